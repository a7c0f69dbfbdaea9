"""Chung & Ooi (2011) benchmark tests 1-8 for the Hertz-Mindlin DEM engine.

Y.C. Chung and J.Y. Ooi, "Benchmark tests for verifying discrete element modelling codes at
particle impact level", Granular Matter 13, 643-656 (2011). Set-ups as implemented in:

- KratosMultiphysics/Kratos, applications/DEMApplication/python_scripts/Chung_Ooi_class.py and
  DEM_benchmarks_class.py (pass rule: relative L1 error 100 sum|DEM - REF| / sum|REF| below
  10 % per plotted quantity; oblique tests checked in the sliding regime), with the set-ups of
  test_examples/basic_benchmarks/benchmark{1..8}DEM.mdpa;
- Yade, examples/Benchmarks_Chung_and_Ooi/Test1.py ... Test4.py;
- PySPH, pysph/examples/dem/discontinuous_dem/chung_test_{5,7,8}.py.

References used here are closed forms, not digitised curves:

- tests 1-2: Hertz theory (peak force, peak overlap, duration, and the whole force history
  from m* x'' = -4/3 E* sqrt(R*) x^1.5 integrated by scipy);
- test 3: e_out = e_in (the ln(e) damping of the Tsuji dashpot is exact only if the normal
  force may become attractive); with F_n >= 0 clamped, the restitution that the same damped
  Hertz law gives when integrated by scipy;
- tests 4-8: rigid-body impulse theory in gross sliding (|F_t| = mu F_n throughout the
  contact), an identity of a Coulomb-capped DEM that holds whatever E, nu, R and dt are. Only
  points with chi = 3.5 mu (1 + e) v_n / u0 <= 0.8 are used (u0: initial contact-point slip),
  a margin past the regime threshold chi = 1: the stick branch of rigid theory is no
  reference for a tangentially compliant contact.

Walls and the "infinite" sphere of test 8 use the stiffest and densest materials the
configuration accepts (E <= 1e13 Pa, rho <= 1e5 kg/m3), not Kratos' 7e20 Pa and x1000
density: the Hertz references take E* and m* from both bodies, and the sliding references
take the mass ratio, so nothing depends on the partner being truly rigid.
"""
from __future__ import annotations

import functools
import itertools
import math
from dataclasses import dataclass

import numba
import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.special import beta as beta_function

from screw_vehicle_sim.dem.contact import damping_beta
from screw_vehicle_sim.dem.params import (ContactModelParams, DemParams, MaterialsParams,
                                          material_table)
from screw_vehicle_sim.dem.particles import concatenate, make_particles, sphere_template
from screw_vehicle_sim.dem.simulation import DemSimulation, Plane

# name: (Young's modulus [Pa], Poisson ratio, density [kg/m3]), Chung & Ooi table 1
MATERIALS = {
    "glass": (4.8e10, 0.20, 2800.0),
    "limestone": (2.0e10, 0.25, 2500.0),
    "al_alloy_t2": (7.0e10, 0.30, 2699.0),  # test 2 (Yade, Kratos): nu 0.30, rho 2699
    "mg_alloy": (4.0e10, 0.35, 1800.0),
    "al_oxide": (3.8e11, 0.23, 4000.0),
    "al_alloy": (7.0e10, 0.33, 2700.0),  # tests 4, 6-8
    "steel": (2.08e11, 0.30, 7850.0),
    "polyethylene": (1.0e9, 0.40, 1400.0),
    "nylon": (2.5e9, 0.40, 1000.0),
    # partners standing in for rigid bodies: the configuration's upper limits of E and rho
    "wall": (1.0e13, 0.30, 7850.0),
    "heavy": (1.0e13, 0.33, 1.0e5),
}

L1_TOL_PERCENT = 10.0  # Kratos Chung_Ooi_class pass rule, per quantity over a test's points
HERTZ_TOL = 0.02  # tests 1-2: peak force, peak overlap, contact duration
RESTITUTION_TOL = 0.02  # test 3
# Per sweep point, tighter than the L1 rule: rigid theory misses only the tangential
# compliance near the threshold and the finite overlap (the friction acts at R - delta/2, not
# R: up to 1.1 % on the spin and 2.5 % on the near-threshold recoil of the soft polyethylene
# of test 5, see test_spin_deficit_is_the_lever_arm_of_the_overlap); a wrong sign, factor or
# law is off by far more.
POINT_TOL = 0.05
SLIDING_CHI_MAX = 0.8  # margin past the gross-sliding threshold chi = 1
STEPS_PER_CONTACT = 400  # dt = Hertz contact duration / 400
QUIET_STEPS = 10  # force-free steps after the contact that end a run
HERTZ_INTEGRAL = 0.4 * beta_function(0.4, 0.5)  # int_0^1 dx / sqrt(1 - x^2.5) = 1.47164
K_SOLID_SPHERE = 0.4  # I / (m R^2); 1 + 1/K = 3.5 in the impulse formulas

REPORT: list[tuple[str, str, float]] = []  # (case, quantity, error %) printed at the end


