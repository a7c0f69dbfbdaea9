"""Velocity-Verlet integration of particle bodies (single spheres and rigid clumps).

One step is  kick(dt/2) + drift(dt)  ->  forces  ->  kick(dt/2), so positions, velocities
and forces in the state are all at the same time level. Translation is plain velocity
Verlet. Spheres rotate with w += dt/2 T/I. Clumps carry their world-frame angular momentum L
(kicked like a velocity) and a unit quaternion q = (w, x, y, z); the drift rotates q by the
half-step angular velocity omega = R I^-1 R^T L, evaluated at the mid-rotation (one fixed-point
iteration), so a torque-free clump keeps L exactly and its energy to second order in dt.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit, prange


@njit(cache=True)
def _rotate(w, x, y, z, vx, vy, vz):
    # t = 2 q_vec x v ; v' = v + w t + q_vec x t
    tx = 2.0 * (y * vz - z * vy)
    ty = 2.0 * (z * vx - x * vz)
    tz = 2.0 * (x * vy - y * vx)
    return (vx + w * tx + (y * tz - z * ty),
            vy + w * ty + (z * tx - x * tz),
            vz + w * tz + (x * ty - y * tx))


@njit(cache=True)
def quat_rotate(q, vx, vy, vz):
    """Rotate vector v by unit quaternion q = (w, x, y, z) (body -> world frame)."""
    return _rotate(q[0], q[1], q[2], q[3], vx, vy, vz)


@njit(cache=True)
def quat_rotate_inverse(q, vx, vy, vz):
    """Rotate vector v by the conjugate of q (world -> body frame)."""
    return _rotate(q[0], -q[1], -q[2], -q[3], vx, vy, vz)


@njit(cache=True)
def quat_advance(q, wx, wy, wz, dt, out):
    """out = exp(omega dt / 2) * q, renormalised (omega in the world frame)."""
    ang = math.sqrt(wx * wx + wy * wy + wz * wz) * dt
    if ang > 0.0:
        s = math.sin(0.5 * ang) / (ang / dt)
        c = math.cos(0.5 * ang)
        rw, rx, ry, rz = c, wx * s, wy * s, wz * s
    else:
        rw, rx, ry, rz = 1.0, 0.0, 0.0, 0.0
    w, x, y, z = q[0], q[1], q[2], q[3]
    nw = rw * w - rx * x - ry * y - rz * z
    nx = rw * x + rx * w + ry * z - rz * y
    ny = rw * y - rx * z + ry * w + rz * x
    nz = rw * z + rx * y - ry * x + rz * w
    norm = math.sqrt(nw * nw + nx * nx + ny * ny + nz * nz)
    out[0] = nw / norm
    out[1] = nx / norm
    out[2] = ny / norm
    out[3] = nz / norm


@njit(cache=True)
def omega_from_momentum(q, L, inertia):
    """World angular velocity R I^-1 R^T L for principal inertia ``inertia`` (body frame)."""
    lx, ly, lz = quat_rotate_inverse(q, L[0], L[1], L[2])
    return quat_rotate(q, lx / inertia[0], ly / inertia[1], lz / inertia[2])


@njit(cache=True)
def _place_body_elements(b, bx, bq, b_sphere, elem_start, e_offset, ex):
    for e in range(elem_start[b], elem_start[b + 1]):
        if b_sphere[b]:
            ox = oy = oz = 0.0
        else:
            ox, oy, oz = quat_rotate(bq[b], e_offset[e, 0], e_offset[e, 1], e_offset[e, 2])
        ex[e, 0] = bx[b, 0] + ox
        ex[e, 1] = bx[b, 1] + oy
        ex[e, 2] = bx[b, 2] + oz


@njit(cache=True, parallel=True)
def kick_drift(dt, gravity, drag_rate, bx, bv, bw, bq, bL, bf, bt, b_mass, b_inertia, b_sphere,
               elem_start, e_offset, ex, ex_ref, disp2):
    """Half kick with the current forces, full drift, new element positions.

    ``drag_rate`` [1/s] is a global viscous drag used only to quench a bed while it settles.
    ``disp2[b]`` gets the largest squared displacement of b's elements since ``ex_ref``
    (the positions at the last neighbour-list build).
    """
    h = 0.5 * dt
    qmid = np.empty((bx.shape[0], 4))
    for b in prange(bx.shape[0]):
        inv_m = 1.0 / b_mass[b]
        for a in range(3):
            bv[b, a] += h * (bf[b, a] * inv_m + gravity[a] - drag_rate * bv[b, a])
            bx[b, a] += dt * bv[b, a]
        if b_sphere[b]:
            inv_i = 1.0 / b_inertia[b, 0]
            for a in range(3):
                bw[b, a] += h * bt[b, a] * inv_i
        else:
            for a in range(3):
                bL[b, a] += h * bt[b, a]
            q = bq[b]
            w0 = omega_from_momentum(q, bL[b], b_inertia[b])
            quat_advance(q, w0[0], w0[1], w0[2], h, qmid[b])
            wm = omega_from_momentum(qmid[b], bL[b], b_inertia[b])
            quat_advance(q, wm[0], wm[1], wm[2], dt, q)
            w1 = omega_from_momentum(q, bL[b], b_inertia[b])
            bw[b, 0], bw[b, 1], bw[b, 2] = w1[0], w1[1], w1[2]
        _place_body_elements(b, bx, bq, b_sphere, elem_start, e_offset, ex)
        worst = 0.0
        for e in range(elem_start[b], elem_start[b + 1]):
            d0 = ex[e, 0] - ex_ref[e, 0]
            d1 = ex[e, 1] - ex_ref[e, 1]
            d2 = ex[e, 2] - ex_ref[e, 2]
            dd = d0 * d0 + d1 * d1 + d2 * d2
            if dd > worst:
                worst = dd
        disp2[b] = worst


@njit(cache=True, parallel=True)
def collect_and_kick(dt, gravity, drag_rate, bv, bw, bq, bL, bf, bt, b_mass, b_inertia, b_sphere,
                     elem_start, ef, et):
    """Sum element forces into body forces ``bf``/``bt``, then the closing half kick."""
    h = 0.5 * dt
    for b in prange(bv.shape[0]):
        fx = fy = fz = 0.0
        tx = ty = tz = 0.0
        for e in range(elem_start[b], elem_start[b + 1]):
            fx += ef[e, 0]
            fy += ef[e, 1]
            fz += ef[e, 2]
            tx += et[e, 0]
            ty += et[e, 1]
            tz += et[e, 2]
        bf[b, 0], bf[b, 1], bf[b, 2] = fx, fy, fz
        bt[b, 0], bt[b, 1], bt[b, 2] = tx, ty, tz
        inv_m = 1.0 / b_mass[b]
        for a in range(3):
            bv[b, a] += h * (bf[b, a] * inv_m + gravity[a] - drag_rate * bv[b, a])
        if b_sphere[b]:
            inv_i = 1.0 / b_inertia[b, 0]
            for a in range(3):
                bw[b, a] += h * bt[b, a] * inv_i
        else:
            for a in range(3):
                bL[b, a] += h * bt[b, a]
            w1 = omega_from_momentum(bq[b], bL[b], b_inertia[b])
            bw[b, 0], bw[b, 1], bw[b, 2] = w1[0], w1[1], w1[2]


@njit(cache=True, parallel=True)
def place_elements(bx, bq, b_sphere, elem_start, e_offset, ex):
    """Element positions from body poses (after loading or editing a state)."""
    for b in prange(bx.shape[0]):
        _place_body_elements(b, bx, bq, b_sphere, elem_start, e_offset, ex)


@njit(cache=True)
def rotation_matrix(q) -> np.ndarray:
    """Rotation matrix (3, 3) of the unit quaternion q = (w, x, y, z) (body -> world)."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    R = np.empty((3, 3))
    R[0, 0], R[0, 1], R[0, 2] = 1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - w * z), 2.0 * (x * z + w * y)
    R[1, 0], R[1, 1], R[1, 2] = 2.0 * (x * y + w * z), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - w * x)
    R[2, 0], R[2, 1], R[2, 2] = 2.0 * (x * z - w * y), 2.0 * (y * z + w * x), 1.0 - 2.0 * (x * x + y * y)
    return R


