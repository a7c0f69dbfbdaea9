"""The craft's multi-body equations: momenta, internal motor torques, gyrostat motion."""
import numpy as np
import pytest

from screw_vehicle_sim.craft.rigid_body import (CraftInertia, RotorJoint, initial_state, joint_pose,
                                                kinetic_energy, step)
from screw_vehicle_sim.dem.integrate import quat_matrix

J = 2.5e-3  # rotor axial inertia (screw + reflected motor rotor) [kg m^2]
CHASSIS = np.diag([0.010, 0.012, 0.018])


G = 7.5e-3  # motor rotor reflected through a 50:1 gearbox [kg m^2]


def _craft(n_rotors=2, reflected=0.0):
    rotors = tuple(RotorJoint((1.0, 0.0, 0.0), (0.0, y, -0.02), J, reflected) for y in (0.04, -0.04)[:n_rotors])
    locked = CHASSIS + sum(J * np.outer(r.axis, r.axis) for r in rotors)
    return CraftInertia(1.2, locked, rotors)


def _run(inertia, state, n, dt=1e-4, torque=(0, 0, 0), motor=None, gravity=(0, 0, 0)):
    k = len(inertia.rotors)
    motor = np.zeros(k) if motor is None else np.asarray(motor, float)
    for _ in range(n):
        state = step(state, inertia, dt, np.zeros(3), torque, np.zeros(k), motor, gravity)
    return state


def test_free_fall_follows_the_parabola():
    c = _craft()
    s = initial_state(c, x=(0, 0, 1.0), v=(0.3, 0, 0))
    s = _run(c, s, 10000, gravity=(0, 0, -9.81))
    assert s.time_s == pytest.approx(1.0)
    np.testing.assert_allclose(s.x, [0.3, 0, 1.0 - 0.5 * 9.81], rtol=0, atol=1e-3)
    np.testing.assert_allclose(s.v, [0.3, 0, -9.81], rtol=1e-12)


def test_a_motor_spinning_one_screw_turns_the_chassis_the_other_way():
    c = _craft(1)
    s = _run(c, initial_state(c, x=(0, 0, 0)), 2000, motor=[0.05])
    np.testing.assert_array_equal(s.H, 0.0)  # internal torque: total angular momentum stays zero
    assert s.phidot[0] > 0 and s.omega[0] < 0
    # about x: (I_chassis,xx) omega_x + J (omega_x + phidot) = 0 ... and s = J (omega_x + phidot) = 0.05 t
    np.testing.assert_allclose(s.omega[0], -0.05 * s.time_s / CHASSIS[0, 0], rtol=1e-6)


def test_reflected_motor_inertia_slows_the_spin_up_and_the_chassis_reaction():
    """s = J (a.omega) + (J + G) phidot grows at the motor torque; H stays 0:
    (I_ch + J - J^2/(J + G)) omega_x = -J s / (J + G)."""
    c = _craft(1, reflected=G)
    s = _run(c, initial_state(c, x=(0, 0, 0)), 2000, motor=[0.05])
    np.testing.assert_array_equal(s.H, 0.0)
    mom = 0.05 * s.time_s
    np.testing.assert_allclose(s.s, [mom], rtol=1e-12)
    omega_x = -J * mom / (J + G) / (CHASSIS[0, 0] + J - J * J / (J + G))
    np.testing.assert_allclose(s.omega[0], omega_x, rtol=1e-9)
    np.testing.assert_allclose(s.phidot[0], (mom - J * omega_x) / (J + G), rtol=1e-9)


def test_counter_rotating_screws_leave_the_chassis_still():
    c = _craft(2)
    s = _run(c, initial_state(c, x=(0, 0, 0)), 2000, motor=[0.05, -0.05])
    np.testing.assert_allclose(s.omega, 0.0, atol=1e-15)
    np.testing.assert_allclose(s.phidot, [0.05 * 0.2 / J, -0.05 * 0.2 / J], rtol=1e-9)


def test_torque_free_gyrostat_keeps_momentum_and_energy():
    c = _craft(1, reflected=G)
    s = initial_state(c, x=(0, 0, 0), omega=(0.5, -2.0, 3.0), phidot=[40.0])
    H0, e0 = s.H.copy(), kinetic_energy(s, c)
    s = _run(c, s, 20000, dt=5e-5)
    np.testing.assert_allclose(s.H, H0, rtol=1e-13)
    assert kinetic_energy(s, c) == pytest.approx(e0, rel=1e-4)
    assert np.linalg.norm(s.omega - [0.5, -2.0, 3.0]) > 0.5  # the gyrostat does tumble


def test_joint_pose_and_twist():
    c = _craft(2)
    s = initial_state(c, x=(0.1, 0.2, 0.3), q=(np.cos(0.2), 0, 0, np.sin(0.2)), v=(0.01, 0, 0),
                      omega=(0, 0, 0.5), phidot=[10.0, -10.0])
    s = _run(c, s, 100)
    pos, quat, vel, ang = joint_pose(s, c, 0)
    R = quat_matrix(s.q)
    arm = R @ np.array(c.rotors[0].position_m)
    np.testing.assert_allclose(pos, s.x + arm, rtol=1e-14)
    np.testing.assert_allclose(vel, s.v + np.cross(s.omega, arm), rtol=1e-14)
    np.testing.assert_allclose(ang, s.omega + s.phidot[0] * R @ [1, 0, 0], rtol=1e-14)
    # the rotor frame is the chassis frame turned by phi about the axis
    Rk = quat_matrix(quat)
    np.testing.assert_allclose(Rk @ [1, 0, 0], R @ [1, 0, 0], atol=1e-12)
    np.testing.assert_allclose(Rk @ [0, 1, 0], R @ [0, np.cos(s.phi[0]), np.sin(s.phi[0])], atol=1e-12)


def test_chassis_needs_inertia_of_its_own():
    with pytest.raises(ValueError, match="positive definite"):
        CraftInertia(1.0, np.diag([J, 0.01, 0.01]), (RotorJoint((1, 0, 0), (0, 0, 0), J),))
