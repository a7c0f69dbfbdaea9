"""Bed preparation: insert particles into a box, settle them, measure and cache the bed.

Protocol (the same as the LAMMPS peer benchmark's ``in.settle.lmp``, so both codes settle
alike): random sequential addition of non-overlapping particles into a loose column, then
1. pour: free fall with restitution ``pour_restitution`` so no particle is thrown off,
2. quench: plus global viscous drag (time constant ``drag_time_s``) until the mean kinetic
   energy per particle falls below that of ``settle_speed_m_s``,
3. relax: ``relax_steps`` with the real restitution and no drag.
A denser bed, as a lab's tapped or compacted one, is poured and quenched with a lower
grain-grain friction (``settle.settling_friction``, rolling friction 0 while it applies) and
relaxed with the grains' own contact: the lower that friction, the denser the bed (0 packs
spheres near random close packing, about 0.64; Scott & Kilgour, J. Phys. D 2, 863, 1969).
The settled bed is saved (``.npz``) under a name that hashes everything that shapes it, so
later runs load it instead of settling again. A settle checkpoints itself as it goes (the
paper's 2.6e5 grains settle for hours): stopped short, it goes on from its last checkpoint the
next time the bed is asked for, to the bed it would have made (``settle``).
"""
from __future__ import annotations

import hashlib
import json
import logging
import math
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np
from numba import njit
from pydantic import Field, model_validator
from scipy.spatial import cKDTree

from ..config import Params
from ..errors import ConfigError, StateFileError
from ..files import atomic_path
from .params import DemParams, MaterialsParams, MaterialTable, material_table, materials_from_file
from .particles import (PARTICLE_FIELDS, ClumpTemplate, Particles, make_particles, random_quaternions,
                        sample_diameters, sphere_template, two_sphere_clump)
from .simulation import DemSimulation, box_planes
from .state_io import read_checkpoint, save_checkpoint

log = logging.getLogger(__name__)
BED_FORMAT = 1


class ParticleShapeParams(Params):
    """The bed's grains: the paper's are two overlapping spheres, aspect ratio 1.1."""

    shape: Literal["sphere", "clump2"] = "clump2"
    aspect_ratio: float = Field(default=1.1, ge=1.0, lt=2.0)
    mean_diameter_m: float = Field(default=2.0e-3, gt=0.0, le=0.1)  # volume-equivalent
    diameter_std_m: float = Field(default=1.0e-4, ge=0.0)
    truncate_sigma: float = Field(default=3.0, gt=0.0, le=5.0)
    material: str = "glass"

    @model_validator(mode="after")
    def _positive_sizes(self):
        if self.mean_diameter_m - self.truncate_sigma * self.diameter_std_m <= 0:
            raise ValueError("particles: mean_diameter_m - truncate_sigma * diameter_std_m must be > 0 "
                             f"(got {self.mean_diameter_m} - {self.truncate_sigma} * {self.diameter_std_m})")
        return self

    def template(self) -> ClumpTemplate:
        return sphere_template() if self.shape == "sphere" else two_sphere_clump(self.aspect_ratio)


class SettleParams(Params):
    insertion_packing: float = Field(default=0.30, gt=0.0, le=0.40)
    pour_restitution: float = Field(default=0.3, gt=0.0, le=1.0)
    drag_time_s: float = Field(default=0.01, gt=0.0)
    settle_speed_m_s: float = Field(default=2.0e-3, gt=0.0)
    relax_steps: int = Field(default=4000, ge=0)
    max_time_s: float = Field(default=5.0, gt=0.0)
    # grain-grain sliding friction while pouring and quenching (rolling friction 0 then); the
    # relax and everything after use the grains' own contact. None: the grains' own throughout
    # (a poured bed). Left out of the dump, so of the bed's hash, at None.
    settling_friction: float | None = Field(default=None, ge=0.0, le=2.0, exclude_if=lambda v: v is None)


class BedParams(Params):
    """A box of grains: footprint length x width, filled to about ``depth_m`` when settled."""

    length_m: float = Field(gt=0.0, le=10.0)  # along x
    width_m: float = Field(gt=0.0, le=10.0)  # along y
    depth_m: float = Field(gt=0.0, le=10.0)
    n_particles: int | None = Field(default=None, ge=1, le=10_000_000)  # overrides depth_m
    expected_packing: float = Field(default=0.60, gt=0.3, lt=0.75)  # to size n from depth
    wall_material: str = "glass"
    seed: int = 12345
    particles: ParticleShapeParams = ParticleShapeParams()
    settle: SettleParams = SettleParams()
    dem: DemParams = DemParams()