@pytest.fixture(scope="module", autouse=True)
def restore_numba_threads():
    """The runs use one thread (DemParams.threads = 1): for two particles a parallel launch
    costs more than the work, and on a loaded machine far more. Restore the setting after."""
    threads = numba.get_num_threads()
    yield
    numba.set_num_threads(threads)


@pytest.fixture(scope="module", autouse=True)
def print_error_table():
    yield
    print("\nChung & Ooi benchmarks: measured errors (%)")
    for case, quantity, err in REPORT:
        print(f"  {case:<26s} {quantity:<40s} {err:11.4g}")


# --------------------------------------------------------------------------- set-up helpers
def material_set(names, restitution, friction):
    """Material table of ``names`` plus the wall; every pair gets the same e and mu."""
    names = list(dict.fromkeys([*names, "wall"]))
    materials = {n: dict(youngs_modulus_pa=MATERIALS[n][0], poisson=MATERIALS[n][1],
                         density_kg_m3=MATERIALS[n][2]) for n in names}
    interactions = [dict(pair=pair, restitution=restitution, static_friction=friction,
                         rolling_friction=0.0)
                    for pair in itertools.combinations_with_replacement(names, 2)]
    return material_table(MaterialsParams(materials=materials, interactions=interactions))


def sphere(table, material, radius, centre, velocity=(0.0, 0.0, 0.0), spin=(0.0, 0.0, 0.0)):
    p = make_particles(sphere_template(), np.array([2.0 * radius]), MATERIALS[material][2],
                       np.array([centre], float), material=table.index(material))
    p.v[0] = velocity
    p.w[0] = spin
    return p


def simulation(particles, table, dt, *, floor=False, clamp=False):
    """No gravity; one thread; optionally the plane z = 0 (normal +z) made of ``wall``."""
    planes = [Plane(point=(0.0, 0.0, 0.0), normal=(0.0, 0.0, 1.0), material=table.index("wall"))]
    params = DemParams(timestep_s=dt, gravity_m_s2=(0.0, 0.0, 0.0), threads=1,
                       skin_m=min(0.5 * float(particles.e_radius.min()), 0.1),
                       contact=ContactModelParams(clamp_normal_force=clamp))
    return DemSimulation(particles, table, params, planes=planes if floor else [])


def sphere_mass(material, radius):
    return MATERIALS[material][2] * 4.0 / 3.0 * math.pi * radius**3


def hertz_impact(m_star, R_star, E_star, v):
    """Elastic Hertz impact at approach speed v: (F_max [N], delta_max [m], t_c [s])."""
    delta_max = (15.0 * m_star * v**2 / (16.0 * E_star * math.sqrt(R_star))) ** 0.4
    f_max = 4.0 / 3.0 * E_star * math.sqrt(R_star) * delta_max**1.5
    return f_max, delta_max, 2.0 * HERTZ_INTEGRAL * delta_max / v


def timestep(m_star, R_star, E_star, v):
    return hertz_impact(m_star, R_star, E_star, v)[2] / STEPS_PER_CONTACT


def approach_gap(v, dt):
    """A gap closed in 2.5 steps: the contact starts between two steps, almost at once."""
    return 2.5 * v * dt


# --------------------------------------------------------------------------- running
@dataclass
class Impact:
    """The rebound state by particle id, and (if recorded) the per-step history."""

    v: np.ndarray  # (n, 3) [m/s]
    w: np.ndarray  # (n, 3) [rad/s]
    time: np.ndarray | None = None  # (steps,) [s]
    force: np.ndarray | None = None  # (steps, n, 3) contact force [N]
    position: np.ndarray | None = None  # (steps, n, 3) [m]


def by_id(p, array):
    """Rows of a body array in creation order (the engine re-sorts bodies into cells)."""
    return array[np.argsort(p.ids)].copy()


def run_impact(sim, *, record=False, max_contact_steps=20 * STEPS_PER_CONTACT):
    """Step until a contact has started and the force has then stayed zero QUIET_STEPS steps.

    With F_n clamped the force vanishes while the overlap is still closing; the particles
    fly free from then on, so the rebound state is final either way.
    """
    p = sim.particles
    times, forces, positions = [], [], []
    touched, quiet, steps = False, 0, 0
    while quiet < QUIET_STEPS:
        sim.step(1)
        steps += 1
        if np.any(p.f != 0.0) or np.any(p.t != 0.0):
            touched, quiet = True, 0
        elif touched:
            quiet += 1
        if record:
            times.append(sim.time_s)
            forces.append(by_id(p, p.f))
            positions.append(by_id(p, p.x))
        assert steps < max_contact_steps, f"no rebound within {steps} steps (touched: {touched})"
    impact = Impact(v=by_id(p, p.v), w=by_id(p, p.w))
    if record:
        impact.time, impact.force, impact.position = map(np.array, (times, forces, positions))
    return impact


