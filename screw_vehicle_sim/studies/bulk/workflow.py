"""The grains calibrated on bulk tests through the model-versus-measurement workflow.

The bulk tests are the measurements (a targets file, ``MeasurementSet.from_targets``: each a
figure from the literature or a lab's bulk test with its tolerance), the contact law's and the
preparation's parameters are effects (``diagnosis.effects``: ``grain_friction``,
``grain_rolling_friction``, ``settling_friction``), and the model is a model file
(``diagnosis.model.ModelSpec``) on a DEM run configuration. ``BulkPredictor`` runs a model's
bulk tests the way the diagnosis's predictor runs the craft (cached by content, on workers or a
Dask cluster), so ``diagnosis.compare`` measures the misfit in tolerance units and
``diagnosis.fit`` fits the effects (Gauss-Newton within their bounds; standard errors from a
Jacobian at the result, on the DEM the regression through every model evaluated). A second
targets file judges the fit: compared before and after, never fitted.

A target's condition names its test and the test's settings (lengths in grain diameters
where the name gives no unit):

==============  ==================================================  =====================
test            settings (default)                                  output
==============  ==================================================  =====================
repose          grains (800), tube_diameter (10), lift_speed (0.1)  repose_angle_deg
drain           grains (7000), box (26), orifice (8)                drain_angle_deg
packing         footprint (12), depth (10)                          packing_fraction
plate           plate_mm (50), depth_mm (30), pressure_pa (1000)    plate_sinkage_m
craft_at_rest   screw (the run's), duration_s (1.0)                 sinkage_m
towed           screw (P6), rpm (60), ratio (0), load_n (3.5),      towed_thrust_n,
                duration_s (0.4)                                    towed_sinkage_m
==============  ==================================================  =====================

``packing`` prepares the run's own bed (its ``bed.settle``, settling friction included) on a
small footprint; ``craft_at_rest`` is the full run at 0 rpm on the run's bed (minutes, not
seconds: a judge, not a target to fit on); ``towed`` is one travel ratio of the loaded
towed-screw rig (``towed``: at free depth under ``load_n``), on the DEM or on an RFT model's
medium, so that the fast model can be fitted to what the DEM's screw does (the RFT medium's
effects: ``bed_packing``, ``grain_shape``). A seed moves the bed's and the heap's random fill.
"""
from __future__ import annotations

import json
import logging
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ...diagnosis.compare import Comparison, compare, condition_variables
from ...diagnosis.fit import FitResult, fit
from ...diagnosis.measurements import OUTPUTS, MeasurementSet, condition_label
from ...diagnosis.model import Model, Predictor
from ...errors import ConfigError
from .common import pyplot, save_figure

log = logging.getLogger(__name__)

# test -> (its output, its settings and their defaults)
TESTS: dict[str, tuple[str, dict]] = {
    "repose": ("repose_angle_deg", {"grains": 800, "tube_diameter": 10.0, "lift_speed": 0.1}),
    "drain": ("drain_angle_deg", {"grains": 7000, "box": 26.0, "orifice": 8.0}),
    "packing": ("packing_fraction", {"footprint": 12.0, "depth": 10.0}),
    "plate": ("plate_sinkage_m", {"plate_mm": 50.0, "depth_mm": 30.0, "pressure_pa": 1000.0}),
    "craft_at_rest": ("sinkage_m", {"screw": None, "duration_s": 1.0}),
    "towed": ("towed_thrust_n", {"screw": "P6", "rpm": 60.0, "ratio": 0.0, "load_n": 3.5, "duration_s": 0.4}),
}
# the tests that also run on an RFT model (terrain: rft); the others need a DEM bed
RFT_TESTS = ("towed",)
# outputs a test gives beside its own (a targets file may name them)
EXTRA_OUTPUTS = {"towed": ("towed_sinkage_m",)}


