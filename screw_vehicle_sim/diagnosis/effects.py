"""Effects: named pieces of physics a model may lack, each with parameters that have units,
bounds and an "off" value at which the model is exactly the model without it.

An effect acts through one or more hooks, all optional:

- ``configure(data, values)``: edits the resolved run configuration (a ``RunConfig`` dump) and
  the instrument (``data["mocap"]``, a ``MocapParams`` dump) before they are validated: a
  contact-law coefficient, a bed property, a drive-chain figure, a marker position;
- ``external_load(values, model)``: a load on the craft from outside the terrain and the drive
  (``craft.coupling.ExternalLoad``): a tether, a user's force.

A user's effect is a subclass in the user's own module, registered by one line of the model
file (``plugins: [my_module:MyEffect]``) or by an entry point of the group
``screw_vehicle_sim.effects``; the package is not touched.

The built-in candidates (``BUILTIN``) cover the places the brief names: contact law, craft
forces, drive chain, bed, instrument. Each says in its docstring why it is a candidate for
this craft; ``probe`` is a plausible magnitude where its fingerprint is taken (some effects,
a current limit, do nothing to first order at their off value).
"""
from __future__ import annotations

import importlib
import math
from dataclasses import dataclass
from importlib.metadata import entry_points
from typing import ClassVar

import numpy as np

from ..errors import ConfigError

ACTS_ON = ("contact law", "terrain", "craft forces", "drive chain", "bed", "instrument")
ENTRY_POINT_GROUP = "screw_vehicle_sim.effects"


@dataclass(frozen=True)
class Parameter:
    name: str
    unit: str
    off: float  # the value at which the effect is absent
    lower: float
    upper: float
    probe: float  # a plausible magnitude: where the fingerprint is taken

    def check(self, value, where: str) -> float:
        try:
            v = float(value)
        except (TypeError, ValueError):
            v = math.nan
        if not (math.isfinite(v) and self.lower <= v <= self.upper):
            raise ConfigError(f"{where}.{self.name}: must be a finite number in [{self.lower:g}, {self.upper:g}] "
                              f"{self.unit} (got {value!r})")
        return v


class Effect:
    """Base class of effects (module doc). Subclasses set ``name``, ``acts_on``, ``parameters``
    (and ``backends`` if not both terrains) and override the hooks they use; the class
    docstring is the effect's physical meaning, shown in reports."""

    name: ClassVar[str]
    acts_on: ClassVar[str]
    parameters: ClassVar[tuple[Parameter, ...]]
    backends: ClassVar[frozenset[str]] = frozenset({"dem", "rft"})

    def configure(self, data: dict, values: dict[str, float]) -> None:
        """Edit the resolved run configuration ``data`` (and ``data["mocap"]``) in place."""

    def external_load(self, values: dict[str, float], model):
        """An ``ExternalLoad`` on the craft (``model``: its ``CraftModel``), or None."""
        return None

    @classmethod
    def meaning(cls) -> str:
        return " ".join((cls.__doc__ or "").strip().split("\n\n")[0].split())

    @classmethod
    def off_values(cls) -> dict[str, float]:
        return {p.name: p.off for p in cls.parameters}

    @classmethod
    def probe_values(cls) -> dict[str, float]:
        return {p.name: p.probe for p in cls.parameters}

    @classmethod
    def check_values(cls, values: dict) -> dict[str, float]:
        """The effect's full parameter set: given values checked against their bounds, the
        others at their off value."""
        names = {p.name for p in cls.parameters}
        unknown = set(values) - names
        if unknown:
            raise ConfigError(f"effects.{cls.name}: unknown parameter(s) {sorted(unknown)}; "
                              f"it has {sorted(names)}")
        return {p.name: p.check(values.get(p.name, p.off), f"effects.{cls.name}") for p in cls.parameters}

    @classmethod
    def is_off(cls, values: dict) -> bool:
        return all(values.get(p.name, p.off) == p.off for p in cls.parameters)


def _get(data: dict, dotted: str):
    for part in dotted.split("."):
        data = data[part]
    return data


