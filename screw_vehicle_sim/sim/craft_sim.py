"""The simulated craft, stepped one interval at a time and commanded as its host commands it.

Three simulations share one interface (``CraftSimulation``), used by ``runs.run`` (the paper's
protocol) and by the ROS node (``sim_node``):

- ``BedSimulation``: the craft on a settled DEM bed, DEM and multi-body coupled every
  ``run.coupling_steps`` DEM steps (``craft.coupling``), with the moving window.
- ``RftSimulation``: the same craft on the resistive-force half-space (``terrain.rft``),
  coupled every ``rft.interval_s``: hundreds of times cheaper, calibrated against the DEM.
- ``StandSimulation``: the craft held on a test stand, screws turning in air (no grains): each
  joint carries the screw's and the reflected rotor's inertia, driven by the same drive chain.
  The lab's no-load check of encoders and PID; the node runs it at about 7 times real time
  (measured on 2 busy cores; its cost is mostly the publishing, /clock at 1 kHz).

Per screw everything on this interface is in the *forward* sense (positive = the spin that
drives the craft forward: the right screw, left-handed, turns the other way about its axis),
as the lab's firmware wiring presents it: set-points, rpm, angles, encoder ticks, torque.
"""
from __future__ import annotations

import logging
import math
from abc import ABC, abstractmethod
from typing import Callable, NamedTuple

import numpy as np
from numba import njit

from ..craft.assembly import CraftModel, build_craft
from ..craft.coupling import CoupledCraft, ExternalLoad, part_pose
from ..terrain.dem_bed import dem_terrain
from ..craft.drives import CraftDrives
from ..craft.rigid_body import initial_state
from ..dem.bed import BedParams, SettledBed, levelled_surface, prepare_bed
from ..dem.integrate import mat_vec3, place_elements, quat_matrix, rotation_matrix
from ..dem.moving_window import MovingWindow
from ..dem.params import gravity_vector, material_table
from ..dem.simulation import DemSimulation, resolve_timestep
from ..drive import chain
from ..drive.chain import S_ANGLE, S_CURRENT, S_MECH_POWER, S_RPM, S_TICKS, S_TORQUE, check_rpm
from ..drive.sabertooth import PacketError, parse_packet, signed_power
from ..errors import ConfigError, TimestepError
from ..terrain.rft import RftTerrain

log = logging.getLogger(__name__)

STAND_STEP_S = 1.0e-3  # the stand's joint integration step (the PID frame is 33 ms)
ExternalLoadOf = Callable[[CraftModel], "ExternalLoad | None"]  # the craft's model -> its external load


class CraftSample(NamedTuple):
    """The craft after a step. World frame, SI; per-screw arrays are (2,) = (left, right) in
    the forward sense (module doc). (A named tuple, as ``DriveSample``: one is made every step.)"""

    time_s: float
    position_m: np.ndarray  # centre of mass
    orientation: np.ndarray  # (w, x, y, z)
    velocity_m_s: np.ndarray
    angular_velocity_rad_s: np.ndarray
    markers_m: np.ndarray  # (3, 3) OptiTrack marker positions
    screw_angle_rad: np.ndarray
    screw_rpm: np.ndarray
    screw_torque_nm: np.ndarray  # motor torque on the joint
    screw_current_a: np.ndarray
    screw_power_w: np.ndarray  # mechanical: torque x joint speed
    encoder_ticks: np.ndarray  # cumulative, integer
    rpm_setpoint: np.ndarray  # what the firmware is holding (0 after its watchdog stopped it)
    n_particles: int


# ``CraftSample``'s array fields, in order
SAMPLE_ARRAYS = CraftSample._fields[1:-1]


def sample_columns(n_rows: int, n_screws: int) -> dict[str, np.ndarray]:
    """Arrays of ``n_rows`` samples' array fields (``CraftSimulation.sample_into`` writes a row)."""
    shapes = dict(position_m=(3,), orientation=(4,), velocity_m_s=(3,), angular_velocity_rad_s=(3,),
                  markers_m=(3, 3))
    return {name: np.zeros((n_rows, *shapes.get(name, (n_screws,))), np.int64 if name == "encoder_ticks" else float)
            for name in SAMPLE_ARRAYS}