def settings_of(condition: dict) -> tuple[str, dict]:
    """The test a condition names and its full settings (defaults filled in); a ConfigError
    naming the test or setting that is not known."""
    name = condition.get("test")
    if name not in TESTS:
        raise ConfigError(f"condition {condition}: test must be one of {sorted(TESTS)} (got {name!r})")
    defaults = TESTS[name][1]
    unknown = set(condition) - {"test"} - set(defaults)
    if unknown:
        raise ConfigError(f"condition {condition}: test {name} has no setting(s) {sorted(unknown)}; "
                          f"it has {sorted(defaults)}")
    out = dict(defaults)
    for k, v in condition.items():
        if k == "test":
            continue
        kind = type(defaults[k]) if defaults[k] is not None else str
        try:  # as the default's type, so that 6 and 6.0 are the same test (and the same cache key)
            out[k] = kind(v)
        except (TypeError, ValueError):
            raise ConfigError(f"condition {condition}: {name}.{k} must be a {kind.__name__} (got {v!r})") from None
    return name, out


def check_targets(meas: MeasurementSet) -> None:
    """Every condition a bulk test, and every measured output the one its test gives."""
    for i, c in enumerate(meas.conditions):
        name, _ = settings_of(c)
        gives = (TESTS[name][0], *EXTRA_OUTPUTS.get(name, ()))
        for j, o in enumerate(meas.outputs):
            if meas.n[i, j] and o not in gives:
                raise ConfigError(f"targets {meas.name}: test {name} gives {', '.join(gives)}, not {o}")


def bulk_task(model: Model, condition: dict, seed: int) -> dict:
    """Everything one bulk test of ``model`` needs, as plain data (a worker's input, the cache key)."""
    name, settings = settings_of(condition)
    cfg, _ = model.configured({}, seed)
    if cfg.bed is None and name not in RFT_TESTS:
        raise ConfigError(f"model {model.spec.base}: test {name} needs a DEM bed (terrain: dem), not terrain "
                          f"{cfg.terrain!r}; on RFT: {', '.join(RFT_TESTS)}")
    return {"kind": "bulk", "test": name, "settings": settings, "seed": int(seed),
            "config": cfg.model_dump(mode="json")}


def run_bulk_task(task: dict) -> dict:
    """Run one bulk test (``bulk_task``): its output, its other figures and ``wall_s``."""
    from ...sim.runs import RunConfig
    from .common import load_grains

    t0 = time.perf_counter()
    cfg = RunConfig.model_validate(task["config"])
    s, seed = task["settings"], task["seed"]
    test = task["test"]
    if test == "towed":
        from .towed import TowedParams, towed_screw, towed_screw_rft

        params = TowedParams(screw=s["screw"], rpm=s["rpm"], travel_ratios=(s["ratio"],), duration_s=s["duration_s"],
                             vertical_load_n=s["load_n"])
        r = (towed_screw_rft(cfg, params, progress=False) if cfg.terrain == "rft" else
             towed_screw(load_grains(cfg), params, cache_dir=cfg.cache_dir, progress=False))
        (pt,) = r.points
        row = {"towed_thrust_n": pt.thrust_n, "towed_sinkage_m": pt.sinkage_m, "towed_lift_n": pt.lift_n,
               "towed_torque_n_m": pt.torque_n_m}
    elif test == "repose":
        from .repose import ReposeParams, angle_of_repose

        r = angle_of_repose(load_grains(cfg), ReposeParams(n_grains=int(s["grains"]), tube_diameter_grains=s["tube_diameter"],
                                                 lift_speed_m_s=s["lift_speed"], seed=1 + seed), progress=False)
        row = {"repose_angle_deg": r.angle_deg, "column_packing": r.column_packing, "at_rest": r.at_rest}
    elif test == "drain":
        from .drain import DrainParams, drained_angle

        r = drained_angle(load_grains(cfg), DrainParams(n_grains=int(s["grains"]), box_grains=s["box"],
                                              orifice_grains=s["orifice"], seed=1 + seed), progress=False)
        row = {"drain_angle_deg": r.angle_deg, "grains_left": r.n_left, "at_rest": r.at_rest}
    elif test == "packing":
        from .packing import bed_packing

        r = bed_packing(load_grains(cfg), "poured", s["footprint"], s["depth"], cache_dir=cfg.cache_dir, progress=False)
        row = {"packing_fraction": r.packing_fraction, "coordination_number": r.coordination_number}
    elif test == "plate":
        from .plate import PlateParams, plate_sinkage

        r = plate_sinkage(load_grains(cfg), PlateParams(plate_side_m=s["plate_mm"] * 1e-3, depth_m=s["depth_mm"] * 1e-3,
                                              pressure_pa=s["pressure_pa"]), cache_dir=cfg.cache_dir, progress=False)
        row = {"plate_sinkage_m": r.sinkage_at_pressure_m, "bekker_k": r.bekker_k, "bekker_n": r.bekker_n}
    else:  # craft_at_rest
        from .sinkage import static_sinkage

        r = static_sinkage(cfg, s["screw"], float(s["duration_s"]), progress=False)
        row = {"sinkage_m": r.sinkage_m, "below_surface_m": r.below_surface_m, "sinkage_rate_m_s": r.sinkage_rate_m_s,
               "pitch_end_deg": r.pitch_end_deg}
    row["wall_s"] = time.perf_counter() - t0
    return {k: (v.item() if isinstance(v, np.generic) else v) for k, v in row.items()}


