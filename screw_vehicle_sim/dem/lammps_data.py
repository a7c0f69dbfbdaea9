"""Read a LAMMPS ``atom_style sphere`` data file (the peer benchmark's settled beds)."""
from __future__ import annotations

import numpy as np

from ..errors import StateFileError


def read_lammps_sphere_data(path):
    """Return dict with ids, diameter_m, density, x (n, 3), v (n, 3), w (n, 3) and box.

    Atoms lines: ``id type diameter density x y z ix iy iz``; Velocities: ``id vx vy vz wx wy wz``.
    """
    with open(path) as fh:
        lines = fh.read().splitlines()
    box = {}
    n = None
    sections = {}
    k = 0
    while k < len(lines):
        s = lines[k].strip()
        if s.endswith("atoms") and n is None:
            n = int(s.split()[0])
        for ax in ("x", "y", "z"):
            if s.endswith(f"{ax}lo {ax}hi"):
                lo, hi = s.split()[:2]
                box[ax] = (float(lo), float(hi))
        head = s.split("#")[0].strip()
        if head in ("Atoms", "Velocities"):
            rows = []
            k += 2
            while k < len(lines) and lines[k].strip() and len(rows) < n:
                rows.append(lines[k].split())
                k += 1
            sections[head] = rows
            continue
        k += 1
    if n is None or "Atoms" not in sections or len(sections["Atoms"]) != n:
        raise StateFileError(f"{path}: not a complete LAMMPS sphere data file")
    atoms = np.array(sections["Atoms"], dtype=float)
    order = np.argsort(atoms[:, 0])
    atoms = atoms[order]
    out = dict(ids=atoms[:, 0].astype(np.int64), diameter_m=atoms[:, 2], density=atoms[:, 3],
               x=atoms[:, 4:7].copy(), v=np.zeros((n, 3)), w=np.zeros((n, 3)), box=box)
    if "Velocities" in sections:
        vel = np.array(sections["Velocities"], dtype=float)
        vel = vel[np.argsort(vel[:, 0])]
        out["v"] = vel[:, 1:4].copy()
        out["w"] = vel[:, 4:7].copy()
    return out