@njit(cache=True)
def write_sample(row, x, q, v, w, markers_body, drive_rows, setpoints, signs, position, orientation, velocity,
                 angular_velocity, markers, angle, rpm, torque, current, power, ticks, rpm_setpoint):
    """Row ``row`` of a sample's arrays: the chassis pose, the markers in the world and each screw's
    figures from its chain's latest sample (``drive_rows``, NaN before the first step: zeros) in
    the forward sense (``signs``; module doc)."""
    position[row], orientation[row], velocity[row], angular_velocity[row] = x, q, v, w
    R = rotation_matrix(q)
    for m in range(markers_body.shape[0]):
        markers[row, m] = mat_vec3(R, markers_body[m]) + x
    stepped = not np.isnan(drive_rows[0, 0])
    for k in range(signs.shape[0]):
        d, sign = drive_rows[k], signs[k]
        angle[row, k] = sign * d[S_ANGLE] if stepped else 0.0
        rpm[row, k] = sign * d[S_RPM] if stepped else 0.0
        torque[row, k] = sign * d[S_TORQUE] if stepped else 0.0
        current[row, k] = abs(d[S_CURRENT]) if stepped else 0.0
        power[row, k] = d[S_MECH_POWER] if stepped else 0.0
        ticks[row, k] = np.int64(sign) * np.int64(d[S_TICKS]) if stepped else 0
        rpm_setpoint[row, k] = sign * setpoints[k]


class CraftSimulation(ABC):
    """What both simulations offer: ``command``, ``step``, ``sample``; each supplies its
    clock (``time_s``), its step and the chassis pose (``_pose``)."""

    model: CraftModel
    drives: CraftDrives
    signs: np.ndarray  # (2,) forward_spin_sign of each mount
    interval_s: float

    @property
    @abstractmethod
    def time_s(self) -> float:
        """Simulated time [s]."""

    def command(self, rpm_forward) -> None:
        """Send both firmware channels a set-point [rpm, forward sense]; it is also the
        watchdog's keep-alive. Out-of-range values raise ``ConfigError`` (``drive.chain.check_rpm``)."""
        rpm = [check_rpm(self.drives.params, r) for r in np.asarray(rpm_forward, float).reshape(-1)]
        if len(rpm) != len(self.signs):
            raise ConfigError(f"rpm_forward: {len(self.signs)} values (left, right) expected, got {len(rpm)}")
        self.drives.command(self.signs * np.asarray(rpm))

    def sabertooth_serial(self, data: bytes) -> tuple[int, list[str]]:
        """Packet-serial bytes for the Sabertooth, as a host driving it directly sends them:
        motor 1 = left, motor 2 = right, power in the forward sense. Packets for another
        address are ignored, as the driver does; malformed ones are dropped. Returns the number
        applied and why the others were dropped."""
        address = self.drives.params.driver.address
        applied, dropped = 0, []
        buf = bytes(data)
        i = 0
        while i < len(buf):
            if buf[i] < 128:  # the driver resynchronises on the next address byte
                dropped.append(f"byte {buf[i]} outside a packet")
                i += 1
                continue
            try:
                addr, command, value = parse_packet(buf[i:i + 4])
                motor, power = signed_power(command, value)
            except PacketError as err:
                dropped.append(str(err))
                i += 1
                continue
            i += 4
            if addr == address:
                chain.direct_power(self.drives.states[motor - 1], int(self.signs[motor - 1]) * power)
                applied += 1
        return applied, dropped

    @abstractmethod
    def step(self) -> None:
        """Advance one interval (``interval_s``)."""

    @abstractmethod
    def _pose(self):
        """Chassis centre of mass, orientation (w, x, y, z), velocity, angular velocity (world)."""

    def sample(self) -> CraftSample:
        columns = sample_columns(1, len(self.signs))
        self.sample_into(columns, 0)
        return CraftSample(self.time_s, *(columns[name][0] for name in SAMPLE_ARRAYS), self.n_particles)

    def sample_into(self, columns: dict[str, np.ndarray], row: int) -> None:
        """Write the array fields of ``sample()`` into row ``row`` of ``columns`` (the arrays of
        ``sample_columns``: a run's recording, written in place every interval)."""
        x, q, v, w = self._pose()
        c = columns
        write_sample(row, x, q, v, w, self.model.markers_m, self.drives.last, self.drives.floats[:, chain.RPM_SETPOINT],
                     self.signs, c["position_m"], c["orientation"], c["velocity_m_s"], c["angular_velocity_rad_s"],
                     c["markers_m"], c["screw_angle_rad"], c["screw_rpm"], c["screw_torque_nm"], c["screw_current_a"],
                     c["screw_power_w"], c["encoder_ticks"], c["rpm_setpoint"])

    @property
    def n_particles(self) -> int:
        return 0


