"""Round trips of the ParaView writers (screw_vehicle_sim.dem.vtk).

meshio reads the .vtu files; it has no PolyData reader, so the .vtp files are decoded with
the small XML/base64 reader below, itself checked against meshio on a .vtu.
"""
import base64
import xml.etree.ElementTree as ET

import meshio
import numpy as np
import pytest

from screw_vehicle_sim.dem.integrate import quat_matrix, quat_rotate
from screw_vehicle_sim.dem.mesh import MeshBody, plate_mesh
from screw_vehicle_sim.dem.params import DemParams, MaterialsParams, material_table
from screw_vehicle_sim.dem.particles import make_particles, sphere_template, two_sphere_clump
from screw_vehicle_sim.dem.simulation import DemSimulation, Plane
from screw_vehicle_sim.dem.vtk import (PvdCollection, VtkOutput, write_mesh_vtp,
                                       write_particles_vtu)

NUMPY_TYPE = {"Float64": "<f8", "Int64": "<i8", "UInt8": "u1"}


def read_vtk_xml(path) -> dict[str, dict[str, np.ndarray]]:
    """{section tag: {array name: values}} of an uncompressed, inline-binary VTK XML file."""
    root = ET.parse(path).getroot()
    assert root.get("header_type") == "UInt64" and root.get("byte_order") == "LittleEndian"
    piece = root.find("./*/Piece")
    sections = {}
    for section in piece:
        arrays = {}
        for da in section.findall("DataArray"):
            assert da.get("format") == "binary"
            raw = base64.b64decode(da.text.strip())
            n_bytes = int(np.frombuffer(raw[:8], "<u8")[0])
            assert n_bytes == len(raw) - 8
            values = np.frombuffer(raw[8:], NUMPY_TYPE[da.get("type")])
            k = int(da.get("NumberOfComponents", "1"))
            arrays[da.get("Name")] = values.reshape(-1, k) if k > 1 else values
        sections[section.tag] = arrays
    return sections


def pvd_entries(path) -> list[tuple[float, str]]:
    root = ET.parse(path).getroot()
    assert root.get("type") == "Collection"
    return [(float(d.get("timestep")), d.get("file")) for d in root.iter("DataSet")]


@pytest.fixture
def particle_arrays():
    rng = np.random.default_rng(3)
    n = 7
    return dict(positions=rng.normal(size=(n, 3)), radii=rng.uniform(1e-3, 2e-3, n),
                point_data={"id": np.arange(10, 10 + n), "velocity": rng.normal(size=(n, 3)),
                            "material": rng.integers(0, 3, n)})


def test_particles_vtu_round_trip_through_meshio(tmp_path, particle_arrays):
    a = particle_arrays
    path = tmp_path / "p.vtu"
    write_particles_vtu(path, a["positions"], a["radii"], a["point_data"])
    mesh = meshio.read(path)
    np.testing.assert_array_equal(mesh.points, a["positions"])
    assert [c.type for c in mesh.cells] == ["vertex"]
    np.testing.assert_array_equal(mesh.cells[0].data.ravel(), np.arange(len(a["radii"])))
    np.testing.assert_array_equal(mesh.point_data["radius"], a["radii"])
    for name, values in a["point_data"].items():
        np.testing.assert_array_equal(mesh.point_data[name], values)
    assert mesh.point_data["id"].dtype == np.int64


def test_test_reader_agrees_with_meshio(tmp_path, particle_arrays):
    a = particle_arrays
    path = tmp_path / "p.vtu"
    write_particles_vtu(path, a["positions"], a["radii"], a["point_data"])
    ours, theirs = read_vtk_xml(path), meshio.read(path)
    np.testing.assert_array_equal(ours["Points"]["Points"], theirs.points)
    for name, values in theirs.point_data.items():
        np.testing.assert_array_equal(ours["PointData"][name], values)


def test_mesh_vtp_round_trip(tmp_path):
    g = plate_mesh(0.02, 0.01, divisions=3)
    body = np.arange(g.n_faces) % 2
    path = tmp_path / "m.vtp"
    write_mesh_vtp(path, g.vertices, g.faces, {"body": body})
    assert ET.parse(path).getroot().get("type") == "PolyData"
    data = read_vtk_xml(path)
    np.testing.assert_array_equal(data["Points"]["Points"], g.vertices)
    np.testing.assert_array_equal(data["Polys"]["connectivity"].reshape(-1, 3), g.faces)
    np.testing.assert_array_equal(data["Polys"]["offsets"], 3 * np.arange(1, g.n_faces + 1))
    np.testing.assert_array_equal(data["CellData"]["body"], body)