class BulkPredictor(Predictor):
    """A ``diagnosis.model.Predictor`` whose runs are bulk tests (module doc): the same
    caching, workers and Dask client; a condition is a test and its settings."""

    run_task = staticmethod(run_bulk_task)

    def tasks(self, model: Model, conditions: list[dict], windows: list | None = None) -> list[dict]:
        return [bulk_task(model, c, s) for c in conditions for s in range(model.spec.seeds)]


@dataclass
class BulkCalibration:
    """A fit of contact and preparation effects to bulk targets, and its judgement."""

    before: Comparison
    result: FitResult
    judged_before: Comparison | None = None
    judged_after: Comparison | None = None

    @property
    def after(self) -> Comparison:
        return self.result.comparison

    def parameters(self) -> list[dict]:
        """Per fitted parameter: the value, its standard error and 95 % interval."""
        out = []
        for n, pn in self.result.names:
            lo, hi = self.result.interval95(n, pn)
            out.append(dict(effect=n, parameter=pn, value=self.result.effects[n][pn],
                            stderr=self.result.stderr[n][pn], lo95=lo, hi95=hi))
        return out


def calibrate(model: Model, targets: MeasurementSet, predictor: Predictor, effects: list[str],
              judge: MeasurementSet | None = None, max_evaluations: int = 6) -> BulkCalibration:
    """Fit ``effects`` of ``model`` to the bulk ``targets``; ``judge``: targets compared before
    and after, never fitted."""
    check_targets(targets)
    if judge is not None:
        check_targets(judge)
    before = compare(model, targets, predictor)
    log.info("bulk calibration: start %s, chi2 %.3g over %d targets", model.label(), before.chi2, before.n_data)
    result = fit(before, predictor, effects, max_evaluations=max_evaluations)
    log.info("bulk calibration: fitted %s, chi2 %.3g", result.comparison.model.label(), result.comparison.chi2)
    cal = BulkCalibration(before, result)
    if judge is not None:
        cal.judged_before = compare(model, judge, predictor)
        cal.judged_after = compare(result.comparison.model, judge, predictor)
    return cal


def fitted_materials(model: Model) -> dict:
    """The fitted model's materials and bed preparation, as a materials file and the bed's
    ``settle`` block (what a run configuration beside the base one would carry)."""
    cfg, _ = model.configured({}, 0)
    if cfg.terrain == "rft":  # the medium: an rft_file's block
        return {"rft": cfg.rft.model_dump(mode="json")}
    return {"materials": cfg.materials.model_dump(mode="json"),
            "bed_settle": cfg.bed.settle.model_dump(mode="json")}


def contact_line(model: Model) -> str:
    """The grain-grain contact and the pour of ``model`` (on RFT: its medium's coefficients), in words."""
    cfg, _ = model.configured({}, 0)
    if cfg.terrain == "rft":
        return (f"RFT medium: penetration coefficient {cfg.rft.penetration_coefficient:.4g}, drag factor "
                f"{cfg.rft.drag_factor:.4g}")
    grain = cfg.bed.particles.material
    it = cfg.materials.interaction(grain, grain)
    sf = cfg.bed.settle.settling_friction
    return (f"{grain}-{grain} sliding friction {it.static_friction:.4g}, rolling friction {it.rolling_friction:.4g}; "
            f"bed poured at {'its own contact' if sf is None else f'settling friction {sf:.4g}'}")


