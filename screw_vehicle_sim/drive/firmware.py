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


import numpy as np
from numba import njit
from pydantic import Field

from ..config import Params
from .slots import ArraySlot

# a PID channel's fields in its int64 array (``PidState``; rows of the chain's state)
TARGET, ENCODER, PREV_ENC, PREV_INPUT, ITERM, OUTPUT, MOVING = range(7)
PID_FIELDS = 7
# the gains' array (``FirmwareParams.gains``)
KP, KD, KI, KO, MAX_PWM = range(5)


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

    def gains(self) -> np.ndarray:
        """(5,) int64: KP, KD, KI, KO, MAX_PWM, as the kernels take them. (Made on each call: an
        array cached on the model would make two models' ``==`` raise.)"""
        return np.array([self.kp, self.kd, self.ki, self.ko, self.max_pwm], np.int64)


class PidState:
    """``SetPointInfo`` of one motor, plus the firmware's ``moving`` flag: named views of an
    int64 array of ``PID_FIELDS`` (its own, or a row of a chain's state that the kernels step)."""

    target_ticks_per_frame = ArraySlot("fields", TARGET)
    encoder = ArraySlot("fields", ENCODER)
    prev_enc = ArraySlot("fields", PREV_ENC)
    prev_input = ArraySlot("fields", PREV_INPUT)
    iterm = ArraySlot("fields", ITERM)
    output = ArraySlot("fields", OUTPUT)
    moving = ArraySlot("fields", MOVING, bool)

    def __init__(self, target_ticks_per_frame: int = 0, moving: bool = False, *, fields: np.ndarray | None = None):
        """A new channel's state, or (``fields``) the view of one that exists."""
        if fields is not None and (target_ticks_per_frame or moving):
            raise ValueError("PidState: either values for a new state or the fields of one that exists")
        self.fields = np.zeros(PID_FIELDS, np.int64) if fields is None else fields
        if fields is None:
            self.target_ticks_per_frame, self.moving = target_ticks_per_frame, moving

    def __eq__(self, other):
        return isinstance(other, PidState) and np.array_equal(self.fields, other.fields)

    def __repr__(self):
        return (f"PidState(target_ticks_per_frame={self.target_ticks_per_frame}, encoder={self.encoder}, "
                f"prev_enc={self.prev_enc}, prev_input={self.prev_input}, iterm={self.iterm}, "
                f"output={self.output}, moving={self.moving})")


@njit(cache=True)
def c_div(a, b):
    """C integer division (truncates toward zero; Python's // floors)."""
    q = abs(a) // abs(b)
    return q if (a >= 0) == (b >= 0) else -q


@njit(cache=True)
def reset_pid(pid, encoder_ticks):
    """``resetPID()`` of the fields ``pid``."""
    pid[TARGET] = 0
    pid[ENCODER] = encoder_ticks
    pid[PREV_ENC] = encoder_ticks
    pid[OUTPUT] = 0
    pid[PREV_INPUT] = 0
    pid[ITERM] = 0


@njit(cache=True)
def do_pid(pid, gains):
    """``doPID()``: one frame of the incremental PID, on integers (module doc)."""
    inp = pid[ENCODER] - pid[PREV_ENC]
    error = pid[TARGET] - inp
    output = c_div(gains[KP] * error - gains[KD] * (inp - pid[PREV_INPUT]) + pid[ITERM], gains[KO])
    pid[PREV_ENC] = pid[ENCODER]
    output += pid[OUTPUT]
    max_pwm = gains[MAX_PWM]
    if output >= max_pwm:
        output = max_pwm
    elif output <= -max_pwm:
        output = -max_pwm
    else:
        pid[ITERM] += gains[KI] * error  # integrate only while unsaturated (anti-windup)
    pid[OUTPUT] = output
    pid[PREV_INPUT] = inp


@njit(cache=True)
def update_pid(pid, gains, encoder_ticks):
    """``updatePID()``: whether the motor is moving, in which case its new PWM is
    ``pid[OUTPUT]`` (when not, the motors keep their last setting)."""
    pid[ENCODER] = encoder_ticks
    if pid[MOVING] == 0:
        if pid[PREV_INPUT] != 0:  # reset once after a stop, to avoid a start-up spike
            reset_pid(pid, encoder_ticks)
        return False
    do_pid(pid, gains)
    return True


@njit(cache=True)
def motor_speeds_command(pid, ticks_per_frame, encoder_ticks):
    """The ``m`` command for this motor; returns whether the motor now runs (``moving``)."""
    if ticks_per_frame == 0:  # a single chain treats 0 as "m 0 0": stop and reset
        reset_pid(pid, encoder_ticks)
        pid[MOVING] = 0
    else:
        pid[MOVING] = 1
    pid[TARGET] = ticks_per_frame
    return pid[MOVING] != 0


@njit(cache=True)
def auto_stop(pid, encoder_ticks):
    """AUTO_STOP: motors to 0, ``moving = 0``. The firmware resets the PID on its next frame; we
    reset at once (same effect) so the set-point reads 0 immediately."""
    pid[MOVING] = 0
    reset_pid(pid, encoder_ticks)


def host_ticks_per_frame(rpm: float, counts_per_rev: float, host_loop_rate_hz: float) -> int:
    """diffdrive_arduino's set-point in ticks per frame, truncated toward zero as its int cast."""
    return int(rpm / 60.0 * counts_per_rev / host_loop_rate_hz)


@njit(cache=True)
def pwm_to_power(pwm, max_pwm):
    """Firmware PWM (+-MAX_PWM) -> Sabertooth power (+-127), in C integer arithmetic."""
    return c_div(pwm * 127, max_pwm)