class BedConfig(Params):
    """config/bed*.yaml: the bed and its materials (``materials_file``'s, with the fields of an
    optional ``materials`` block laid over them: ``params.materials_from_file``)."""

    materials_file: str | None = "materials"
    materials: MaterialsParams
    bed: BedParams
    cache_dir: str | None = None

    _materials_from_file = model_validator(mode="before")(materials_from_file)


@dataclass
class BedStats:
    packing_fraction: float
    coordination_number: float
    surface_height_m: float
    n_particles: int
    n_sampled: int
    margin_diameters: float = 3.0  # interior kept this many mean diameters from walls, floor, surface

    def as_dict(self):
        return dict(self.__dict__)


@dataclass
class SettledBed:
    particles: Particles
    box_lo: np.ndarray
    box_hi: np.ndarray
    stats: BedStats
    params: BedParams
    path: Path | None = None


def particle_count(bed: BedParams) -> int:
    if bed.n_particles is not None:
        return bed.n_particles
    d = bed.particles.mean_diameter_m
    v = math.pi / 6.0 * (d**3 + 3.0 * d * bed.particles.diameter_std_m**2)  # E[d^3]
    return max(1, int(round(bed.expected_packing * bed.length_m * bed.width_m * bed.depth_m / v)))


@njit(cache=True)
def _rsa(bound_r, lo, hi, seed, max_tries):
    """Random sequential addition of spheres of bounding radii ``bound_r`` in [lo, hi]."""
    np.random.seed(seed)
    n = bound_r.shape[0]
    cell = 2.0 * bound_r.max()
    dims = np.empty(3, np.int64)
    for a in range(3):
        dims[a] = max(1, int((hi[a] - lo[a]) / cell) + 1)
    head = np.full(dims[0] * dims[1] * dims[2], -1, np.int64)
    nxt = np.full(n, -1, np.int64)
    pos = np.empty((n, 3))
    tries = 0
    for i in range(n):
        r = bound_r[i]
        while True:
            tries += 1
            if tries > max_tries:
                return pos[:i]
            x = lo[0] + r + np.random.random() * (hi[0] - lo[0] - 2 * r)
            y = lo[1] + r + np.random.random() * (hi[1] - lo[1] - 2 * r)
            z = lo[2] + r + np.random.random() * (hi[2] - lo[2] - 2 * r)
            cx = min(int((x - lo[0]) / cell), dims[0] - 1)
            cy = min(int((y - lo[1]) / cell), dims[1] - 1)
            cz = min(int((z - lo[2]) / cell), dims[2] - 1)
            ok = True
            for a in range(max(cx - 1, 0), min(cx + 2, dims[0])):
                for b in range(max(cy - 1, 0), min(cy + 2, dims[1])):
                    for c in range(max(cz - 1, 0), min(cz + 2, dims[2])):
                        j = head[(c * dims[1] + b) * dims[0] + a]
                        while j >= 0 and ok:
                            dx, dy, dz = x - pos[j, 0], y - pos[j, 1], z - pos[j, 2]
                            if dx * dx + dy * dy + dz * dz < (r + bound_r[j]) ** 2:
                                ok = False
                            j = nxt[j]
            if ok:
                pos[i, 0], pos[i, 1], pos[i, 2] = x, y, z
                k = (cz * dims[1] + cy) * dims[0] + cx
                nxt[i] = head[k]
                head[k] = i
                break
    return pos


def insert_particles(bed: BedParams, table: MaterialTable) -> Particles:
    """Loose random column of non-overlapping particles over the bed's footprint."""
    rng = np.random.default_rng(bed.seed)
    shape = bed.particles
    template = shape.template()
    n = particle_count(bed)
    diam = sample_diameters(n, shape.mean_diameter_m, shape.diameter_std_m, rng, shape.truncate_sigma)
    bound_unit = float((np.linalg.norm(template.offsets, axis=1) + template.radii).max())
    bound_r = bound_unit * diam
    bound_volume = 4.0 / 3.0 * math.pi * float((bound_r**3).sum())  # RSA packs bounding spheres
    height = bound_volume / (bed.settle.insertion_packing * bed.length_m * bed.width_m)
    lo = np.array([0.0, 0.0, 0.0])
    hi = np.array([bed.length_m, bed.width_m, height + 2 * bound_r.max()])
    if np.any(hi[:2] < 2 * bound_r.max()):
        raise ConfigError(f"bed.length_m/width_m must exceed one particle ({2 * bound_r.max():.4g} m)")
    pos = _rsa(bound_r, lo, hi, bed.seed, 2000 * n)
    if pos.shape[0] < n:
        raise ConfigError(f"bed.settle.insertion_packing = {bed.settle.insertion_packing} is too dense: "
                          f"placed {pos.shape[0]} of {n} particles; lower it (allowed (0, 0.40])")
    q = None if template.is_sphere else random_quaternions(n, rng)
    return make_particles(template, diam, table.density[table.index(shape.material)], pos,
                          material=table.index(shape.material), orientations=q)