def _short_label(cond: dict, output: str, comp: Comparison) -> str:
    """A column's name: the output at the settings that vary over the targets."""
    varying = condition_variables(comp.measurements.conditions)
    return output + "".join(f" {k}={cond[k]}" for k in varying if k in cond)


def _entries(comp: Comparison) -> list[tuple[dict, str]]:
    """(condition, output) of each measured entry, row-major."""
    m = comp.measurements
    return [(m.conditions[i], m.outputs[j]) for i, j in zip(*np.nonzero(m.n))]


def _rows(comp: Comparison, after: Comparison | None) -> list[str]:
    lines = ["| test | output | target | tolerance | before | z | after | z |", "|---|---|---|---|---|---|---|---|"]
    m = comp.measurements
    for i, c in enumerate(m.conditions):
        for j, o in enumerate(m.outputs):
            if not m.n[i, j]:
                continue
            post = ("", "") if after is None else (f"{after.prediction.mean[i, j]:.4g}", f"{after.z[i, j]:+.2f}")
            lines.append(f"| {condition_label(c)} | {o} | {m.mean[i, j]:.4g} | {m.std[i, j]:.3g} | "
                         f"{comp.prediction.mean[i, j]:.4g} | {comp.z[i, j]:+.2f} | {post[0]} | {post[1]} |")
    return lines


