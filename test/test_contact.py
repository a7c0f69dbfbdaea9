"""The Hertz-Mindlin law as pure functions, on scalars, against Hertz/Mindlin theory."""
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from screw_vehicle_sim.dem.contact import (HISTORY_DISPLACEMENT, HISTORY_FORCE, damping_beta,
                                           effective_shear_modulus, effective_youngs_modulus,
                                           hertz_contact_duration, hertz_normal, mindlin_tangential,
                                           rayleigh_time, rolling_torque)

E, NU = 7.0e7, 0.24  # the paper's glass


def test_effective_moduli_of_identical_materials():
    assert effective_youngs_modulus(E, NU, E, NU) == pytest.approx(E / (2 * (1 - NU**2)), rel=1e-14)
    assert effective_shear_modulus(E, NU, E, NU) == pytest.approx(E / (4 * (2 - NU) * (1 + NU)), rel=1e-14)


def test_rayleigh_time_of_the_paper_step():
    # dem_contact_model.md: the paper's dt = 4.84e-6 s is about 15 % of T_R for R = 1 mm
    t_r = rayleigh_time(1e-3, 2500.0, E, NU)
    assert 4.84e-6 / t_r == pytest.approx(0.15, abs=0.002)


def test_hertz_elastic_force_and_stiffness():
    Es, Rs, d = 4.0e7, 5e-4, 3e-6
    f, s = hertz_normal(d, 0.0, Es, Rs, 1e-5, 0.0, False)
    assert f == pytest.approx(4.0 / 3.0 * Es * math.sqrt(Rs) * d**1.5, rel=1e-14)
    assert s == pytest.approx(2 * Es * math.sqrt(Rs * d), rel=1e-14)
    # S_n is dF/d(delta)
    f2, _ = hertz_normal(d * (1 + 1e-6), 0.0, Es, Rs, 1e-5, 0.0, False)
    assert (f2 - f) / (d * 1e-6) == pytest.approx(s, rel=1e-5)


def test_damping_opposes_approach_and_clamp():
    beta = damping_beta(0.5)
    assert beta < 0 and damping_beta(1.0) == 0.0
    f_in, _ = hertz_normal(1e-6, +0.1, 4e7, 5e-4, 1e-5, beta, False)
    f_out, _ = hertz_normal(1e-6, -0.1, 4e7, 5e-4, 1e-5, beta, False)
    f_el, _ = hertz_normal(1e-6, 0.0, 4e7, 5e-4, 1e-5, beta, False)
    assert f_in > f_el > f_out
    f_fast_out, _ = hertz_normal(1e-9, -10.0, 4e7, 5e-4, 1e-5, beta, False)
    f_clamped, _ = hertz_normal(1e-9, -10.0, 4e7, 5e-4, 1e-5, beta, True)
    assert f_fast_out < 0.0 and f_clamped == 0.0


@pytest.mark.parametrize("e", [0.1, 0.3, 0.5, 0.7, 0.9, 0.97])
def test_restitution_of_the_law_itself(e):
    """Integrate m x'' = -F_n(x, x') to machine accuracy: unclamped, e_out = e exactly."""
    Es, Rs, m = 4.0e7, 5e-4, 1.0e-5
    beta = damping_beta(e)

    def rhs(t, y):
        f, _ = hertz_normal(max(y[0], 0.0), y[1], Es, Rs, m, beta, False)
        return [y[1], -f / m]

    sep = lambda t, y: y[0]  # noqa: E731
    sep.terminal, sep.direction = True, -1
    sol = solve_ivp(rhs, [0, 1.0], [0.0, 1.0], events=sep, rtol=1e-11, atol=1e-16, max_step=1e-6)
    assert -sol.y_events[0][0][1] == pytest.approx(e, rel=1e-5)


def test_hertz_duration_formula_matches_integration():
    Es, Rs, m, v = 4.0e7, 5e-4, 1.0e-5, 0.5

    def rhs(t, y):
        f, _ = hertz_normal(max(y[0], 0.0), y[1], Es, Rs, m, 0.0, False)
        return [y[1], -f / m]

    sep = lambda t, y: y[0] if t > 0 else 1.0  # noqa: E731
    sep.terminal, sep.direction = True, -1
    sol = solve_ivp(rhs, [0, 1.0], [0.0, v], events=sep, rtol=1e-11, atol=1e-16, max_step=1e-6)
    # 2.87 is EDEM's rounding of 2.8683
    assert sol.t_events[0][0] == pytest.approx(hertz_contact_duration(m, Rs, Es, v), rel=2e-3)


def _tangential(h, v_t, delta, f_n, mode, dt=1e-6, mu=0.5, beta=0.0):
    n = (0.0, 0.0, 1.0)
    out = mindlin_tangential(h[0], h[1], h[2], *n, *v_t, delta, f_n, 3e7, 5e-4, 1e-5, beta, mu, dt, mode)
    return np.array(out[:3]), np.array(out[3:])