def _settling_table(table: MaterialTable, bed: BedParams) -> MaterialTable:
    """The pour's and quench's contact: restitution ``pour_restitution`` everywhere, and the
    grains' own friction or ``settling_friction`` (rolling friction 0) between grains."""
    from dataclasses import replace

    from .contact import damping_beta

    beta = np.where(np.isnan(table.beta), np.nan, damping_beta(bed.settle.pour_restitution))
    if bed.settle.settling_friction is None:
        return replace(table, beta=beta)
    g = table.index(bed.particles.material)
    mu_s, mu_r = table.mu_s.copy(), table.mu_r.copy()
    mu_s[g, g], mu_r[g, g] = bed.settle.settling_friction, 0.0
    return replace(table, beta=beta, mu_s=mu_s, mu_r=mu_r)


SETTLE_PHASES = ("pour", "quench", "relax")


def settle(particles: Particles, bed: BedParams, table: MaterialTable, progress: bool = True,
           observers=(), checkpoint: str | os.PathLike | None = None,
           checkpoint_every_s: float = 600.0) -> DemSimulation:
    """Pour, quench and relax (module docstring); returns the simulation at rest.

    ``observers`` (e.g. ``vtk.VtkOutput``) are called as in ``DemSimulation.run``.
    ``checkpoint``: a file to save the settling's state to every ``checkpoint_every_s`` of wall
    time (between chunks of steps), and, if it holds one already, to go on from: a resumed
    settle is the settle never stopped, step for step (the paper's bed settles for hours)."""
    s = bed.settle
    resumed = _load_settle_checkpoint(checkpoint) if checkpoint is not None else None
    if resumed is None:
        lo = np.zeros(3)
        hi = np.array([bed.length_m, bed.width_m, np.inf])
        sim = DemSimulation(particles, _settling_table(table, bed), bed.dem,
                            planes=box_planes(lo, hi, table.index(bed.wall_material)))
        g = float(np.linalg.norm(sim.gravity))
        top = float(particles.x[:, 2].max())
        t_fall = math.sqrt(2.0 * top / g) if g > 0 else 0.0
        # free fall for 1.15 x the fall time of the highest grain, as a step count so that a
        # resumed pour ends on the same step
        phase, phase_end_step = "pour", int(round(1.15 * t_fall / sim.dt))
    else:
        sim, phase, phase_end_step = resumed
        log.info("resuming the settle from %s: %s, t = %.4f s, %d particles", checkpoint, phase, sim.time_s,
                 sim.particles.n_bodies)
    ke_stop = 0.5 * float(sim.particles.mass.mean()) * s.settle_speed_m_s**2
    last_saved = last_log = time.perf_counter()
    chunk = 500  # the quench's steps between looks at the kinetic energy
    while True:
        if checkpoint is not None and time.perf_counter() - last_saved >= checkpoint_every_s:
            save_checkpoint(sim, checkpoint, extra=dict(settle_phase=phase, phase_end_step=phase_end_step))
            last_saved = time.perf_counter()
        if phase == "pour":
            left = phase_end_step - sim.step_count
            if left > 0:
                sim.run(min(left, 20 * chunk) * sim.dt, progress=progress, observers=observers)
                continue
            phase, sim.drag_rate = "quench", 1.0 / s.drag_time_s
        elif phase == "quench":
            if sim.time_s >= s.max_time_s:
                log.warning("settling stopped at max_time_s = %.3g s before KE fell below the threshold", s.max_time_s)
            else:
                sim.run(chunk * sim.dt, progress=False, observers=observers)
                ke = sim.particles.kinetic_energy() / sim.particles.n_bodies
                if ke >= ke_stop:
                    if progress and time.perf_counter() - last_log > 5.0:
                        last_log = time.perf_counter()
                        log.info("settling: t = %.3f s, mean KE per particle %.3g J (stop below %.3g J), "
                                 "%d particles", sim.time_s, ke, ke_stop, sim.particles.n_bodies)
                    continue
            phase, phase_end_step = "relax", sim.step_count + s.relax_steps
            sim.drag_rate = 0.0
            sim.table = table
        else:
            left = phase_end_step - sim.step_count
            if left <= 0:
                return sim
            sim.run(min(left, 20 * chunk) * sim.dt, progress=False, observers=observers)