# --------------------------------------------------------------------------- references
@functools.lru_cache(maxsize=None)
def damped_hertz_rebound(restitution, clamp):
    """Normal impact under the engine's law, scaled: x = delta/delta_max(elastic),
    s = t v / delta_max. Then x'' = -(5/4) x^1.5 + (5/2) beta x^0.25 x' (the Tsuji dashpot;
    beta < 0); ``clamp`` keeps the total force >= 0. Returns (e_out, duration in s units, the
    dense solution). With e = 1 this is the Hertz curve, force / F_max = x^1.5."""
    beta = damping_beta(restitution)

    def rhs(_, y):
        x = max(y[0], 0.0)
        force = 1.25 * x**1.5 - 2.5 * beta * x**0.25 * y[1]
        return [y[1], -(max(force, 0.0) if clamp else force)]

    def separated(_, y):
        return y[0]
    separated.terminal, separated.direction = True, -1
    sol = solve_ivp(rhs, (0.0, 20.0), [0.0, 1.0], method="DOP853", rtol=1e-12, atol=1e-14,
                    events=separated, dense_output=True)
    return -sol.y_events[0][0][1], sol.t_events[0][0], sol


def hertz_mean_overlap():
    """Force-weighted mean overlap of an elastic Hertz impact, int delta F dt / int F dt,
    as a fraction of delta_max."""
    _, s_end, sol = damped_hertz_rebound(1.0, False)
    s = np.linspace(0.0, s_end, 100001)
    x = np.maximum(sol.sol(s)[0], 0.0)
    return np.trapezoid(x**2.5, s) / np.trapezoid(x**1.5, s)


def positive_normal_impulse_ratio(restitution):
    """int max(F_n, 0) dt / int F_n dt of the unclamped damped Hertz law: the friction
    impulse of a contact sliding under the cap mu max(F_n, 0), in units of mu J_n."""
    e_out, s_end, sol = damped_hertz_rebound(restitution, False)
    s = np.linspace(0.0, s_end, 100001)
    x, x_rate = sol.sol(s)
    x = np.maximum(x, 0.0)
    force = 1.25 * x**1.5 - 2.5 * damping_beta(restitution) * x**0.25 * x_rate
    return np.trapezoid(np.maximum(force, 0.0), s) / (1.0 + e_out)  # scaled J_n = 1 + e


def hertz_force_history(t, f_max, delta_max, v):
    """Hertz force at times t after first touch (0 outside the contact)."""
    _, s_end, sol = damped_hertz_rebound(1.0, False)
    s = np.asarray(t) * v / delta_max
    inside = (s > 0.0) & (s < s_end)
    out = np.zeros_like(s)
    out[inside] = f_max * np.maximum(sol.sol(s[inside])[0], 0.0) ** 1.5
    return out


@dataclass(frozen=True)
class Sliding:
    """Rigid-body impact of body 1 in gross sliding (sign-convention free magnitudes).

    dv_t: change of body 1's centre velocity along the initial slip; ds: change of the spin
    part of its contact-point velocity along the slip; u1: final slip of 1 relative to 2;
    vn1: final normal separation speed.
    """

    chi: float
    dv_t: float
    ds: float
    u1: float
    vn1: float


def gross_sliding(u0, vn, mu, e, mass_ratio=1.0):
    """u0 > 0 initial slip, vn > 0 normal approach speed, mass_ratio = m*/m1 (1 for a wall):
    J_t = mu J_n = mu m* (1 + e) vn, dv_t = -J_t/m1, ds = -J_t/(K m1), and the slip change
    3.5 mu (1 + e) vn whatever the masses. Valid for chi <= 1."""
    j = mu * (1.0 + e) * vn * mass_ratio
    return Sliding(chi=(1.0 + 1.0 / K_SOLID_SPHERE) * mu * (1.0 + e) * vn / u0, dv_t=-j,
                   ds=-j / K_SOLID_SPHERE, u1=u0 - (1.0 + 1.0 / K_SOLID_SPHERE) * mu * (1.0 + e) * vn,
                   vn1=e * vn)


def rel_err(dem, ref):
    return abs(dem - ref) / abs(ref)


def l1_error_percent(dem, ref):
    dem, ref = np.asarray(dem, float), np.asarray(ref, float)
    return 100.0 * np.abs(dem - ref).sum() / np.abs(ref).sum()


def check_points(case, quantities):
    """Each (DEM, reference) pair within POINT_TOL; all of them recorded for the report."""
    for name, (dem, ref) in quantities.items():
        REPORT.append((case, name, 100.0 * rel_err(dem, ref)))
    bad = {k: v for k, v in quantities.items() if rel_err(*v) > POINT_TOL}
    assert not bad, f"{case}: (DEM, reference) off by more than {POINT_TOL:.0%}: {bad}"


def check_sweep_l1(case, runs):
    """Kratos rule: per quantity, L1 error over the sweep's points below L1_TOL_PERCENT."""
    errors = {}
    for name in runs[0]:
        errors[name] = l1_error_percent([r[name][0] for r in runs], [r[name][1] for r in runs])
        REPORT.append((case, f"L1 {name} ({len(runs)} pts)", errors[name]))
    assert max(errors.values()) < L1_TOL_PERCENT, f"{case}: L1 errors (%) {errors}"


def gross_sliding_angles(chi_of_angle):
    """Kratos' incidence angles 5..85 deg whose nominal chi leaves the sliding margin."""
    return [a for a in range(5, 90, 5) if chi_of_angle(math.radians(a)) <= SLIDING_CHI_MAX]


