"""Normal restitution equals the configured one for sphere-sphere, -plane and -mesh contacts,
and a flat mesh gives exactly the plane's rebound wherever the sphere lands."""
import numpy as np
import pytest

from screw_vehicle_sim.dem.mesh import MeshBody, plate_mesh
from screw_vehicle_sim.dem.simulation import DemSimulation, Plane

from .helpers import by_id, params, spheres, table

R = 1e-3
V = 0.5  # m/s impact speed
E_VALUES = [0.3, 0.5, 0.7, 0.9, 0.97]


def _run_until_apart(sim, gap_of, max_steps=20000):
    """Step until the contact has come and gone; returns the peak force vector on body 0
    and, if there is a mesh, the peak reaction on it."""
    touched = False
    peak, peak_mesh = np.zeros(3), np.zeros(3)
    for _ in range(max_steps):
        sim.step(1)
        f = sim.particles.f[0]
        if np.abs(f).max() > np.abs(peak).max():
            peak = f.copy()
            if sim.meshes:
                peak_mesh = sim.meshes[0].force.copy()
        g = gap_of(sim)
        touched |= g < 0
        if touched and g > 1e-6:
            return peak, peak_mesh
    raise AssertionError("contact did not end")


def _sphere_sphere(e):
    p = spheres([[-R - 2e-6, 0, 0], [R + 2e-6, 0, 0]], velocities=[[V, 0, 0], [-V, 0, 0]])
    sim = DemSimulation(p, table(restitution=e, friction=0.0), params(dt=1e-7))
    _run_until_apart(sim, lambda s: abs(s.ex[1, 0] - s.ex[0, 0]) - 2 * R)
    v = by_id(sim, "v")
    return (v[1, 0] - v[0, 0]) / (2 * V)


def _sphere_on_plane(e):
    p = spheres([[0, 0, R + 2e-6]], velocities=[[0, 0, -V]])
    sim = DemSimulation(p, table(restitution=e, friction=0.0), params(dt=1e-7),
                        planes=[Plane((0, 0, 0), (0, 0, 1), 1)])
    peak, _ = _run_until_apart(sim, lambda s: s.ex[0, 2] - R)
    return sim.particles.v[0, 2] / V, peak


def _sphere_on_mesh(e, xy=(0.0, 0.0)):
    p = spheres([[xy[0], xy[1], R + 2e-6]], velocities=[[0, 0, -V]])
    plate = MeshBody(plate_mesh(0.02, 0.02, divisions=4), material=1)
    sim = DemSimulation(p, table(restitution=e, friction=0.0), params(dt=1e-7), meshes=[plate])
    peak, peak_mesh = _run_until_apart(sim, lambda s: s.ex[0, 2] - R)
    return sim.particles.v[0, 2] / V, peak, peak_mesh


@pytest.mark.parametrize("e", E_VALUES)
@pytest.mark.parametrize("kind", ["sphere-sphere", "sphere-plane", "sphere-mesh"])
def test_measured_restitution_equals_configured(kind, e):
    measured = {"sphere-sphere": _sphere_sphere, "sphere-plane": lambda e: _sphere_on_plane(e)[0],
                "sphere-mesh": lambda e: _sphere_on_mesh(e, (1.3e-3, 2.1e-3))[0]}[kind](e)
    assert measured == pytest.approx(e, rel=0.02)


# plate_mesh(0.02, 0.02, 4): vertices every 5 mm; (0, 0) is a vertex shared by 6 triangles,
# (2.5e-3, 0) lies on an edge shared by 2, (1.3e-3, 2.1e-3) inside a face
@pytest.mark.parametrize("xy", [(1.3e-3, 2.1e-3), (2.5e-3, 0.0), (0.0, 0.0), (2.5e-3, 2.5e-3)],
                         ids=["face", "edge", "vertex", "diagonal-edge"])
def test_mesh_rebound_equals_plane_anywhere_on_a_flat_mesh(xy):
    e_plane, f_plane = _sphere_on_plane(0.7)
    e_mesh, f_mesh, f_reaction = _sphere_on_mesh(0.7, xy)
    assert e_mesh == pytest.approx(e_plane, rel=1e-9)  # one contact, not 2 or 6
    np.testing.assert_allclose(f_mesh, f_plane, rtol=1e-9, atol=1e-12 * abs(f_plane[2]))
    np.testing.assert_allclose(f_reaction, -f_mesh, rtol=1e-12)  # the plate feels the reaction