def _load_settle_checkpoint(path):
    """(simulation, phase, phase_end_step) of a settle's checkpoint at ``path``; None if there is
    none, or it cannot be read (said, and the settle starts afresh)."""
    if not Path(path).is_file():
        return None
    try:
        sim, extra = read_checkpoint(path)
    except StateFileError as exc:
        log.warning("%s; settling from the start", exc)
        return None
    if extra.get("settle_phase") not in SETTLE_PHASES:
        log.warning("%s: not a settle's checkpoint (no settle phase); settling from the start", path)
        return None
    return sim, extra["settle_phase"], int(extra["phase_end_step"])


def levelled_surface(centres, radii, lo_xy, hi_xy, d: float) -> float:
    """The free surface a levelled bed shows [m]: the median, over columns about two grain
    diameters ``d`` square tiling the footprint [lo_xy, hi_xy], of each column's highest
    element top (elements at ``centres`` with ``radii``); columns without one are left out."""
    nx = max(1, int((hi_xy[0] - lo_xy[0]) / (2 * d)))
    ny = max(1, int((hi_xy[1] - lo_xy[1]) / (2 * d)))
    ix = np.clip(((centres[:, 0] - lo_xy[0]) / (hi_xy[0] - lo_xy[0]) * nx).astype(int), 0, nx - 1)
    iy = np.clip(((centres[:, 1] - lo_xy[1]) / (hi_xy[1] - lo_xy[1]) * ny).astype(int), 0, ny - 1)
    col_top = np.full(nx * ny, -np.inf)
    np.maximum.at(col_top, ix * ny + iy, centres[:, 2] + radii)
    return float(np.median(col_top[np.isfinite(col_top)]))


def bed_stats(sim: DemSimulation, box_lo, box_hi, margin_diameters: float = 3.0,
              resolution: int = 40) -> BedStats:
    """Packing fraction and mean coordination number in the bed's interior.

    The interior keeps ``margin_diameters`` mean diameters clear of the side walls, the floor
    and the free surface (median height of the tops of the highest grains over a grid of
    columns), so wall and surface layering do not bias either figure. The solid fraction
    is the fraction of a regular grid of sample points that lies inside some element sphere
    (exact for clumps, whose spheres overlap); the coordination number counts distinct
    touching particles of the particles whose centre lies in the interior.
    """
    p = sim.particles
    d = 2.0 * float(np.cbrt(p.volume.mean() * 3.0 / (4.0 * np.pi)))
    surface = levelled_surface(sim.ex, p.e_radius, box_lo, box_hi, d)
    # a bed only a few grains deep (a test bed) is measured with the margin that leaves an
    # interior one grain across; the margin used is reported with the figures
    extent = min(box_hi[0] - box_lo[0], box_hi[1] - box_lo[1], surface - box_lo[2])
    margin_diameters = min(margin_diameters, (extent / d - 1.0) / 2.0)
    if margin_diameters < 0.5:
        raise ConfigError(f"bed is too small to measure: an interior one grain across, half a grain from "
                          f"walls, floor and surface, does not fit ({extent:.3g} m across, grains {d:.3g} m); "
                          f"use a larger bed")
    m = margin_diameters * d
    lo = np.array([box_lo[0] + m, box_lo[1] + m, box_lo[2] + m])
    hi = np.array([box_hi[0] - m, box_hi[1] - m, surface - m])
    h = (hi - lo).max() / resolution
    axes = [lo[a] + h * (np.arange(max(1, int((hi[a] - lo[a]) / h))) + 0.5) for a in range(3)]
    pts = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    tree = cKDTree(sim.ex)
    rmax = float(p.e_radius.max())
    inside = np.zeros(pts.shape[0], bool)
    for k, nb in enumerate(tree.query_ball_point(pts, rmax)):
        if nb:
            nb = np.asarray(nb)
            inside[k] = bool((((sim.ex[nb] - pts[k]) ** 2).sum(axis=1) <= p.e_radius[nb] ** 2).any())
    phi = float(inside.mean())
    bi, bj = sim.contact_pairs()
    z = np.bincount(bi, minlength=p.n_bodies) + np.bincount(bj, minlength=p.n_bodies)
    sel = np.all((p.x >= lo) & (p.x <= hi), axis=1)
    cn = float(z[sel].mean()) if sel.any() else float("nan")
    return BedStats(phi, cn, surface, p.n_bodies, int(sel.sum()), float(margin_diameters))