def _put(data: dict, dotted: str, value) -> None:
    parts = dotted.split(".")
    for part in parts[:-1]:
        data = data.setdefault(part, {})
    data[parts[-1]] = value


class FieldEffect(Effect):
    """An effect that offsets (``mode = "add"``) or scales (``mode = "scale"``) one dotted
    ``field`` of the run configuration (or of ``mocap``) by its one parameter."""

    field: ClassVar[str]
    mode: ClassVar[str] = "add"

    def configure(self, data, values):
        (value,) = values.values()
        old = _get(data, self.field)
        _put(data, self.field, old + value if self.mode == "add" else old * value)


# --------------------------------------------------------------------------- built-ins

class TetherDrag(Effect):
    """The lab's craft was tethered to a PC and bench supply: the cable it drags over the
    beads pulls it back with a roughly constant force.

    Horizontal, backwards (-x of the world), constant, applied on the centre line at the
    height of the screws' axes (the cable clamped to the frame between the screw bearings), so
    that it pulls along the line of the screws' thrust. Pulling from higher up it would also
    pitch the craft nose-up, and the craft has little pitch stiffness on a bed its spinning
    screws shear (it tilts back slowly even untethered: a tenth of a newton at the markers'
    height doubles the tilt rate); that case is a different effect. The cable's sag and a
    length-dependent drag are not modelled."""

    name = "tether_drag"
    acts_on = "craft forces"
    parameters = (Parameter("force_n", "N", 0.0, 0.0, 2.0, 0.1),)

    def external_load(self, values, model):
        force = float(values["force_n"])
        if force == 0.0:
            return None
        from ..dem.integrate import quat_matrix

        axis_z = np.mean([m.position_m[2] for m in model.mounts]) - model.centre_of_mass_m[2]
        attach = np.array([0.0, 0.0, axis_z])  # body frame, from the centre of mass
        k = len(model.inertia.rotors)
        f = np.array([-force, 0.0, 0.0])

        def load(state, inertia):
            return np.concatenate([f, np.cross(quat_matrix(state.q) @ attach, f), np.zeros(k)])

        return load


class BedSlope(FieldEffect):
    """The bed's surface is not level along the direction of travel (a tank on an uneven lab
    floor, a surface levelled by hand): the craft drives up (positive) or down a slope, and a
    component g sin(slope) of gravity pulls it back. RFT only (a DEM bed would have to be
    settled on the slope)."""

    name = "bed_slope"
    acts_on = "bed"
    parameters = (Parameter("slope_deg", "deg", 0.0, -10.0, 10.0, 0.5),)
    backends = frozenset({"rft"})
    field = "run.slope_deg"


class PayloadMass(FieldEffect):
    """The craft weighs more (or less) than the model's mass budget: cables, glue, screws and
    beads caught in the pontoons, the tether's weight on the craft. Heavier, it sinks deeper,
    which changes both the screws' thrust and the bed's resistance."""

    name = "payload_mass"
    acts_on = "craft forces"
    parameters = (Parameter("added_mass_kg", "kg", 0.0, -0.3, 1.5, 0.15),)
    field = "craft.chassis_mass_kg"


class ScrewFriction(Effect):
    """Grain-screw friction differs from the glass-ABS coefficient of the paper's Table 1
    (0.174): printed ABS is ridged along its layers and wears, and friction on the flights
    sets both how hard the screw pulls and how much torque it takes. On the DEM it changes the
    static friction of the grains' interaction with the screws' material in the run's
    materials, which the RFT medium reads too (unless its file sets a friction of its own:
    then that one)."""

    name = "screw_friction"
    acts_on = "contact law"
    parameters = (Parameter("delta_friction", "-", 0.0, -0.15, 0.8, 0.1),)

    def configure(self, data, values):
        delta = values["delta_friction"]
        if data.get("terrain") == "dem":
            grain = data["bed"]["particles"]["material"]
        elif data["rft"].get("friction") is not None:
            data["rft"]["friction"] += delta
            return
        else:
            grain = data["rft"]["grain_material"]
        pair = sorted([grain, data["craft"]["screw_material"]])
        for interaction in data["materials"]["interactions"]:
            if sorted(interaction["pair"]) == pair:
                interaction["static_friction"] += delta
                return
        raise ConfigError(f"effects.screw_friction: the materials have no interaction {pair}")


