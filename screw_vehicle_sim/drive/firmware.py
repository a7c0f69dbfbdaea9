"""ros_arduino_bridge base controller: the ``m`` command, the PID frame, AUTO_STOP, PWM -> Sabertooth.

Reproduces joshnewans/ros_arduino_bridge@210a122 (``ROSArduinoBridge.ino``, ``diff_controller.h``),
including its integer arithmetic, because the quantization is part of what the craft does:

    input  = Encoder - PrevEnc                       (ticks in this frame)
    Perror = TargetTicksPerFrame - input
    output = (Kp*Perror - Kd*(input - PrevInput) + ITerm) / Ko + output_prev   (C division)
    clamp to +-MAX_PWM, else ITerm += Ki*Perror

i.e. an incremental ("velocity form") PID: Kp/Ko acts as integral gain on the PWM, Kd/Ko as a
proportional gain on the measured speed, with the derivative on the measurement (no kick).
Frames: ``PID_INTERVAL = 1000 / PID_RATE`` integer ms, so 33 ms at 30 Hz (30.3 Hz, not 30).
``m a b`` sets the target (integer ticks per frame, ``atoi``); ``m 0 0`` stops and resets the PID.
No ``m`` for more than AUTO_STOP_INTERVAL (2000 ms): motors to 0, ``moving = 0``.

The stock firmware has no Sabertooth driver; we assume the lab's ``setMotorSpeed(i, spd)`` maps
the PWM range onto the Sabertooth's: ``power = spd * 127 / MAX_PWM`` (C division), then
``Sabertooth::motor`` clamps to +-126. With MAX_PWM = 255 one power step is two PWM steps.
The host (diffdrive_arduino) converts its set-point with ``(int)(rad_s / rad_per_count / loop_rate)``,
truncating toward zero and assuming exactly 30 Hz frames.
"""
from __future__ import annotations

from dataclasses import dataclass

from pydantic import Field

from ..config import Params


class FirmwareParams(Params):
    """#defines and PID gains of the firmware, and the host's assumed loop rate."""

    pid_rate_hz: int = Field(30, gt=0, le=1000)
    kp: int = 20
    kd: int = 12
    ki: int = 0
    ko: int = Field(50, ge=1)
    max_pwm: int = Field(255, gt=0, le=32767)
    auto_stop_s: float = Field(2.0, gt=0.0)
    host_loop_rate_hz: float = Field(30.0, gt=0.0)  # diffdrive_arduino loop_rate

    @property
    def pid_interval_ns(self) -> int:
        return (1000 // self.pid_rate_hz) * 1_000_000  # integer ms, as the firmware computes it


@dataclass
class PidState:
    """``SetPointInfo`` of one motor, plus the firmware's ``moving`` flag."""

    target_ticks_per_frame: int = 0
    encoder: int = 0
    prev_enc: int = 0
    prev_input: int = 0
    iterm: int = 0
    output: int = 0
    moving: bool = False


def c_div(a: int, b: int) -> int:
    """C integer division (truncates toward zero; Python's // floors)."""
    q = abs(a) // abs(b)
    return q if (a >= 0) == (b >= 0) else -q


def reset_pid(s: PidState, encoder_ticks: int) -> None:
    """``resetPID()``."""
    s.target_ticks_per_frame = 0
    s.encoder = s.prev_enc = encoder_ticks
    s.output = s.prev_input = s.iterm = 0


def do_pid(p: FirmwareParams, s: PidState) -> None:
    """``doPID()``: one frame of the incremental PID, on integers."""
    inp = s.encoder - s.prev_enc
    error = s.target_ticks_per_frame - inp
    output = c_div(p.kp * error - p.kd * (inp - s.prev_input) + s.iterm, p.ko)
    s.prev_enc = s.encoder
    output += s.output
    if output >= p.max_pwm:
        output = p.max_pwm
    elif output <= -p.max_pwm:
        output = -p.max_pwm
    else:
        s.iterm += p.ki * error  # integrate only while unsaturated (anti-windup)
    s.output = output
    s.prev_input = inp


def update_pid(p: FirmwareParams, s: PidState, encoder_ticks: int) -> int | None:
    """``updatePID()``: the new PWM, or None when not moving (motors keep their last setting)."""
    s.encoder = encoder_ticks
    if not s.moving:
        if s.prev_input != 0:  # reset once after a stop, to avoid a start-up spike
            reset_pid(s, encoder_ticks)
        return None
    do_pid(p, s)
    return s.output


def motor_speeds_command(s: PidState, ticks_per_frame: int, encoder_ticks: int) -> bool:
    """The ``m`` command for this motor; returns whether the motor now runs (``moving``)."""
    if ticks_per_frame == 0:  # a single chain treats 0 as "m 0 0": stop and reset
        reset_pid(s, encoder_ticks)
        s.moving = False
    else:
        s.moving = True
    s.target_ticks_per_frame = int(ticks_per_frame)
    return s.moving


def auto_stop(s: PidState, encoder_ticks: int) -> None:
    """AUTO_STOP: motors to 0, ``moving = 0``. The firmware resets the PID on its next frame; we
    reset at once (same effect) so the set-point reads 0 immediately."""
    s.moving = False
    reset_pid(s, encoder_ticks)


def host_ticks_per_frame(rpm: float, counts_per_rev: float, host_loop_rate_hz: float) -> int:
    """diffdrive_arduino's set-point in ticks per frame, truncated toward zero as its int cast."""
    return int(rpm / 60.0 * counts_per_rev / host_loop_rate_hz)


def pwm_to_power(pwm: int, max_pwm: int) -> int:
    """Firmware PWM (+-MAX_PWM) -> Sabertooth power (+-127), in C integer arithmetic."""
    return c_div(pwm * 127, max_pwm)