def test_writers_reject_mismatched_arrays(tmp_path, particle_arrays):
    a = particle_arrays
    with pytest.raises(ValueError, match="velocity"):
        write_particles_vtu(tmp_path / "p.vtu", a["positions"], a["radii"], {"velocity": np.zeros((3, 3))})
    with pytest.raises(ValueError, match="vertex indices"):
        write_mesh_vtp(tmp_path / "m.vtp", np.zeros((3, 3)), [[0, 1, 3]])


def test_pvd_lists_files_with_times_in_order(tmp_path):
    path = tmp_path / "series.pvd"
    with PvdCollection(path) as pvd:
        pvd.add(0.0, "a_000000.vtu")
        assert pvd_entries(path) == [(0.0, "a_000000.vtu")]  # valid after every add
        pvd.add(0.25, "a_000001.vtu")
        pvd.add(0.5, "a_000002.vtu")
    assert pvd_entries(path) == [(0.0, "a_000000.vtu"), (0.25, "a_000001.vtu"), (0.5, "a_000002.vtu")]


def test_quat_matrix_matches_quat_rotate():
    rng = np.random.default_rng(5)
    for _ in range(5):
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        v = rng.normal(size=3)
        np.testing.assert_allclose(quat_matrix(q) @ v, quat_rotate(q, *v), atol=1e-14)


def plate_at(position, orientation=(1.0, 0.0, 0.0, 0.0)) -> MeshBody:
    return MeshBody(plate_mesh(0.02, 0.02), material=0, position=np.array(position, float),
                    orientation=np.array(orientation, float))


def glass_table():
    mp = MaterialsParams(
        materials={"glass": dict(youngs_modulus_pa=7e7, poisson=0.24, density_kg_m3=2500)},
        interactions=[dict(pair=("glass", "glass"), restitution=0.5, static_friction=0.3, rolling_friction=0.0)])
    return material_table(mp)


def small_simulation(meshes) -> DemSimulation:
    """Four 1 mm spheres over the plane z = 0 and a plate at z = 0.01: one resting on the
    plate (at its Hertz overlap under gravity, ~0.16 um), one pressed into it, two falling."""
    positions = np.array([[-0.005, -0.005, 0.011 - 1.6e-7], [0.005, -0.005, 0.01099],
                          [-0.005, 0.005, 0.0112], [0.005, 0.005, 0.0115]])
    particles = make_particles(sphere_template(), np.full(4, 2e-3), 2500, positions, material=0)
    return DemSimulation(particles, glass_table(), DemParams(timestep_s=5e-6),
                         planes=[Plane((0, 0, 0), (0, 0, 1), 0)], meshes=meshes)


def test_vtk_output_end_to_end(tmp_path):
    sim = small_simulation([plate_at([0.0, 0.0, 0.01])])
    out = VtkOutput(tmp_path, interval_s=5e-4)
    # 400 steps in chunks of 40 (2e-4 s): chunk ends at 2, 4, ..., 20 x 1e-4 s; the first in
    # each 5e-4 s window writes: 2, 6, 10, 16, 20 x 1e-4 s
    sim.run(0.002, observers=[out], chunk_steps=40, progress=False)
    expected_times = [2e-4, 6e-4, 1e-3, 1.6e-3, 2e-3]
    vtus = sorted(tmp_path.glob("dem_particles_*.vtu"))
    vtps = sorted(tmp_path.glob("dem_meshes_*.vtp"))
    assert len(vtus) == len(vtps) == len(expected_times)
    for pvd, files in (("dem_particles.pvd", vtus), ("dem_meshes.pvd", vtps)):
        entries = pvd_entries(tmp_path / pvd)
        np.testing.assert_allclose([t for t, _ in entries], expected_times, rtol=1e-9)
        assert [f for _, f in entries] == [f.name for f in files]

    last = meshio.read(vtus[-1])
    p = sim.particles
    assert sim.time_s == pytest.approx(2e-3)
    # a state that moved, with contact forces (and torques that differ from them)
    assert not np.allclose(p.v, 0) and p.f[:, 2].max() > 5e-5 and not np.allclose(p.f, p.t)
    np.testing.assert_array_equal(last.points, sim.ex)
    np.testing.assert_array_equal(last.point_data["radius"], p.e_radius)
    np.testing.assert_array_equal(last.point_data["id"], p.ids[p.e_body])
    np.testing.assert_array_equal(last.point_data["velocity"], p.v[p.e_body])
    np.testing.assert_array_equal(last.point_data["angular_velocity"], p.w[p.e_body])
    np.testing.assert_array_equal(last.point_data["material"], p.e_material)
    np.testing.assert_array_equal(last.point_data["force"], p.f[p.e_body])

    mesh = read_vtk_xml(vtps[-1])
    g = sim.meshes[0].geometry
    np.testing.assert_allclose(mesh["Points"]["Points"], g.vertices + [0.0, 0.0, 0.01], atol=1e-15)
    np.testing.assert_array_equal(mesh["Polys"]["connectivity"].reshape(-1, 3), g.faces)
    np.testing.assert_array_equal(mesh["CellData"]["body"], np.zeros(g.n_faces))


