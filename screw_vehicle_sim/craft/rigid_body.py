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

from dataclasses import dataclass, field, replace

import numpy as np

from ..dem.integrate import cross3, quat_advance, quat_matrix, quat_multiply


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
    return np.array([R @ np.asarray(r.axis, float) for r in inertia.rotors]).reshape(-1, 3)


def _rotor_inertias(inertia: CraftInertia):
    J = np.array([r.axial_inertia_kg_m2 for r in inertia.rotors])
    G = np.array([r.reflected_inertia_kg_m2 for r in inertia.rotors])
    return J, J + G


def _free_inertia(R, a, inertia: CraftInertia):
    """I_w - sum c_k J_k a_k a_k^T: the inertia that omega sees once rotor momenta are given."""
    J, JG = _rotor_inertias(inertia)
    I_w = R @ inertia.inertia_body_kg_m2 @ R.T
    return I_w - ((J * J / JG)[:, None, None] * a[:, :, None] * a[:, None, :]).sum(axis=0)


def _velocities(q, H, s, inertia: CraftInertia):
    R = quat_matrix(q)
    a = _axes_world(R, inertia)
    J, JG = _rotor_inertias(inertia)
    omega = np.linalg.solve(_free_inertia(R, a, inertia), H - ((J * s / JG)[:, None] * a).sum(axis=0))
    phidot = (s - J * (a @ omega)) / JG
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
    J, JG = _rotor_inertias(inertia)
    H = R @ inertia.inertia_body_kg_m2 @ R.T @ omega + (J * phidot) @ a
    s = J * (a @ omega) + JG * phidot
    st = CraftState(np.asarray(x, float).copy(), q, np.asarray(v, float).copy(), H, s, np.zeros(k))
    st.omega, st.phidot = omega.copy(), phidot.copy()
    return st


def step(state: CraftState, inertia: CraftInertia, dt: float, force_n, torque_nm,
         rotor_torque_nm, motor_torque_nm, gravity_m_s2) -> CraftState:
    """Advance by ``dt``.

    force_n, torque_nm: external force and torque about the centre of mass (world frame) on
    the whole craft; rotor_torque_nm (k,): external torque on each rotor about its axis
    (part of torque_nm too); motor_torque_nm (k,): each motor's torque on its rotor.
    """
    H = state.H + dt * np.asarray(torque_nm, float)
    s = state.s + dt * (np.asarray(motor_torque_nm, float) + np.asarray(rotor_torque_nm, float))
    v = state.v + dt * (np.asarray(force_n, float) / inertia.mass_kg + np.asarray(gravity_m_s2, float))
    omega0, _ = _velocities(state.q, H, s, inertia)
    q_mid = np.empty(4)
    quat_advance(state.q, omega0[0], omega0[1], omega0[2], 0.5 * dt, q_mid)
    omega_mid, phidot_mid = _velocities(q_mid, H, s, inertia)
    q = np.empty(4)
    quat_advance(state.q, omega_mid[0], omega_mid[1], omega_mid[2], dt, q)
    new = replace(state, x=state.x + dt * v, q=q, v=v, H=H, s=s, phi=state.phi + dt * phidot_mid,
                  time_s=state.time_s + dt)
    new.omega, new.phidot = _velocities(q, H, s, inertia)
    return new


def joint_pose(state: CraftState, inertia: CraftInertia, k: int):
    """World pose and twist of rotor k: (position of its joint point, orientation quaternion
    (chassis orientation turned by phi_k about the axis), velocity there, angular velocity)."""
    r = inertia.rotors[k]
    R = quat_matrix(state.q)
    arm = R @ np.asarray(r.position_m, float)
    pos = state.x + arm
    vel = state.v + cross3(state.omega, arm)
    axis_b = np.asarray(r.axis, float)
    half = 0.5 * state.phi[k]
    spin = np.concatenate([[np.cos(half)], np.sin(half) * axis_b])  # body-frame rotation about the axis
    quat = quat_multiply(state.q, spin)
    ang = state.omega + state.phidot[k] * (R @ axis_b)
    return pos, quat, vel, ang


def mass_matrix(state: CraftState, inertia: CraftInertia) -> np.ndarray:
    """The (6 + k) square matrix M of KE = 1/2 u^T M u in u = (v, omega, phidot) (module doc):
    M u = (momentum, H, s)."""
    R = quat_matrix(state.q)
    a = _axes_world(R, inertia)
    J, JG = _rotor_inertias(inertia)
    k = len(J)
    M = np.zeros((6 + k, 6 + k))
    M[:3, :3] = inertia.mass_kg * np.eye(3)
    M[3:6, 3:6] = R @ inertia.inertia_body_kg_m2 @ R.T
    M[3:6, 6:] = (J[:, None] * a).T
    M[6:, 3:6] = J[:, None] * a
    M[6:, 6:] = np.diag(JG)
    return M


def kinetic_energy(state: CraftState, inertia: CraftInertia) -> float:
    """Translational + chassis + rotor kinetic energy [J] (module docstring's KE)."""
    R = quat_matrix(state.q)
    free = _free_inertia(R, _axes_world(R, inertia), inertia)
    _, JG = _rotor_inertias(inertia)
    w = state.omega
    return float(0.5 * inertia.mass_kg * state.v @ state.v + 0.5 * w @ free @ w + 0.5 * (state.s**2 / JG).sum())
