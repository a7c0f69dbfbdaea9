"""The twin experiments of ``test/test_diagnosis.py`` as a table, and the full report of one
(the out-of-library effect, before and after its plug-in is registered):

    python -m screw_vehicle_sim.diagnosis.twins_report [--out docs/diagnosis] [--workers 2]

Writes ``twins.md`` (one row per twin: what was hidden, what ranked first, whether it was
accepted, the fitted value and its 95 % interval, held-out error and chi2_red before and
after) and ``bulldozing_before/``, ``bulldozing_after/`` (the reports).
"""
from __future__ import annotations

import argparse
import logging
import time
from pathlib import Path

from .model import Model, Predictor, load_model_spec
from .report import write_report
from .twin import twin_measurements
from .workflow import compare, improve

CONDITIONS = [{"screw": s, "rpm": float(r), "gravity": "earth"} for s in ("P4", "P6", "P8") for r in (45, 75, 105)]
TWINS = [  # (label, hidden effects, the model under test has the user's plug-in)
    ("tether", {"tether_drag": {"force_n": 0.28}}, False),
    ("payload", {"payload_mass": {"added_mass_kg": 0.15}}, False),
    ("friction", {"screw_friction": {"delta_friction": 0.08}}, False),
    ("packing", {"bed_packing": {"resistance_scale": 1.4}}, False),
    ("null", {}, False),
    ("confounded", {"gear_ratio_error": {"ratio_scale": 1.04}}, False),
    ("out of library", {"bulldozing": {"drag_coefficient": 60.0}}, False),
    ("out of library, plug-in registered", {"bulldozing": {"drag_coefficient": 60.0}}, True),
]
PLUGIN = "test.effect_plugins:Bulldozing"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default="docs/diagnosis")
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--cache", help="folder caching the model's runs")
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.WARNING)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    spec = load_model_spec("model_rft")
    user_spec = spec.model_copy(update={"plugins": [PLUGIN]})
    base, user = Model.from_spec(spec), Model.from_spec(user_spec)
    rows = ["| twin | hidden (truth) | ranked first | accepted | fitted value (95 % interval) | held-out RMS z "
            "before -> after | chi2_red before -> after (truth's) | runs, wall |", "|---|---|---|---|---|---|---|---|"]
    with Predictor(workers=args.workers, cache_dir=args.cache) as predictor:
        for label, hidden, with_plugin in TWINS:
            t0, runs0 = time.perf_counter(), predictor.runs_done
            truth = user.with_effects(hidden)
            meas = twin_measurements(truth, CONDITIONS, predictor, trials=3, seed=1)
            model = user if with_plugin else base
            steps = improve(model, meas, predictor, max_effects=1, top=3, final_diagnosis=False)
            d, dec = steps[0].diagnosis, steps[0].decision
            floor = compare(truth, meas, predictor).chi2_red
            fitted = held = chi = ""
            if dec is not None:
                name, par = dec.fit.names[0]
                lo, hi = dec.fit.interval95(name, par)
                fitted = f"{name}.{par} = {dec.fit.effects[name][par]:.4g} ({lo:.4g} .. {hi:.4g})"
                held = f"{dec.figures['holdout_before']:.2f} -> {dec.figures['holdout_after']:.2f}"
                chi = f"{steps[0].comparison.chi2_red:.3g} -> {dec.fit.comparison.chi2_red:.3g} ({floor:.3g})"
            first = d.candidates[0].name if d.candidates else ""
            conf = "; ".join(f"{e['pair'][0]} ~ {e['pair'][1]}, measure {e['suggest']} "
                             f"({e['separation_sigma']:.1f} sigma; {e['trials_for_3_sigma']} trials for 3)" for e in d.confounded)
            truth_txt = ", ".join(f"{n}.{p} = {v:g}" for n, vals in hidden.items() for p, v in vals.items()) or "none"
            rows.append(f"| {label} | {truth_txt} | {first} | {'yes' if dec and dec.accepted else 'no'}"
                        f"{' (indistinguishable: ' + conf + ')' if conf else ''} | {fitted} | {held} | {chi} | "
                        f"{predictor.runs_done - runs0}, {time.perf_counter() - t0:.0f} s |")
            if label.startswith("out of library"):
                write_report(steps, out / ("bulldozing_after" if with_plugin else "bulldozing_before"),
                             user_spec if with_plugin else spec, title=f"Twin: {label}")
            print(rows[-1], flush=True)
    (out / "twins.md").write_text("\n".join(rows) + "\n")
    print(f"wrote {out / 'twins.md'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
