"""One screw's drive chain: rpm set-point -> firmware PID -> Sabertooth -> gearmotor -> joint torque.

The chain reads the joint (angle and speed, owned by the rigid-body solver) and returns the torque
on it. One ``step`` per solver step, in this order: the encoder follows the joint angle; AUTO_STOP;
a PID frame if one is due (its PWM goes to the Sabertooth as a packet and becomes a held voltage);
then the gearmotor torque at the current joint speed, averaged over the step, in which any frame
falling due runs at its own time (the encoder read at the joint's angle then). The voltage is a
zero-order hold over the 33 ms frame; the serial latency of the packet (~4 ms at 9600 baud) is
neglected.

The arithmetic is compiled (numba) and is the chain's only implementation: ``step`` steps one
chain, ``step_chains`` a craft's chains in one call, on the state's arrays (``DriveState``).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numba import njit
from pydantic import Field

from ..config import Params
from ..errors import ConfigError
from . import firmware as fw
from .encoder import EncoderState, count
from .firmware import (FirmwareParams, PidState, auto_stop, host_ticks_per_frame, motor_speeds_command,
                       pwm_to_power, update_pid)
from .motor import GearmotorParams, reflected_inertia_kg_m2, torque_and_current
from .sabertooth import SabertoothParams, clamp_power, duty, power_to_voltage
from .slots import ArraySlot

RPM_PER_RAD_S = 60.0 / (2.0 * math.pi)

# A chain's state: an int64 array (clock, the next frame, the last command, the Sabertooth power
# in effect, the encoder's ticks, then the PID's fields) and a float64 array (the joint angle the
# encoder last read, the encoder's fraction, the set-point); a row a chain for several.
TIME_NS, NEXT_PID_NS, LAST_COMMAND_NS, POWER, TICKS, PID = range(6)
INT_FIELDS = PID + fw.PID_FIELDS
JOINT_ANGLE, FRACTION, RPM_SETPOINT = range(3)
FLOAT_FIELDS = 3
# the kernels' constants (``DriveParams.kernel_constants``): int64 (the firmware's gains at
# their ``firmware.KP ..`` places, then its clocks) and float64 (gearmotor, driver, encoder)
PID_INTERVAL_NS, AUTO_STOP_NS = 5, 6
(RESISTANCE, K_E, K_T, FRICTION_CURRENT, GEAR_RATIO, EFFICIENCY, SUPPLY_V, SOURCE_RESISTANCE, CURRENT_LIMIT,
 ROTOR_INERTIA, COUNTS_PER_REV) = range(11)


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

    def kernel_constants(self) -> tuple[np.ndarray, np.ndarray]:
        """(int64, float64) constants of the chain's kernels (module constants name the entries).
        (Made on each call, as ``FirmwareParams.gains``: ``CraftDrives`` keeps its own.)"""
        f, c, d = self.firmware, self.motor.constants, self.driver
        ints = np.concatenate([f.gains(), [f.pid_interval_ns, round(f.auto_stop_s * 1e9)]]).astype(np.int64)
        floats = np.array([c.resistance_ohm, c.k_e_v_s_rad, c.k_t_nm_a, c.friction_current_a, c.gear_ratio,
                           c.efficiency, d.supply_v, d.source_resistance_ohm,
                           math.inf if d.current_limit_a is None else d.current_limit_a,
                           self.motor.rotor_inertia_kg_m2, self.motor.counts_per_output_rev], float)
        return ints, floats


class DriveState:
    """Mutable state of one chain: named views of its int64 and float64 arrays (module
    constants; its own, or a row of a craft's chains). ``power`` is the Sabertooth power in
    effect."""

    time_ns = ArraySlot("ints", TIME_NS)
    next_pid_ns = ArraySlot("ints", NEXT_PID_NS)
    last_command_ns = ArraySlot("ints", LAST_COMMAND_NS)
    power = ArraySlot("ints", POWER)
    joint_angle_rad = ArraySlot("floats", JOINT_ANGLE, float)
    rpm_setpoint = ArraySlot("floats", RPM_SETPOINT, float)

    def __init__(self, counts_per_rev: float, ints: np.ndarray | None = None, floats: np.ndarray | None = None):
        self.counts_per_rev = float(counts_per_rev)
        self.ints = np.zeros(INT_FIELDS, np.int64) if ints is None else ints
        self.floats = np.zeros(FLOAT_FIELDS) if floats is None else floats

    @property
    def pid(self) -> PidState:
        return PidState(fields=self.ints[PID:])

    @property
    def encoder(self) -> EncoderState:
        return EncoderState(self.counts_per_rev, ticks_at=self.ints[TICKS:TICKS + 1],
                            fraction_at=self.floats[FRACTION:FRACTION + 1])

    def __eq__(self, other):
        return (isinstance(other, DriveState) and self.counts_per_rev == other.counts_per_rev
                and np.array_equal(self.ints, other.ints) and np.array_equal(self.floats, other.floats))

    def __repr__(self):
        return (f"DriveState(time_ns={self.time_ns}, next_pid_ns={self.next_pid_ns}, "
                f"last_command_ns={self.last_command_ns}, power={self.power}, ticks={self.encoder.ticks}, "
                f"joint_angle_rad={self.joint_angle_rad!r}, rpm_setpoint={self.rpm_setpoint!r}, pid={self.pid!r})")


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

    @classmethod
    def of_row(cls, row) -> "DriveSample":
        """The sample a kernel wrote as a row of ``SAMPLE_FIELDS`` floats."""
        return cls(*(float(x) for x in row[:_FIRST_INT]), *(int(x) for x in row[_FIRST_INT:]))


SAMPLE_FIELDS = len(DriveSample._fields)
_FIRST_INT = DriveSample._fields.index("power")
S_TIME, S_ANGLE, S_RPM, S_CURRENT, S_TORQUE, S_MECH_POWER, S_VOLTAGE, S_POWER, S_TICKS, S_TARGET = range(SAMPLE_FIELDS)


def new_state(params: DriveParams, joint_angle_rad: float = 0.0) -> DriveState:
    state = DriveState(params.motor.counts_per_output_rev)
    state.next_pid_ns = params.firmware.pid_interval_ns
    state.joint_angle_rad = joint_angle_rad
    return state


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
    if not motor_speeds_command(state.ints[PID:], ticks, state.ints[TICKS]):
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


@njit(cache=True)
def _read_encoder(ints, floats, angle_rad, counts_per_rev):
    """The encoder follows the joint to ``angle_rad``."""
    ints[TICKS], floats[FRACTION] = count(ints[TICKS], floats[FRACTION], angle_rad - floats[JOINT_ANGLE],
                                          counts_per_rev)
    floats[JOINT_ANGLE] = angle_rad


@njit(cache=True)
def _pid_frame(ints, iconst):
    """The firmware's frame due now: the PID on the encoder count, its PWM to the Sabertooth as
    the packet's 7-bit power (``sabertooth.clamp_power``)."""
    ints[NEXT_PID_NS] += iconst[PID_INTERVAL_NS]
    pid = ints[PID:]
    if update_pid(pid, iconst, ints[TICKS]):
        ints[POWER] = clamp_power(pwm_to_power(pid[fw.OUTPUT], iconst[fw.MAX_PWM]))


@njit(cache=True)
def _firmware_tick(ints, floats, iconst):
    if ints[PID + fw.MOVING] != 0 and ints[TIME_NS] - ints[LAST_COMMAND_NS] > iconst[AUTO_STOP_NS]:
        auto_stop(ints[PID:], ints[TICKS])
        ints[POWER] = 0
        floats[RPM_SETPOINT] = 0.0
    while ints[TIME_NS] >= ints[NEXT_PID_NS]:
        _pid_frame(ints, iconst)


@njit(cache=True)
def _motor(power, joint_speed_rad_s, fconst, friction_speed):
    """(torque, current, voltage) of the gearmotor at a Sabertooth power and joint speed; the bus
    sags by R_s I_bus, I_bus = duty x motor current: R_s appears as duty^2 R_s in series."""
    voltage_v = power_to_voltage(power, fconst[SUPPLY_V])
    d = duty(power)
    torque_nm, current_a = torque_and_current(
        voltage_v, joint_speed_rad_s, fconst[RESISTANCE], fconst[K_E], fconst[K_T], fconst[FRICTION_CURRENT],
        fconst[GEAR_RATIO], fconst[EFFICIENCY], d ** 2 * fconst[SOURCE_RESISTANCE], fconst[CURRENT_LIMIT],
        friction_speed)
    return torque_nm, current_a, voltage_v


@njit(cache=True)
def step_chain(ints, floats, iconst, fconst, dt_ns, dt_s, joint_angle_rad, joint_speed_rad_s, sample):
    """``step`` on a chain's arrays; writes its ``DriveSample`` into ``sample`` (SAMPLE_FIELDS,)."""
    _read_encoder(ints, floats, joint_angle_rad, fconst[COUNTS_PER_REV])
    _firmware_tick(ints, floats, iconst)
    start_ns, start_power, start_ticks = ints[TIME_NS], ints[POWER], ints[TICKS]
    end_ns = start_ns + dt_ns
    # The torque is held over the step: below the motor speed that kinetic friction, back-driven
    # through the gearbox (1 / efficiency), takes from the rotor's own inertia in one step, held
    # friction would reverse the joint and leave it hunting about zero (0.02 rad/s at 2 ms), so it
    # ramps to zero up to twice that speed, a viscous friction well inside a step's stability
    # (0.8 rpm at the screw at 2 ms; ``run_on_joint`` also stops the joint at zero).
    j_rotor = fconst[ROTOR_INERTIA]
    friction_speed = (2.0 * dt_s * fconst[K_T] * fconst[FRICTION_CURRENT] / (fconst[EFFICIENCY] * j_rotor)
                      if j_rotor > 0.0 else 0.0)
    torque_ns = current_ns = voltage_ns = 0.0  # time integrals over the step [x ns]
    piece_ns = start_ns
    while True:  # the step in pieces of constant Sabertooth power, split at the frames inside it
        until_ns = min(ints[NEXT_PID_NS], end_ns)
        torque_nm, current_a, voltage_v = _motor(ints[POWER], joint_speed_rad_s, fconst, friction_speed)
        torque_ns += torque_nm * (until_ns - piece_ns)
        current_ns += current_a * (until_ns - piece_ns)
        voltage_ns += voltage_v * (until_ns - piece_ns)
        if until_ns >= end_ns:
            break
        _read_encoder(ints, floats, joint_angle_rad + joint_speed_rad_s * (until_ns - start_ns) * 1e-9,
                      fconst[COUNTS_PER_REV])
        ints[TIME_NS] = piece_ns = until_ns
        _pid_frame(ints, iconst)
    span_ns = end_ns - start_ns
    torque_nm = torque_ns / span_ns
    sample[S_TIME] = start_ns * 1e-9
    sample[S_ANGLE] = joint_angle_rad
    sample[S_RPM] = joint_speed_rad_s * RPM_PER_RAD_S
    sample[S_CURRENT] = current_ns / span_ns
    sample[S_TORQUE] = torque_nm
    sample[S_MECH_POWER] = torque_nm * joint_speed_rad_s
    sample[S_VOLTAGE] = voltage_ns / span_ns
    sample[S_POWER] = start_power
    sample[S_TICKS] = start_ticks
    sample[S_TARGET] = ints[PID + fw.TARGET]
    ints[TIME_NS] = end_ns


@njit(cache=True)
def step_chains(ints, floats, iconst, fconst, dt_ns, dt_s, joint_angle_rad, joint_speed_rad_s, samples):
    """``step_chain`` on each row of a craft's chains (one call for all: the interval's cost);
    False, and nothing stepped, where a joint's angle or speed is not finite."""
    for k in range(ints.shape[0]):
        if not (math.isfinite(joint_angle_rad[k]) and math.isfinite(joint_speed_rad_s[k])):
            return False
    for k in range(ints.shape[0]):
        step_chain(ints[k], floats[k], iconst, fconst, dt_ns, dt_s, joint_angle_rad[k], joint_speed_rad_s[k],
                   samples[k])
    return True


def non_finite_joint(angle_rad, speed_rad_s) -> ConfigError:
    """The error of a step given a joint that is not finite (the chain stays as it was)."""
    return ConfigError(f"joint_angle_rad, joint_speed_rad_s: must be finite (got {angle_rad!r} rad, "
                       f"{speed_rad_s!r} rad/s)")


def step_ns(dt_s: float) -> int:
    """A step's length on the firmware's clock [ns]; refuses what it cannot count."""
    if not (math.isfinite(dt_s) and dt_s >= 1e-9):  # the firmware's clock counts nanoseconds
        raise ConfigError(f"dt_s: must be a finite number >= 1e-9 s (got {dt_s!r})")
    return round(dt_s * 1e9)


def step(params: DriveParams, state: DriveState, dt_s: float, joint_angle_rad: float,
         joint_speed_rad_s: float) -> DriveSample:
    """Advance the chain by ``dt_s`` from the joint state at the step's start; the returned
    ``joint_torque_nm`` (and ``current_a``, ``voltage_v``) is the mean over the step and acts on
    the joint over it. A firmware frame due inside the step runs at its own time, reading the
    encoder at the angle the joint has turned to by then (at ``joint_speed_rad_s``): the
    firmware's 33 ms clock, not the step's, sets the windows its PID counts ticks over (run at
    the next step's start, a frame would count 40 ms of ticks every sixth frame at 8 ms steps, a
    21 % error in the speed it regulates); the voltage it sets acts from then on."""
    dt_ns = step_ns(dt_s)
    if not (math.isfinite(joint_angle_rad) and math.isfinite(joint_speed_rad_s)):
        raise non_finite_joint(joint_angle_rad, joint_speed_rad_s)  # before anything moves
    sample = np.empty(SAMPLE_FIELDS)
    step_chain(state.ints, state.floats, *params.kernel_constants(), dt_ns, float(dt_s), float(joint_angle_rad),
               float(joint_speed_rad_s), sample)
    return DriveSample.of_row(sample)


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
