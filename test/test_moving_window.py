"""Particle exchange and the moving window: recycling grains disturbs nothing else."""
import numpy as np
import pytest

from screw_vehicle_sim.config import load
from screw_vehicle_sim.dem.bed import BedParams, ParticleShapeParams, prepare_bed
from screw_vehicle_sim.dem.moving_window import MovingWindow, MovingWindowParams, template_slab
from screw_vehicle_sim.dem.params import DemParams, MaterialsParams, material_table
from screw_vehicle_sim.dem.simulation import DemSimulation, box_planes
from screw_vehicle_sim.errors import ConfigError

from .helpers import by_id

D = 5e-3


@pytest.fixture(scope="module")
def small_bed(tmp_path_factory):
    mats = load(MaterialsParams, "materials")
    bed = BedParams(length_m=0.09, width_m=0.045, depth_m=0.035, dem=DemParams(skin_m=1e-3),
                    particles=ParticleShapeParams(shape="sphere", mean_diameter_m=D, diameter_std_m=2.5e-4))
    return prepare_bed(bed, mats, cache_dir=tmp_path_factory.mktemp("beds"), progress=False), material_table(mats)


def _sim(small_bed):
    bed, table = small_bed
    p = bed.particles.subset(np.ones(bed.particles.n_bodies, bool))
    return DemSimulation(p, table, bed.params.dem, planes=box_planes(bed.box_lo, bed.box_hi, table.index("glass")))


def _overlap(sim):
    """Largest overlap of any particle pair or particle-plane contact [m]."""
    ex, r = sim.ex, sim.particles.e_radius
    i = np.repeat(np.arange(ex.shape[0]), np.diff(sim.pair_start))
    d = np.linalg.norm(ex[i] - ex[sim.pair_j], axis=1)
    worst = float(np.max(r[i] + r[sim.pair_j] - d, initial=0.0))
    for k in range(len(sim.planes)):
        worst = max(worst, float(np.max(r - (ex - sim.plane_point[k]) @ sim.plane_normal[k])))
    return worst


def test_exchanging_nothing_leaves_the_trajectory_unchanged(small_bed):
    """Keep every body, add none: all contact springs carry over, so the bed moves on as if
    nothing happened (to round-off: the pair list is rebuilt in another order)."""
    a, b = _sim(small_bed), _sim(small_bed)
    for s in (a, b):
        s.particles.v[:, 0] = 0.02  # shear the bed against the walls: springs are loaded
        s.step(300)
    b.exchange_particles(np.ones(b.particles.n_bodies, bool))
    a.step(300)
    b.step(300)
    np.testing.assert_allclose(by_id(b, "x"), by_id(a, "x"), rtol=0, atol=1e-9)
    np.testing.assert_allclose(by_id(b, "v"), by_id(a, "v"), rtol=0, atol=1e-7)


def test_a_shift_recycles_one_slab_keeps_ids_unique_and_the_bed_at_rest(small_bed):
    bed, table = small_bed
    sim = _sim(small_bed)
    params = MovingWindowParams(enabled=True, ahead_m=0.01, slab_m=0.025)
    window = MovingWindow.from_bed(params, bed.particles, bed.box_lo, bed.box_hi, table.index("glass"))
    n0 = sim.particles.n_bodies
    overlap0 = _overlap(sim)
    assert window.needs_shift(front_x_m=bed.box_hi[0] - 0.005)
    window.shift(sim, rear_x_m=0.06)
    p = sim.particles
    assert np.unique(p.ids).shape[0] == p.n_bodies
    assert abs(p.n_bodies - n0) < 0.25 * n0  # one slab out, one in: about as many
    assert window.box_lo[0] == pytest.approx(0.025) and window.box_hi[0] == pytest.approx(bed.box_hi[0] + 0.025)
    assert p.x[:, 0].min() > window.box_lo[0] and p.x[:, 0].max() < window.box_hi[0]
    assert _overlap(sim) <= overlap0 + 1e-12  # no grain put inside another or inside a wall
    # the seams (a gap of up to one grain at each end wall) slump: no grain falls further
    # than one diameter, and the bed comes back to rest
    sim.step(int(0.05 / sim.dt))
    assert np.linalg.norm(p.v, axis=1).max() < np.sqrt(2 * 9.81 * D)
    sim.step(int(0.15 / sim.dt))
    speed = np.linalg.norm(p.v, axis=1)
    print(f"\nafter 0.2 s: mean speed {speed.mean():.4f} m/s, max {speed.max():.4f} m/s")
    assert speed.mean() < 0.005 and speed.max() < 0.1


def test_window_parameters_out_of_range_are_refused(small_bed):
    bed, _ = small_bed
    with pytest.raises(ConfigError, match="slab_m"):
        template_slab(bed.particles, bed.box_lo, bed.box_hi, slab_m=D)  # under two grains
    with pytest.raises(ConfigError, match="slab_m"):
        template_slab(bed.particles, bed.box_lo, bed.box_hi, slab_m=0.05)  # over a third of the bed
    window = MovingWindow.from_bed(MovingWindowParams(enabled=True, slab_m=0.025), bed.particles,
                                   bed.box_lo, bed.box_hi, 0)
    with pytest.raises(ConfigError, match="too short"):
        window.shift(_sim(small_bed), rear_x_m=0.03)
