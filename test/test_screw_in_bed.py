"""A screw turning in a bed of grains pushes the way its handedness predicts.

Kinematic screws (turned at a fixed rate, held in place) half buried in a coarse bed of 5 mm
glass spheres: the grains' force on the screw is its thrust. Geometry convention
(craft/geometry.py): a right-handed screw spun at +omega about +x advances along +x, so the
grains push it forward; its bottom moves sideways at omega x r and the grains push it back
the other way. The craft's left-handed twin, spun at -omega, is its mirror image: same thrust,
opposite sideways push, which is why the counter-rotating pair drives straight.
"""
import numpy as np
import pytest

from screw_vehicle_sim.config import load
from screw_vehicle_sim.craft.geometry import screw_mesh, screw_preset
from screw_vehicle_sim.dem.bed import BedParams, ParticleShapeParams, prepare_bed
from screw_vehicle_sim.dem.mesh import MeshBody
from screw_vehicle_sim.dem.params import MaterialsParams, material_table
from screw_vehicle_sim.dem.simulation import DemSimulation, box_planes

OMEGA = 2 * np.pi  # 60 rpm
GRAIN = 5e-3


@pytest.fixture(scope="module")
def carved_bed(tmp_path_factory):
    mats = load(MaterialsParams, "materials")
    bed = BedParams(length_m=0.13, width_m=0.08, depth_m=0.04,
                    particles=ParticleShapeParams(shape="sphere", mean_diameter_m=GRAIN, diameter_std_m=2.5e-4))
    settled = prepare_bed(bed, mats, cache_dir=tmp_path_factory.mktemp("beds"), progress=False)
    centre = np.array([bed.length_m / 2, bed.width_m / 2, settled.stats.surface_height_m - 0.005])
    p = settled.particles
    # make room for the screw: no grain may start inside its envelope
    reach = 0.025 + 0.6 * GRAIN
    inside = (np.hypot(p.x[:, 1] - centre[1], p.x[:, 2] - centre[2]) < reach) & \
             (np.abs(p.x[:, 0] - centre[0]) < 0.05 + 0.6 * GRAIN)
    return settled, material_table(mats), centre, p.subset(~inside), bed


_RUNS = {}  # (handedness, spin) -> result: each run once per session


def _mean_force(carved_bed, handedness, spin):
    if (handedness, spin) not in _RUNS:
        _RUNS[handedness, spin] = _run_screw(carved_bed, handedness, spin)
    return _RUNS[handedness, spin]


def _run_screw(carved_bed, handedness, spin):
    settled, table, centre, grains, bed = carved_bed
    screw = MeshBody(screw_mesh(screw_preset("P6", handedness)), table.index("abs"), position=centre.copy(),
                     angular_velocity=np.array([spin * OMEGA, 0.0, 0.0]))
    sim = DemSimulation(grains.subset(np.ones(grains.n_bodies, bool)), table, bed.dem,
                        planes=box_planes(settled.box_lo, settled.box_hi, table.index("glass")), meshes=[screw])
    samples = []
    for _ in range(100):  # 0.2 s: a fifth of a turn; the second half is averaged
        sim.step(200)
        samples.append(screw.force.copy())
    f = np.array(samples[50:])
    return f.mean(axis=0), f.std(axis=0) / np.sqrt(len(f))


def test_right_handed_screw_pushes_forward_when_spun_positive_and_back_when_reversed(carved_bed):
    fwd, se_f = _mean_force(carved_bed, "right", +1)
    back, se_b = _mean_force(carved_bed, "right", -1)
    print(f"\nright-handed, +omega: F = {fwd} N (se {se_f}); -omega: F = {back} N (se {se_b})")
    assert fwd[0] > 3 * se_f[0] and back[0] < -3 * se_b[0]
    assert fwd[1] < -3 * se_f[1]  # sideways push opposes the bottom's motion (+y at +omega)


def test_left_handed_twin_spun_negative_pushes_forward_with_the_opposite_side_force(carved_bed):
    right, se_r = _mean_force(carved_bed, "right", +1)
    left, se_l = _mean_force(carved_bed, "left", -1)
    print(f"\nright +omega: F = {right} N; left -omega: F = {left} N")
    assert left[0] > 3 * se_l[0]
    assert left[1] > 3 * se_l[1] and right[1] < -3 * se_r[1]  # the pair's side forces cancel
