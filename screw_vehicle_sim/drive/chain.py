"""One screw's drive chain: rpm set-point -> firmware PID -> Sabertooth -> gearmotor -> joint torque.

The chain reads the joint (angle and speed, owned by the rigid-body solver) and returns the torque
on it. One ``step`` per solver step, in this order: the encoder follows the joint angle; AUTO_STOP;
a PID frame if one is due (its PWM goes to the Sabertooth as a packet and becomes a held voltage);
then the gearmotor torque at the current joint speed, averaged over the step, in which any frame
falling due runs at its own time (the encoder read at the joint's angle then). The voltage is a
zero-order hold over the 33 ms frame; the serial latency of the packet (~4 ms at 9600 baud) is
neglected.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import NamedTuple

from pydantic import Field

from ..config import Params
from ..errors import ConfigError
from .encoder import EncoderState
from .firmware import (FirmwareParams, PidState, auto_stop, host_ticks_per_frame,
                       motor_speeds_command, pwm_to_power, update_pid)
from .motor import GearmotorParams, motor_torque_nm, reflected_inertia_kg_m2
from .sabertooth import (SabertoothParams, clamp_power, duty, motor_packet, parse_packet, power_to_voltage,
                         signed_power)

RPM_PER_RAD_S = 60.0 / (2.0 * math.pi)


class DriveParams(Params):
    """Gearmotor + encoder, Sabertooth channel, firmware."""

    motor: GearmotorParams = Field(default_factory=GearmotorParams)
    driver: SabertoothParams = Field(default_factory=SabertoothParams)
    firmware: FirmwareParams = Field(default_factory=FirmwareParams)
    # Encoder counts per screw revolution the host software converts rpm with; None: the
    # motor's exact value. It differs when the gearbox's true ratio is not the catalogue one.
    host_counts_per_rev: float | None = Field(None, gt=0.0)

    @property
    def host_cpr(self) -> float:
        return self.host_counts_per_rev or self.motor.counts_per_output_rev


@dataclass
class DriveState:
    """Mutable state of one chain. ``power`` is the Sabertooth power in effect."""

    encoder: EncoderState
    pid: PidState = field(default_factory=PidState)
    time_ns: int = 0
    next_pid_ns: int = 0
    last_command_ns: int = 0
    joint_angle_rad: float = 0.0
    power: int = 0
    rpm_setpoint: float = 0.0


class DriveSample(NamedTuple):
    """What is recorded per screw per step: the joint and the encoder at the step's start, the
    motor's current, torque, power and voltage as means over the step. (A named tuple: made
    every step for every screw: a third of a frozen dataclass's cost.)"""

    time_s: float
    screw_angle_rad: float
    screw_rpm: float
    current_a: float
    joint_torque_nm: float
    mech_power_w: float  # joint torque x joint angular speed
    voltage_v: float
    power: int  # Sabertooth signed power at the step's start
    encoder_ticks: int
    target_ticks_per_frame: int


def new_state(params: DriveParams, joint_angle_rad: float = 0.0) -> DriveState:
    return DriveState(encoder=EncoderState(params.motor.counts_per_output_rev),
                      next_pid_ns=params.firmware.pid_interval_ns, joint_angle_rad=joint_angle_rad)


def check_rpm(params: DriveParams, rpm: float) -> float:
    """The allowed set-points: finite and within +-no-load rpm (more cannot be reached)."""
    limit = params.motor.no_load_rpm
    try:
        ok = math.isfinite(float(rpm)) and abs(float(rpm)) <= limit
    except (TypeError, ValueError):
        ok = False
    if not ok:
        raise ConfigError(f"rpm: must be a finite number in [{-limit:g}, {limit:g}] rpm, "
                          f"the motor's no-load speed (got {rpm!r})")
    return float(rpm)


def command_rpm(params: DriveParams, state: DriveState, rpm: float) -> int:
    """Send a set-point as the host does (``m <ticks per frame>``); returns the ticks sent."""
    rpm = check_rpm(params, rpm)
    ticks = host_ticks_per_frame(rpm, params.host_cpr, params.firmware.host_loop_rate_hz)
    state.rpm_setpoint = rpm
    state.last_command_ns = state.time_ns
    if not motor_speeds_command(state.pid, ticks, state.encoder.ticks):
        state.power = 0  # setMotorSpeeds(0, 0)
    return ticks


def direct_power(state: DriveState, power: int) -> None:
    """The host drives the Sabertooth itself (packet serial, e.g. ``Sabertooth::motor``): the
    firmware's PID is out of the loop and the driver holds ``power`` until the next packet, or
    until an ``m`` command hands the motor back to the PID. (The driver's own serial timeout,
    off by default, is not modelled.)"""
    state.pid.moving = False
    state.power = clamp_power(int(power))
    state.rpm_setpoint = 0.0


def _pid_frame(params: DriveParams, state: DriveState) -> None:
    """The firmware's frame due now: the PID on the encoder count, its PWM to the Sabertooth."""
    fw = params.firmware
    state.next_pid_ns += fw.pid_interval_ns
    pwm = update_pid(fw, state.pid, state.encoder.ticks)
    if pwm is not None:
        # Round trip through the bytes, so the 7-bit quantization is the protocol's own.
        drv = params.driver
        sent = motor_packet(drv.address, drv.motor, pwm_to_power(pwm, fw.max_pwm))
        _, command, data = parse_packet(sent)
        state.power = signed_power(command, data)[1]


def _firmware_tick(params: DriveParams, state: DriveState) -> None:
    fw = params.firmware
    if state.pid.moving and state.time_ns - state.last_command_ns > round(fw.auto_stop_s * 1e9):
        auto_stop(state.pid, state.encoder.ticks)
        state.power = 0
        state.rpm_setpoint = 0.0
    while state.time_ns >= state.next_pid_ns:
        _pid_frame(params, state)


