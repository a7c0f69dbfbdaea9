"""The bulk calibration through the model-versus-measurement workflow: targets files, the
contact and preparation effects, and a fit of a bed's preparation to its packing."""
import numpy as np
import pytest

from screw_vehicle_sim.diagnosis.effects import GrainRollingFriction, Registry, SettlingFriction
from screw_vehicle_sim.diagnosis.measurements import MeasurementSet
from screw_vehicle_sim.diagnosis.model import Model, ModelSpec, load_model_spec
from screw_vehicle_sim.errors import ConfigError
from screw_vehicle_sim.studies.bulk import cli
from screw_vehicle_sim.studies.bulk.workflow import BulkPredictor, calibrate, settings_of, write_calibration

# some 350 grains, 5-10 s a bed; a smaller one leaves no interior three grains clear of the walls
SMALL_BED = {"test": "packing", "footprint": 10, "depth": 6}


def _targets(tmp_path, body: str, name="t.yaml"):
    path = tmp_path / name
    path.write_text(body)
    return path


def test_the_shipped_targets_load_as_one_determination_each_with_its_tolerance():
    t = MeasurementSet.from_targets("bulk_targets_glass_beads")
    assert t.outputs == ("repose_angle_deg", "packing_fraction")
    assert t.conditions[0]["test"] == "repose" and t.conditions[1]["test"] == "packing"
    assert t.n.tolist() == [[1, 0], [0, 1]]
    assert t.mean[0, 0] == 23.0 and t.std[1, 1] == 0.01
    assert t.sem()[0, 0] == t.std[0, 0]  # one determination: its tolerance is its standard error
    j = MeasurementSet.from_targets("bulk_judge_lab")
    assert j.outputs == ("sinkage_m",) and j.mean[0, 0] == 0.0


@pytest.mark.parametrize("entry, says", [
    ("{condition: {test: packing}, output: packing_fraction, value: 0.6}", "tolerance"),
    ("{condition: {test: packing}, output: density, value: 0.6, tolerance: 0.01}", "output"),
    ("{condition: {test: packing}, output: packing_fraction, value: 0.6, tolerance: 0}", "tolerance > 0"),
    ("{output: packing_fraction, value: 0.6, tolerance: 0.01}", "condition"),
])
def test_a_bad_target_is_refused_naming_the_entry_and_field(tmp_path, entry, says):
    path = _targets(tmp_path, f"targets:\n  - {entry}\n")
    with pytest.raises(ConfigError, match=r"targets\[0\]") as err:
        MeasurementSet.from_targets(path)
    assert says in str(err.value) and "\n" not in str(err.value)


def test_a_test_is_known_by_name_and_its_settings_checked():
    assert settings_of({"test": "repose", "grains": 300}) == ("repose", {"grains": 300, "tube_diameter": 10.0,
                                                                           "lift_speed": 0.1})
    with pytest.raises(ConfigError, match="test must be one of"):
        settings_of({"test": "shear_box"})
    with pytest.raises(ConfigError, match="no setting"):
        settings_of({"test": "packing", "grains": 300})


def test_the_contact_and_preparation_effects_move_the_grains_own_figures_and_stay_physical():
    data = {"bed": {"particles": {"material": "glass"}, "settle": {"settling_friction": 0.25}},
            "materials": {"interactions": [{"pair": ["glass", "abs"], "rolling_friction": 0.1, "static_friction": 0.2},
                                           {"pair": ["glass", "glass"], "rolling_friction": 0.1, "static_friction": 0.3}]}}
    GrainRollingFriction().configure(data, {"delta_rolling_friction": 0.05})
    SettlingFriction().configure(data, {"delta_settling_friction": -0.1})
    glass_abs, glass = data["materials"]["interactions"]
    assert glass["rolling_friction"] == pytest.approx(0.15) and glass_abs["rolling_friction"] == 0.1  # the screws' contact untouched
    assert data["bed"]["settle"]["settling_friction"] == pytest.approx(0.15)
    GrainRollingFriction().configure(data, {"delta_rolling_friction": -0.5})
    assert glass["rolling_friction"] == 0.0  # never negative
    data["bed"]["settle"]["settling_friction"] = None
    with pytest.raises(ConfigError, match="settling_friction"):
        SettlingFriction().configure(data, {"delta_settling_friction": 0.1})
    assert {"grain_friction", "grain_rolling_friction", "settling_friction"} <= set(Registry().names("dem"))
    assert not {"grain_friction", "settling_friction"} & set(Registry().names("rft"))


