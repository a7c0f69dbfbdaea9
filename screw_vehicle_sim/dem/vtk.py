"""ParaView output of a DEM run as VTK XML files, written with numpy alone.

Files (all inline base64 binary, little-endian, UInt64 headers, Float64/Int64 arrays):

- ``PREFIX_particles_NNNNNN.vtu``: an UnstructuredGrid of VTK_VERTEX cells, one point per
  element sphere (a clump shows as its spheres), with point arrays ``radius`` [m], ``id``
  (the particle's stable id), ``velocity`` [m/s], ``angular_velocity`` [rad/s] and ``force``
  [N] of the particle the sphere belongs to, and ``material`` (the element's material index).
- ``PREFIX_meshes_NNNNNN.vtp``: a PolyData of every mesh boundary's triangles in world
  coordinates, with a ``body`` cell array (index into ``DemSimulation.meshes``).
- ``PREFIX_particles.pvd`` / ``PREFIX_meshes.pvd``: time-series indexes of those files with
  the simulated time of each frame.

In ParaView open the two ``.pvd`` files (File > Open), then, on the particles:

- Filters > Glyph; Glyph Type ``Sphere``; Scale Array ``radius``; Scale Factor ``2`` (the
  sphere glyph has radius 0.5, so radius x 2 gives the true size); Glyph Mode ``All Points``
  (the default mode draws only a sample of the points); Orientation Array ``No orientation
  array``. Colour by any point array, e.g. ``velocity`` or ``id``.
- Or, faster for large beds: Representation ``Point Gaussian``, Shader Preset ``Sphere``,
  Scale By Array ``radius``, Gaussian Radius ``1``.

Use ``VtkOutput`` as an observer of ``DemSimulation.run``; the ``write_*`` functions and
``PvdCollection`` can be used on their own.
"""
from __future__ import annotations

import base64
import math
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np

from ..files import atomic_path
from .integrate import quat_matrix

VTK_VERTEX = 1
VTK_TRIANGLE = 5
_HEADER = np.dtype("<u8")  # matches header_type="UInt64"
_XML_HEAD = '<?xml version="1.0"?>\n'


# ---------------------------------------------------------------------------- encoding
def _binary_block(values: np.ndarray, dtype: str) -> str:
    """Base64 of (byte count, bytes), as VTK's uncompressed inline ``binary`` format wants."""
    data = np.ascontiguousarray(values, dtype=dtype).tobytes()
    return base64.b64encode(np.array([len(data)], _HEADER).tobytes() + data).decode("ascii")


def _data_array(name: str, values, n_rows: int) -> str:
    """One ``<DataArray>``: floats as Float64, integers and booleans as Int64."""
    values = np.asarray(values)
    if values.ndim not in (1, 2) or values.shape[0] != n_rows:
        raise ValueError(f"array {name!r}: expected shape ({n_rows},) or ({n_rows}, k), got {values.shape}")
    if np.issubdtype(values.dtype, np.floating):
        vtk_type, dtype = "Float64", "<f8"
    elif np.issubdtype(values.dtype, np.integer) or values.dtype == bool:
        vtk_type, dtype = "Int64", "<i8"
    else:
        raise ValueError(f"array {name!r}: dtype {values.dtype} is neither float nor integer")
    # scalars leave NumberOfComponents at VTK's default of 1 (readers then keep them 1-D)
    components = "" if values.ndim == 1 else f' NumberOfComponents="{values.shape[1]}"'
    return (f'<DataArray type="{vtk_type}" Name={quoteattr(name)}{components} '
            f'format="binary">{_binary_block(values, dtype)}</DataArray>\n')


def _cell_arrays(connectivity: np.ndarray, points_per_cell: int, vtk_cell_type: int | None) -> str:
    """connectivity/offsets (and types, for an UnstructuredGrid) of equal-sized cells."""
    n_cells = connectivity.shape[0]
    flat = np.asarray(connectivity, np.int64).reshape(-1)
    offsets = np.arange(1, n_cells + 1, dtype=np.int64) * points_per_cell
    text = _data_array("connectivity", flat, flat.size) + _data_array("offsets", offsets, n_cells)
    if vtk_cell_type is not None:
        # VTK reads cell types as unsigned chars
        types = _binary_block(np.full(n_cells, vtk_cell_type), "u1")
        text += f'<DataArray type="UInt8" Name="types" format="binary">{types}</DataArray>\n'
    return text


def _field_block(tag: str, arrays: dict, n_rows: int) -> str:
    return f"<{tag}>\n" + "".join(_data_array(k, v, n_rows) for k, v in arrays.items()) + f"</{tag}>\n"


def _points_block(points: np.ndarray) -> str:
    points = np.asarray(points, float)
    if points.ndim != 2 or points.shape[1] != 3:
        raise ValueError(f"points: expected shape (n, 3), got {points.shape}")
    return "<Points>\n" + _data_array("Points", points, points.shape[0]) + "</Points>\n"


def _vtk_document(dataset: str, piece_attributes: str, body: str) -> str:
    return (f'{_XML_HEAD}<VTKFile type="{dataset}" version="1.0" byte_order="LittleEndian" '
            f'header_type="UInt64">\n<{dataset}>\n<Piece {piece_attributes}>\n{body}'
            f'</Piece>\n</{dataset}>\n</VTKFile>\n')


def _write_atomically(path, text: str) -> None:
    """Write ``text`` so that a reader (ParaView on a running simulation) never sees half a file."""
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="ascii", errors="xmlcharrefreplace")