def terrain_simulation(config, *, bed: SettledBed | None = None,
                       progress: bool = True, external_load: ExternalLoadOf | None = None) -> "CoupledSimulation":
    """The simulation of ``config.terrain`` (``dem``: ``BedSimulation``, ``rft``: ``RftSimulation``);
    ``external_load(model)``: any other load on the craft (``craft.coupling.ExternalLoad`` or
    None), given the craft's model."""
    if config.terrain == "rft":
        if bed is not None:
            raise ConfigError("bed: a run on terrain 'rft' has no DEM bed to take")
        return RftSimulation(config, external_load=external_load)
    return BedSimulation(config, bed=bed, progress=progress, external_load=external_load)


def bed_at_gravity(bed: BedParams, gravity_m_s2: float) -> BedParams:
    """The bed settled under the run's gravity (its own cache entry)."""
    return bed.model_copy(update={"dem": bed.dem.model_copy(update={"gravity_m_s2": gravity_vector(gravity_m_s2)})})


def _signs(model: CraftModel) -> np.ndarray:
    return np.array([m.forward_spin_sign for m in model.mounts], float)


def craft_vertices(model: CraftModel, state) -> np.ndarray:
    """All mesh vertices of the craft in the world frame [m]."""
    out = []
    for part in model.parts:
        pos, q, _, _ = part_pose(part, state, model.inertia)
        out.append(part.geometry.vertices @ quat_matrix(q).T + pos)
    return np.concatenate(out)


def _footprint(model: CraftModel, bed: SettledBed, rear_clearance_m: float):
    """Where ``place_craft`` puts the craft across the bed: (x, y, its extent lo and hi about
    its centre, the grains' element centres, which of them lie under its footprint)."""
    at_origin = initial_state(model.inertia, x=(0.0, 0.0, 0.0))
    v = craft_vertices(model, at_origin)
    lo, hi = v.min(axis=0), v.max(axis=0)
    x = bed.box_lo[0] + rear_clearance_m - lo[0]
    y = 0.5 * (bed.box_lo[1] + bed.box_hi[1])
    if x + hi[0] > bed.box_hi[0] or hi[1] - lo[1] > bed.box_hi[1] - bed.box_lo[1]:
        raise ConfigError(f"bed: the craft ({hi[0] - lo[0]:.3g} x {hi[1] - lo[1]:.3g} m) does not fit on the "
                          f"bed ({bed.box_hi[0] - bed.box_lo[0]:.3g} x {bed.box_hi[1] - bed.box_lo[1]:.3g} m) "
                          f"with run.rear_clearance_m = {rear_clearance_m}; make bed.length_m/width_m larger")
    p = bed.particles
    ex = np.empty((p.n_elements, 3))
    place_elements(p.x, p.q, p.is_sphere, p.elem_start, p.e_offset, ex)
    under = ((ex[:, 0] >= x + lo[0]) & (ex[:, 0] <= x + hi[0]) & (ex[:, 1] >= y + lo[1]) & (ex[:, 1] <= y + hi[1]))
    return x, y, lo, hi, ex, under


def place_craft(model: CraftModel, bed: SettledBed, rear_clearance_m: float, drop_gap_m: float):
    """The craft level and heading +x, its rearmost point ``rear_clearance_m`` ahead of the
    rear wall, centred across the bed, its lowest point ``drop_gap_m`` above the highest grain
    under its footprint. Returns the state and the craft's extent (lo, hi) about its centre."""
    x, y, lo, hi, ex, under = _footprint(model, bed, rear_clearance_m)
    p = bed.particles
    grain_m = 2.0 * float(p.e_radius.max())
    if rear_clearance_m < 2.0 * grain_m:
        # the screws throw grains back against the rear wall, where fewer than two grains
        # jam between wall and flights and lift the rear: the craft climbs the wall nose-up
        # (run_dem_small at 0.01 m: 60 of 136 runs of 3 s pitched beyond 1 rad)
        log.warning("run.rear_clearance_m = %.3g m is under two grain diameters (%.3g m): the craft may "
                    "climb the rear wall", rear_clearance_m, 2.0 * grain_m)
    surface = float((ex[under, 2] + p.e_radius[under]).max()) if under.any() else float(bed.box_lo[2])
    z = surface + drop_gap_m - model.lowest_point_m
    return initial_state(model.inertia, x=(x, y, z)), (lo, hi)