# --------------------------------------------------------------------------- tests 1 and 2
def normal_impact_history(test, material):
    """Tests 1 (two spheres R 10 mm, +-10 m/s) and 2 (sphere R 0.1 m, 0.2 m/s, on the wall).

    Returns (times since first touch [s], normal force on sphere 0 [N], overlap [m],
    approach speed [m/s], (F_max, delta_max, t_c) of Hertz theory)."""
    # friction as in Kratos/Yade (0.35 in test 1); a central impact never slips
    table = material_set([material], restitution=1.0, friction=0.35 if test == 1 else 0.0)
    E_star = table.E_star[table.index(material), table.index(material if test == 1 else "wall")]
    if test == 1:
        R, v = 0.010, 10.0
        m_star, R_star, v_rel = sphere_mass(material, R) / 2.0, R / 2.0, 2.0 * v
        dt = timestep(m_star, R_star, E_star, v_rel)
        half_gap = approach_gap(v_rel, dt) / 2.0
        pair = concatenate([sphere(table, material, R, (-R - half_gap, 0, 0), (v, 0, 0)),
                            sphere(table, material, R, (R + half_gap, 0, 0), (-v, 0, 0))])
        impact = run_impact(simulation(pair, table, dt), record=True)
        force = -impact.force[:, 0, 0]  # sphere 0 is pushed back along -x
        overlap = 2.0 * R - (impact.position[:, 1, 0] - impact.position[:, 0, 0])
    else:
        R, v = 0.10, 0.2
        m_star, R_star, v_rel = sphere_mass(material, R), R, v
        dt = timestep(m_star, R_star, E_star, v_rel)
        ball = sphere(table, material, R, (0, 0, R + approach_gap(v, dt)), (0, 0, -v))
        impact = run_impact(simulation(ball, table, dt, floor=True), record=True)
        force = impact.force[:, 0, 2]
        overlap = R - impact.position[:, 0, 2]
    t_touch = approach_gap(v_rel, dt) / v_rel
    return (impact.time - t_touch, force, overlap, v_rel,
            hertz_impact(m_star, R_star, E_star, v_rel))


def contact_duration(t, overlap):
    """From the first to the last zero crossing of the overlap, interpolated linearly."""
    inside = np.flatnonzero(overlap > 0.0)
    i0, i1 = inside[0], inside[-1]
    t_start = t[i0 - 1] + (t[i0] - t[i0 - 1]) * -overlap[i0 - 1] / (overlap[i0] - overlap[i0 - 1])
    t_end = t[i1] + (t[i1 + 1] - t[i1]) * overlap[i1] / (overlap[i1] - overlap[i1 + 1])
    return t_end - t_start


@pytest.mark.parametrize("test, material", [(1, "glass"), (1, "limestone"),
                                            (2, "al_alloy_t2"), (2, "mg_alloy")],
                         ids=["test1-glass", "test1-limestone", "test2-al_alloy", "test2-mg_alloy"])
def test_elastic_normal_impact_follows_hertz(test, material):
    t, force, overlap, v_rel, (f_max, delta_max, t_c) = normal_impact_history(test, material)
    case = f"test{test}-{material}"
    measured = {"peak force": (force.max(), f_max), "peak overlap": (overlap.max(), delta_max),
                "contact duration": (contact_duration(t, overlap), t_c)}
    for name, (dem, ref) in measured.items():
        REPORT.append((case, name, 100.0 * rel_err(dem, ref)))
    l1 = l1_error_percent(force, hertz_force_history(t, f_max, delta_max, v_rel))
    REPORT.append((case, f"L1 force-time curve ({t.size} pts)", l1))
    bad = {k: v for k, v in measured.items() if rel_err(*v) > HERTZ_TOL}
    assert not bad, f"{case}: (DEM, Hertz) off by more than {HERTZ_TOL:.0%}: {bad}"
    assert l1 < L1_TOL_PERCENT


# --------------------------------------------------------------------------- test 3
TEST3_RADIUS, TEST3_SPEED = 0.0025, 3.9


@functools.lru_cache(maxsize=None)
def normal_restitution(restitution, clamp, material="al_oxide"):
    """Test 3: sphere R 2.5 mm at 3.9 m/s onto the wall, frictionless. Returns e_out."""
    table = material_set([material], restitution=restitution, friction=0.0)
    R, v = TEST3_RADIUS, TEST3_SPEED
    E_star = table.E_star[table.index(material), table.index("wall")]
    dt = timestep(sphere_mass(material, R), R, E_star, v)
    ball = sphere(table, material, R, (0, 0, R + approach_gap(v, dt)), (0, 0, -v))
    impact = run_impact(simulation(ball, table, dt, floor=True, clamp=clamp))
    return impact.v[0, 2] / v


TEST3_RESTITUTIONS = [0.3, 0.5, 0.7, 0.9, 0.97]