def test_vtk_output_poses_meshes_and_leaves_state_alone(tmp_path):
    half = np.sqrt(0.5)
    sim = small_simulation([plate_at([0.0, 0.0, 0.01]),
                            plate_at([0.05, 0.0, 0.02], (half, half, 0.0, 0.0))])  # 90 degrees about x
    state = {k: np.copy(v) for k, v in vars(sim.particles).items() if isinstance(v, np.ndarray)}
    ex = sim.ex.copy()
    poses = [(m.position.copy(), m.orientation.copy()) for m in sim.meshes]
    VtkOutput(tmp_path, interval_s=1.0, prefix="init")(sim)  # a direct call writes the initial state

    for name, before in state.items():
        np.testing.assert_array_equal(getattr(sim.particles, name), before, err_msg=name)
    np.testing.assert_array_equal(sim.ex, ex)
    for m, (position, orientation) in zip(sim.meshes, poses):
        np.testing.assert_array_equal(m.position, position)
        np.testing.assert_array_equal(m.orientation, orientation)
    assert pvd_entries(tmp_path / "init_particles.pvd") == [(0.0, "init_particles_000000.vtu")]

    # both meshes in one file: vertices posed per body, faces renumbered, body per face
    written = read_vtk_xml(tmp_path / "init_meshes_000000.vtp")
    expected = np.concatenate([np.array([quat_rotate(m.orientation, *v) for v in m.geometry.vertices])
                               + m.position for m in sim.meshes])
    np.testing.assert_allclose(written["Points"]["Points"], expected, atol=1e-15)
    g0, g1 = sim.meshes[0].geometry, sim.meshes[1].geometry
    np.testing.assert_array_equal(written["Polys"]["connectivity"].reshape(-1, 3),
                                  np.concatenate([g0.faces, g1.faces + len(g0.vertices)]))
    np.testing.assert_array_equal(written["CellData"]["body"], np.repeat([0, 1], [g0.n_faces, g1.n_faces]))
    assert np.ptp(expected[len(g0.vertices):, 2]) > 0.01  # the rotated plate stands in a y = const plane


def test_clump_elements_carry_their_body_data(tmp_path):
    """Each element sphere of a clump is a point with its own radius and its body's data."""
    positions = np.array([[0.0, 0.0, 0.0], [0.01, 0.0, 0.0], [0.0, 0.01, 0.0]])
    particles = make_particles(two_sphere_clump(1.5), np.full(3, 2e-3), 2500, positions, material=0)
    particles.v[:] = [[0.1, 0.0, 0.0], [0.0, 0.2, 0.0], [0.0, 0.0, 0.3]]  # distinct per body
    particles.w[:] = [[5.0, 0.0, 0.0], [0.0, 6.0, 0.0], [0.0, 0.0, 7.0]]
    sim = DemSimulation(particles, glass_table(), DemParams(timestep_s=5e-6))
    sim.run(2e-4, observers=[VtkOutput(tmp_path, interval_s=1e-3)], chunk_steps=40, progress=False)  # one chunk, one frame

    written = meshio.read(tmp_path / "dem_particles_000000.vtu")
    p = sim.particles
    assert len(written.points) == p.n_elements == 6
    np.testing.assert_array_equal(written.points, sim.ex)
    np.testing.assert_array_equal(written.point_data["radius"], p.e_radius)
    np.testing.assert_array_equal(written.point_data["id"], np.repeat(p.ids, 2))
    np.testing.assert_array_equal(written.point_data["velocity"], np.repeat(p.v, 2, axis=0))
    np.testing.assert_array_equal(written.point_data["angular_velocity"], np.repeat(p.w, 2, axis=0))
    assert sorted(f.name for f in tmp_path.iterdir()) == ["dem_particles.pvd", "dem_particles_000000.vtu"]
