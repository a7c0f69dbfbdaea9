"""Two-way DEM - rigid-body coupling: a craft at rest on grains carries its weight on them."""
import numpy as np
import pytest

from screw_vehicle_sim.craft.coupling import CoupledCraft, CraftPart
from screw_vehicle_sim.craft.rigid_body import CraftInertia, initial_state
from screw_vehicle_sim.dem.mesh import box_mesh
from screw_vehicle_sim.dem.simulation import DemSimulation, box_planes

from .helpers import params, spheres, table

D = 2e-3


def _layer(n=8):
    g = np.stack(np.meshgrid(np.arange(n), np.arange(n), indexing="ij"), -1).reshape(-1, 2)
    pos = np.column_stack([(g + 0.5) * D * 1.001, np.full(len(g), D / 2)])
    return spheres(pos), n * D * 1.001


def _plate_on_grains(coupling_steps, mass=0.01):
    grains, side = _layer()
    size = (0.6 * side, 0.6 * side, 3e-3)
    box = np.diag([size[1] ** 2 + size[2] ** 2, size[0] ** 2 + size[2] ** 2, size[0] ** 2 + size[1] ** 2]) * mass / 12
    inertia = CraftInertia(mass, box, ())
    state = initial_state(inertia, x=(side / 2, side / 2, D + size[2] / 2 + 2e-5))
    t = table(restitution=0.3, friction=0.5)

    def dem(meshes):
        return DemSimulation(grains, t, params(gravity=(0, 0, -9.81)),
                             planes=box_planes((0, 0, 0), (side, side, 1), 1), meshes=meshes)

    craft = CoupledCraft(dem, [CraftPart("plate", box_mesh(size), material=1)], inertia, state,
                         motor_torque=lambda t, phi, phidot: np.zeros(0), coupling_steps=coupling_steps)
    return craft


@pytest.mark.parametrize("coupling_steps", [1, 10])
def test_craft_at_rest_carries_its_weight_on_the_grains(coupling_steps):
    craft = _plate_on_grains(coupling_steps)
    craft.step(30000 // coupling_steps)
    weight = craft.inertia.mass_kg * 9.81
    assert craft.last_wrench[2] == pytest.approx(weight, rel=0.02)
    assert abs(craft.state.v[2]) < 1e-3
    # and the grains under it are at rest too: their contact forces balance their weight
    p = craft.dem.particles
    assert p.f[:, 2].sum() == pytest.approx(p.mass.sum() * 9.81, rel=0.02)
