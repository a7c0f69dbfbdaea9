"""The craft's trajectory from its three markers, frame by frame, as Motive solves a rigid body.

The marker template is the first frame in which all markers are seen, about their centroid
(the pivot Motive gives a new asset); orientations are relative to the craft's pose then.
Frames with every marker: least-squares rotation (Kabsch, batched SVD) and the centroid.
Frames with one or two markers: the orientation of the nearest complete frame, and the pivot
that puts the template's visible markers on the seen ones. Frames with none: pivot linearly
interpolated between its neighbours. Bridged frames are flagged.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from ..errors import ScrewSimError


@dataclass(frozen=True)
class Track:
    t_s: np.ndarray  # (n,)
    pivot_m: np.ndarray  # (n, 3)
    orientation: np.ndarray  # (n, 4) w, x, y, z, relative to the template frame
    bridged: np.ndarray  # (n,) bool: not every marker was seen
    template_m: np.ndarray  # (k, 3) markers about the pivot


def kabsch_rotations(template: np.ndarray, centred: np.ndarray) -> np.ndarray:
    """Rotations R (n, 3, 3) minimising sum_k |R template_k - centred[n, k]|^2."""
    H = np.einsum("ki,nkj->nij", template, centred)
    U, _, Vt = np.linalg.svd(H)
    d = np.sign(np.linalg.det(np.einsum("nji,nkj->nik", Vt, U)))  # det(V U^T)
    D = np.zeros_like(H)
    D[:, 0, 0] = D[:, 1, 1] = 1.0
    D[:, 2, 2] = d
    return np.einsum("nji,njk,nlk->nil", Vt, D, U)  # V D U^T


def rigid_track(t_s, markers_m) -> Track:
    """Track of marker frames ``markers_m`` (n, k, 3), NaN where a marker was not seen."""
    t = np.asarray(t_s, float)
    m = np.asarray(markers_m, float)
    seen = np.isfinite(m).all(axis=2)
    full = seen.all(axis=1)
    if not full.any():
        raise ScrewSimError("markers: no frame sees every marker, so the rigid body cannot be defined")
    first = m[np.argmax(full)]
    template = first - first.mean(axis=0)
    n = len(t)
    R = np.empty((n, 3, 3))
    pivot = np.full((n, 3), np.nan)
    c = m[full].mean(axis=1)
    R[full] = kabsch_rotations(template, m[full] - c[:, None, :])
    pivot[full] = c
    idx_full = np.flatnonzero(full)
    # nearest complete frame for the others' orientation
    pos = np.searchsorted(idx_full, np.arange(n))
    before = idx_full[np.clip(pos - 1, 0, len(idx_full) - 1)]
    after = idx_full[np.clip(pos, 0, len(idx_full) - 1)]
    nearest = np.where(np.abs(np.arange(n) - before) <= np.abs(after - np.arange(n)), before, after)
    partial = ~full & seen.any(axis=1)
    for i in np.flatnonzero(~full):
        R[i] = R[nearest[i]]
    for i in np.flatnonzero(partial):
        k = seen[i]
        pivot[i] = (m[i, k] - template[k] @ R[i].T).mean(axis=0)
    known = np.isfinite(pivot[:, 0])
    for j in range(3):
        pivot[~known, j] = np.interp(t[~known], t[known], pivot[known, j])
    xyzw = Rotation.from_matrix(R).as_quat()
    return Track(t, pivot, xyzw[:, [3, 0, 1, 2]], ~full, template)
