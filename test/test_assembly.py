"""The assembled craft: masses, centre of mass, inertia and joints from the meshes."""
import numpy as np
import pytest

from screw_vehicle_sim.config import load
from screw_vehicle_sim.craft.assembly import CraftParams, build_craft
from screw_vehicle_sim.craft.coupling import part_pose
from screw_vehicle_sim.craft.geometry import screw_preset
from screw_vehicle_sim.craft.rigid_body import initial_state
from screw_vehicle_sim.dem.params import MaterialsParams, material_table


@pytest.fixture(scope="module")
def table():
    return material_table(load(MaterialsParams, "materials"))


@pytest.mark.parametrize("preset", ["P4", "P6", "P8"])
def test_mass_and_screw_inertia_follow_the_geometry(table, preset):
    model = build_craft(CraftParams(screw=preset), table)
    s = screw_preset(preset)
    rho = table.density[table.index("abs")]
    r, R, L = s.hub_diameter_m / 2, s.outer_diameter_m / 2, s.length_m
    hub = np.pi * r**2 * L
    flights = s.flights * s.flight_thickness_m / s.pitch_m * np.pi * (R**2 - r**2) * L
    m_screw = rho * (hub + flights)
    assert model.inertia.mass_kg == pytest.approx(0.62 + 2 * m_screw, rel=0.01)
    J_axial = rho * (hub * r**2 / 2 + flights * (R**2 + r**2) / 2)  # cylinder + annular flights
    for joint in model.inertia.rotors:
        assert joint.axial_inertia_kg_m2 == pytest.approx(J_axial, rel=0.03)
        assert joint.reflected_inertia_kg_m2 == pytest.approx(50.0**2 * 3e-6)


def test_symmetric_craft_has_its_centre_of_mass_on_the_midplane(table):
    model = build_craft(CraftParams(), table)
    assert abs(model.centre_of_mass_m[1]) < 1e-9
    I = model.inertia.inertia_body_kg_m2
    np.testing.assert_allclose(I, I.T, atol=1e-15)
    assert abs(I[0, 1]) < 1e-9 * I[0, 0] and abs(I[1, 2]) < 1e-9 * I[2, 2]
    left, right = model.inertia.rotors
    assert left.position_m[1] == pytest.approx(0.04) and right.position_m[1] == pytest.approx(-0.04)
    assert model.lowest_point_m == pytest.approx(-0.025 - model.centre_of_mass_m[2], abs=1e-6)


def test_parts_sit_where_the_layout_puts_them(table):
    model = build_craft(CraftParams(), table)
    state = initial_state(model.inertia, x=(0.5, 0.2, 0.1))
    for part in model.parts:
        pos, quat, vel, ang = part_pose(part, state, model.inertia)
        world = part.geometry.vertices + pos  # identity orientation
        if part.rotor is not None:
            mount = model.mounts[part.rotor]
            centre = np.array([0.5, 0.2, 0.1]) + mount.position_m - model.centre_of_mass_m
            np.testing.assert_allclose(world.mean(axis=0)[1:], centre[1:], atol=2e-3)
        else:
            # above the screws, clear of their flights
            assert world[:, 2].min() > 0.1 - model.centre_of_mass_m[2] + 0.025