class BedPacking(FieldEffect):
    """The bed is packed denser or looser than the one the terrain was calibrated on (the
    paper re-mixed the beads by hand after every trial): granular resistance grows steeply
    with packing fraction, and Li et al. (2013) capture the change by one scale factor of all
    resistive stresses."""

    name = "bed_packing"
    acts_on = "bed"
    parameters = (Parameter("resistance_scale", "-", 1.0, 0.3, 3.0, 1.2),)
    backends = frozenset({"rft"})
    field = "rft.penetration_coefficient"
    mode = "scale"


class GrainShape(FieldEffect):
    """The real beads are not the model's grains (the paper's are two overlapping spheres,
    aspect 1.1; a coarse model's are spheres): non-spherical, rougher grains interlock and
    resist shear (drag along a surface) more than normal penetration, which changes the ratio
    of the screws' thrust to the bed's drag."""

    name = "grain_shape"
    acts_on = "contact law"
    parameters = (Parameter("drag_scale", "-", 1.0, 0.3, 3.0, 1.2),)
    backends = frozenset({"rft"})
    field = "rft.drag_factor"
    mode = "scale"


class InertialResistance(FieldEffect):
    """Speed-dependent resistance: grains set moving by the flights carry momentum, a stress
    rho (v.n)^2 on top of the quasi-static one (dynamic RFT, Agarwal et al. 2021). It grows
    with rpm and weighs more at low gravity, where the paper saw the scaling laws fail."""

    name = "inertial_resistance"
    acts_on = "terrain"
    parameters = (Parameter("inertial_coefficient", "-", 0.0, 0.0, 10.0, 1.0),)
    backends = frozenset({"rft"})
    field = "rft.inertial_coefficient"


class SupplySag(FieldEffect):
    """The 12 V reaches the driver through the tether's thin wires and a bench supply's
    leads: under load the bus sags by R I, so a motor near its voltage limit loses speed at
    high rpm and torque."""

    name = "supply_sag"
    acts_on = "drive chain"
    parameters = (Parameter("source_resistance_ohm", "ohm", 0.0, 0.0, 10.0, 1.0),)
    field = "craft.drive.driver.source_resistance_ohm"


class CurrentLimit(Effect):
    """The motors cannot draw the current the model gives them (a bench supply's current
    limit, a polyfuse, the driver's limit set low): torque is capped, so the screws slow down
    under the heaviest loads. Off at the motor's stall current (it then never binds)."""

    name = "current_limit"
    acts_on = "drive chain"
    parameters = (Parameter("current_limit_a", "A", 5.5, 0.3, 5.5, 1.5),)

    def configure(self, data, values):
        limit = values["current_limit_a"]
        stall = _get(data, "craft.drive.motor.stall_current_a")
        _put(data, "craft.drive.driver.current_limit_a", None if limit >= stall else limit)


class GearRatioError(Effect):
    """The gearbox's true ratio is not the one the host converts rpm to encoder ticks with:
    the catalogue's round number (Pololu lists 50:1 for a ratio that is not exactly 50), or
    another gearbox of the range than the one configured (the 37D comes as 30:1, 50:1, 70:1:
    70 / 50 = 1.4, the upper bound's reason). The screws turn at the set-point / scale,
    though the encoders report it exactly. The motor's output speed and torque scale with
    the ratio."""

    name = "gear_ratio_error"
    acts_on = "drive chain"
    parameters = (Parameter("ratio_scale", "-", 1.0, 0.8, 1.5, 1.05),)

    def configure(self, data, values):
        s = values["ratio_scale"]
        motor = _get(data, "craft.drive.motor")
        drive = _get(data, "craft.drive")
        if drive.get("host_counts_per_rev") is None:
            drive["host_counts_per_rev"] = motor["encoder_counts_per_motor_rev"] * motor["gear_ratio"]
        motor["gear_ratio"] *= s
        motor["no_load_rpm"] /= s
        motor["stall_torque_nm"] *= s


