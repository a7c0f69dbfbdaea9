"""``screw-vehicle-sim model VERB MODEL --measurements SOURCE``: the model-versus-measurement
workflow from the command line (``python -m screw_vehicle_sim.diagnosis`` is the same).

    compare   run the model at every measured condition: misfit, where it fails, residual plot
    diagnose  rank the candidate effects by how much of the misfit each explains
    add EFF   fit effect EFF into the model, accept it or not (held-out, BIC/AIC, LR test)
    report    the loop (compare, diagnose, add the best while one is accepted) and its report
    effects   list the effects the registry holds (built-ins and plug-ins)

MODEL: a model file (``diagnosis.model.ModelSpec``; a name in config/ or a path). SOURCE: a
trial table (.csv), ``paper`` (the paper's experiments, paper_reference.yaml), or recordings
(.mcap files / rosbag2 folders). Everything goes to ``--out``: report.md, figures, summary.json
and the final model.yaml (the input model with the accepted effects, ready to run again).
``--fit-screws P6``: compare, diagnose, add and report use only those screws' conditions; the
others' are judged (report: the first and the final model compared there, never fitted on).
"""
from __future__ import annotations

import argparse
import json
import logging
import sys
from pathlib import Path

from ..errors import ConfigError, ScrewSimError
from .measurements import MeasurementSet
from .model import Model, Predictor, load_model_spec
from .report import final_model, plot_residuals, write_report
from .acceptance import add_effect
from .compare import compare
from .loop import improve
from .screening import FEASIBLE_LAB, FeasibleSet, diagnose

log = logging.getLogger(__name__)


def load_measurements(sources: list[str], outputs: list[str]) -> MeasurementSet:
    if sources == ["paper"]:
        from ..analysis.pipeline import load_paper_reference

        ref = load_paper_reference()
        if ref is None:
            raise ConfigError("measurements: paper_reference.yaml not found (shared/reference/ above the "
                              "working folder)")
        return MeasurementSet.from_paper(ref, tuple(outputs))
    if len(sources) == 1 and sources[0].endswith(".csv"):
        return MeasurementSet.from_csv(sources[0], tuple(outputs))
    missing = [s for s in sources if not Path(s).exists()]
    if missing:
        raise ConfigError(f"measurements: not found: {', '.join(missing)}")
    return MeasurementSet.from_recordings(sources, tuple(outputs))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="screw-vehicle-sim model", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("verb", choices=["compare", "diagnose", "add", "report", "effects"])
    ap.add_argument("model", help="model file (name in config/ or path)")
    ap.add_argument("effect", nargs="?", help="the effect to add (verb add)")
    ap.add_argument("--measurements", nargs="+", default=[], help="trial table .csv, 'paper', or recordings")
    ap.add_argument("--outputs", nargs="+", default=["velocity_m_s", "power_w"],
                    help="measured outputs to compare (velocity_m_s, power_w, screw_rpm, sinkage_m; "
                         "paper: velocity_m_s, sinkage_m)")
    ap.add_argument("--fit-screws", nargs="+", choices=("P4", "P6", "P8"),
                    help="fit on these screws' conditions only; the others are judged (report)")
    ap.add_argument("--out", default="model_out", help="output folder (default: model_out)")
    ap.add_argument("--workers", type=int, default=1, help="processes running the model (default 1)")
    ap.add_argument("--cache", help="folder caching the model's runs (by content hash)")
    ap.add_argument("--max-effects", type=int, default=3, help="report: effects to add at most (default 3)")
    ap.add_argument("--top", type=int, default=3, help="candidates fitted for real per round (default 3)")
    ap.add_argument("--refit-existing", action="store_true",
                    help="add/report: fit the model's effects again with the new one")
    ap.add_argument("--lab-rpm", nargs=2, type=float, default=[30.0, 120.0], metavar=("LO", "HI"),
                    help="rpm set-points the lab can run, for suggested measurements (default 30 120; P4 from 45)")
    ap.add_argument("--lab-gravity", nargs="+", default=["earth"], help="gravities the lab has (default earth)")
    ap.add_argument("--max-trials", type=int, default=10, help="trials the lab can run at one condition (default 10)")
    ap.add_argument("--quiet", action="store_true")
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.WARNING if args.quiet else logging.INFO,
                        format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    try:
        return _run(args)
    except ScrewSimError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2


