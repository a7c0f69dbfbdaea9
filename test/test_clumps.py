"""Rigid multi-sphere clumps: mass properties, free rotation, collisions, resting on a floor."""
import math

import numpy as np
import pytest

from screw_vehicle_sim.dem.integrate import quat_rotate
from screw_vehicle_sim.dem.particles import (concatenate, make_particles, sphere_template,
                                             two_sphere_clump, union_mass_properties)
from screw_vehicle_sim.dem.simulation import DemSimulation, Plane

from .helpers import params, table


def test_union_mass_properties_single_and_disjoint_spheres():
    v, c, inertia = union_mass_properties(np.zeros((1, 3)), np.array([1.0]))
    assert v == pytest.approx(4 / 3 * math.pi, rel=5e-3)
    np.testing.assert_allclose(np.diag(inertia), 0.4, rtol=5e-3)
    d = 3.0  # two unit spheres 3 apart along x: parallel-axis theorem
    v, c, inertia = union_mass_properties(np.array([[-d / 2, 0, 0], [d / 2, 0, 0]]), np.array([1.0, 1.0]))
    assert v == pytest.approx(8 / 3 * math.pi, rel=5e-3)
    np.testing.assert_allclose(c, 0.0, atol=1e-9)
    np.testing.assert_allclose(np.diag(inertia), [0.4, 0.4 + (d / 2) ** 2, 0.4 + (d / 2) ** 2], rtol=5e-3)


def test_paper_grain_is_two_overlapping_spheres_of_aspect_ratio_1_1():
    t = two_sphere_clump(1.1)
    r = t.radii[0]
    length = np.ptp(t.offsets[:, 0]) + 2 * r
    assert length / (2 * r) == pytest.approx(1.1, rel=1e-12)
    # volume of two spheres minus their lens (radius r, centres s apart), for unit volume-equivalent d
    s = np.ptp(t.offsets[:, 0])
    lens = math.pi * (4 * r + s) * (2 * r - s) ** 2 / 12
    assert t.volume == pytest.approx(2 * 4 / 3 * math.pi * r**3 - lens, rel=5e-3)
    assert t.volume == pytest.approx(math.pi / 6, rel=5e-3)  # d = 1 is the volume-equivalent diameter
    assert t.inertia_per_mass[0] < t.inertia_per_mass[1] == pytest.approx(t.inertia_per_mass[2], rel=1e-3)


def _clump(positions, q=None, d=2e-3):
    return make_particles(two_sphere_clump(1.4), np.full(len(positions), d), 2500.0, np.asarray(positions, float),
                          orientations=q)


def _set_spin(p, b, w):
    """Set a clump's world angular velocity (and its angular momentum to match)."""
    q = p.q[b]
    body = np.array(quat_rotate(np.array([q[0], -q[1], -q[2], -q[3]]), *w))
    p.L[b] = np.array(quat_rotate(q, *(p.inertia[b] * body)))
    p.w[b] = w


def test_torque_free_clump_precesses_as_a_symmetric_top():
    """The two-sphere clump is a symmetric top (I1 < I2 = I3): torque-free, L is constant
    and the symmetry axis turns about L at the rate |L| / I2 (Landau & Lifshitz, 33)."""
    q = np.array([[math.cos(0.3), math.sin(0.3) * 0.6, math.sin(0.3) * 0.8, 0.0]])
    p = _clump([[0, 0, 0]], q)
    _set_spin(p, 0, np.array([300.0, -200.0, 500.0]))
    sim = DemSimulation(p, table(), params())
    L0, ke0 = p.L[0].copy(), p.kinetic_energy()
    axis0 = np.array(quat_rotate(p.q[0], 1.0, 0.0, 0.0))
    sim.step(20000)
    np.testing.assert_allclose(sim.particles.L[0], L0, rtol=1e-14)
    assert sim.particles.kinetic_energy() == pytest.approx(ke0, rel=1e-6)
    rate = np.linalg.norm(L0) / p.inertia[0, 1]
    angle = rate * sim.time_s
    assert angle > 4 * math.pi  # several precession turns
    k = L0 / np.linalg.norm(L0)  # Rodrigues rotation of axis0 about k by angle
    expect = (axis0 * math.cos(angle) + np.cross(k, axis0) * math.sin(angle)
              + k * (k @ axis0) * (1 - math.cos(angle)))
    axis = np.array(quat_rotate(sim.particles.q[0], 1.0, 0.0, 0.0))
    assert np.linalg.norm(axis - expect) < 2e-3


def test_clump_sphere_collision_conserves_momentum():
    clump = _clump([[0, 0, 0]], q=np.array([[math.cos(0.4), 0, 0, math.sin(0.4)]]))
    ball = make_particles(sphere_template(), np.array([2e-3]), 2500.0, np.array([[0.6e-3, -3e-3, 0.3e-3]]))
    ball.v[0] = [0, 1.0, 0]
    p = concatenate([clump, ball])
    sim = DemSimulation(p, table(restitution=0.6, friction=0.5), params(dt=2e-7))

    def momenta():
        q = sim.particles
        lin = (q.mass[:, None] * q.v).sum(axis=0)
        spin = np.where(q.is_sphere[:, None], q.inertia[:, :1] * q.w, q.L).sum(axis=0)
        return lin, (q.mass[:, None] * np.cross(q.x, q.v)).sum(axis=0) + spin

    lin0, ang0 = momenta()
    sim.step(20000)
    lin1, ang1 = momenta()
    clump_now = sim.particles.ids == 0
    assert np.linalg.norm(sim.particles.w[clump_now]) > 10.0  # an off-centre hit spun the clump
    np.testing.assert_allclose(lin1, lin0, atol=1e-10 * np.abs(lin0).max())
    np.testing.assert_allclose(ang1, ang0, atol=1e-8 * np.abs(ang0).max())


def test_tilted_clump_falls_over_and_lies_on_both_spheres():
    tilt = math.radians(30)
    q = np.array([[math.cos(tilt / 2), 0, -math.sin(tilt / 2), 0]])  # long (x) axis tilted up
    p = _clump([[0, 0, 1.6e-3]], q)
    sim = DemSimulation(p, table(restitution=0.3, friction=0.5), params(gravity=(0, 0, -9.81)),
                        planes=[Plane((0, 0, 0), (0, 0, 1), 1)])
    sim.step(60000)
    axis = np.array(quat_rotate(sim.particles.q[0], 1.0, 0.0, 0.0))
    assert abs(axis[2]) < 1e-3  # lying flat
    assert sim.particles.f[0, 2] == pytest.approx(sim.particles.mass[0] * 9.81, rel=1e-3)
    heights = sim.ex[:, 2]
    np.testing.assert_allclose(heights, heights.mean(), atol=1e-6)
