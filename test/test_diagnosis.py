"""Model versus measurement (screw_vehicle_sim.diagnosis): effects, measurement sets, and twin
experiments with hidden effects: the simulator with an effect the model lacks is the truth,
measured with trial-to-trial bed scatter, mocap jitter and integer encoders."""
import math
from types import SimpleNamespace

import numpy as np
import pytest

from screw_vehicle_sim.diagnosis.effects import BUILTIN, Effect, Parameter, Registry
from screw_vehicle_sim.diagnosis.measurements import MeasurementSet
from screw_vehicle_sim.diagnosis.model import Model, Predictor, load_model_spec
from screw_vehicle_sim.diagnosis.report import write_report
from screw_vehicle_sim.diagnosis.twin import TWIN_CONDITIONS as CONDITIONS
from screw_vehicle_sim.diagnosis.twin import twin_experiment, twin_measurements
from screw_vehicle_sim.diagnosis.compare import compare
from screw_vehicle_sim.errors import ConfigError


# ----------------------------------------------------------------- effects and measurement sets

def test_registry_has_ten_builtin_effects_with_a_valid_off_value_each():
    reg = Registry(entry_point_plugins=False)
    assert len(BUILTIN) >= 10
    for cls in BUILTIN:
        assert cls.meaning(), cls.name
        for p in cls.parameters:
            assert p.lower <= p.off <= p.upper and p.probe != p.off
    assert len(reg.names("rft")) >= 10


def test_effect_values_out_of_range_name_the_field_and_range():
    model = Model.from_spec(load_model_spec("model_rft"))
    with pytest.raises(ConfigError, match=r"effects.tether_drag.force_n: must be a finite number in \[0, 2\] N"):
        model.with_effects({"tether_drag": {"force_n": float("nan")}})
    with pytest.raises(ConfigError, match="unknown effect 'nope'"):
        model.with_effects({"nope": {}})
    with pytest.raises(ConfigError, match="not available on terrain 'rft'"):
        model.with_effects({"bed_width": {"width_scale": 0.8}})


def test_an_effect_at_its_off_value_is_the_model_without_it():
    model = Model.from_spec(load_model_spec("model_rft"))
    at_off = model.with_effects({"gear_ratio_error": {"ratio_scale": 1.0}, "tether_drag": {"force_n": 0.0}})
    assert at_off.effects == {}
    assert at_off.task(CONDITIONS[0], 0) == model.task(CONDITIONS[0], 0)
    on = model.with_effects({"gear_ratio_error": {"ratio_scale": 1.05}})
    cfg = on.task(CONDITIONS[0], 0)["config"]["craft"]["drive"]
    assert cfg["motor"]["gear_ratio"] == pytest.approx(52.5) and cfg["host_counts_per_rev"] == pytest.approx(3200)


@pytest.mark.parametrize("spec", ["model_dem", "model_rft"])
def test_screw_friction_changes_the_grain_screw_interaction_only(spec):
    """On both terrains: the RFT medium reads its friction from the same materials table."""
    from screw_vehicle_sim.sim.runs import RunConfig

    model = Model.from_spec(load_model_spec(spec))
    before = model.task(CONDITIONS[0], 0)["config"]
    after = model.with_effects({"screw_friction": {"delta_friction": 0.1}}).task(CONDITIONS[0], 0)["config"]
    changed = [(a, b) for a, b in zip(before["materials"]["interactions"], after["materials"]["interactions"]) if a != b]
    assert len(changed) == 1 and sorted(changed[0][0]["pair"]) == ["abs", "glass"]
    assert changed[0][1]["static_friction"] == pytest.approx(changed[0][0]["static_friction"] + 0.1)
    if spec == "model_rft":
        mu = [RunConfig.model_validate(c).rft_medium().friction for c in (before, after)]
        assert mu[1] == pytest.approx(mu[0] + 0.1) and mu[0] == changed[0][0]["static_friction"]