def feasible_set(args) -> FeasibleSet:
    """The lab's feasible conditions from the flags (``screening.FeasibleSet``)."""
    from ..dem.params import GRAVITY_PRESETS_M_S2

    lo, hi = args.lab_rpm
    if not 0.0 < lo <= hi <= 300.0:
        raise ConfigError(f"--lab-rpm: need 0 < LO <= HI <= 300 rpm (got {lo:g} {hi:g})")
    bad = [g for g in args.lab_gravity if g not in GRAVITY_PRESETS_M_S2]
    if bad:
        raise ConfigError(f"--lab-gravity: {bad[0]!r} is not one of {sorted(GRAVITY_PRESETS_M_S2)}")
    if args.max_trials < 1:
        raise ConfigError(f"--max-trials: at least 1 (got {args.max_trials})")
    ranges = tuple((s, max(lo, s_lo), hi) for s, s_lo, _ in FEASIBLE_LAB.rpm_range if max(lo, s_lo) <= hi)
    return FeasibleSet(rpm_range=ranges, gravities=tuple(args.lab_gravity), max_trials=args.max_trials)


def _run(args) -> int:
    spec = load_model_spec(args.model)
    feasible = feasible_set(args)
    model = Model.from_spec(spec)
    if args.verb == "effects":
        for row in model.registry.table():
            print(f"{row['name']:22s} {row['acts_on']:13s} {','.join(row['backends']):8s} "
                  f"{'; '.join(row['parameters'])}\n    {row['meaning']}")
        return 0
    if not args.measurements:
        raise ConfigError("--measurements: give a trial table (.csv), 'paper' or recordings")
    meas = load_measurements(args.measurements, args.outputs)
    judged = None
    if args.fit_screws:
        on = [c["screw"] in args.fit_screws for c in meas.conditions]
        if not any(on):
            raise ConfigError(f"--fit-screws: the measurements have no condition of {' '.join(args.fit_screws)}")
        meas, judged = meas.subset(on), (meas.subset([not k for k in on]) if not all(on) else None)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    with Predictor(workers=args.workers, cache_dir=args.cache) as predictor:
        if args.verb == "report":
            steps = improve(model, meas, predictor, max_effects=args.max_effects, top=args.top,
                            refit_existing=args.refit_existing, feasible=feasible)
            held = None if judged is None else (compare(model, judged, predictor),
                                                compare(final_model(steps), judged, predictor))
            path = write_report(steps, out, spec, judged=held)
            print(path.read_text())
            return 0
        comparison = compare(model, meas, predictor)
        if args.verb == "compare":
            plot_residuals(comparison, comparison, out / "residuals.png")
            (out / "compare.json").write_text(json.dumps(comparison.summary() | {"failures": comparison.failures()},
                                                         indent=2, default=float))
            print(json.dumps(comparison.summary(), indent=2, default=float))
            print("\n".join(comparison.failures()) or "no failure beyond noise")
            return 0
        if args.verb == "diagnose":
            d = diagnose(comparison, predictor, top=args.top, feasible=feasible)
            rows = [dict(effect=c.name, acts_on=c.acts_on, screening_delta_chi2=c.screening_delta_chi2,
                         fitted_delta_chi2=c.delta_chi2 if c.fit else None,
                         values=c.fit.effects if c.fit else c.screening_values) for c in d.candidates]
            (out / "diagnosis.json").write_text(json.dumps(dict(verdict=d.verdict, ranking=rows, confounded=d.confounded,
                                                                warnings=d.warnings, structure=d.structure),
                                                           indent=2, default=str))
            print(d.verdict)
            for r in rows:
                print(f"  {r['effect']:22s} screening {r['screening_delta_chi2']:9.1f}  fitted "
                      f"{'' if r['fitted_delta_chi2'] is None else round(r['fitted_delta_chi2'], 1)}")
            for e in d.confounded:
                print(f"indistinguishable: {e['pair'][0]} and {e['pair'][1]}; measure {e.get('suggest')} "
                      f"({e.get('trials_for_3_sigma')} trials there for 3 sigma)")
            print("\n".join(d.warnings))
            return 0
        if not args.effect:
            raise ConfigError("add: name the effect to add (see: model effects)")
        dec = add_effect(comparison, args.effect, predictor, refit_existing=args.refit_existing)
        (out / "decision.json").write_text(json.dumps(dict(effect=dec.effect, accepted=dec.accepted,
                                                           status=dec.status, criteria=dec.criteria, figures=dec.figures,
                                                           values=dec.fit.effects, stderr=dec.fit.stderr,
                                                           interval95={f"{n}.{p}": dec.fit.interval95(n, p)
                                                                       for n, p in dec.fit.names}),
                                                      indent=2, default=float))
        print(f"{dec.effect}: {dec.verdict} ({dec.reasons()})")
        return 0


if __name__ == "__main__":
    sys.exit(main())