def quat_matrix(q) -> np.ndarray:
    """``rotation_matrix`` of any sequence of four numbers (outside the kernels)."""
    return rotation_matrix(np.asarray(q, float))


@njit(cache=True)
def matrix_quaternion(R) -> np.ndarray:
    """The unit quaternion (w, x, y, z), w >= 0, of a rotation matrix: ``rotation_matrix``'s
    inverse. Shepperd's method: from the largest of the trace and the diagonal, so no
    division is by a small number whatever the angle."""
    t = R[0, 0] + R[1, 1] + R[2, 2]
    q = np.empty(4)
    if t >= R[0, 0] and t >= R[1, 1] and t >= R[2, 2]:
        s = 2.0 * math.sqrt(1.0 + t)
        q[0], q[1], q[2], q[3] = 0.25 * s, (R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s
    elif R[0, 0] >= R[1, 1] and R[0, 0] >= R[2, 2]:
        s = 2.0 * math.sqrt(1.0 + R[0, 0] - R[1, 1] - R[2, 2])
        q[0], q[1], q[2], q[3] = (R[2, 1] - R[1, 2]) / s, 0.25 * s, (R[0, 1] + R[1, 0]) / s, (R[0, 2] + R[2, 0]) / s
    elif R[1, 1] >= R[2, 2]:
        s = 2.0 * math.sqrt(1.0 + R[1, 1] - R[0, 0] - R[2, 2])
        q[0], q[1], q[2], q[3] = (R[0, 2] - R[2, 0]) / s, (R[0, 1] + R[1, 0]) / s, 0.25 * s, (R[1, 2] + R[2, 1]) / s
    else:
        s = 2.0 * math.sqrt(1.0 + R[2, 2] - R[0, 0] - R[1, 1])
        q[0], q[1], q[2], q[3] = (R[1, 0] - R[0, 1]) / s, (R[0, 2] + R[2, 0]) / s, (R[1, 2] + R[2, 1]) / s, 0.25 * s
    q /= math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    return q if q[0] >= 0.0 else -q


@njit(cache=True, inline="always")
def mat_vec3(R, u) -> np.ndarray:
    """R u of a 3 x 3 matrix and a 3-vector, in the kernels (numpy's product calls BLAS, whose
    call costs more than the product)."""
    out = np.empty(3)
    for r in range(3):
        out[r] = R[r, 0] * u[0] + R[r, 1] * u[1] + R[r, 2] * u[2]
    return out


@njit(cache=True, inline="always")
def cross3(a, b) -> np.ndarray:
    """a x b of two 3-vectors, in the kernels."""
    out = np.empty(3)
    out[0] = a[1] * b[2] - a[2] * b[1]
    out[1] = a[2] * b[0] - a[0] * b[2]
    out[2] = a[0] * b[1] - a[1] * b[0]
    return out


@njit(cache=True)
def quat_product(a, b) -> np.ndarray:
    """Hamilton product a * b (rotate by b, then by a) of two quaternion arrays."""
    w1, x1, y1, z1 = a[0], a[1], a[2], a[3]
    w2, x2, y2, z2 = b[0], b[1], b[2], b[3]
    out = np.empty(4)
    out[0] = w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2
    out[1] = w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2
    out[2] = w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2
    out[3] = w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2
    return out


def quat_multiply(a, b) -> np.ndarray:
    """``quat_product`` of any two sequences of four numbers (outside the kernels)."""
    return quat_product(np.asarray(a, float), np.asarray(b, float))