def test_over_the_labs_steady_window_a_model_is_measured_as_over_its_own_and_moves_with_late_stamps():
    """On the RFT: a run observed over the window the criterion chose on it gives the same
    figures; a free observation's task is as before (no window in its cache key). A mocap
    latency beyond the model file's delays the marker stamps: the criterion, reading them,
    slides its window by as much, and so does the lab's window held for that model; the
    steady velocity is blind to it either way."""
    model = Model.from_spec(load_model_spec("model_rft"))
    p = Predictor()
    conds = [{"screw": "P6", "rpm": 75.0, "gravity": "earth"}]
    assert "steady_window_s" not in model.task(conds[0], 0)
    free = p.predict(model, conds)
    row = free.rows[0][0]
    windows = [(row["steady_start_s"], row["steady_end_s"])]
    held = p.predict(model, conds, windows=windows)
    assert held.mean == pytest.approx(free.mean, rel=1e-9)
    late = model.with_effects({"mocap_latency": {"extra_latency_s": 0.15}})
    assert late.task(conds[0], 0, window=windows[0])["steady_window_s"] == pytest.approx(
        [windows[0][0] + 0.15, windows[0][1] + 0.15])
    late_free, late_held = p.predict(late, conds), p.predict(late, conds, windows=windows)
    assert late_free.rows[0][0]["steady_start_s"] == pytest.approx(row["steady_start_s"] + 0.15, abs=0.01)
    assert late_held.mean == pytest.approx(late_free.mean, rel=2e-3)
    assert late_held.mean[0, 0] == pytest.approx(free.mean[0, 0], rel=1e-3)


class Cable(Effect):
    """A test plug-in."""

    name = "cable"
    acts_on = "craft forces"
    parameters = (Parameter("force_n", "N", 0.0, 0.0, 1.0, 0.1),)


def test_a_user_effect_registers_by_module_path_without_touching_the_package():
    reg = Registry(entry_point_plugins=False)
    assert "bulldozing" not in reg
    reg.load("test.effect_plugins:Bulldozing")
    assert reg["bulldozing"].acts_on == "craft forces"
    reg.add(Cable)
    with pytest.raises(ConfigError, match="must be 'package.module:Class'"):
        reg.load("no_colon")
    with pytest.raises(ConfigError, match="not a subclass"):
        reg.add(dict)


def test_pooled_scatter_recovers_the_trial_noise():
    rng = np.random.default_rng(3)
    rows = []
    for s in ("P4", "P6", "P8"):
        for rpm in (30, 60, 90, 120):
            v = 0.4e-3 * rpm * {"P4": 1.0, "P6": 1.5, "P8": 2.0}[s]
            rows += [dict(screw=s, rpm=rpm, gravity="earth", velocity_m_s=v * (1 + 0.05 * rng.normal()))
                     for _ in range(4)]
    m = MeasurementSet.from_trials(rows, ("velocity_m_s",))
    assert len(m) == 12 and (m.n == 4).all()
    rel = m.pooled_std()[:, 0] / m.mean[:, 0]
    assert rel == pytest.approx(0.05, rel=0.3)  # 36 degrees of freedom: within 30 %


# the parts of shared/reference/paper_reference.yaml the loader reads (the paper's figures)
PAPER = {"earth_results": {"experiment_velocity_slope_mm_s_per_rpm": {"P4": 0.386, "P6": 0.656, "P8": 0.855},
                           "largest_standard_error_mm_s": 1.9},
         "protocol": {"rpm_setpoints": [30, 45, 60, 75, 90, 105, 120], "trials_per_point": 10,
                      "rpm_range": {"P4": [45, 120], "P6": [30, 120], "P8": [30, 120]}}}


def test_a_dem_model_with_one_seed_counts_its_run_as_one_more_trial():
    # one DEM run is one bed's realisation: its prediction is as uncertain as one trial
    from screw_vehicle_sim.diagnosis.model import Prediction
    from screw_vehicle_sim.diagnosis.compare import Comparison

    rows = [dict(screw="P6", rpm=rpm, gravity="earth", velocity_m_s=v) for rpm, vs in
            ((60.0, (0.050, 0.056, 0.062)), (90.0, (0.080, 0.090, 0.094))) for v in vs]
    meas = MeasurementSet.from_trials(rows, ("velocity_m_s",))
    pred = Prediction(meas.conditions, meas.outputs, meas.mean * 0.9, np.zeros_like(meas.mean), [[], []])
    dem, rft = Model.from_spec(load_model_spec("model_dem")), Model.from_spec(load_model_spec("model_rft"))
    assert dem.stochastic and not rft.stochastic
    s_trial, sem = meas.pooled_std(), meas.sem()
    assert Comparison(dem, meas, pred).sigma == pytest.approx(np.sqrt(sem ** 2 + s_trial ** 2))
    assert Comparison(rft, meas, pred).sigma == pytest.approx(sem)  # deterministic: the measurement's alone
    seeded = Model(dem.spec.model_copy(update={"seeds": 3}), dem.registry)
    assert Comparison(seeded, meas, pred).sigma == pytest.approx(sem)  # seeds give their own spread (0 here)