def test_the_bulk_predictor_packs_a_bed_poured_frictionless_denser_and_runs_a_model_once(tmp_path):
    model = Model.from_spec(ModelSpec(base="run_coarse", overrides={"bed.settle.settling_friction": 0.0}))
    loose = model.with_effects({"settling_friction": {"delta_settling_friction": 0.2}})
    with BulkPredictor(cache_dir=tmp_path / "cache") as predictor:
        dense_phi = predictor.predict(model, [SMALL_BED], ("packing_fraction",)).mean[0, 0]
        loose_phi = predictor.predict(loose, [SMALL_BED], ("packing_fraction",)).mean[0, 0]
        runs = predictor.runs_done
        again = predictor.predict(loose, [{"test": "packing", "footprint": 10.0, "depth": 6.0}], ("packing_fraction",))
        assert predictor.runs_done == runs == 2  # 10 and 10.0 grains are the same test, not run again
    assert dense_phi > loose_phi + 0.02 and 0.55 < loose_phi < dense_phi < 0.68
    assert again.mean[0, 0] == loose_phi


@pytest.mark.slow
def test_fitting_the_settling_friction_to_a_looser_target_packs_the_bed_to_it(tmp_path):
    """A twin: the target is the packing the model itself gives poured at settling friction
    0.2, the model starts at 0 (frictionless: dense, 0.65 against 0.60 on this bed). Packing
    falls as the pouring friction rises, so the fit must raise it and end within two sigma of
    the target, chi2 falling tenfold. (Above 0.2 the packing of 8 mm spheres hardly falls
    further: 0.60 at 0.2 and 0.5 alike.) Some 90 s of settling on two cores: opt-in
    (``-m slow``); the fit itself is checked on the RFT twin below in CI."""
    model = Model.from_spec(ModelSpec(base="run_coarse", overrides={"bed.settle.settling_friction": 0.0}))
    loose = model.with_effects({"settling_friction": {"delta_settling_friction": 0.2}})
    with BulkPredictor(cache_dir=tmp_path / "cache") as predictor:
        truth = predictor.predict(loose, [SMALL_BED], ("packing_fraction",)).mean[0, 0]
        dense = predictor.predict(model, [SMALL_BED], ("packing_fraction",)).mean[0, 0]
        assert dense > truth + 0.02  # the premise: a frictionless pour packs denser
        path = _targets(tmp_path, "name: twin\ntargets:\n  - {condition: {test: packing, footprint: 10, depth: 6}, "
                                  f"output: packing_fraction, value: {truth}, tolerance: 0.005}}\n")
        cal = calibrate(model, MeasurementSet.from_targets(path), predictor, ["settling_friction"], max_evaluations=4)
        runs = predictor.runs_done
        again = predictor.predict(cal.after.model, [SMALL_BED], ("packing_fraction",))
        assert predictor.runs_done == runs  # a model already evaluated is not run again
    (p,) = cal.parameters()
    assert p["value"] > 0.05  # the pour's friction raised
    assert abs(cal.after.z[0, 0]) < 2.0 and cal.after.chi2 < 0.1 * cal.before.chi2
    assert again.mean[0, 0] == cal.after.prediction.mean[0, 0]
    report = write_calibration(cal, tmp_path / "report")
    text = report.read_text()
    assert "settling_friction" in text and (tmp_path / "report" / "calibration.png").stat().st_size > 5000
    assert "settling_friction" in (tmp_path / "report" / "fitted_materials.yaml").read_text()