@pytest.mark.parametrize("e_in", TEST3_RESTITUTIONS, ids=[f"test3-e{e}" for e in TEST3_RESTITUTIONS])
def test_restitution_is_exact_without_clamping(e_in):
    e_out = normal_restitution(e_in, clamp=False)
    REPORT.append((f"test3-e{e_in}", "e_out (unclamped)", 100.0 * rel_err(e_out, e_in)))
    assert e_out == pytest.approx(e_in, rel=RESTITUTION_TOL)


def test_restitution_l1_over_sweep():
    e_out = [normal_restitution(e, clamp=False) for e in TEST3_RESTITUTIONS]
    l1 = l1_error_percent(e_out, TEST3_RESTITUTIONS)
    REPORT.append(("test3", f"L1 e_out ({len(e_out)} pts)", l1))
    assert l1 < L1_TOL_PERCENT


def test_clamping_normal_force_raises_restitution():
    """F_n >= 0 cuts off the attractive end of the dashpot, so less energy is lost:
    e_in = 0.3 rebounds with about 0.397, the value the damped Hertz ODE gives."""
    e_in = 0.3
    e_out = normal_restitution(e_in, clamp=True)
    e_expected, _, _ = damped_hertz_rebound(e_in, True)
    REPORT.append(("test3-e0.3-clamped", f"e_out vs ODE {e_expected:.4f}",
                   100.0 * rel_err(e_out, e_expected)))
    assert e_out > e_in
    assert e_out == pytest.approx(e_expected, rel=RESTITUTION_TOL)


# --------------------------------------------------------------------------- tests 4 and 5
def oblique_wall_impact(material, radius, v_t, v_n, mu, e, clamp=False):
    """Tests 4-5 (Kratos axes): sphere without spin hits the wall with v = (0, v_t, -v_n).
    The slip is u = v_y + R w_x. Returns (rebound v, rebound w, measured restitution, the
    sliding reference with that restitution)."""
    table = material_set([material], restitution=e, friction=mu)
    E_star = table.E_star[table.index(material), table.index("wall")]
    dt = timestep(sphere_mass(material, radius), radius, E_star, v_n)
    ball = sphere(table, material, radius, (0, 0, radius + approach_gap(v_n, dt)), (0, v_t, -v_n))
    impact = run_impact(simulation(ball, table, dt, floor=True, clamp=clamp))
    v, w = impact.v[0], impact.w[0]
    e_measured = v[2] / v_n
    return v, w, e_measured, gross_sliding(v_t, v_n, mu, e_measured)


TEST4_MU, TEST4_E, TEST4_SPEED, TEST4_RADIUS = 0.092, 0.98, 3.9, 0.0025
TEST4_ANGLES = gross_sliding_angles(lambda th: 3.5 * TEST4_MU * (1 + TEST4_E) / math.tan(th))
TEST4_MATERIALS = ["al_oxide", "al_alloy"]


@functools.lru_cache(maxsize=None)
def benchmark4_point(material, angle_deg):
    """e_t = v_y'/v_y, w_x' and the contact-point rebound angle atan((v_y' + R w_x')/v_z')."""
    th = math.radians(angle_deg)
    v_t, v_n, R = TEST4_SPEED * math.sin(th), TEST4_SPEED * math.cos(th), TEST4_RADIUS
    v, w, _, ref = oblique_wall_impact(material, R, v_t, v_n, TEST4_MU, TEST4_E)
    assert ref.chi <= SLIDING_CHI_MAX
    return {
        "tangential restitution e_t": (v[1] / v_t, 1.0 + ref.dv_t / v_t),
        "rebound spin w_x' [rad/s]": (w[0], ref.ds / R),
        "rebound angle [deg]": (math.degrees(math.atan2(v[1] + R * w[0], v[2])),
                                math.degrees(math.atan2(ref.u1, ref.vn1))),
    }


@pytest.mark.parametrize("material, angle", [(m, a) for m in TEST4_MATERIALS for a in TEST4_ANGLES],
                         ids=[f"test4-{a}deg-{m}" for m in TEST4_MATERIALS for a in TEST4_ANGLES])
def test_oblique_impact_constant_speed(material, angle):
    check_points(f"test4-{angle}deg-{material}", benchmark4_point(material, angle))


@pytest.mark.parametrize("material", TEST4_MATERIALS, ids=[f"test4-{m}" for m in TEST4_MATERIALS])
def test_oblique_impact_constant_speed_l1(material):
    check_sweep_l1(f"test4-{material}", [benchmark4_point(material, a) for a in TEST4_ANGLES])


TEST5_MU, TEST5_SPEED, TEST5_RADIUS = 0.3, 5.0, 1e-5
TEST5_ANGLES = gross_sliding_angles(lambda th: 3.5 * TEST5_MU * 2.0 / math.tan(th))
TEST5_MATERIALS = ["steel", "polyethylene"]


@functools.lru_cache(maxsize=None)
def benchmark5_point(material, angle_deg):
    """Elastic impact at v_n = 5 m/s, v_t = 5 tan(theta): normalised recoil
    (v_y' + R w_x')/(mu v_z') and normalised spin R w_x'/(mu v_n) (Kratos' quantities)."""
    v_n, R, mu = TEST5_SPEED, TEST5_RADIUS, TEST5_MU
    v_t = v_n * math.tan(math.radians(angle_deg))
    v, w, _, ref = oblique_wall_impact(material, R, v_t, v_n, mu, 1.0)
    assert ref.chi <= SLIDING_CHI_MAX
    return {
        "normalised recoil": ((v[1] + R * w[0]) / (mu * v[2]), ref.u1 / (mu * ref.vn1)),
        "normalised spin": (R * w[0] / (mu * v_n), ref.ds / (mu * v_n)),
    }