def test_a_fit_through_beds_shared_by_every_condition_reports_their_common_error():
    """Predictions that are means over the same S = 4 beds at every condition share each bed's
    offset (a fast bed is fast everywhere). Over 4000 synthetic experiments (12 data, a known
    slope J, beds with a common offset twice their own noise), the least-squares estimate
    scatters as the sandwich with the beds' estimated correlation says (within 10 %), while
    (J^T J)^-1, which takes the errors as independent, claims less than half that variance."""
    from screw_vehicle_sim.diagnosis.compare import parameter_covariance, shared_error_correlation

    rng = np.random.default_rng(11)
    n, S, trials = 12, 4, 4000
    slope = np.linspace(0.5, 1.5, n)  # d prediction / d value
    common, own, meas = 0.10, 0.05, 0.05  # bed offset, a run's own noise, the measured mean's noise
    sigma = np.sqrt(meas ** 2 + (common ** 2 + own ** 2) / S)  # each entry's full standard error
    J = (slope / sigma)[:, None]
    theta, sandwich = [], []
    for _ in range(trials):
        beds = rng.normal(0, common, S)[:, None] + rng.normal(0, own, (S, n))  # (seeds, data)
        residual = rng.normal(0, meas, n) - beds.mean(0)  # measured - predicted at the true value
        theta.append(np.linalg.lstsq(J, residual / sigma, rcond=None)[0][0])
        sandwich.append(parameter_covariance(J, shared_error_correlation(beds, sigma))[0, 0])
    empirical = np.var(theta)
    assert np.mean(sandwich) == pytest.approx(empirical, rel=0.10)
    assert parameter_covariance(J)[0, 0] < 0.5 * empirical
    r = shared_error_correlation(np.array([[1.0, 2.0, np.nan], [3.0, 4.0, 5.0]]), np.ones(3))
    assert np.diag(r) == pytest.approx(1.0) and r[0, 1] == pytest.approx(2.0 / 2) and r[0, 2] == 0.0


def test_the_slope_of_a_noisy_model_is_the_regression_through_its_evaluations():
    """Predictions with a true slope of -1 sigma per 0.1 and run-to-run noise of 0.2 sigma (a
    chaotic bed: every value is another realisation), evaluated at 1.0 .. 1.25 as a fit does:
    the regression through all six recovers the slope within 30 % (3 standard errors); a
    finite step of 0.0125 would carry a noise of 0.2 sqrt(2) / 0.0125 = 23 sigma per unit,
    2.3x the slope itself."""
    from screw_vehicle_sim.diagnosis.fit import regression_jacobian

    rng = np.random.default_rng(5)
    thetas = np.array([1.0, 1.05, 1.1, 1.18, 1.22, 1.25])
    sigma = np.full((6, 2), 0.01)
    used = np.ones((6, 2), bool)
    used[0, 1] = False
    evaluated = []
    for t in thetas:
        mean = 0.05 - 10.0 * sigma * (t - 1.0) + rng.normal(0.0, 0.2, (6, 2)) * sigma
        evaluated.append((np.array([t]), mean))
    evaluated[2][1][3, 0] = np.nan  # a lost steady state at one value: that entry regresses on the rest
    fallback = np.full((used.sum(), 1), 99.0)
    J = regression_jacobian(evaluated, np.array([1.22]), sigma, used, fallback)
    assert J[:, 0] == pytest.approx(np.full(used.sum(), -10.0), rel=0.3)
    assert regression_jacobian(evaluated[:2], np.array([1.0]), sigma, used, fallback)[0, 0] == 99.0  # too few