@pytest.mark.parametrize("mode", [HISTORY_FORCE, HISTORY_DISPLACEMENT])
def test_tangential_spring_is_mindlin_stiffness(mode):
    delta, dt = 2e-6, 1e-6
    s_t = 8 * 3e7 * math.sqrt(5e-4 * delta)
    f, h = _tangential((0.0, 0.0, 0.0), (0.01, 0.0, 0.0), delta, 1.0, mode, dt=dt)
    assert f[0] == pytest.approx(-s_t * 0.01 * dt, rel=1e-12)
    assert f[1] == 0.0 and f[2] == 0.0


@pytest.mark.parametrize("mode", [HISTORY_FORCE, HISTORY_DISPLACEMENT])
def test_coulomb_cap_and_spring_rebuilt_from_capped_force(mode):
    f, h = _tangential((0.0, 0.0, 0.0), (10.0, 0.0, 0.0), 2e-6, 1e-3, mode, mu=0.3)
    assert np.linalg.norm(f) == pytest.approx(0.3e-3, rel=1e-12)
    # no further sliding: the rebuilt spring alone gives the capped force back
    f2, _ = _tangential(h, (0.0, 0.0, 0.0), 2e-6, 1e-3, mode, mu=0.3)
    np.testing.assert_allclose(f2, f, rtol=1e-12)


def test_history_rotates_into_the_tangent_plane_keeping_length():
    n = np.array([0.0, math.sin(0.1), math.cos(0.1)])
    h = (1e-4, 2e-4, 0.0)
    out = mindlin_tangential(*h, *n, 0.0, 0.0, 0.0, 2e-6, 1.0, 3e7, 5e-4, 1e-5, 0.0, 0.5, 1e-6, HISTORY_FORCE)
    f = np.array(out[:3])
    assert abs(f @ n) < 1e-18
    assert np.linalg.norm(f) == pytest.approx(np.linalg.norm(h), rel=1e-12)


def test_unloading_at_fixed_tangential_displacement():
    """lammps PR 2196: the two history forms differ only when delta_n changes.

    Load to delta0 and shear; then unload the normal overlap with no tangential motion.
    Force history keeps F_t until the Coulomb cap (mu F_n) reaches it and then follows the
    cap; displacement history scales F_t with S_t ~ sqrt(delta_n).
    """
    Es, Gs, Rs, mu = 4e7, 3e7, 5e-4, 0.5
    d0 = 4e-6
    fn = lambda d: 4 / 3 * Es * math.sqrt(Rs) * d**1.5  # noqa: E731
    results = {}
    for mode in (HISTORY_FORCE, HISTORY_DISPLACEMENT):
        h = (0.0, 0.0, 0.0)
        out = mindlin_tangential(*h, 0, 0, 1, 0.02, 0, 0, d0, fn(d0), Gs, Rs, 1e-5, 0.0, mu, 1e-6, mode)
        f_loaded, h = out[0], out[3:]
        for d in np.linspace(d0, 0.2 * d0, 50)[1:]:
            out = mindlin_tangential(*h, 0, 0, 1, 0.0, 0, 0, d, fn(d), Gs, Rs, 1e-5, 0.0, mu, 1e-6, mode)
            h = out[3:]
            if mode == HISTORY_FORCE:
                assert abs(out[0]) == pytest.approx(min(abs(f_loaded), mu * fn(d)), rel=1e-12)
            else:
                expect = abs(f_loaded) * math.sqrt(d / d0)
                assert abs(out[0]) == pytest.approx(min(expect, mu * fn(d)), rel=1e-9)
        results[mode] = out[0]
    assert results[HISTORY_FORCE] != pytest.approx(results[HISTORY_DISPLACEMENT])


def test_rolling_torque_constant_and_opposing_spin():
    t = np.array(rolling_torque(0.0, 5.0, 0.0, 2.0, 0.1, 1e-3, 1.0, 1e-6))
    np.testing.assert_allclose(t, [0.0, -0.1 * 2.0 * 1e-3, 0.0], rtol=1e-14)
    # constant: independent of the spin rate
    t2 = np.array(rolling_torque(0.0, 50.0, 0.0, 2.0, 0.1, 1e-3, 1.0, 1e-6))
    np.testing.assert_allclose(t2, t, rtol=1e-14)
    # anti-chatter limit: cannot reverse a tiny spin in one step
    tiny = np.array(rolling_torque(0.0, 1e-9, 0.0, 2.0, 0.1, 1e-3, 1e-9, 1e-6))
    assert abs(tiny[1]) * 1e-6 / 1e-9 <= 1e-9 * (1 + 1e-12)