def step(params: DriveParams, state: DriveState, dt_s: float, joint_angle_rad: float,
         joint_speed_rad_s: float) -> DriveSample:
    """Advance the chain by ``dt_s`` from the joint state at the step's start; the returned
    ``joint_torque_nm`` (and ``current_a``, ``voltage_v``) is the mean over the step and acts on
    the joint over it. A firmware frame due inside the step runs at its own time, reading the
    encoder at the angle the joint has turned to by then (at ``joint_speed_rad_s``): the
    firmware's 33 ms clock, not the step's, sets the windows its PID counts ticks over (run at
    the next step's start, a frame would count 40 ms of ticks every sixth frame at 8 ms steps, a
    21 % error in the speed it regulates); the voltage it sets acts from then on."""
    if not (math.isfinite(dt_s) and dt_s >= 1e-9):  # the firmware's clock counts nanoseconds
        raise ConfigError(f"dt_s: must be a finite number >= 1e-9 s (got {dt_s!r})")
    if not (math.isfinite(joint_angle_rad) and math.isfinite(joint_speed_rad_s)):
        # checked before anything moves, so the chain stays as it was
        raise ConfigError(f"joint_angle_rad, joint_speed_rad_s: must be finite "
                          f"(got {joint_angle_rad!r} rad, {joint_speed_rad_s!r} rad/s)")
    state.encoder.advance(joint_angle_rad - state.joint_angle_rad)
    state.joint_angle_rad = joint_angle_rad
    _firmware_tick(params, state)
    start_ns, start_power, start_ticks = state.time_ns, state.power, state.encoder.ticks
    end_ns = start_ns + round(dt_s * 1e9)
    drv = params.driver
    # the bus sags by R_s I_bus, I_bus = duty x motor current: R_s appears as duty^2 R_s in series
    c = params.motor.constants
    # The torque is held over the step: below the motor speed that kinetic friction, back-driven
    # through the gearbox (1 / efficiency), takes from the rotor's own inertia in one step, held
    # friction would reverse the joint and leave it hunting about zero (0.02 rad/s at 2 ms), so it
    # ramps to zero up to twice that speed, a viscous friction well inside a step's stability
    # (0.8 rpm at the screw at 2 ms; ``run_on_joint`` also stops the joint at zero).
    j_rotor = params.motor.rotor_inertia_kg_m2
    friction_speed = (2.0 * dt_s * c.k_t_nm_a * c.friction_current_a / (c.efficiency * j_rotor)
                      if j_rotor > 0.0 else 0.0)
    torque_ns = current_ns = voltage_ns = 0.0  # time integrals over the step [x ns]
    piece_ns = start_ns
    while True:  # the step in pieces of constant Sabertooth power, split at the frames inside it
        until_ns = min(state.next_pid_ns, end_ns)
        voltage_v = power_to_voltage(state.power, drv.supply_v)
        torque_nm, current_a = motor_torque_nm(voltage_v, joint_speed_rad_s, c,
                                               duty(state.power) ** 2 * drv.source_resistance_ohm,
                                               drv.current_limit_a, friction_speed)
        torque_ns += torque_nm * (until_ns - piece_ns)
        current_ns += current_a * (until_ns - piece_ns)
        voltage_ns += voltage_v * (until_ns - piece_ns)
        if until_ns >= end_ns:
            break
        angle_rad = joint_angle_rad + joint_speed_rad_s * (until_ns - start_ns) * 1e-9
        state.encoder.advance(angle_rad - state.joint_angle_rad)
        state.joint_angle_rad = angle_rad
        state.time_ns = piece_ns = until_ns
        _pid_frame(params, state)
    span_ns = end_ns - start_ns
    torque_nm = torque_ns / span_ns
    sample = DriveSample(time_s=start_ns * 1e-9, screw_angle_rad=joint_angle_rad,
                         screw_rpm=joint_speed_rad_s * RPM_PER_RAD_S, current_a=current_ns / span_ns,
                         joint_torque_nm=torque_nm, mech_power_w=torque_nm * joint_speed_rad_s,
                         voltage_v=voltage_ns / span_ns, power=start_power, encoder_ticks=start_ticks,
                         target_ticks_per_frame=state.pid.target_ticks_per_frame)
    state.time_ns = end_ns
    return sample


@dataclass
class JointState:
    """A screw joint spinning on its own inertia, for bench runs and tests."""

    inertia_kg_m2: float
    angle_rad: float = 0.0
    speed_rad_s: float = 0.0


def bench_joint(params: DriveParams, screw_inertia_kg_m2: float) -> JointState:
    """Joint with the screw's inertia plus the rotor's, reflected through the gearbox."""
    return JointState(screw_inertia_kg_m2 + reflected_inertia_kg_m2(params.motor))


def run_on_joint(params: DriveParams, state: DriveState, joint: JointState, duration_s: float,
                 dt_s: float = 1e-3, load_torque_nm: float = 0.0, held: bool = False) -> list[DriveSample]:
    """Integrate J dw/dt = tau_motor - tau_load (semi-implicit Euler); ``held`` locks the joint.

    A speed that crosses zero in a step stops at zero, so Coulomb friction cannot make it chatter.
    """
    samples = []
    for _ in range(round(duration_s / dt_s)):
        s = step(params, state, dt_s, joint.angle_rad, joint.speed_rad_s)
        samples.append(s)
        if held:
            continue
        w = joint.speed_rad_s + (s.joint_torque_nm - load_torque_nm) / joint.inertia_kg_m2 * dt_s
        joint.speed_rad_s = 0.0 if w * joint.speed_rad_s < 0.0 else w
        joint.angle_rad += joint.speed_rad_s * dt_s
    return samples
