"""What the bulk tests share: a configuration's grains and materials, a rough floor, an open
tube mesh, a fresh loose fill of grains, running until the grains are at rest, and plots."""
from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ...config import validate
from ...dem.bed import BedParams, insert_particles
from ...dem.mesh import MeshGeometry, mesh_geometry
from ...dem.params import (
    DemParams,
    InteractionParams,
    MaterialsParams,
    MaterialTable,
    material_table,
)
from ...dem.particles import Particles
from ...dem.simulation import DemSimulation
from ...errors import ConfigError
from ...sim.runs import RunConfig, load_run_config

log = logging.getLogger(__name__)

# The apparatus's surfaces are fixed, not the configuration's, so that a scan of the grains'
# friction does not change the test rig with it.
ROUGH_FLOOR = "rough_floor"
# a floor the grains touching it can neither slide nor roll on (the lab's sandpaper or glued
# grains, as a plane: friction 1 and rolling friction 0.5 lock a sphere on it), and that does
# not bounce them off (restitution 0.3: grains scattered over the floor are no part of the heap)
ROUGH_FLOOR_CONTACT = {"restitution": 0.3, "static_friction": 1.0, "rolling_friction": 0.5}
SMOOTH_WALL = "smooth_wall"
# the repose test's tube: a smooth wall (polished steel or acrylic on glass, friction about 0.2)
SMOOTH_WALL_CONTACT = {"restitution": 0.5, "static_friction": 0.2, "rolling_friction": 0.0}


@dataclass
class Grains:
    """A configuration's grains: its materials (with the apparatus's added), the bed's
    description (shape, size, DEM numerics) and the configuration's name."""

    name: str
    materials: MaterialsParams
    bed: BedParams
    config: RunConfig

    @property
    def grain_material(self) -> str:
        return self.bed.particles.material

    @property
    def diameter_m(self) -> float:
        return self.bed.particles.mean_diameter_m

    def table(self) -> MaterialTable:
        return material_table(self.materials)

    def interaction(self):
        return self.materials.interaction(self.grain_material, self.grain_material)


def with_apparatus(materials: MaterialsParams, grain: str) -> MaterialsParams:
    """``materials`` plus the rough floor and the smooth wall (elastic copies of the grain's
    material) and their interactions with the grain."""
    if ROUGH_FLOOR in materials.materials:
        return materials
    solid = materials.materials[grain]
    return MaterialsParams(
        materials={**materials.materials, ROUGH_FLOOR: solid, SMOOTH_WALL: solid},
        interactions=[*materials.interactions,
                      InteractionParams(pair=(grain, ROUGH_FLOOR), **ROUGH_FLOOR_CONTACT),
                      InteractionParams(pair=(grain, SMOOTH_WALL), **SMOOTH_WALL_CONTACT)])


def config_name(config: str | RunConfig) -> str:
    """What a test calls a configuration in its figures and file names: a name as given, a
    path by its file's stem (``--config my/run.yaml``: ``run``), a RunConfig ``custom``."""
    if not isinstance(config, str):
        return "custom"
    return Path(config).stem if ("/" in config or config.endswith((".yaml", ".yml"))) else config


def load_grains(config: str | RunConfig, friction: float | None = None, rolling_friction: float | None = None,
                shape: str | None = None, diameter_m: float | None = None) -> Grains:
    """The grains of a run configuration (a name such as ``run_coarse`` or a RunConfig), the
    grain-grain ``friction`` and ``rolling_friction`` replaced where given, and optionally another
    particle ``shape`` (sphere, clump2) and mean diameter (its spread and the neighbour skin
    scaled with it)."""
    cfg = load_run_config(config) if isinstance(config, str) else config
    name = config_name(config)
    if cfg.bed is None:
        raise ConfigError(f"{name}: the bulk tests need a DEM bed (terrain: dem), not terrain {cfg.terrain!r}")
    bed = cfg.bed
    grain = bed.particles.material
    mats = cfg.materials
    if friction is not None or rolling_friction is not None:
        data = mats.model_dump()
        for it in data["interactions"]:
            if list(it["pair"]) == [grain, grain]:
                if friction is not None:
                    it["static_friction"] = friction
                if rolling_friction is not None:
                    it["rolling_friction"] = rolling_friction
        mats = validate(MaterialsParams, data, root="materials")
    if shape is not None or diameter_m is not None:
        bed = grain_sized(bed, diameter_m, shape)
    return Grains(name, with_apparatus(mats, grain), bed, cfg)


def grain_sized(bed: BedParams, diameter_m: float | None, shape: str | None = None) -> BedParams:
    """``bed`` with grains of mean diameter ``diameter_m`` (and ``shape``) instead of its own:
    their spread, the neighbour skin and a fixed time step scale with the grain (a time step
    left to the Rayleigh rule follows it by itself)."""
    p = bed.particles
    d = p.mean_diameter_m if diameter_m is None else diameter_m
    scale = d / p.mean_diameter_m
    particles = p.model_copy(update={"shape": shape or p.shape, "mean_diameter_m": d,
                                     "diameter_std_m": p.diameter_std_m * scale})
    dem = bed.dem.model_copy(update={"skin_m": bed.dem.skin_m * scale})
    if dem.timestep_s is not None:
        dem = dem.model_copy(update={"timestep_s": dem.timestep_s * scale})
    return bed.model_copy(update={"particles": particles, "dem": dem})