def test_the_papers_experiments_load_as_a_measurement_set():
    m = MeasurementSet.from_paper(PAPER)
    assert len(m) == 6 + 7 + 7
    p4 = [c for c in m.conditions if c["screw"] == "P4"]
    assert min(c["rpm"] for c in p4) == 45  # P4 could not start at 30 rpm
    i = m.conditions.index({"screw": "P8", "rpm": 120.0, "gravity": "earth"})
    assert m.mean[i, 0] == pytest.approx(0.855 * 120 * 1e-3)
    assert m.sem()[i, 0] == pytest.approx(1.9e-3)


def test_the_papers_no_sinkage_is_a_measurement_with_its_stated_tolerance():
    m = MeasurementSet.from_paper(PAPER, ("velocity_m_s", "power_w", "sinkage_m"))
    assert m.outputs == ("velocity_m_s", "sinkage_m")  # the paper gives no power
    assert np.all(m.mean[:, 1] == 0.0) and m.sem()[:, 1] == pytest.approx(np.full(len(m), 2.5e-3))
    assert "sinkage" in m.source


def test_one_screw_at_one_gravity_is_held_out_by_rpm():
    from screw_vehicle_sim.diagnosis.acceptance import holdout_variable

    p6 = MeasurementSet.from_paper(PAPER)
    p6 = p6.subset([c["screw"] == "P6" for c in p6.conditions])
    assert holdout_variable(p6) == "rpm"
    with pytest.raises(ConfigError, match="two rpm set-points"):
        holdout_variable(p6.subset([c["rpm"] == 60.0 for c in p6.conditions]))


def test_recordings_load_through_the_analysis_pipeline(node_recording):
    m = MeasurementSet.from_recordings([node_recording])
    assert m.conditions == [{"screw": "P6", "rpm": 60.0, "gravity": "earth"}]
    assert m.n.tolist() == [[1, 1]] and np.all(np.isfinite(m.mean)) and m.mean[0, 0] > 0


def test_a_prediction_stopped_by_a_failing_run_keeps_the_runs_it_finished(tmp_path):
    import copy

    model = Model.from_spec(load_model_spec("model_rft").model_copy(update={"duration_s": 0.5}))
    good = model.task(CONDITIONS[0], 0)
    bad = copy.deepcopy(good)
    bad["config"]["run"]["rpm"] = float("nan")
    with Predictor(cache_dir=tmp_path) as predictor, pytest.raises(Exception, match="rpm"):
        predictor.run_tasks([good, bad])
    again = Predictor(cache_dir=tmp_path)
    assert np.isfinite(again.run_tasks([good])[0]["screw_rpm"]) and again.runs_done == 0  # from the disk


# ----------------------------------------------------------------- twin experiments

@pytest.fixture(scope="module")
def lab(tmp_path_factory):
    spec = load_model_spec("model_rft")
    with Predictor(workers=2, cache_dir=tmp_path_factory.mktemp("model_cache")) as predictor:
        yield SimpleNamespace(spec=spec, model=Model.from_spec(spec), predictor=predictor)


@pytest.mark.parametrize("effect, parameter, value", [
    ("tether_drag", "force_n", 0.28),
    ("payload_mass", "added_mass_kg", 0.15),
    ("screw_friction", "delta_friction", 0.08),
    ("bed_packing", "resistance_scale", 1.4),
])
def test_a_hidden_effect_is_found_fitted_and_the_error_falls(lab, effect, parameter, value):
    twin = twin_experiment(lab.model, {effect: {parameter: value}}, lab.predictor)
    _assert_found(twin.steps, twin.noise_floor(lab.predictor), effect, parameter, value)


def _assert_found(steps, noise_floor, effect, parameter, value, holdout_fall=0.7):
    """The issue's criteria for a twin: the hidden effect ranks first and is accepted, the
    held-out error falls by at least ``holdout_fall`` (the issue's 70 %), chi2_red comes within
    2x of the noise floor (the truth's own), and the truth lies in the fitted value's 95 % interval."""
    first = steps[0]
    assert first.diagnosis.candidates[0].name == effect, [c.name for c in first.diagnosis.candidates[:3]]
    dec = first.decision
    assert dec.accepted, dec.reasons()
    f = dec.figures
    assert f["holdout_after"] <= (1.0 - holdout_fall) * f["holdout_before"], dec.reasons()
    assert dec.fit.comparison.chi2_red <= 2.0 * max(1.0, noise_floor)
    lo, hi = dec.fit.interval95(effect, parameter)
    assert lo <= value <= hi, (lo, dec.fit.effects, hi)