def surface_under_craft(model: CraftModel, bed: SettledBed, rear_clearance_m: float) -> tuple[float, float]:
    """(highest grain top, levelled surface) [m] under the footprint ``place_craft`` uses: the
    craft is set on the first; the second is the median over columns two grain diameters
    square of each column's highest grain top, the surface a levelled bed shows
    (``dem.bed.levelled_surface``, as ``bed_stats`` takes it). On coarse grains the two differ
    by a good part of a grain."""
    x, y, lo, hi, ex, under = _footprint(model, bed, rear_clearance_m)
    p = bed.particles
    if not under.any():
        return float(bed.box_lo[2]), float(bed.box_lo[2])
    r = p.e_radius[under]
    levelled = levelled_surface(ex[under], r, (x + lo[0], y + lo[1]), (x + hi[0], y + hi[1]), 2.0 * float(r.mean()))
    return float((ex[under, 2] + r).max()), levelled


class CoupledSimulation(CraftSimulation):
    """A craft coupled to a terrain (``craft.coupling.CoupledCraft`` in ``self.craft``)."""

    craft: CoupledCraft
    config: object  # runs.RunConfig

    @property
    def time_s(self) -> float:
        return self.craft.state.time_s

    def _pose(self):
        st = self.craft.state
        return st.x, st.q, st.v, st.omega

    def step(self) -> None:
        self.craft.step(1)
        x = self.craft.state.x
        if not math.isfinite(x[0] + x[1] + x[2]):  # (NaN and inf carry through the sum; numpy's check costs 2 us)
            raise TimestepError(f"the craft's state became non-finite at t = {self.time_s:.4g} s; lower "
                                f"{self._interval_setting()}")

    @abstractmethod
    def _interval_setting(self) -> str:
        """The setting that sets the coupling interval, and its value (for the error above)."""

    @abstractmethod
    def terrain_counters(self) -> dict:
        """The terrain's per-step statistics (contacts, list builds, submerged triangles)."""

    @abstractmethod
    def run_info(self) -> dict:
        """What a run records of its terrain."""


class BedSimulation(CoupledSimulation):
    """The craft on a DEM bed (module doc). ``config`` is a ``runs.RunConfig``; the bed is
    prepared at ``config.run``'s gravity (or ``bed`` is used: it must be at that gravity)."""

    def __init__(self, config, *, bed: SettledBed | None = None,
                 progress: bool = True, external_load: ExternalLoadOf | None = None):
        rp = config.run
        if rp.slope_deg != 0.0:
            raise ConfigError(f"run.slope_deg: only 0 on terrain 'dem' (got {rp.slope_deg}); a sloped bed "
                              "needs terrain: rft")
        self.config = config
        materials = config.materials
        table = material_table(materials)
        self.bed_params = bed_at_gravity(config.bed, rp.gravity_m_s2)
        if bed is None:
            bed = prepare_bed(self.bed_params, materials, cache_dir=config.cache_dir, progress=progress)
        elif not np.allclose(bed.params.dem.gravity_m_s2, self.bed_params.dem.gravity_m_s2):
            raise ConfigError(f"bed was settled at gravity {bed.params.dem.gravity_m_s2}, "
                              f"the run is at {rp.gravity_m_s2} m/s^2")
        self.bed = bed
        self.model = build_craft(config.craft, table)
        self.signs = _signs(self.model)
        self.start_state, (self._lo, self._hi) = place_craft(self.model, bed, rp.rear_clearance_m, rp.drop_gap_m)
        wall = table.index(config.bed.wall_material)
        self.window = MovingWindow.from_bed(rp.moving_window, bed.particles, bed.box_lo, bed.box_hi, wall)
        particles = bed.particles.subset(np.ones(bed.particles.n_bodies, bool))  # the cached bed stays as it was
        self.dt_s = resolve_timestep(self.bed_params.dem, particles.e_radius, particles.e_material, table)
        self.drives = CraftDrives(config.craft.drive, interval_s=rp.coupling_steps * self.dt_s)
        self.n_particles_start = particles.n_bodies

        def dem_factory(meshes):
            return DemSimulation(particles, table, self.bed_params.dem, planes=self.window.planes(), meshes=meshes)

        self.craft = CoupledCraft(dem_terrain(dem_factory, rp.coupling_steps), list(self.model.parts),
                                  self.model.inertia, self.start_state, self.drives,
                                  external_load(self.model) if external_load else None)
        self.dem = self.craft.terrain.dem
        self.interval_s = self.craft.coupling_interval_s

    @property
    def n_particles(self) -> int:
        return self.dem.particles.n_bodies

    def step(self) -> None:
        st = self.craft.state
        if self.window.needs_shift(st.x[0] + self._hi[0]):
            self.window.shift(self.dem, st.x[0] + self._lo[0])
        super().step()

    def _interval_setting(self) -> str:
        return f"run.coupling_steps (now {self.config.run.coupling_steps})"

    def terrain_counters(self) -> dict:
        return dict(n_mesh_contacts=int((self.dem.slot_key >= 0).sum()), n_list_builds=self.dem.n_rebuilds)

    def run_info(self) -> dict:
        return dict(terrain="dem", dt_s=self.dt_s, n_particles_start=self.n_particles_start,
                    bed_file=str(self.bed.path or ""), bed_stats=self.bed.stats.as_dict(),
                    window_shifts=self.window.shifts)