class MarkerOffset(Effect):
    """The markers sit higher (or lower) above the centre of mass than the model puts them:
    the tracked point then moves with the craft's pitch, and the craft tilts back during a run
    (the paper saw it), so the measured velocity differs from the centre of mass's by the
    lever arm times the pitch rate."""

    name = "marker_offset"
    acts_on = "instrument"
    parameters = (Parameter("height_offset_m", "m", 0.0, -0.1, 0.1, 0.03),)

    def configure(self, data, values):
        dz = values["height_offset_m"]
        markers = _get(data, "craft.markers")
        markers["positions_m"] = [[x, y, z + dz] for x, y, z in markers["positions_m"]]


class MocapLatency(FieldEffect):
    """The motion-capture stream is later than the model's instrument says (Motive's
    processing, the network, the driver's stamp at receive time): every pose is shifted in
    time. A steady velocity is blind to it; only time-resolved data can see it."""

    name = "mocap_latency"
    acts_on = "instrument"
    parameters = (Parameter("extra_latency_s", "s", 0.0, 0.0, 0.5, 0.05),)
    field = "mocap.latency_s"


class BedWidth(FieldEffect):
    """Sidewall effects: the bed is narrower than the one the model reproduces, so the walls
    confine the grains the screws push against (the paper shrank its DEM bed until no wall
    effect remained). DEM only (RFT is a half-space without walls)."""

    name = "bed_width"
    acts_on = "bed"
    parameters = (Parameter("width_scale", "-", 1.0, 0.5, 2.0, 0.8),)
    backends = frozenset({"dem"})
    field = "bed.width_m"
    mode = "scale"


def _grain_pair(data: dict, effect: str) -> dict:
    """The grain-grain interaction of the run's materials (a DEM run: its bed's grain material)."""
    grain = data["bed"]["particles"]["material"]
    for interaction in data["materials"]["interactions"]:
        if list(interaction["pair"]) == [grain, grain]:
            return interaction
    raise ConfigError(f"effects.{effect}: the materials have no interaction [{grain}, {grain}]")


class _GrainContactEffect(Effect):
    """An offset of one coefficient (``coefficient``) of the grain-grain interaction, kept at
    zero or above."""

    coefficient: ClassVar[str]
    backends = frozenset({"dem"})

    def configure(self, data, values):
        (delta,) = values.values()
        pair = _grain_pair(data, self.name)
        pair[self.coefficient] = max(0.0, pair[self.coefficient] + delta)


class GrainFriction(_GrainContactEffect):
    """The grains' sliding friction on each other differs from the assumed one: glass-glass
    friction is 0.1-0.5 by cleanliness, humidity and wear (the paper's Table 1 takes 0.16), and
    it sets the bed's angle of repose and its shear strength under a load. DEM only; the grains
    keep at least no friction."""

    name = "grain_friction"
    acts_on = "contact law"
    parameters = (Parameter("delta_friction", "-", 0.0, -0.5, 1.0, 0.1),)
    coefficient = "static_friction"


class GrainRollingFriction(_GrainContactEffect):
    """The model's spheres roll more freely than the real beads: out-of-round, rough and
    bonded by humidity, real grains resist rolling, which a rolling friction stands in for (as
    EDEM's does); it raises the angle of repose and the bed's resistance to shear. DEM only;
    the grains keep at least none."""

    name = "grain_rolling_friction"
    acts_on = "contact law"
    parameters = (Parameter("delta_rolling_friction", "-", 0.0, -0.5, 0.5, 0.05),)
    coefficient = "rolling_friction"