@pytest.mark.parametrize("material, angle", [(m, a) for m in TEST5_MATERIALS for a in TEST5_ANGLES],
                         ids=[f"test5-{a}deg-{m}" for m in TEST5_MATERIALS for a in TEST5_ANGLES])
def test_oblique_impact_constant_normal_speed(material, angle):
    check_points(f"test5-{angle}deg-{material}", benchmark5_point(material, angle))


@pytest.mark.parametrize("material", TEST5_MATERIALS, ids=[f"test5-{m}" for m in TEST5_MATERIALS])
def test_oblique_impact_constant_normal_speed_l1(material):
    check_sweep_l1(f"test5-{material}", [benchmark5_point(material, a) for a in TEST5_ANGLES])


def test_spin_deficit_is_the_lever_arm_of_the_overlap():
    """Rigid theory applies the friction R from the centre; the engine applies it at the
    middle of the overlap, R - delta/2 from the centre (forces.py). In gross sliding the
    angular impulse is then mu int (R - delta/2) F_n dt, and the spin falls short of the rigid
    value by <delta>/(2R), <delta> the force-weighted mean overlap: 1.09 % for the soft
    polyethylene of test 5 (delta_max/R = 2.7 %). Nothing else is left over."""
    material, R, v_n = "polyethylene", TEST5_RADIUS, TEST5_SPEED
    table = material_set([material], restitution=1.0, friction=TEST5_MU)
    E_star = table.E_star[table.index(material), table.index("wall")]
    _, delta_max, _ = hertz_impact(sphere_mass(material, R), R, E_star, v_n)
    expected_ratio = 1.0 - hertz_mean_overlap() * delta_max / (2.0 * R)
    dem, rigid = benchmark5_point(material, 80)["normalised spin"]
    REPORT.append(("test5-80deg-polyethylene", f"spin/rigid vs 1 - <delta>/2R = {expected_ratio:.5f}",
                   100.0 * rel_err(dem / rigid, expected_ratio)))
    assert dem / rigid == pytest.approx(expected_ratio, rel=1e-4)


# --------------------------------------------------------------------------- tests 6 and 8
# e = 0.5 (tests 6, 7-slip, 8): unclamped, the dashpot turns F_n attractive near separation;
# the Coulomb cap mu max(F_n, 0) ignores that part, so the friction impulse exceeds mu J_n
# (by 3.4 % with this cap; a cap mu |F_n| would give 6.7 %), which is no error of the law
# but breaks the rigid identity J_t = mu J_n (test_attractive_dashpot_raises_friction_impulse).
# These run with F_n >= 0 clamped (J_t = mu J_n exactly) and take the reference from the
# measured restitution (about 0.55 instead of 0.5), as the notes behind this file recommend.
SPIN_MU, SPIN_E, SPIN_VN, SPIN_RADIUS = 0.4, 0.5, 0.2, 0.1
SPIN_ANGLES = gross_sliding_angles(
    lambda th: 3.5 * SPIN_MU * (1 + damped_hertz_rebound(SPIN_E, True)[0]) / math.tan(th))


def kratos_spin_quantities(u1, v_n1, u0):
    """beta = -u'/u0 (contact-point tangential restitution) and tan(recoil) = u'/v_n'."""
    return -u1 / u0, u1 / v_n1


@functools.lru_cache(maxsize=None)
def benchmark6_point(material, angle_deg):
    """Test 6 (Kratos axes): v = (0, 0, -0.2), w_y = -V_t/R with V_t = 0.2 tan(theta), so the
    contact point slips at +V_t along x: u = v_x - R w_y."""
    R, v_n = SPIN_RADIUS, SPIN_VN
    u0 = v_n * math.tan(math.radians(angle_deg))
    table = material_set([material], restitution=SPIN_E, friction=SPIN_MU)
    E_star = table.E_star[table.index(material), table.index("wall")]
    dt = timestep(sphere_mass(material, R), R, E_star, v_n)
    ball = sphere(table, material, R, (0, 0, R + approach_gap(v_n, dt)), (0, 0, -v_n),
                  spin=(0, -u0 / R, 0))
    impact = run_impact(simulation(ball, table, dt, floor=True, clamp=True))
    v, w = impact.v[0], impact.w[0]
    ref = gross_sliding(u0, v_n, SPIN_MU, v[2] / v_n)
    assert ref.chi <= SLIDING_CHI_MAX
    beta, tan_recoil = kratos_spin_quantities(v[0] - R * w[1], v[2], u0)
    beta_ref, tan_ref = kratos_spin_quantities(ref.u1, ref.vn1, u0)
    return {"beta": (beta, beta_ref), "tan(recoil)": (tan_recoil, tan_ref)}