def bed_key(bed: BedParams, materials: MaterialsParams) -> str:
    """Hash of everything that shapes the settled bed."""
    used = {bed.particles.material, bed.wall_material}
    blob = json.dumps({"format": BED_FORMAT, "bed": bed.model_dump(mode="json"),
                       "materials": {k: v.model_dump(mode="json") for k, v in materials.materials.items() if k in used},
                       "interactions": [i.model_dump(mode="json") for i in materials.interactions
                                        if set(i.pair) <= used]}, sort_keys=True)
    return hashlib.sha1(blob.encode()).hexdigest()[:12]


def default_cache_dir() -> Path:
    return Path(os.environ.get("SCREW_VEHICLE_SIM_CACHE", Path.home() / ".cache" / "screw_vehicle_sim")) / "beds"


def save_bed(bed: SettledBed, path: Path, key: str) -> Path:
    p = bed.particles
    with atomic_path(path, ".npz") as tmp:  # campaign workers may settle the same bed at once
        np.savez_compressed(
            tmp, format=BED_FORMAT, key=key, params=bed.params.model_dump_json(),
            stats=json.dumps(bed.stats.as_dict()), box_lo=bed.box_lo, box_hi=bed.box_hi,
            **{f"p_{name}": getattr(p, name) for name in PARTICLE_FIELDS})
    return path


def load_bed(path) -> SettledBed:
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as z:
            if int(z["format"]) != BED_FORMAT:
                raise StateFileError(f"{path}: bed format {int(z['format'])}, expected {BED_FORMAT}")
            particles = Particles(**{name: z[f"p_{name}"].copy() for name in PARTICLE_FIELDS})
            params = BedParams.model_validate_json(str(z["params"]))
            stats = BedStats(**json.loads(str(z["stats"])))
            return SettledBed(particles, z["box_lo"].copy(), z["box_hi"].copy(), stats, params, path)
    except StateFileError:
        raise
    except Exception as exc:  # noqa: BLE001 - zip/npz/json errors of a truncated or foreign file
        raise StateFileError(f"{path}: cannot read settled bed ({type(exc).__name__}: {exc})") from None


def prepare_bed(bed: BedParams, materials: MaterialsParams, cache_dir: str | os.PathLike | None = None,
                progress: bool = True, force: bool = False, observers=(),
                checkpoint_every_s: float = 600.0) -> SettledBed:
    """The settled bed for ``bed``: loaded from the cache, or inserted, settled and saved.

    ``observers`` see the settling (e.g. ``vtk.VtkOutput`` for a ParaView movie of it). A
    settle saves its state every ``checkpoint_every_s`` of wall time beside the bed it makes
    (``bed_<key>.settling.npz``), and a settle stopped short (killed, Ctrl-C) goes on from there
    when the bed is next asked for; ``force`` starts it afresh."""
    key = bed_key(bed, materials)
    cache = Path(cache_dir) if cache_dir else default_cache_dir()
    path = cache / f"bed_{key}.npz"
    settling = cache / f"bed_{key}.settling.npz"
    if force:
        settling.unlink(missing_ok=True)
    if path.is_file() and not force:
        try:
            loaded = load_bed(path)
            log.info("loaded settled bed %s (%d particles)", path, loaded.particles.n_bodies)
            return loaded
        except StateFileError as exc:
            log.warning("%s; settling again", exc)
    table = material_table(materials)
    particles = insert_particles(bed, table)
    log.info("settling %d particles (%d spheres) in a %.3g x %.3g m box", particles.n_bodies,
             particles.n_elements, bed.length_m, bed.width_m)
    sim = settle(particles, bed, table, progress=progress, observers=observers, checkpoint=settling,
                 checkpoint_every_s=checkpoint_every_s)
    box_lo = np.zeros(3)
    box_hi = np.array([bed.length_m, bed.width_m, float((sim.ex[:, 2] + sim.particles.e_radius).max())])
    stats = bed_stats(sim, box_lo, box_hi)
    p = sim.particles
    p.v[:] = 0.0  # a bed at rest: the residual jitter (about settle_speed) is not kept
    p.w[:] = 0.0
    p.L[:] = 0.0
    settled = SettledBed(p, box_lo, box_hi, stats, bed)
    settled.path = save_bed(settled, path, key)
    settling.unlink(missing_ok=True)
    log.info("settled bed: packing fraction %.4f, coordination number %.3f (%d interior particles), "
             "surface at %.4g m; saved %s", stats.packing_fraction, stats.coordination_number,
             stats.n_sampled, stats.surface_height_m, path)
    return settled