@pytest.mark.slow
def test_on_the_dem_a_hidden_gear_ratio_error_is_found_fitted_and_the_error_falls(tmp_path):
    """The twin end to end on the DEM backend (model_dem: the small soft-sphere bed), reduced
    from the shipped one (docs/diagnosis/dem_twin.md: 6 conditions, 5 trials, 4 beds, 4
    candidates, 510 runs): P6/P8 x 75/90 rpm, the lab's 10 trials a condition (the paper's
    protocol), 4 beds a prediction, and the two candidates the DEM's screening has confused
    (lower grain-screw friction and slower screws both lower the power), both fitted for real.
    Hidden: a gear ratio 1.25 times the assumed one, as the shipped twin. 75 and 90 rpm: at 60
    rpm, slowed by the ratio, 1.5 s runs on these 12 mm grains often end before a steady window
    (P6: both beds, at ratios of 1.1 and more). Some 300 runs of 12 s of one core: 30 minutes on
    two, beyond what CI's 30 minutes hold beside the rest, so opt-in: ``python -m pytest -m
    slow``. The report is written to the test's tmp_path (pytest keeps the last three).

    2026-12-17 (296 runs, 30 min on two workers; its report is docs/diagnosis/dem_twin_pytest/):
    ranked first and accepted, 1.240 (1.195 .. 1.286), held-out RMS z 4.36 -> 0.77 (an 82 %
    fall), chi2_red 19 -> 0.38 against the truth's 0.63. With 3 trials a condition (268 runs)
    the held-out error fell only 57 % (3.34 -> 1.44): with three trials the truth's own misfit
    was 1.77, a floor the right fit cannot go below; ten trials bring it to 0.63. With a ratio
    of 1.4 at 90/105 rpm (10 trials, 296 runs) screw_friction was picked (chi2_red 82.7 ->
    9.4): slowed screws of P6 at 90 rpm lost their steady window in some beds, and a lower
    friction tipped P8 at 105 rpm. With 2 beds a prediction (140 runs) the pick was right but
    each parameter value is another realisation of the beds: chi2_red stayed at 5.3 against
    the truth's 1.6, not accepted."""
    from screw_vehicle_sim.diagnosis.report import write_report
    from screw_vehicle_sim.studies.twins_report import dem_twin

    conditions = [{"screw": s, "rpm": r, "gravity": "earth"} for s in ("P6", "P8") for r in (75.0, 90.0)]
    hidden = {"gear_ratio_error": {"ratio_scale": 1.25}}
    with Predictor(workers=2) as predictor:
        steps, noise_floor, spec, row = dem_twin(predictor, 1.5, trials=10, seeds=4, conditions=conditions,
                                                 hidden=hidden, candidates=["screw_friction", "gear_ratio_error"])
    write_report(steps, tmp_path / "report", spec, title="Twin on the DEM: hidden gear_ratio_error (pytest)")
    print("\n" + row + f"\nreport: {tmp_path / 'report'}")
    _assert_found(steps, noise_floor, "gear_ratio_error", "ratio_scale", 1.25)


def test_an_existing_effect_at_a_wrong_value_is_recalibrated(lab):
    from screw_vehicle_sim.diagnosis.fit import fit

    truth = lab.model.with_effects({"payload_mass": {"added_mass_kg": 0.15}})
    meas = twin_measurements(truth, CONDITIONS, lab.predictor, trials=3, seed=1)
    wrong = lab.model.with_effects({"payload_mass": {"added_mass_kg": 0.05}})
    before = compare(wrong, meas, lab.predictor, n_params=1)
    f = fit(before, lab.predictor, ["payload_mass"])
    lo, hi = f.interval95("payload_mass", "added_mass_kg")
    assert lo <= 0.15 <= hi and hi - lo < 0.02
    assert f.comparison.chi2 < 0.1 * before.chi2 and f.comparison.n_params == 1  # refitted, not a new one


def test_null_twin_accepts_nothing(lab):
    steps = twin_experiment(lab.model, {}, lab.predictor).steps
    assert all(s.decision is None or not s.decision.accepted for s in steps)
    assert "none of the candidates" in steps[0].diagnosis.verdict