class SettlingFriction(Effect):
    """The bed is packed differently from the model's: the lab pours, mixes and levels its
    beads by hand, and a bed poured more gently or tapped packs denser. The model prepares its
    bed by pouring the grains with a sliding friction of their own (``bed.settle.
    settling_friction``; lower packs denser) before relaxing them with their real contact; this
    moves that friction. DEM only; the run's bed must set a settling friction, and it stays
    within [0, 2]."""

    name = "settling_friction"
    acts_on = "bed"
    parameters = (Parameter("delta_settling_friction", "-", 0.0, -1.0, 1.0, 0.1),)
    backends = frozenset({"dem"})

    def configure(self, data, values):
        settle = data["bed"].setdefault("settle", {})
        if settle.get("settling_friction") is None:
            raise ConfigError("effects.settling_friction: the run's bed settles with the grains' own contact; "
                              "set bed.settle.settling_friction (e.g. in the model's overrides) to move it")
        settle["settling_friction"] = min(2.0, max(0.0, settle["settling_friction"] + values["delta_settling_friction"]))


BUILTIN: tuple[type[Effect], ...] = (TetherDrag, BedSlope, PayloadMass, ScrewFriction, BedPacking, GrainShape,
                                     InertialResistance, SupplySag, CurrentLimit, GearRatioError, MarkerOffset,
                                     MocapLatency, BedWidth, GrainFriction, GrainRollingFriction, SettlingFriction)


# --------------------------------------------------------------------------- registry

class Registry:
    """Effects by name: the built-ins, the entry points of ``ENTRY_POINT_GROUP`` and any
    registered by module path (``package.module:Class``)."""

    def __init__(self, effects=BUILTIN, entry_point_plugins: bool = True):
        self._effects: dict[str, type[Effect]] = {}
        for cls in effects:
            self.add(cls)
        if entry_point_plugins:
            for ep in entry_points(group=ENTRY_POINT_GROUP):
                self.add(ep.load())

    def add(self, cls) -> type[Effect]:
        if not (isinstance(cls, type) and issubclass(cls, Effect)):
            raise ConfigError(f"plugins: {cls!r} is not a subclass of screw_vehicle_sim.diagnosis.effects.Effect")
        for attr in ("name", "acts_on", "parameters"):
            if not hasattr(cls, attr):
                raise ConfigError(f"plugins: effect {cls.__name__} has no {attr}")
        if cls.acts_on not in ACTS_ON:
            raise ConfigError(f"plugins: effect {cls.name}: acts_on must be one of {ACTS_ON} (got {cls.acts_on!r})")
        for p in cls.parameters:
            if not (p.lower <= p.off <= p.upper and p.lower <= p.probe <= p.upper and p.probe != p.off):
                raise ConfigError(f"plugins: effect {cls.name}.{p.name}: off and probe must lie in "
                                  f"[{p.lower}, {p.upper}] and differ")
        known = self._effects.get(cls.name)
        if known is not None and known is not cls:
            raise ConfigError(f"plugins: effect name {cls.name!r} is taken by {known.__module__}.{known.__name__}")
        self._effects[cls.name] = cls
        return cls

    def load(self, path: str) -> type[Effect]:
        """Register the effect at ``package.module:Class``."""
        module, _, attr = path.partition(":")
        if not module or not attr:
            raise ConfigError(f"plugins: {path!r} must be 'package.module:Class'")
        try:
            cls = getattr(importlib.import_module(module), attr)
        except (ImportError, AttributeError) as err:
            raise ConfigError(f"plugins: cannot load {path!r}: {err}") from None
        return self.add(cls)

    def __getitem__(self, name: str) -> type[Effect]:
        try:
            return self._effects[name]
        except KeyError:
            raise ConfigError(f"effects: unknown effect {name!r}; known: {', '.join(sorted(self._effects))}") from None

    def __contains__(self, name) -> bool:
        return name in self._effects

    def names(self, backend: str | None = None) -> list[str]:
        return [n for n, c in self._effects.items() if backend is None or backend in c.backends]

    def table(self) -> list[dict]:
        return [dict(name=c.name, acts_on=c.acts_on, backends=sorted(c.backends),
                     parameters=[f"{p.name} [{p.unit}] off {p.off:g}, [{p.lower:g}, {p.upper:g}]"
                                 for p in c.parameters], meaning=c.meaning()) for c in self._effects.values()]