# ---------------------------------------------------------------------------- file writers
def write_particles_vtu(path, positions, radii, point_data: dict) -> None:
    """Spheres as VTK_VERTEX points with a ``radius`` point array plus ``point_data``."""
    positions = np.asarray(positions, float)
    n = positions.shape[0]
    if "radius" in point_data:
        raise ValueError("point_data: 'radius' is written from the radii argument")
    arrays = {"radius": np.asarray(radii, float), **point_data}
    body = (_field_block("PointData", arrays, n) + _points_block(positions)
            + "<Cells>\n" + _cell_arrays(np.arange(n).reshape(n, 1), 1, VTK_VERTEX) + "</Cells>\n")
    _write_atomically(path, _vtk_document("UnstructuredGrid",
                                          f'NumberOfPoints="{n}" NumberOfCells="{n}"', body))


def write_mesh_vtp(path, vertices, faces, cell_data: dict | None = None) -> None:
    """A triangle surface as PolyData; ``cell_data`` arrays have one row per triangle."""
    faces = np.asarray(faces, np.int64)
    if faces.ndim != 2 or faces.shape[1] != 3:
        raise ValueError(f"faces: expected shape (nt, 3), got {faces.shape}")
    nv, nt = np.shape(vertices)[0], faces.shape[0]
    if nt and (faces.min() < 0 or faces.max() >= nv):
        raise ValueError(f"faces: vertex indices must lie in 0..{nv - 1}")
    body = (_field_block("CellData", cell_data or {}, nt) + _points_block(vertices)
            + "<Polys>\n" + _cell_arrays(faces, 3, None) + "</Polys>\n")
    _write_atomically(path, _vtk_document("PolyData", f'NumberOfPoints="{nv}" NumberOfVerts="0" '
                                          f'NumberOfLines="0" NumberOfStrips="0" NumberOfPolys="{nt}"', body))


class PvdCollection:
    """A ``.pvd`` time-series index. ``add`` rewrites the whole (small) file each time, so the
    index on disk always lists every frame written so far, even after a crash."""

    def __init__(self, path):
        self.path = Path(path)
        self.entries: list[tuple[float, str, int]] = []

    def add(self, time_s: float, relative_file, part: int = 0) -> None:
        """Record ``relative_file`` (relative to the .pvd's folder) at ``time_s`` and rewrite."""
        self.entries.append((float(time_s), Path(relative_file).as_posix(), int(part)))
        self.write()

    def write(self) -> None:
        rows = "".join(f'<DataSet timestep="{t!r}" part="{part}" file={quoteattr(name)}/>\n'
                       for t, name, part in self.entries)
        _write_atomically(self.path, f'{_XML_HEAD}<VTKFile type="Collection" version="1.0">\n'
                                     f"<Collection>\n{rows}</Collection>\n</VTKFile>\n")

    def __enter__(self) -> "PvdCollection":
        return self

    def __exit__(self, *exc) -> None:
        self.write()


# ---------------------------------------------------------------------------- simulation output
def particle_point_data(sim) -> dict:
    """Per-element arrays of the simulation's particles (copies; the state is not touched)."""
    p = sim.particles
    body = p.e_body
    return {"id": p.ids[body], "velocity": p.v[body], "angular_velocity": p.w[body],
            "material": p.e_material, "force": p.f[body]}


def world_meshes(meshes) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(vertices, faces, body index per face) of all mesh bodies in world coordinates."""
    vertices, faces, bodies, n_vertices = [], [], [], 0
    for k, m in enumerate(meshes):
        g = m.geometry
        vertices.append(g.vertices @ quat_matrix(np.asarray(m.orientation, float)).T + np.asarray(m.position, float))
        faces.append(g.faces + n_vertices)
        bodies.append(np.full(g.n_faces, k, np.int64))
        n_vertices += g.vertices.shape[0]
    return np.concatenate(vertices), np.concatenate(faces), np.concatenate(bodies)


class VtkOutput:
    """Observer for ``DemSimulation.run(observers=[...])`` writing ParaView frames.

    Simulated time is split into windows of ``interval_s``; a frame is written at the first
    observer call (end of a chunk of steps) in each window, so at most one per window and on
    a regular clock however the chunks fall. Calling ``output(sim)`` directly writes a frame
    unconditionally (e.g. the initial state before ``run``).
    """

    def __init__(self, directory, interval_s: float, prefix: str = "dem"):
        if not interval_s > 0:
            raise ValueError(f"interval_s must be > 0, got {interval_s}")
        self.directory = Path(directory)
        self.directory.mkdir(parents=True, exist_ok=True)
        self.interval_s = float(interval_s)
        self.prefix = prefix
        self.frame = 0  # index of the next file
        self._last_window: int | None = None
        self.particles_pvd = PvdCollection(self.directory / f"{prefix}_particles.pvd")
        self.meshes_pvd = PvdCollection(self.directory / f"{prefix}_meshes.pvd")

    def _window(self, time_s: float) -> int:
        # the small slack keeps t = k * interval (accumulated as step_count * dt) in window k
        return math.floor(time_s / self.interval_s + 1e-9)

    def due(self, sim) -> bool:
        return self._last_window is None or self._window(sim.time_s) > self._last_window

    def __call__(self, sim) -> None:
        name = f"{self.prefix}_particles_{self.frame:06d}.vtu"
        write_particles_vtu(self.directory / name, sim.ex, sim.particles.e_radius, particle_point_data(sim))
        self.particles_pvd.add(sim.time_s, name)
        if sim.meshes:
            name = f"{self.prefix}_meshes_{self.frame:06d}.vtp"
            vertices, faces, bodies = world_meshes(sim.meshes)
            write_mesh_vtp(self.directory / name, vertices, faces, {"body": bodies})
            self.meshes_pvd.add(sim.time_s, name)
        self.frame += 1
        self._last_window = self._window(sim.time_s)
