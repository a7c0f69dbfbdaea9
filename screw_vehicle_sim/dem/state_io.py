"""Checkpoint and restart of a DemSimulation.

A checkpoint holds everything the next step reads: particle bodies and elements, forces at
the current time (velocity Verlet kicks with them), the neighbour list with its reference
positions and tangential springs, plane and mesh springs, mesh candidates, poses and the
references they were built at. Restoring it continues the same trajectory bit for bit
(tested), so a restart has no "bump" (cf. chaos-polymtl/lethe PR 257).
"""
from __future__ import annotations

import json
from dataclasses import asdict, fields
from pathlib import Path

import numpy as np

from ..errors import StateFileError
from ..files import atomic_path
from .mesh import MeshBody, MeshGeometry
from .params import DemParams, MaterialTable
from .particles import PARTICLE_FIELDS, Particles
from .simulation import DemSimulation, Plane

CHECKPOINT_FORMAT = 1
SIM_ARRAYS = ("ex", "ef", "et", "disp2", "slot_key", "slot_body", "slot_hist", "slot_normal",
              "slot_force", "slot_torque", "plane_hist", "pair_start", "pair_j", "pair_hist",
              "trans_start", "trans_pair", "pair_fj", "pair_tj", "ex_ref", "cand_start", "cand_tri",
              "mesh_active")
SIM_SCALARS = ("time_s", "step_count", "n_rebuilds", "drag_rate", "dt", "_mesh_particle_disp")
MESH_POSE = ("position", "orientation", "velocity", "angular_velocity", "force", "torque")


def save_checkpoint(sim: DemSimulation, path, extra: dict | None = None) -> Path:
    """Write the full state to ``path`` (.npz), atomically; ``extra``: what the caller's own
    protocol needs to go on (JSON-able; ``read_checkpoint`` gives it back)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    arrays = {f"p_{k}": getattr(sim.particles, k) for k in PARTICLE_FIELDS}
    arrays.update({f"s_{k}": getattr(sim, k) for k in SIM_ARRAYS})
    arrays.update({f"t_{f.name}": getattr(sim.table, f.name) for f in fields(MaterialTable) if f.name != "names"})
    meshes = []
    for k, m in enumerate(sim.meshes):
        g = m.geometry
        for name in ("vertices", "faces", "face_edges", "edges"):
            arrays[f"m{k}_{name}"] = getattr(g, name)
        for name in MESH_POSE:
            arrays[f"m{k}_{name}"] = getattr(m, name)
        arrays[f"m{k}_ref_position"], arrays[f"m{k}_ref_orientation"] = sim._mesh_ref_pos[k], sim._mesh_ref_quat[k]
        meshes.append(dict(name=g.name, material=m.material, mass_kg=m.mass_kg, kinematic=m.kinematic))
    meta = dict(format=CHECKPOINT_FORMAT, params=sim.params.model_dump(mode="json"),
                scalars={k: getattr(sim, k) for k in SIM_SCALARS}, names=list(sim.table.names),
                planes=[asdict(p) for p in sim.planes], meshes=meshes, extra=extra or {})
    with atomic_path(path, ".npz") as tmp:
        np.savez(tmp, meta=json.dumps(meta), **arrays)
    return path


def load_checkpoint(path) -> DemSimulation:
    """A DemSimulation that continues exactly where ``save_checkpoint`` left it."""
    return read_checkpoint(path)[0]


def read_checkpoint(path) -> tuple[DemSimulation, dict]:
    """``load_checkpoint``'s simulation and the ``extra`` saved with it."""
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as z:
            meta = json.loads(str(z["meta"]))
            if meta.get("format") != CHECKPOINT_FORMAT:
                raise StateFileError(f"{path}: checkpoint format {meta.get('format')}, expected {CHECKPOINT_FORMAT}")
            data = {k: z[k].copy() for k in z.files if k != "meta"}
    except StateFileError:
        raise
    except Exception as exc:  # noqa: BLE001 - zip/npz/json errors of a truncated file
        raise StateFileError(f"{path}: cannot read checkpoint ({type(exc).__name__}: {exc})") from None
    particles = Particles(**{k: data[f"p_{k}"] for k in PARTICLE_FIELDS})
    table = MaterialTable(names=tuple(meta["names"]),
                          **{f.name: data[f"t_{f.name}"] for f in fields(MaterialTable) if f.name != "names"})
    planes = [Plane(tuple(p["point"]), tuple(p["normal"]), p["material"], tuple(p["velocity"])) for p in meta["planes"]]
    meshes, mesh_ref = [], []
    for k, m in enumerate(meta["meshes"]):
        g = MeshGeometry(m["name"], *(data[f"m{k}_{n}"] for n in ("vertices", "faces", "face_edges", "edges")))
        meshes.append(MeshBody(g, m["material"], mass_kg=m["mass_kg"], kinematic=m["kinematic"],
                               **{n: data[f"m{k}_{n}"] for n in MESH_POSE}))
        mesh_ref.append((data[f"m{k}_ref_position"], data[f"m{k}_ref_orientation"]))
    restore = {k: data[f"s_{k}"] for k in SIM_ARRAYS}
    restore.update(meta["scalars"])
    restore["_mesh_ref_pos"] = np.array([r[0] for r in mesh_ref], float).reshape(-1, 3)
    restore["_mesh_ref_quat"] = np.array([r[1] for r in mesh_ref], float).reshape(-1, 4)
    sim = DemSimulation(particles, table, DemParams.model_validate(meta["params"]), planes, meshes, _restore=restore)
    return sim, meta.get("extra", {})