class RftSimulation(CoupledSimulation):
    """The craft on the resistive-force half-space (``terrain.rft``): same craft, drive chain
    and protocol as ``BedSimulation``; no particles. The craft starts level, heading +x, its
    lowest point ``run.drop_gap_m`` above the free surface."""

    def __init__(self, config, *, external_load: ExternalLoadOf | None = None):
        rp = config.run
        self.config = config
        self.model = build_craft(config.craft, material_table(config.materials))
        self.signs = _signs(self.model)
        surface = config.rft.surface_z_m
        self.start_state = initial_state(self.model.inertia,
                                         x=(0.0, 0.0, surface + rp.drop_gap_m - self.model.lowest_point_m))
        self.drives = CraftDrives(config.craft.drive, interval_s=config.rft.interval_s)
        gravity = rp.gravity_vector_m_s2
        self.craft = CoupledCraft(lambda meshes: RftTerrain(config.rft_medium(), meshes, gravity), list(self.model.parts),
                                  self.model.inertia, self.start_state, self.drives,
                                  external_load(self.model) if external_load else None)
        self.interval_s = self.craft.coupling_interval_s

    def _interval_setting(self) -> str:
        return f"rft.interval_s (now {self.config.rft.interval_s})"

    def terrain_counters(self) -> dict:
        return dict(n_submerged_triangles=sum(self.craft.terrain.n_submerged.tolist()))

    def run_info(self) -> dict:
        return dict(terrain="rft", rft=self.config.rft.model_dump(mode="json"),
                    terrain_wall_s=self.craft.terrain.wall_s, newton_intervals=self.craft.newton_intervals)


class StandSimulation(CraftSimulation):
    """The craft on a test stand: chassis fixed at ``position_m``, level, heading +x; the
    screws turn in air (module doc)."""

    def __init__(self, model: CraftModel, drive_params, position_m=(0.0, 0.0, 0.1), step_s: float = STAND_STEP_S):
        if not (math.isfinite(step_s) and 0.0 < step_s <= 0.01):
            raise ConfigError(f"step_s: the stand's step must be in (0, 0.01] s (got {step_s!r})")
        self.model = model
        self.signs = _signs(model)
        self.interval_s = step_s
        self.drives = CraftDrives(drive_params, interval_s=step_s)
        self.joints = [chain.JointState(r.axial_inertia_kg_m2 + r.reflected_inertia_kg_m2)
                       for r in model.inertia.rotors]
        self._x = np.asarray(position_m, float)
        self._steps = 0

    @property
    def time_s(self) -> float:
        return self._steps * self.interval_s

    def step(self) -> None:
        for k, (st, joint) in enumerate(zip(self.drives.states, self.joints)):
            self.drives.last[k] = chain.run_on_joint(self.drives.params, st, joint, self.interval_s,
                                                     dt_s=self.interval_s)[-1]
        self._steps += 1

    def _pose(self):
        return self._x, np.array([1.0, 0.0, 0.0, 0.0]), np.zeros(3), np.zeros(3)