def plot_calibration(cal: BulkCalibration, path: Path) -> Path:
    """Each target with its tolerance beside the start's and the fit's predictions (judged ones too)."""
    plt = pyplot()
    sets = [("fitted on", cal.before, cal.after)]
    if cal.judged_before is not None:
        sets.append(("judged on", cal.judged_before, cal.judged_after))
    entries = [(kind, b, a, i, j) for kind, b, a in sets for i, j in zip(*np.nonzero(b.measurements.n))]
    cols = min(5, len(entries))
    rows = -(-len(entries) // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(3.0 * cols, 3.4 * rows), squeeze=False)
    for ax in axes.ravel()[len(entries):]:
        ax.set_visible(False)
    for ax, (kind, b, a, i, j) in zip(axes.ravel(), entries):
        m = b.measurements
        ax.axhspan(m.mean[i, j] - m.std[i, j], m.mean[i, j] + m.std[i, j], color="0.9")
        ax.errorbar([0], [m.mean[i, j]], yerr=[m.std[i, j]], fmt="ks", capsize=4, label="target +- tolerance")
        ax.plot([1], [b.prediction.mean[i, j]], "o", color="C3", label="start")
        ax.plot([2], [a.prediction.mean[i, j]], "o", color="C0", label="fitted")
        ax.set_xticks([0, 1, 2])
        ax.set_xticklabels(["target", "start", "fitted"], fontsize=7)
        ax.set_xlim(-0.5, 2.5)
        settings = condition_label(m.conditions[i]).split(" ")
        ax.set_title(f"{kind}: {settings[0]}\n{' '.join(settings[1:])}", fontsize=7)
        ax.set_ylabel(OUTPUTS[m.outputs[j]], fontsize=7)
    axes[0][0].legend(fontsize=6)
    fig.tight_layout()
    return save_figure(fig, path.parent, path.name)


def write_calibration(cal: BulkCalibration, out_dir) -> Path:
    """``report.md``, ``calibration.png``, ``summary.json`` and the fitted model's materials
    (``fitted_materials.yaml``) to ``out_dir``."""
    import yaml

    from ...provenance import git_revision

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    plot_calibration(cal, out / "calibration.png")
    after = cal.after
    lines = ["# Bulk calibration", "",
             f"Model: `{cal.before.model.spec.base}` with {cal.before.model.label()}; fitted: "
             f"{', '.join(dict.fromkeys(n for n, _ in cal.result.names))}. Targets: **{cal.before.measurements.name}** "
             f"({cal.before.measurements.source}).", "",
             f"chi2 {cal.before.chi2:.3g} -> {after.chi2:.3g} over {after.n_data} targets "
             f"({cal.result.n_evaluations} fit steps; sigma: each target's tolerance"
             + (", with one bed's realisation, as uncertain as one determination)." if cal.before.model.stochastic
                else "; the model is deterministic)."), "",
             "| effect | parameter | value | s.e. | 95 % interval |", "|---|---|---|---|---|"]
    lines += [f"| {p['effect']} | {p['parameter']} | {p['value']:.4g} | {p['stderr']:.2g} | "
              f"{p['lo95']:.4g} .. {p['hi95']:.4g} |" for p in cal.parameters()]
    lines += ["", f"Start: {contact_line(cal.before.model)}.", "", f"Fitted: **{contact_line(after.model)}**."]
    if cal.result.at_bound:
        lines += ["", f"At a bound: {', '.join(cal.result.at_bound)}."]
    lines += ["", "## Fitted on", ""] + _rows(cal.before, after)
    lines += ["", "## Every model the fit evaluated", "",
              "(in order; on the DEM each is another realisation of the heap and the bed, so the steps "
              "between nearby values show the tests' noise)", "",
              "| " + " | ".join(f"{n}.{pn}" for n, pn in cal.result.names) + " | "
              + " | ".join(_short_label(c, o, cal.before) for c, o in _entries(cal.before)) + " |",
              "|" + "---|" * (len(cal.result.names) + len(_entries(cal.before)))]
    idx = list(zip(*np.nonzero(cal.before.measurements.n)))
    for theta, mean in cal.result.evaluated:
        lines.append("| " + " | ".join(f"{v:.4g}" for v in theta) + " | "
                     + " | ".join(f"{mean[i, j]:.4g}" for i, j in idx) + " |")
    if cal.judged_before is not None:
        lines += ["", f"## Judged on (never fitted): {cal.judged_before.measurements.name}", ""]
        lines += _rows(cal.judged_before, cal.judged_after)
    mats = fitted_materials(after.model)
    lines += ["", "![targets, start and fit](calibration.png)", "", "## Provenance", "",
              f"- git revision {git_revision()}", f"- model: `{cal.before.model.spec.model_dump_json()}`",
              f"- fitted effects: `{json.dumps(after.model.effects)}`"]
    (out / "report.md").write_text("\n".join(lines) + "\n")
    (out / "fitted_materials.yaml").write_text(yaml.safe_dump(mats, sort_keys=False))
    summary = dict(before=cal.before.summary(), after=after.summary(), parameters=cal.parameters(),
                   judged_before=None if cal.judged_before is None else cal.judged_before.summary(),
                   judged_after=None if cal.judged_after is None else cal.judged_after.summary())
    (out / "summary.json").write_text(json.dumps(summary, indent=2, default=float))
    return out / "report.md"


def summary_lines(cal: BulkCalibration) -> list[str]:
    """What ``bulk fit`` prints."""
    lines = [f"start {cal.before.model.label()}: chi2 {cal.before.chi2:.3g} ({contact_line(cal.before.model)})",
             f"fitted {cal.after.model.label()}: chi2 {cal.after.chi2:.3g} ({contact_line(cal.after.model)})"]
    for p in cal.parameters():
        lines.append(f"  {p['effect']}.{p['parameter']} = {p['value']:.4g} +- {p['stderr']:.2g} "
                     f"(95 %: {p['lo95']:.4g} .. {p['hi95']:.4g})")
    for title, b, a in (("fitted on", cal.before, cal.after), ("judged on", cal.judged_before, cal.judged_after)):
        if b is None:
            continue
        m = b.measurements
        for i, j in zip(*np.nonzero(m.n)):
            lines.append(f"  {title} {condition_label(m.conditions[i])}: {m.outputs[j]} target {m.mean[i, j]:.4g} "
                         f"+- {m.std[i, j]:.3g}, start {b.prediction.mean[i, j]:.4g}, fitted {a.prediction.mean[i, j]:.4g}")
    return lines