def test_a_confounded_pair_is_flagged_with_the_condition_that_tells_them_apart(lab):
    # a gearbox ratio 4 % above the catalogue's and a lower grain drag both slow the craft and
    # cut its power alike on this grid (fingerprint cos -0.95): their fits end within the pair
    # limit (9 x the better fit's chi2_red) of each other, so the pair is flagged and neither
    # accepted (docs/diagnosis.md). Observed with the criterion's own window on each run, noise
    # draw 7 once put them 11.9 apart (within the limit only through the dispersion); over the
    # lab's windows 3.2. (At 8 % the misfit is 2000: the 5 % of it the two fingerprints do not
    # share tells them apart.)
    steps = twin_experiment(lab.model, {"gear_ratio_error": {"ratio_scale": 1.04}}, lab.predictor, seed=7).steps
    d = steps[0].diagnosis
    pairs = [set(e["pair"]) for e in d.confounded]
    assert {"gear_ratio_error", "grain_shape"} in pairs, d.confounded
    assert not steps[0].decision.accepted  # no confident pick between them
    entry = d.confounded[pairs.index({"gear_ratio_error", "grain_shape"})]
    assert entry["suggest"] is not None and entry["suggest"] not in CONDITIONS
    assert entry["separation_sigma"] >= 1.0 and entry["trials_for_3_sigma"] <= 30  # a day's trials


def test_an_out_of_library_effect_is_not_explained_until_its_plug_in_is_registered(lab, tmp_path):
    user_spec = lab.spec.model_copy(update={"plugins": ["test.effect_plugins:Bulldozing"]})
    user = Model.from_spec(user_spec)
    hidden = {"bulldozing": {"drag_coefficient": 60.0}}
    before = twin_experiment(lab.model, hidden, lab.predictor, truth_of=user).steps
    assert all(s.decision is None or not s.decision.accepted for s in before), before[0].decision.reasons()
    assert "none of the candidates" in before[0].diagnosis.verdict
    assert any("velocity_m_s" in line for line in before[0].diagnosis.structure)
    after = twin_experiment(user, hidden, lab.predictor).steps  # the same trials (the same draw)
    dec = after[0].decision
    assert after[0].diagnosis.candidates[0].name == "bulldozing" and dec.accepted, dec.reasons()
    assert dec.fit.comparison.chi2 < 0.2 * after[0].comparison.chi2
    # through time within the runs: the drag grows as the craft speeds up, so the model's
    # velocity runs ahead of the measured one from the start of the steady part on
    label, t, z = max(before[0].comparison.time_residuals(), key=lambda r: -np.mean(r[2]))
    assert t[-1] - t[0] > 0.5 and np.mean(z[t > 0.6]) < -2.0, (label, z)
    report = write_report(after, tmp_path / "report", user_spec).read_text()
    assert "Decision on **bulldozing**: ACCEPTED" in report and "time_residuals.png" in report
    assert (tmp_path / "report" / "error.png").stat().st_size > 0
    assert (tmp_path / "report" / "residuals.png").stat().st_size > 0
    assert math.isfinite(dec.fit.effects["bulldozing"]["drag_coefficient"])


def test_a_slope_pulls_the_craft_back_as_a_force_of_its_weight_component_does():
    # on a bed tilted by a, gravity's component m g sin a along the bed acts at the centre of
    # mass; that force applied on a level bed (craft.coupling.ExternalLoad) must leave the craft
    # at the same steady velocity (the normal load differs by cos a, 4e-5 at 0.5 deg)
    from screw_vehicle_sim.sim.runs import RunConfig, run

    model = Model.from_spec(load_model_spec("model_rft"))
    cond = {"screw": "P6", "rpm": 75.0, "gravity": "earth"}
    level = RunConfig.model_validate(model.task(cond, 0)["config"]).with_overrides(duration_s=1.5)
    sloped = level.with_overrides(slope_deg=0.5)

    def pull(craft):
        q = np.zeros(6 + len(craft.inertia.rotors))
        q[0] = -craft.inertia.mass_kg * 9.81 * math.sin(math.radians(0.5))
        return lambda state, inertia: q

    v_level = run(level, progress=False).summary["steady_velocity_m_s"]
    v_slope = run(sloped, progress=False).summary["steady_velocity_m_s"]
    v_pull = run(level, progress=False, external_load=pull).summary["steady_velocity_m_s"]
    assert v_slope < 0.97 * v_level
    assert v_slope == pytest.approx(v_pull, rel=0.01)