TEST6_MATERIALS = ["al_alloy", "nylon"]


def test_attractive_dashpot_raises_friction_impulse():
    """Why tests 6-8 clamp F_n: unclamped (e = 0.5 exactly), the cap mu max(F_n, 0) ignores
    the attractive end of the contact, so the friction impulse exceeds mu J_n by the ratio
    int max(F_n, 0) dt / int F_n dt of the damped Hertz law, about 1.034."""
    R, v_n, mu, e = SPIN_RADIUS, SPIN_VN, SPIN_MU, SPIN_E
    u0 = v_n * math.tan(math.radians(80))
    table = material_set(["al_alloy"], restitution=e, friction=mu)
    E_star = table.E_star[table.index("al_alloy"), table.index("wall")]
    dt = timestep(sphere_mass("al_alloy", R), R, E_star, v_n)
    ball = sphere(table, "al_alloy", R, (0, 0, R + approach_gap(v_n, dt)), (0, 0, -v_n),
                  spin=(0, -u0 / R, 0))
    v = run_impact(simulation(ball, table, dt, floor=True, clamp=False)).v[0]
    ratio = -v[0] / (mu * (1.0 + v[2] / v_n) * v_n)  # J_t / (mu J_n), from the centre's velocity
    expected = positive_normal_impulse_ratio(e)
    REPORT.append(("test6-80deg-unclamped", f"J_t/(mu J_n) vs {expected:.4f}", 100.0 * rel_err(ratio, expected)))
    assert v[2] / v_n == pytest.approx(e, rel=RESTITUTION_TOL)
    assert ratio - 1.0 == pytest.approx(expected - 1.0, rel=0.02)  # the 3.4 % excess, to 2 %


@pytest.mark.parametrize("material, angle", [(m, a) for m in TEST6_MATERIALS for a in SPIN_ANGLES],
                         ids=[f"test6-{a}deg-{m}" for m in TEST6_MATERIALS for a in SPIN_ANGLES])
def test_spinning_sphere_on_wall(material, angle):
    check_points(f"test6-{angle}deg-{material}", benchmark6_point(material, angle))


@pytest.mark.parametrize("material", TEST6_MATERIALS, ids=[f"test6-{m}" for m in TEST6_MATERIALS])
def test_spinning_sphere_on_wall_l1(material):
    check_sweep_l1(f"test6-{material}", [benchmark6_point(material, a) for a in SPIN_ANGLES])


TEST8_BIG_RADIUS = 0.5


@functools.lru_cache(maxsize=None)
def benchmark8_point(angle_deg):
    """Test 8: sphere 1 (Al alloy, R1 0.1) at v_x = +0.2 with w_y = -V_t/R1 hits sphere 2
    (R2 0.5, at rest, free, "heavy"). Sphere 1's contact point (arm +R1 x) slips at +V_t
    along z: u = v_z - R1 w_y. Kratos' beta and tan(recoil) = u'/(-v_x') of sphere 1."""
    R1, R2, v_n = SPIN_RADIUS, TEST8_BIG_RADIUS, SPIN_VN
    u0 = v_n * math.tan(math.radians(angle_deg))
    table = material_set(["al_alloy", "heavy"], restitution=SPIN_E, friction=SPIN_MU)
    m1, m2 = sphere_mass("al_alloy", R1), sphere_mass("heavy", R2)
    m_star, E_star = m1 * m2 / (m1 + m2), table.E_star[table.index("al_alloy"), table.index("heavy")]
    dt = timestep(m_star, R1 * R2 / (R1 + R2), E_star, v_n)
    pair = concatenate([
        sphere(table, "al_alloy", R1, (-R1 - approach_gap(v_n, dt), 0, 0), (v_n, 0, 0),
               spin=(0, -u0 / R1, 0)),
        sphere(table, "heavy", R2, (R2, 0, 0))])
    impact = run_impact(simulation(pair, table, dt, clamp=True))
    v1, w1 = impact.v[0], impact.w[0]
    e_measured = (impact.v[1, 0] - v1[0]) / v_n
    ref = gross_sliding(u0, v_n, SPIN_MU, e_measured, mass_ratio=m_star / m1)
    assert ref.chi <= SLIDING_CHI_MAX
    # sphere 1 alone: its own contact-point velocity and its own normal rebound speed
    u1_ref = u0 + ref.dv_t + ref.ds
    v1x_ref = v_n - (1.0 + e_measured) * v_n * m_star / m1
    beta, tan_recoil = kratos_spin_quantities(v1[2] - R1 * w1[1], -v1[0], u0)
    beta_ref, tan_ref = kratos_spin_quantities(u1_ref, -v1x_ref, u0)
    return {"beta": (beta, beta_ref), "tan(recoil)": (tan_recoil, tan_ref)}


@pytest.mark.parametrize("angle", SPIN_ANGLES, ids=[f"test8-{a}deg" for a in SPIN_ANGLES])
def test_spinning_sphere_on_large_sphere(angle):
    check_points(f"test8-{angle}deg", benchmark8_point(angle))


def test_spinning_sphere_on_large_sphere_l1():
    check_sweep_l1("test8", [benchmark8_point(a) for a in SPIN_ANGLES])