def loose_fill(grains: Grains, table: MaterialTable, lo_xy, hi_xy, n: int, seed: int | None = None,
               z0: float = 0.0) -> Particles:
    """A loose random column of about ``n`` grains over the footprint [lo_xy, hi_xy], its
    bottom at ``z0`` (``dem.bed.insert_particles`` on a box of that footprint)."""
    lx, ly = hi_xy[0] - lo_xy[0], hi_xy[1] - lo_xy[1]
    bed = grains.bed.model_copy(update={"length_m": lx, "width_m": ly, "n_particles": int(n),
                                        "seed": grains.bed.seed if seed is None else seed})
    p = insert_particles(bed, table)
    p.x[:, 0] += lo_xy[0]
    p.x[:, 1] += lo_xy[1]
    p.x[:, 2] += z0
    return p


def tube_mesh(radius_m: float, height_m: float, segments: int = 48, rings: int | None = None,
              name: str = "tube") -> MeshGeometry:
    """An open cylinder (no ends) about +z from z = 0 to ``height_m``: the repose test's tube.
    A mesh contact is two-sided, so the grains inside see its inner face."""
    rings = rings or max(2, math.ceil(height_m / (2 * math.pi * radius_m / segments)))
    phi = 2 * math.pi * np.arange(segments) / segments
    z = np.linspace(0.0, height_m, rings + 1)
    verts = np.array([[radius_m * math.cos(a), radius_m * math.sin(a), zz] for zz in z for a in phi])
    faces = []
    for k in range(rings):
        for j in range(segments):
            a, b = k * segments + j, k * segments + (j + 1) % segments
            c, d = a + segments, b + segments
            faces += [[a, b, d], [a, d, c]]
    return mesh_geometry(verts, np.array(faces), name)


def dem_params(grains: Grains, threads: int | None = None) -> DemParams:
    p = grains.bed.dem
    return p.model_copy(update={"threads": threads}) if threads is not None else p


def mean_speed(sim: DemSimulation) -> float:
    """The grains' root-mean-square speed [m/s]."""
    return float(np.sqrt((sim.particles.v ** 2).sum(axis=1).mean()))


class Progress:
    """A progress line every ``every_s`` of wall time (long tests show they are alive)."""

    def __init__(self, what: str, total_s: float, every_s: float = 10.0, show: bool = True):
        self.what, self.total_s, self.every_s, self.show = what, total_s, every_s, show
        self.wall0 = self.last = time.perf_counter()

    def __call__(self, sim: DemSimulation, extra: str = "") -> None:
        now = time.perf_counter()
        if self.show and now - self.last >= self.every_s:
            self.last = now
            log.info("%s: t = %.3f / %.3g s | real-time factor %.3g | %d grains | rms speed %.3g m/s %s",
                     self.what, sim.time_s, self.total_s, sim.time_s / (now - self.wall0), sim.particles.n_bodies,
                     mean_speed(sim), extra)

    @property
    def wall_s(self) -> float:
        return time.perf_counter() - self.wall0


def run_until_rest(sim: DemSimulation, max_s: float, rest_speed_m_s: float, progress: Progress,
                   chunk_s: float = 0.01, min_s: float = 0.0) -> bool:
    """Step until the grains' rms speed falls below ``rest_speed_m_s`` (after ``min_s``) or
    ``max_s`` more of simulated time pass; True if they came to rest."""
    t_end = sim.time_s + max_s
    t_min = sim.time_s + min_s
    n = max(1, round(chunk_s / sim.dt))
    while sim.time_s < t_end:
        sim.step(n)
        progress(sim)
        if sim.time_s >= t_min and mean_speed(sim) < rest_speed_m_s:
            return True
    return False


def settle_fill(sim: DemSimulation, top_m: float, drag_time_s: float, max_s: float, rest_speed_m_s: float,
                progress: Progress) -> None:
    """A loose fill brought to rest: free fall from ``top_m``, then global drag (time constant
    ``drag_time_s``) until still or ``max_s`` pass, then a short relax without it."""
    sim.run(math.sqrt(2.0 * top_m / float(np.linalg.norm(sim.gravity))), progress=False)
    sim.drag_rate = 1.0 / drag_time_s
    run_until_rest(sim, max_s, rest_speed_m_s, progress)
    sim.drag_rate = 0.0
    run_until_rest(sim, 0.2, rest_speed_m_s, progress, min_s=0.02)


def save_figure(fig, out_dir, name: str) -> Path:
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    path = out / name
    fig.savefig(path, dpi=110, bbox_inches="tight")
    import matplotlib.pyplot as plt

    plt.close(fig)
    return path


def pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt
