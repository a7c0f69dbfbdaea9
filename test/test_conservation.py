"""Energy and momentum: elastic frictionless gas in a box; rolling friction deceleration."""
import math

import numpy as np
import pytest

from screw_vehicle_sim.dem.simulation import DemSimulation, Plane, box_planes

from .helpers import params, spheres, table


def test_energy_drift_of_an_elastic_frictionless_box_under_gravity():
    rng = np.random.default_rng(7)
    n_side = (8, 8, 5)
    g = np.stack(np.meshgrid(*(np.arange(k) for k in n_side), indexing="ij"), -1).reshape(-1, 3)
    pos = (g + 0.5) * 2.6e-3 + rng.uniform(-2e-4, 2e-4, g.shape)
    p = spheres(pos, velocities=rng.normal(0.0, 0.3, g.shape))
    hi = np.array(n_side) * 2.6e-3
    sim = DemSimulation(p, table(restitution=1.0, friction=0.0), params(gravity=(0, 0, -9.81)),
                        planes=box_planes((0, 0, 0), hi, 1, top=True))
    assert p.n_bodies == 320

    def total():
        return sim.particles.kinetic_energy() + sim.potential_energy() + sim.elastic_energy()

    e0 = total()
    contacts = 0
    for _ in range(10):
        sim.step(1000)
        contacts += len(sim.contact_pairs()[0])
    drift = abs(total() - e0) / e0
    assert contacts > 100  # the gas really collides
    assert drift < 0.005


def test_total_momentum_is_conserved_in_free_collisions_with_friction():
    rng = np.random.default_rng(1)
    pos = rng.uniform(0, 8e-3, (40, 3))
    pos = pos[np.argsort(pos[:, 0])]
    keep = [0]
    for i in range(1, len(pos)):
        if np.min(np.linalg.norm(pos[keep] - pos[i], axis=1)) > 2.05e-3:
            keep.append(i)
    p = spheres(pos[keep], velocities=rng.normal(0, 0.5, (len(keep), 3)))
    p.w[:] = rng.normal(0, 50, (len(keep), 3))
    sim = DemSimulation(p, table(restitution=0.5, friction=0.5), params())

    def momenta():
        q = sim.particles
        lin = (q.mass[:, None] * q.v).sum(axis=0)
        ang = (q.mass[:, None] * np.cross(q.x, q.v)).sum(axis=0) + (q.inertia[:, :1] * q.w).sum(axis=0)
        return lin, ang

    lin0, ang0 = momenta()
    sim.step(5000)
    lin1, ang1 = momenta()
    scale_l = (sim.particles.mass * np.linalg.norm(sim.particles.v, axis=1)).sum()
    np.testing.assert_allclose(lin1, lin0, atol=1e-12 * scale_l)
    scale_a = np.abs(ang0).max()
    np.testing.assert_allclose(ang1, ang0, atol=1e-9 * scale_a)


def test_rolling_friction_decelerates_at_the_constant_torque_rate():
    """Sphere rolling without slip on a plane under tau = mu_r F_n R:
    m a R + I a / R = -mu_r m g R  ->  a = -(5/7) mu_r g."""
    mu_r, g, R, v0 = 0.05, 9.81, 1e-3, 0.2
    t = table(restitution=0.5, friction=0.8, rolling=mu_r)
    E_star = 1.0 / (2 * (1 - 0.24**2) / 7.0e7)
    m = 2500 * 4 / 3 * math.pi * R**3
    delta0 = (m * g / (4 / 3 * E_star * math.sqrt(R))) ** (2 / 3)  # static overlap: no bounce
    p = spheres([[0, 0, R - delta0]], velocities=[[v0, 0, 0]])
    p.w[0] = [0, v0 / (R - delta0), 0]  # rolling in +x
    sim = DemSimulation(p, t, params(gravity=(0, 0, -g)), planes=[Plane((0, 0, 0), (0, 0, 1), 1)])
    times, speeds = [], []
    for _ in range(40):
        sim.step(250)
        times.append(sim.time_s)
        speeds.append(sim.particles.v[0, 0])
    a = np.polyfit(times, speeds, 1)[0]
    assert speeds[-1] > 0.1  # still rolling
    assert a == pytest.approx(-5 / 7 * mu_r * g, rel=0.01)