def test_the_fit_verb_refuses_a_missing_input_or_unknown_effect_with_status_2(capsys):
    assert cli.main(["fit", "--model", "model_bulk", "--targets", "bulk_targets_glass_beads"]) == 2
    assert "--fit" in capsys.readouterr().err
    assert cli.main(["fit", "--model", "model_bulk", "--targets", "bulk_targets_glass_beads", "--fit", "grain_glue"]) == 2
    err = capsys.readouterr().err
    assert "unknown effect 'grain_glue'" in err and err.count("\n") == 1
    assert cli.main(["fit", "--model", "model_bulk", "--targets", "bulk_targets_glass_beads", "--fit",
                     "settling_friction", "--workers", "0"]) == 2
    assert "--workers must be in [1, 64]" in capsys.readouterr().err


def test_the_shipped_start_model_is_table_1_with_the_sliding_friction_held_at_0_30():
    model = Model.from_spec(load_model_spec("model_bulk"))
    cfg, _ = model.configured({}, 0)
    glass = cfg.materials.interaction("glass", "glass")
    assert glass.static_friction == pytest.approx(0.30) and glass.rolling_friction == pytest.approx(2.5e-5)
    assert cfg.bed.settle.settling_friction == pytest.approx(0.16)
    assert np.isclose(cfg.bed.particles.mean_diameter_m, 0.008)


def test_on_rft_the_loaded_towed_screw_carries_its_load_and_loses_thrust_as_it_nears_no_slip():
    from screw_vehicle_sim.studies.bulk.towed import TowedParams, towed_screw_rft

    r = towed_screw_rft("run_rft_lab", TowedParams(travel_ratios=(0.0, 0.5, 1.0), vertical_load_n=3.5,
                                                   duration_s=0.3), progress=False)
    thrust = [p.thrust_n for p in r.points]
    assert all(abs(p.lift_n - 3.5) < 0.05 for p in r.points)  # at free depth the grains bear the load
    assert thrust[0] > thrust[1] > 0 > thrust[2]  # thrust falls with the travel ratio, through zero
    assert 0.5 < r.zero_thrust_ratio < 1.0
    assert all(0.005 < p.sinkage_m < 0.025 for p in r.points)  # sunk into the medium, not through it


def test_the_rft_medium_fitted_to_a_towed_screw_twin_recovers_its_resistance(tmp_path):
    """Targets: the towed screw on the RFT model at a resistance scale of 1.5 (thrust and
    sinkage at two travel ratios); the fit starts at 1 and must land on 1.5 (RFT is
    deterministic: nothing but the fit's own error remains)."""
    model = Model.from_spec(load_model_spec("model_rft_lab"))
    truth = model.with_effects({"bed_packing": {"resistance_scale": 1.5}})
    conds = [{"test": "towed", "ratio": r, "duration_s": 0.3} for r in (0.0, 0.8)]
    with BulkPredictor() as predictor:
        pred = predictor.predict(truth, conds, ("towed_thrust_n", "towed_sinkage_m"))
        lines = ["name: rft_twin", "targets:"]
        for c, (thrust, sink) in zip(conds, pred.mean):
            cond = "{test: towed, ratio: %g, duration_s: 0.3}" % c["ratio"]
            lines += [f"  - {{condition: {cond}, output: towed_thrust_n, value: {thrust}, tolerance: 0.05}}",
                      f"  - {{condition: {cond}, output: towed_sinkage_m, value: {sink}, tolerance: 0.001}}"]
        targets = MeasurementSet.from_targets(_targets(tmp_path, "\n".join(lines) + "\n"))
        cal = calibrate(model, targets, predictor, ["bed_packing"])
    (p,) = cal.parameters()
    assert p["value"] == pytest.approx(1.5, abs=0.03) and p["lo95"] <= 1.5 <= p["hi95"]
    assert cal.after.chi2 < 0.01 * cal.before.chi2
