"""Mesh boundaries: validation, topology, moving meshes and the wrench on the mesh body."""
import math

import numpy as np
import pytest

from screw_vehicle_sim.dem.mesh import MeshBody, load_mesh_file, mesh_geometry, plate_mesh
from screw_vehicle_sim.dem.simulation import DemSimulation, Plane
from screw_vehicle_sim.errors import MeshError

from .helpers import params, spheres, table

R = 1e-3
G = 9.81


def _resting_sphere_on(mesh_body=None, planes=(), xy=(0.0, 0.0), steps=20000, friction=0.5):
    """A sphere released just above a surface, damped (e = 0.3) until it rests."""
    p = spheres([[xy[0], xy[1], R - 1e-6]])
    sim = DemSimulation(p, table(restitution=0.3, friction=friction), params(gravity=(0, 0, -G)),
                        planes=list(planes), meshes=[mesh_body] if mesh_body else [])
    sim.step(steps)
    return sim


@pytest.mark.parametrize("xy", [(0.0, 0.0), (2.5e-3, 0.0), (1.0e-3, 1.7e-3)], ids=["vertex", "edge", "face"])
def test_resting_on_a_flat_mesh_is_the_same_as_on_a_plane(xy):
    plane = _resting_sphere_on(planes=[Plane((0, 0, 0), (0, 0, 1), 1)], xy=xy)
    mesh = _resting_sphere_on(MeshBody(plate_mesh(0.02, 0.02, 4), material=1), xy=xy)
    m = plane.particles.mass[0]
    assert plane.particles.f[0, 2] == pytest.approx(m * G, rel=1e-4)
    np.testing.assert_allclose(mesh.particles.x, plane.particles.x, rtol=0, atol=1e-12)
    np.testing.assert_allclose(mesh.particles.f, plane.particles.f, rtol=1e-9, atol=1e-15)


def test_wrench_on_the_mesh_body_about_its_reference_point():
    a = 3.1e-3
    plate = MeshBody(plate_mesh(0.02, 0.02, 4), material=1, position=np.zeros(3))
    sim = _resting_sphere_on(plate, xy=(a, 0.0))
    w = sim.particles.mass[0] * G
    np.testing.assert_allclose(plate.force, [0, 0, -w], rtol=1e-4, atol=1e-12 * w)
    # torque of -w z at (a, 0, 0) about the origin: (0, a w, 0)
    np.testing.assert_allclose(plate.torque, [0, a * w, 0], rtol=1e-4, atol=1e-9 * w * a)


def test_concave_crease_gives_both_faces():
    """A sphere in a 90-degree V groove touches both faces: mesh equals two planes."""
    s = 1 / math.sqrt(2)
    L = 0.01
    verts = np.array([[-L, -L, L], [L, -L, L], [-L, 0, 0], [L, 0, 0], [-L, L, L], [L, L, L]]) * [1, 1, 1]
    faces = np.array([[0, 2, 1], [1, 2, 3], [2, 4, 3], [3, 4, 5]])
    groove = MeshBody(mesh_geometry(verts, faces, "groove"), material=1)
    planes = [Plane((0, 0, 0), (0, s, s), 1), Plane((0, 0, 0), (0, -s, s), 1)]
    z0 = R * math.sqrt(2)
    for sim_kwargs in ({"meshes": [groove]}, {"planes": planes}):
        p = spheres([[1e-3, 0.0, z0 - 1e-6]])
        sim = DemSimulation(p, table(restitution=0.3, friction=0.5), params(gravity=(0, 0, -G)), **sim_kwargs)
        sim.step(20000)
        f = sim.particles.f[0]
        m = sim.particles.mass[0]
        assert f[2] == pytest.approx(m * G, rel=1e-4)
        assert abs(f[1]) < 1e-9 * m * G
        if "meshes" in sim_kwargs:
            f_mesh = f.copy()
        else:
            np.testing.assert_allclose(f_mesh, f, rtol=1e-7, atol=1e-12)


def test_translating_mesh_launches_a_sphere():
    """A rigid plate moving up at u hits a sphere at rest: rebound (1 + e) u."""
    u, e = 0.3, 0.7
    plate = MeshBody(plate_mesh(0.02, 0.02, 2), material=1, position=np.array([0, 0, -1e-5]),
                     velocity=np.array([0.0, 0.0, u]))
    p = spheres([[0.0, 0.0, R + 1e-6]])
    sim = DemSimulation(p, table(restitution=e, friction=0.0), params(dt=1e-7), meshes=[plate])
    sim.step(4000)
    assert sim.particles.v[0, 2] == pytest.approx((1 + e) * u, rel=0.02)


def test_rotating_mesh_drags_the_sphere_along_its_surface_velocity():
    """A plate spinning about z under a resting sphere: sliding friction mu m g along
    the plate's velocity at the contact point, omega x r."""
    mu, omega, rho = 0.3, 20.0, 5e-3
    plate = MeshBody(plate_mesh(0.03, 0.03, 6), material=1, angular_velocity=np.array([0.0, 0.0, omega]))
    p = spheres([[rho, 0.0, R - 1e-6]])
    sim = DemSimulation(p, table(restitution=0.3, friction=mu), params(gravity=(0, 0, -G)),
                        planes=[], meshes=[plate])
    sim.step(300)  # normal contact settled, still sliding (slip speed ~ omega rho = 0.1 m/s)
    f = sim.particles.f[0]
    x = sim.particles.x[0]
    surface_v = np.cross([0, 0, omega], [x[0], x[1], 0.0])
    slip = surface_v - (sim.particles.v[0] + np.cross(sim.particles.w[0], [0, 0, -R]))
    slip[2] = 0
    ft = f.copy()
    ft[2] = 0
    assert np.linalg.norm(ft) == pytest.approx(mu * f[2], rel=1e-3)
    assert ft @ slip / (np.linalg.norm(ft) * np.linalg.norm(slip)) > 0.999


def test_invalid_meshes_name_the_field(tmp_path):
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], float)
    with pytest.raises(MeshError, match=r"faces\[0\] has zero area"):
        mesh_geometry(v, np.array([[0, 1, 1]]), "flat")
    with pytest.raises(MeshError, match=r"vertices\[1\] is not finite"):
        mesh_geometry(np.array([[0, 0, 0], [np.nan, 0, 0], [0, 1, 0]]), np.array([[0, 1, 2]]))
    with pytest.raises(MeshError, match=r"faces\[0\] = \[0 1 7\] indexes outside"):
        mesh_geometry(v, np.array([[0, 1, 7]]))
    bad = tmp_path / "broken.stl"
    bad.write_text("solid nothing\nendsolid nothing\n")
    with pytest.raises(MeshError, match="broken.stl"):
        load_mesh_file(bad)


def test_stl_round_trip_merges_vertices_into_shared_edges(tmp_path):
    import trimesh

    plate = plate_mesh(0.02, 0.02, 3)
    path = tmp_path / "plate.stl"
    trimesh.Trimesh(plate.vertices, plate.faces).export(path)  # STL: 3 unshared vertices per face
    loaded = load_mesh_file(path)
    assert loaded.vertices.shape[0] == plate.vertices.shape[0]
    assert loaded.edges.shape[0] == plate.edges.shape[0]