# --------------------------------------------------------------------------- test 7
TEST7_OMEGAS = [2.0 * math.tan(math.radians(a)) for a in range(5, 90, 5)]  # Kratos' 17 spins
TEST7_VN_EACH = 0.2


def two_spinning_spheres(omega1, omega2, clamp):
    """Identical Al alloy spheres R 0.1 on the x axis, each approaching at 0.2 m/s, spins
    about y. Returns the rebound (v, w) by id and the relative normal restitution."""
    R, v = SPIN_RADIUS, TEST7_VN_EACH
    table = material_set(["al_alloy"], restitution=SPIN_E, friction=SPIN_MU)
    E_star = table.E_star[table.index("al_alloy"), table.index("al_alloy")]
    dt = timestep(sphere_mass("al_alloy", R) / 2.0, R / 2.0, E_star, 2.0 * v)
    half_gap = approach_gap(2.0 * v, dt) / 2.0
    pair = concatenate([sphere(table, "al_alloy", R, (-R - half_gap, 0, 0), (v, 0, 0), (0, omega1, 0)),
                        sphere(table, "al_alloy", R, (R + half_gap, 0, 0), (-v, 0, 0), (0, omega2, 0))])
    impact = run_impact(simulation(pair, table, dt, clamp=clamp))
    return impact.v, impact.w, (impact.v[1, 0] - impact.v[0, 0]) / (2.0 * v)


@functools.lru_cache(maxsize=None)
def benchmark7_no_slip_point(omega):
    """Counter-rotating spins (w_y = +Omega, -Omega): the contact points move together,
    u = (R w1 + R w2) x n = 0, so nothing changes tangentially (Kratos' test 7). Unclamped,
    so the normal rebound is exactly e = 0.5."""
    v, w, _ = two_spinning_spheres(omega, -omega, clamp=False)
    return v, w


TEST7_TANGENTIAL_TOL = 1e-9  # [m/s]: round-off; a code adding w1 - w2 gets about 0.1 m/s


@pytest.mark.parametrize("omega", TEST7_OMEGAS, ids=[f"test7-omega{o:.3f}" for o in TEST7_OMEGAS])
def test_counter_rotating_spheres_do_not_slip(omega):
    v, w = benchmark7_no_slip_point(omega)
    case = f"test7-omega{omega:.3f}"
    REPORT.append((case, "max |v_z'| [m/s] (absolute)", float(np.abs(v[:, 2]).max())))
    assert np.abs(v[:, 2]).max() < TEST7_TANGENTIAL_TOL
    check_points(case, {"w_y' sphere 1": (w[0, 1], omega), "w_y' sphere 2": (w[1, 1], -omega),
                        "v_x' sphere 1": (v[0, 0], -SPIN_E * TEST7_VN_EACH)})


def test_counter_rotating_spheres_l1():
    runs = []
    for omega in TEST7_OMEGAS:
        v, w = benchmark7_no_slip_point(omega)
        runs.append({"w_y' sphere 1": (w[0, 1], omega), "w_y' sphere 2": (w[1, 1], -omega)})
    check_sweep_l1("test7", runs)


# Same-sense spins: the slip is 2 Omega R, sliding for Omega R >= 3.5 mu (1 + e) v
TEST7_SLIP_OMEGAS = [o for o in TEST7_OMEGAS
                     if 3.5 * SPIN_MU * (1 + damped_hertz_rebound(SPIN_E, True)[0]) * TEST7_VN_EACH
                     / (o * SPIN_RADIUS) <= SLIDING_CHI_MAX]


@functools.lru_cache(maxsize=None)
def benchmark7_slip_point(omega):
    """Both spheres spin at +Omega about y. Sphere 1's contact point moves at -Omega R along
    z, sphere 2's at +Omega R: friction drives sphere 1 to +z and sphere 2 to -z and brakes
    both spins (clamped F_n, measured e: see above tests 6 and 8)."""
    R, v_each = SPIN_RADIUS, TEST7_VN_EACH
    v, w, e_measured = two_spinning_spheres(omega, omega, clamp=True)
    ref = gross_sliding(2.0 * omega * R, 2.0 * v_each, SPIN_MU, e_measured, mass_ratio=0.5)
    assert ref.chi <= SLIDING_CHI_MAX
    return {"v_z' sphere 1": (v[0, 2], -ref.dv_t), "v_z' sphere 2": (v[1, 2], ref.dv_t),
            "w_y' sphere 1": (w[0, 1], omega + ref.ds / R), "w_y' sphere 2": (w[1, 1], omega + ref.ds / R)}


@pytest.mark.parametrize("omega", TEST7_SLIP_OMEGAS,
                         ids=[f"test7-slip-omega{o:.3f}" for o in TEST7_SLIP_OMEGAS])
def test_co_rotating_spheres_slide(omega):
    check_points(f"test7-slip-omega{omega:.3f}", benchmark7_slip_point(omega))


def test_co_rotating_spheres_l1():
    check_sweep_l1("test7-slip", [benchmark7_slip_point(o) for o in TEST7_SLIP_OMEGAS])
