"""Small systems shared by the DEM tests."""
import numpy as np

from screw_vehicle_sim.dem.params import (ContactModelParams, DemParams, MaterialsParams,
                                          material_table)
from screw_vehicle_sim.dem.particles import make_particles, sphere_template

GLASS = dict(youngs_modulus_pa=7.0e7, poisson=0.24, density_kg_m3=2500.0)
ABS = dict(youngs_modulus_pa=1.8e9, poisson=0.35, density_kg_m3=1070.0)


def table(restitution=0.97, friction=0.16, rolling=0.0, wall=None):
    """glass (index 0) and a wall material (index 1; glass-like unless given)."""
    wall = wall or GLASS
    inter = dict(restitution=restitution, static_friction=friction, rolling_friction=rolling)
    return material_table(MaterialsParams(
        materials={"glass": GLASS, "wall": wall},
        interactions=[dict(pair=("glass", "glass"), **inter), dict(pair=("glass", "wall"), **inter)]))


def spheres(positions, diameter=2e-3, velocities=None, density=2500.0):
    positions = np.atleast_2d(np.asarray(positions, float))
    p = make_particles(sphere_template(), np.full(positions.shape[0], diameter), density, positions)
    if velocities is not None:
        p.v[:] = np.atleast_2d(velocities)
    return p


def params(dt=None, gravity=(0.0, 0.0, 0.0), skin=4e-4, threads=None, **contact):
    return DemParams(timestep_s=dt, gravity_m_s2=gravity, skin_m=skin, threads=threads,
                     contact=ContactModelParams(**contact))


def by_id(sim, field):
    """A body array of the simulation in creation (id) order, whatever the sort."""
    p = sim.particles
    out = np.empty_like(getattr(p, field))
    out[p.ids] = getattr(p, field)
    return out


def interrupt_step_at(monkeypatch, cls, interval: int) -> None:
    """Ctrl-C (a KeyboardInterrupt) during the ``interval``-th ``step`` of a craft simulation class."""
    real_step, calls = cls.step, []

    def step(self):
        calls.append(1)
        if len(calls) == interval:
            raise KeyboardInterrupt
        real_step(self)

    monkeypatch.setattr(cls, "step", step)
