"""The craft as a multi-body system: a 6-DOF chassis carrying axisymmetric rotors (the screws)
on revolute joints, as Adams models it in the reference co-simulation.

Variables (world frame, SI): chassis centre of mass ``x``, velocity ``v``, orientation ``q``
(w, x, y, z; body frame: x forward, y left, z up, REP-103), and the momenta that the step
integrates, so that internal torques conserve them exactly:

    H   = I_w omega + sum_k J_k phidot_k a_k              total angular momentum about the c.o.m.
    s_k = J_k (a_k . omega) + (J_k + G_k) phidot_k         rotor k's generalised momentum

with I_w the whole craft's inertia (rotors included, as if locked) about its centre of mass,
a_k the rotor axis, J_k the screw's axial inertia, G_k = N^2 J_motor the motor rotor's
inertia reflected through the gearbox (it spins N times faster relative to the chassis; its
own locked inertia and the N J_motor cross term are neglected, both ~1e-4 of G_k), and
phidot_k the spin relative to the chassis. These are the Lagrangian momenta of
KE = 1/2 omega I_w omega + sum_k [J_k (a_k . omega) phidot_k + 1/2 (J_k + G_k) phidot_k^2].
The motor torque acts on the rotor and, reversed, on the chassis: it changes s_k but not H
(Greenwood, *Advanced Dynamics*, gyrostat equations).

    dH/dt   = T_ext (about the centre of mass)     dv/dt = F_ext / M + g
    ds_k/dt = tau_motor_k + tau_ext_k . a_k

Velocities follow from the momenta: with c_k = J_k / (J_k + G_k),
omega = (I_w - sum c_k J_k a_k a_k^T)^-1 (H - sum c_k s_k a_k) and
phidot_k = (s_k - J_k a_k . omega) / (J_k + G_k). The step is symplectic Euler in the momenta with the
orientation advanced by the mid-step angular velocity.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
from numba import njit

from ..dem.integrate import cross3, mat_vec3, quat_advance, quat_matrix, quat_product, rotation_matrix


@dataclass(frozen=True)
class RotorJoint:
    """A revolute joint of the chassis: axis (unit, body frame) through ``position_m``
    (body frame, relative to the craft's centre of mass), the rotor's own axial inertia and
    the motor rotor's inertia reflected through the gearbox [kg m^2]."""

    axis: tuple[float, float, float]
    position_m: tuple[float, float, float]
    axial_inertia_kg_m2: float
    reflected_inertia_kg_m2: float = 0.0


@dataclass(frozen=True)
class CraftInertia:
    """Mass properties of the whole craft (rotors included) and its rotor joints."""

    mass_kg: float
    inertia_body_kg_m2: np.ndarray  # (3, 3) about the centre of mass, body frame, rotors locked
    rotors: tuple[RotorJoint, ...]

    def __post_init__(self):
        if not self.mass_kg > 0:
            raise ValueError(f"craft mass_kg must be > 0, got {self.mass_kg}")
        free = self.inertia_body_kg_m2 - sum(r.axial_inertia_kg_m2 * np.outer(r.axis, r.axis) for r in self.rotors)
        if any(r.axial_inertia_kg_m2 <= 0 or r.reflected_inertia_kg_m2 < 0 for r in self.rotors):
            raise ValueError("rotor axial_inertia_kg_m2 must be > 0 and reflected_inertia_kg_m2 >= 0")
        if np.any(np.linalg.eigvalsh(0.5 * (free + free.T)) <= 0):
            raise ValueError("craft inertia minus the rotors' axial inertia must be positive definite "
                             "(the chassis itself needs inertia about every axis)")

    @cached_property
    def arrays(self) -> "InertiaArrays":
        """The kernels' view: body inertia, rotor axes and joint points (k, 3), J and J + G (k,)."""
        k = len(self.rotors)
        J = np.array([r.axial_inertia_kg_m2 for r in self.rotors], float)
        return InertiaArrays(np.ascontiguousarray(self.inertia_body_kg_m2, float),
                             np.array([r.axis for r in self.rotors], float).reshape(k, 3),
                             np.array([r.position_m for r in self.rotors], float).reshape(k, 3),
                             J, J + np.array([r.reflected_inertia_kg_m2 for r in self.rotors], float))


@dataclass(frozen=True)
class InertiaArrays:
    """``CraftInertia`` as the compiled step takes it (SI, body frame)."""

    inertia_body: np.ndarray  # (3, 3)
    axes_body: np.ndarray  # (k, 3) unit rotor axes, body frame
    joints_body: np.ndarray  # (k, 3) joint points, body frame, from the centre of mass
    J: np.ndarray  # (k,) screws' axial inertia
    JG: np.ndarray  # (k,) J + the reflected motor inertia


@dataclass
class CraftState:
    x: np.ndarray  # centre of mass [m]
    q: np.ndarray  # orientation (w, x, y, z)
    v: np.ndarray  # [m/s]
    H: np.ndarray  # total angular momentum about the centre of mass [kg m^2/s]
    s: np.ndarray  # (k,) rotor axial angular momenta [kg m^2/s]
    phi: np.ndarray  # (k,) rotor angles relative to the chassis [rad]
    time_s: float = 0.0
    omega: np.ndarray = field(default=None)  # derived: chassis angular velocity (world) [rad/s]
    phidot: np.ndarray = field(default=None)  # derived: rotor spin relative to the chassis [rad/s]


def _axes_world(R, inertia: CraftInertia) -> np.ndarray:
    return inertia.arrays.axes_body @ R.T


@njit(cache=True)
def world_inertia(R, inertia_body):
    """R I R^T: a body-frame inertia in the world frame."""
    RI = np.zeros((3, 3))
    for r in range(3):
        for t in range(3):
            RI[r, t] = R[r, 0] * inertia_body[0, t] + R[r, 1] * inertia_body[1, t] + R[r, 2] * inertia_body[2, t]
    out = np.zeros((3, 3))
    for r in range(3):
        for t in range(3):
            out[r, t] = RI[r, 0] * R[t, 0] + RI[r, 1] * R[t, 1] + RI[r, 2] * R[t, 2]
    return out


@njit(cache=True)
def free_inertia(q, inertia_body, axes_body, J, JG):
    """(I_w - sum c_k J_k a_k a_k^T, the world axes a (k, 3)): the inertia that omega sees once
    the rotor momenta are given. (Written out: numpy's products of 3 x 3 matrices call BLAS, whose
    call costs more than the product, several times an interval.)"""
    R = rotation_matrix(q)
    k = axes_body.shape[0]
    a = np.zeros((k, 3))
    for j in range(k):
        a[j] = mat_vec3(R, axes_body[j])
    free = world_inertia(R, inertia_body)
    for j in range(k):
        c = J[j] * J[j] / JG[j]
        for r in range(3):
            for t in range(3):
                free[r, t] -= c * a[j, r] * a[j, t]
    return free, a


@njit(cache=True)
def solve3(A, b):
    """x of A x = b for a 3 x 3 matrix (Cramer's rule: the free inertia is symmetric positive
    definite and well conditioned; LAPACK's call costs ten times the solve)."""
    c00 = A[1, 1] * A[2, 2] - A[1, 2] * A[2, 1]
    c01 = A[1, 2] * A[2, 0] - A[1, 0] * A[2, 2]
    c02 = A[1, 0] * A[2, 1] - A[1, 1] * A[2, 0]
    det = A[0, 0] * c00 + A[0, 1] * c01 + A[0, 2] * c02
    x = np.empty(3)
    x[0] = (b[0] * c00 + b[1] * (A[0, 2] * A[2, 1] - A[0, 1] * A[2, 2])
            + b[2] * (A[0, 1] * A[1, 2] - A[0, 2] * A[1, 1])) / det
    x[1] = (b[0] * c01 + b[1] * (A[0, 0] * A[2, 2] - A[0, 2] * A[2, 0])
            + b[2] * (A[0, 2] * A[1, 0] - A[0, 0] * A[1, 2])) / det
    x[2] = (b[0] * c02 + b[1] * (A[0, 1] * A[2, 0] - A[0, 0] * A[2, 1])
            + b[2] * (A[0, 0] * A[1, 1] - A[0, 1] * A[1, 0])) / det
    return x


@njit(cache=True)
def velocities(q, H, s, inertia_body, axes_body, J, JG):
    """(omega (3,), phidot (k,)) from the momenta (module doc)."""
    free, a = free_inertia(q, inertia_body, axes_body, J, JG)
    rhs = H.copy()
    for j in range(a.shape[0]):
        rhs -= (J[j] * s[j] / JG[j]) * a[j]
    omega = solve3(free, rhs)
    phidot = np.empty(a.shape[0])
    for j in range(a.shape[0]):
        phidot[j] = (s[j] - J[j] * (a[j, 0] * omega[0] + a[j, 1] * omega[1] + a[j, 2] * omega[2])) / JG[j]
    return omega, phidot


def initial_state(inertia: CraftInertia, x, q=(1.0, 0.0, 0.0, 0.0), v=(0.0, 0.0, 0.0),
                  omega=(0.0, 0.0, 0.0), phidot=None) -> CraftState:
    """State from velocities (the momenta are computed)."""
    q = np.asarray(q, float) / np.linalg.norm(q)
    k = len(inertia.rotors)
    phidot = np.zeros(k) if phidot is None else np.asarray(phidot, float)
    omega = np.asarray(omega, float)
    R = quat_matrix(q)
    a = _axes_world(R, inertia)
    J, JG = inertia.arrays.J, inertia.arrays.JG
    H = R @ inertia.inertia_body_kg_m2 @ R.T @ omega + (J * phidot) @ a
    s = J * (a @ omega) + JG * phidot
    st = CraftState(np.asarray(x, float).copy(), q, np.asarray(v, float).copy(), H, s, np.zeros(k))
    st.omega, st.phidot = omega.copy(), phidot.copy()
    return st


@njit(cache=True)
def _step(x, q, v, H, s, phi, dt, mass, force, torque, rotor_torque, motor_torque, gravity,
          inertia_body, axes_body, J, JG):
    H1 = H + dt * torque
    s1 = s + dt * (motor_torque + rotor_torque)
    v1 = v + dt * (force / mass + gravity)
    omega0, _ = velocities(q, H1, s1, inertia_body, axes_body, J, JG)
    q_mid = np.empty(4)
    quat_advance(q, omega0[0], omega0[1], omega0[2], 0.5 * dt, q_mid)
    omega_mid, phidot_mid = velocities(q_mid, H1, s1, inertia_body, axes_body, J, JG)
    q1 = np.empty(4)
    quat_advance(q, omega_mid[0], omega_mid[1], omega_mid[2], dt, q1)
    omega1, phidot1 = velocities(q1, H1, s1, inertia_body, axes_body, J, JG)
    return x + dt * v1, q1, v1, H1, s1, phi + dt * phidot_mid, omega1, phidot1


def step(state: CraftState, inertia: CraftInertia, dt: float, force_n, torque_nm,
         rotor_torque_nm, motor_torque_nm, gravity_m_s2) -> CraftState:
    """Advance by ``dt`` (``advance`` with no parts to place).

    force_n, torque_nm: external force and torque about the centre of mass (world frame) on
    the whole craft; rotor_torque_nm (k,): external torque on each rotor about its axis
    (part of torque_nm too); motor_torque_nm (k,): each motor's torque on its rotor.
    """
    load = np.concatenate([np.asarray(force_n, float), np.asarray(torque_nm, float),
                           np.asarray(rotor_torque_nm, float)])
    return advance(state, inertia, dt, load, np.asarray(motor_torque_nm, float), np.asarray(gravity_m_s2, float),
                   *_NO_PARTS)[0]


_NO_PARTS = (np.zeros(0, np.int64), np.zeros((0, 3)), np.zeros((0, 4)))  # ``frames`` of nothing


def advance(state: CraftState, inertia: CraftInertia, dt: float, load, motor_torque_nm, gravity_m_s2,
            rotor_of, offset, orientation):
    """``step`` under the generalised load (6 + k,) (force, torque about the centre of mass, each
    rotor's external axial torque), and the new ``frames`` of the parts at ``rotor_of``,
    ``offset``, ``orientation``, in one compiled call: (state, poses (n, 13): each part's
    position, orientation, velocity and angular velocity, world). The state's arrays are views
    of one array and the poses one array (a new array costs the call more than its arithmetic)."""
    ia = inertia.arrays
    packed, poses = _advance(state.x, state.q, state.v, state.H, state.s, state.phi, float(dt), float(inertia.mass_kg),
                             load, motor_torque_nm, gravity_m_s2, ia.inertia_body, ia.axes_body, ia.J, ia.JG,
                             rotor_of, offset, orientation, ia.joints_body)
    k = len(ia.J)
    return CraftState(packed[0:3], packed[3:7], packed[7:10], packed[10:13], packed[16:16 + k],
                      packed[16 + k:16 + 2 * k], state.time_s + dt, packed[13:16], packed[16 + 2 * k:]), poses


@njit(cache=True)
def _advance(x, q, v, H, s, phi, dt, mass, load, motor_torque, gravity, inertia_body, axes_body, J, JG, rotor_of,
             offset, orientation, joints_body):
    """(x, q, v, H, omega, s, phi, phidot) of the state after ``_step`` packed in one array, and its
    ``frames`` (n, 13)."""
    x1, q1, v1, H1, s1, phi1, omega1, phidot1 = _step(x, q, v, H, s, phi, dt, mass, load[:3], load[3:6], load[6:],
                                                      motor_torque, gravity, inertia_body, axes_body, J, JG)
    k = s.shape[0]
    packed = np.empty(16 + 3 * k)
    packed[0:3], packed[3:7], packed[7:10], packed[10:13], packed[13:16] = x1, q1, v1, H1, omega1
    packed[16:16 + k], packed[16 + k:16 + 2 * k], packed[16 + 2 * k:] = s1, phi1, phidot1
    pos, quat, vel, ang = frames(x1, q1, v1, omega1, phi1, phidot1, rotor_of, offset, orientation, axes_body,
                                 joints_body)
    poses = np.empty((pos.shape[0], 13))
    poses[:, 0:3], poses[:, 3:7], poses[:, 7:10], poses[:, 10:13] = pos, quat, vel, ang
    return packed, poses


@njit(cache=True)
def frames(x, q, v, omega, phi, phidot, rotor_of, offset, orientation, axes_body, joints_body):
    """World (positions (n, 3), orientations (n, 4), velocities (n, 3), angular velocities
    (n, 3)) of n frames fixed to the chassis (``rotor_of[i] = -1``; ``offset[i]``,
    ``orientation[i]`` relative to the centre of mass, body frame) or to rotor k (relative to
    its joint frame: origin on the axis at the joint point, turned by phi_k about the axis)."""
    n = rotor_of.shape[0]
    R = rotation_matrix(q)
    pos, quat = np.empty((n, 3)), np.empty((n, 4))
    vel, ang = np.empty((n, 3)), np.empty((n, 3))
    fx, fv, fw = np.empty(3), np.empty(3), np.empty(3)
    for i in range(n):
        k = rotor_of[i]
        fx[:], fv[:], fw[:] = x, v, omega
        fq = q
        if k >= 0:
            arm = mat_vec3(R, joints_body[k])
            fx += arm
            fv += cross3(omega, arm)
            half = 0.5 * phi[k]
            spin = np.empty(4)
            spin[0] = np.cos(half)
            spin[1:] = np.sin(half) * axes_body[k]
            fq = quat_product(q, spin)
            fw += phidot[k] * mat_vec3(R, axes_body[k])
        arm = mat_vec3(rotation_matrix(fq), offset[i])
        pos[i] = fx + arm
        quat[i] = quat_product(fq, orientation[i])
        vel[i] = fv + cross3(fw, arm)
        ang[i] = fw
    return pos, quat, vel, ang


def frame_poses(state: CraftState, inertia: CraftInertia, rotor_of, offset, orientation):
    """``frames`` of a state: (positions, orientations, velocities, angular velocities), world."""
    ia = inertia.arrays
    return frames(state.x, state.q, state.v, state.omega, state.phi, state.phidot,
                  np.asarray(rotor_of, np.int64), np.asarray(offset, float).reshape(-1, 3),
                  np.asarray(orientation, float).reshape(-1, 4), ia.axes_body, ia.joints_body)


def joint_pose(state: CraftState, inertia: CraftInertia, k: int):
    """World pose and twist of rotor k: (position of its joint point, orientation quaternion
    (chassis orientation turned by phi_k about the axis), velocity there, angular velocity)."""
    pos, quat, vel, ang = frame_poses(state, inertia, [k], np.zeros(3), [1.0, 0.0, 0.0, 0.0])
    return pos[0], quat[0], vel[0], ang[0]


def mass_matrix(state: CraftState, inertia: CraftInertia) -> np.ndarray:
    """The (6 + k) square matrix M of KE = 1/2 u^T M u in u = (v, omega, phidot) (module doc):
    M u = (momentum, H, s)."""
    ia = inertia.arrays
    return _mass_matrix(state.q, float(inertia.mass_kg), ia.inertia_body, ia.axes_body, ia.J, ia.JG)


@njit(cache=True)
def _mass_matrix(q, mass, inertia_body, axes_body, J, JG):
    R = rotation_matrix(q)
    k = J.shape[0]
    M = np.zeros((6 + k, 6 + k))
    for r in range(3):
        M[r, r] = mass
    M[3:6, 3:6] = world_inertia(R, inertia_body)
    for j in range(k):
        a = mat_vec3(R, axes_body[j])
        for r in range(3):
            M[3 + r, 6 + j] = M[6 + j, 3 + r] = J[j] * a[r]
        M[6 + j, 6 + j] = JG[j]
    return M


def kinetic_energy(state: CraftState, inertia: CraftInertia) -> float:
    """Translational + chassis + rotor kinetic energy [J] (module docstring's KE)."""
    ia = inertia.arrays
    free, _ = free_inertia(state.q, ia.inertia_body, ia.axes_body, ia.J, ia.JG)
    w = state.omega
    return float(0.5 * inertia.mass_kg * state.v @ state.v + 0.5 * w @ free @ w + 0.5 * (state.s**2 / ia.JG).sum())
