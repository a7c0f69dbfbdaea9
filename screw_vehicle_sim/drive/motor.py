"""Brushed DC gearmotor: datasheet figures -> motor constants -> output torque and current.

Model, on the motor shaft (speed w_m = N w, N the gear ratio, w the output shaft speed):

    V = R I + k_e w_m                      (steady electrical state)
    tau_m = k_t (I - I_0 sgn w_m)          (no-load current I_0 = Coulomb friction of motor+gearbox)
    tau_out = eta N tau_m   when the motor drives the load (tau_m w_m >= 0),
    tau_out = N tau_m / eta when the load drives the motor (braking, back-driving),

so the gearbox always takes the fraction (1 - eta) of the power flowing through it, in either
direction, and never creates energy. k_t = k_e in SI units (an ideal DC machine, energy balance);
R, k_e and eta then follow from the four datasheet figures (rated voltage, no-load speed and current,
stall torque and current): the torque-speed line passes exactly through the datasheet no-load
point and the (extrapolated) stall point. Textbook DC-motor model, e.g. Hughes & Drury, "Electric
Motors and Drives", 5th ed., ch. 3.

Inductance is neglected: for a motor of this size L ~ 1 mH and R ~ 2 ohm give L/R ~ 0.5 ms, far
below both the mechanical time constant (~80 ms with the reflected rotor inertia) and the 33 ms
firmware frame over which the voltage is held constant.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

from numba import njit
from pydantic import Field, model_validator

from ..config import Params

KGF_CM_NM = 9.80665e-2  # 1 kgf cm in N m (Pololu quotes torques in kg cm / kg mm)


class GearmotorParams(Params):
    """Datasheet figures of one gearmotor with encoder, at its rated voltage.

    Defaults: Pololu item #4753, "50:1 Metal Gearmotor 37Dx70L mm 12V with 64 CPR Encoder
    (Helical Pinion)", from the Pololu "37D Metal Gearmotors" datasheet (rev 1.2) performance table
    at 12 V: 200 rpm and 0.2 A no-load, stall (extrapolated) 210 kg mm (2.06 N m) and 5.5 A,
    gear ratio 50:1 (the table gives the non-round ratios exactly, e.g. 102.08 and 131.25, and this
    one as 50), 64 counts per motor revolution (x4). Datasheet-class typical values, not measured
    on the lab's motors. 200 rpm no-load leaves headroom for ~120 rpm on a 50 mm screw under load.
    """

    rated_v: float = Field(12.0, gt=0.0, le=48.0)
    no_load_rpm: float = Field(200.0, gt=0.0, le=1e5)
    no_load_current_a: float = Field(0.2, ge=0.0)
    stall_torque_nm: float = Field(21.0 * KGF_CM_NM, gt=0.0)
    stall_current_a: float = Field(5.5, gt=0.0)
    gear_ratio: float = Field(50.0, gt=0.0, le=1e4)
    encoder_counts_per_motor_rev: int = Field(64, gt=0)
    # Not published by Pololu: an estimate for a ~20 mm x 25 mm armature (~60 g). Reflected to the
    # output it is N^2 J = 7.5e-3 kg m^2 and dominates the inertia of a small screw.
    rotor_inertia_kg_m2: float = Field(3.0e-6, ge=0.0)

    @model_validator(mode="after")
    def _consistent(self):
        if self.no_load_current_a >= self.stall_current_a:
            raise ValueError(f"no_load_current_a: must be < stall_current_a = {self.stall_current_a} A "
                             f"(got {self.no_load_current_a})")
        eta = _implied_efficiency(self)
        if not 0.0 < eta <= 1.0:
            raise ValueError(f"stall_torque_nm: {self.stall_torque_nm:.4g} N m implies a gearbox efficiency "
                             f"of {eta:.3f}, outside (0, 1]; check it against the no-load speed and currents")
        return self

    @property
    def counts_per_output_rev(self) -> float:
        """Encoder counts per output-shaft revolution: x4 counts per motor revolution x exact ratio."""
        return self.encoder_counts_per_motor_rev * self.gear_ratio

    @property
    def no_load_rad_s(self) -> float:
        return self.no_load_rpm * 2.0 * math.pi / 60.0

    @cached_property
    def constants(self) -> "MotorConstants":
        """``motor_constants`` of these figures, computed once (the drive chain reads them every
        step; a cache keyed on the model would hash and compare its fields every time)."""
        return motor_constants(self)


@dataclass(frozen=True)
class MotorConstants:
    """Constants derived from GearmotorParams (motor-shaft quantities unless named otherwise)."""

    resistance_ohm: float
    k_e_v_s_rad: float
    k_t_nm_a: float
    friction_current_a: float
    gear_ratio: float
    efficiency: float


def _back_emf_constant(p: GearmotorParams) -> float:
    resistance = p.rated_v / p.stall_current_a
    return (p.rated_v - p.no_load_current_a * resistance) / (p.gear_ratio * p.no_load_rad_s)


def _implied_efficiency(p: GearmotorParams) -> float:
    k = _back_emf_constant(p)
    return p.stall_torque_nm / (p.gear_ratio * k * (p.stall_current_a - p.no_load_current_a))


def motor_constants(p: GearmotorParams) -> MotorConstants:
    """R = V/I_stall; k_e from the no-load point; k_t = k_e; eta so that the stall torque matches."""
    k = _back_emf_constant(p)
    return MotorConstants(resistance_ohm=p.rated_v / p.stall_current_a, k_e_v_s_rad=k, k_t_nm_a=k,
                          friction_current_a=p.no_load_current_a, gear_ratio=p.gear_ratio,
                          efficiency=_implied_efficiency(p))


def motor_torque_nm(voltage_v: float, shaft_speed_rad_s: float, c: MotorConstants,
                    series_resistance_ohm: float = 0.0, current_limit_a: float | None = None,
                    friction_speed_rad_s: float = 0.0) -> tuple[float, float]:
    """Output-shaft torque [N m] and winding current [A] at a terminal voltage and output speed.
    ``series_resistance_ohm``: resistance in series with the winding (a sagging supply seen
    through the driver); ``current_limit_a``: the driver holds the current under it;
    ``friction_speed_rad_s``: motor-shaft speed below which the kinetic friction ramps down to
    zero in proportion (``chain.step``: what an explicit step needs to not reverse the rotor)."""
    return torque_and_current(float(voltage_v), float(shaft_speed_rad_s), c.resistance_ohm, c.k_e_v_s_rad,
                              c.k_t_nm_a, c.friction_current_a, c.gear_ratio, c.efficiency,
                              float(series_resistance_ohm), math.inf if current_limit_a is None else current_limit_a,
                              float(friction_speed_rad_s))


@njit(cache=True)
def torque_and_current(voltage_v, shaft_speed_rad_s, resistance_ohm, k_e, k_t, friction_current_a, gear_ratio,
                       efficiency, series_resistance_ohm, current_limit_a, friction_speed_rad_s):
    """``motor_torque_nm`` of the constants one by one (the drive chain's kernel; no limit: inf)."""
    w_m = gear_ratio * shaft_speed_rad_s
    current_a = (voltage_v - k_e * w_m) / (resistance_ohm + series_resistance_ohm)
    if abs(current_a) > current_limit_a:
        current_a = math.copysign(current_limit_a, current_a)
    if w_m != 0.0:
        friction_a = friction_current_a * min(1.0, abs(w_m) / friction_speed_rad_s) if friction_speed_rad_s > 0.0 \
            else friction_current_a
        tau_m = k_t * (current_a - math.copysign(friction_a, w_m))
    else:
        # At rest friction is static: it cancels the electromagnetic torque up to k_t I_0.
        excess_a = max(abs(current_a) - friction_current_a, 0.0)
        tau_m = k_t * math.copysign(excess_a, current_a)
    driving = tau_m * w_m >= 0.0
    ratio = gear_ratio * (efficiency if driving else 1.0 / efficiency)
    return ratio * tau_m, current_a


def reflected_inertia_kg_m2(p: GearmotorParams) -> float:
    """Rotor inertia seen at the output shaft, N^2 J_rotor (add it to the screw's inertia)."""
    return p.gear_ratio ** 2 * p.rotor_inertia_kg_m2
