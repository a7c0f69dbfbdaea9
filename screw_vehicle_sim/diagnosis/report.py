"""The model-versus-measurement report: one Markdown page and its figures.

- ``error.png``: chi2_red, held-out RMS of z and RMSE per output, model version by version;
- ``residuals.png``: standardised residuals of the first and the final model against every
  condition variable, per output;
- the ranking table of every round, the accepted effects with their fitted values and 95 %
  intervals, identifiability warnings (confounded pairs with the condition that would tell
  them apart, parameters at bounds, effects the data cannot see), the verdict and what
  structure remains, and the provenance (model file, git revision, seeds, measurements).
"""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import yaml

from .compare import Comparison, condition_variables
from .loop import Step
from .measurements import OUTPUTS, condition_label, gravity_m_s2


def _fmt(v: float) -> str:
    return "n/a" if v is None or (isinstance(v, float) and not math.isfinite(v)) else f"{v:.4g}"


def _versions(steps: list[Step]) -> tuple[list[Comparison], list[float]]:
    """The model versions (the first model, then one per accepted effect) and their held-out
    RMS z (NaN where no held-out check was made)."""
    accepted = [s.decision for s in steps if s.decision is not None and s.decision.accepted]
    comps = [steps[0].comparison] + [d.fit.comparison for d in accepted]
    first = steps[0].decision
    held = [first.figures["holdout_before"] if first is not None else math.nan]
    held += [d.figures["holdout_after"] for d in accepted]
    return comps, held


def final_model(steps: list[Step]):
    """The loop's final model: the first model with every accepted effect (``_versions``)."""
    return _versions(steps)[0][-1].model


def plot_error(steps: list[Step], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    comps, held = _versions(steps)
    x = np.arange(len(comps))
    outputs = comps[0].outputs
    fig, ax = plt.subplots(1, 1 + len(outputs), figsize=(4.2 * (1 + len(outputs)), 3.8))
    ax[0].plot(x, [c.chi2_red for c in comps], "o-", label="chi2_red")
    ax[0].plot(x, held, "s--", label="held-out RMS z")
    ax[0].axhline(1.0, color="k", lw=0.8, ls=":", label="noise floor")
    ax[0].set_yscale("log")
    ax[0].set_title("misfit in noise units")
    ax[0].legend(fontsize=8)
    for a, o in zip(ax[1:], outputs):
        a.bar(x, [c.rmse()[o] for c in comps], color="C1")
        a.set_title(f"RMSE of {OUTPUTS[o]}", fontsize=9)
    for a in ax:
        a.set_xticks(x)
        a.set_xticklabels([f"v{k}" for k in x])
    fig.suptitle("; ".join(f"v{k}: {c.model.label()}" for k, c in enumerate(comps)), fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_residuals(first: Comparison, final: Comparison, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    conds = first.measurements.conditions
    variables = condition_variables(conds) or ["rpm"]
    outputs = first.outputs
    fig, ax = plt.subplots(len(outputs), len(variables), figsize=(4.0 * len(variables), 3.2 * len(outputs)),
                           squeeze=False)
    for i, o in enumerate(outputs):
        for j, var in enumerate(variables):
            a = ax[i, j]
            vals = [c[var] for c in conds]
            levels = sorted(set(map(str, vals)), key=lambda v: _numeric(v, var))
            xs = np.array([levels.index(str(v)) for v in vals], float)
            for comp, label, dx, color in ((first, "before", -0.1, "C3"), (final, "after", 0.1, "C0")):
                sel = comp.used[:, i]
                a.plot(xs[sel] + dx, comp.z[sel, i], "o", color=color, label=label, alpha=0.8)
            a.axhspan(-2, 2, color="0.9")
            a.axhline(0, color="k", lw=0.6)
            a.set_xticks(range(len(levels)))
            a.set_xticklabels(levels)
            a.set_xlabel(var)
            a.set_ylabel(f"z of {o}")
            if i == 0 and j == 0:
                a.legend(fontsize=8)
    fig.suptitle("standardised residuals (measured - predicted) / sigma; grey: |z| < 2")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_time_residuals(first: Comparison, final: Comparison, path: Path) -> bool:
    """Velocity residual z(t) within the runs, every condition, first and final model;
    False (no figure) where the measurements carry no velocity traces."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = [(title, comp.time_residuals()) for title, comp in (("first model", first), ("final model", final))]
    if not any(res for _, res in panels):
        return False
    fig, ax = plt.subplots(1, 2, figsize=(10, 3.8), sharey=True)
    for a, (title, res) in zip(ax, panels):
        for label, t, z in res:
            a.plot(t, z, lw=1, label=label)
        a.axhspan(-2, 2, color="0.9")
        a.axhline(0, color="k", lw=0.6)
        a.set_title(title)
        a.set_xlabel("time within the run [s] (window centre)")
    ax[0].set_ylabel("velocity z(t) = (measured - predicted) / sigma")
    ax[1].legend(fontsize=6, ncol=2)
    fig.suptitle("local velocity residual through each run (sigma: the condition's steady-velocity s.e.)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return True


def _numeric(v: str, var: str) -> float:
    if var == "gravity":
        try:
            return gravity_m_s2(v)
        except KeyError:
            return float(v)
    try:
        return float(v)
    except ValueError:
        return hash(v) % 1000


def judged_lines(before: Comparison, after: Comparison) -> list[str]:
    """The report's section on conditions no fit used: the first and the final model there."""
    meas = before.measurements
    lines = [f"## Judged on conditions no fit used ({len(meas)}: "
             f"{', '.join(sorted({str(c.get('screw')) for c in meas.conditions}))})", "",
             "| model | chi2_red | " + " | ".join(f"RMSE {o} | bias {o}" for o in meas.outputs) + " |",
             "|---|---|" + "---|---|" * len(meas.outputs)]
    for label, c in (("first", before), ("final", after)):
        lines.append(f"| {label}: {c.model.label()} | {c.chi2_red:.3g} | "
                     + " | ".join(f"{_fmt(c.rmse()[o])} | {_fmt(c.bias()[o])}" for o in meas.outputs) + " |")
    lines += ["", "| condition | output | measured | first | final |", "|---|---|---|---|---|"]
    for i, cond in enumerate(meas.conditions):
        for j, o in enumerate(meas.outputs):
            if meas.n[i, j]:
                lines.append(f"| {condition_label(cond)} | {o} | {_fmt(meas.mean[i, j])} | "
                             f"{_fmt(before.prediction.mean[i, j])} | {_fmt(after.prediction.mean[i, j])} |")
    return lines + [""]


def write_report(steps: list[Step], out_dir, spec=None, title: str = "Model versus measurement",
                 judged: tuple[Comparison, Comparison] | None = None) -> Path:
    """Write ``report.md``, ``error.png``, ``residuals.png`` and ``summary.json`` to ``out_dir``;
    ``judged``: the first and the final model compared on conditions no fit used."""
    from ..provenance import git_revision

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    first = steps[0].comparison
    accepted = [s.decision for s in steps if s.decision is not None and s.decision.accepted]
    comps, _ = _versions(steps)
    final = comps[-1]
    plot_error(steps, out / "error.png")
    plot_residuals(first, final, out / "residuals.png")
    with_time = plot_time_residuals(first, final, out / "time_residuals.png")
    meas = first.measurements
    lines = [f"# {title}", "",
             f"Measurements: **{meas.name}** ({meas.source}); {len(meas)} conditions, outputs "
             f"{', '.join(meas.outputs)}; noise: pooled trial scatter (`diagnosis.measurements`).", "",
             "![error by model version](error.png)", "", "## Model versions", "",
             "| version | model | chi2_red | p (what remains is noise) | "
             + " | ".join(f"RMSE {o}" for o in meas.outputs) + " |",
             "|---|---|---|---|" + "---|" * len(meas.outputs)]
    for k, c in enumerate(comps):
        lines.append(f"| v{k} | {c.model.label()} | {c.chi2_red:.3g} | {c.fit_p_value():.2g} | "
                     + " | ".join(_fmt(c.rmse()[o]) for o in meas.outputs) + " |")
    lines += ["", "## Where the first model fails", ""] + [f"- {f}" for f in first.failures()] + [""]
    for k, st in enumerate(steps):
        d = st.diagnosis
        if d is None:
            continue
        lines += [f"## Round {k + 1}: {st.comparison.model.label()}", "", f"Verdict: **{d.verdict}**.", "",
                  "| rank | effect | acts on | screening delta chi2 | fitted delta chi2 | fitted value "
                  "(+- 1 s.e. where the Jacobian was taken at it) |",
                  "|---|---|---|---|---|---|"]
        for r, c in enumerate(d.candidates, 1):
            val = ""
            if c.fit is not None:
                # a standard error only from a Jacobian taken afresh at the value (``refine``): a
                # ranking fit's secant (Broyden) Jacobian gave errors 20x too small on the DEM
                val = "; ".join(f"{pn} = {c.fit.effects[n][pn]:.4g}" +
                                (f" +- {c.fit.stderr[n][pn]:.2g}" if c.fit.jacobian_final else "")
                                for n, pn in c.fit.names)
            lines.append(f"| {r} | {c.name}{'' if c.seen else ' (unseen)'} | {c.acts_on} | "
                         f"{c.screening_delta_chi2:.1f} | {'' if c.fit is None else f'{c.delta_chi2:.1f}'} | {val} |")
        lines.append("")
        for e in d.confounded:
            sug = e.get("suggest")
            lines.append(f"- **Indistinguishable**: {e['pair'][0]} and {e['pair'][1]} (fingerprint cos "
                         f"{e['cos']:+.2f}, chi2 after fit {e['chi2_after'][0]:.1f} vs {e['chi2_after'][1]:.1f}, "
                         f"within {e['chi2_gap_limit']:.1f}, {e['chi2_gap_limit'] / e['dispersion']:g} x the dispersion "
                         f"{e['dispersion']:.2f}); "
                         + (f"measure {sug} ({e['suggest_output']}): the two predict "
                            f"{e['suggest_predictions'][0]:.4g} vs {e['suggest_predictions'][1]:.4g}, "
                            f"{e['separation_sigma']:.1f} sigma apart with this many trials, 3 sigma with "
                            f"{e['trials_for_3_sigma']} trials there." if sug else "no candidate condition separates them."))
        lines += [f"- {w}" for w in d.warnings]
        if d.unseen:
            lines.append(f"- Cannot be seen in these data (no prediction moves by 1 sigma over the whole "
                         f"range): {', '.join(d.unseen)}.")
        if d.structure:
            lines += ["- What remains:"] + [f"  - {s}" for s in d.structure]
        if st.decision is not None:
            dec = st.decision
            lines += ["", f"Decision on **{dec.effect}**: {'ACCEPTED' if dec.accepted else dec.verdict} "
                          f"({dec.reasons()}; held out by {dec.holdout_variable}). Criteria: "
                      + ", ".join(f"{k} {'yes' if v else 'NO'}" for k, v in dec.criteria.items()) + "."]
        lines.append("")
    lines += ["## Accepted effects", ""]
    if accepted:
        lines += ["| effect | parameter | value | 95 % interval (profile likelihood where one parameter) | meaning |",
                  "|---|---|---|---|---|"]
        for dec in accepted:
            cls = dec.fit.comparison.model.registry[dec.effect]
            for n, pn in dec.fit.names:
                p = next(p for p in cls.parameters if p.name == pn)
                lo, hi = dec.fit.interval95(n, pn)
                lines.append(f"| {n} | {pn} [{p.unit}] | {dec.fit.effects[n][pn]:.4g} | {lo:.4g} .. {hi:.4g} | "
                             f"{cls.meaning()} |")
    else:
        lines.append("None.")
    lines += ["", "![residuals before and after](residuals.png)", ""]
    if judged is not None:
        lines += judged_lines(*judged)
    if with_time:
        lines += ["Within the runs (the steady figures above average over the steady window; a "
                  "transient or a drift shows here):", "", "![residuals through time](time_residuals.png)", ""]
    lines += ["## Provenance", "",
              f"- git revision {git_revision()}",
              f"- model: `{(spec or first.model.spec).model_dump_json()}`",
              f"- measurement source: {meas.source}"]
    (out / "report.md").write_text("\n".join(lines) + "\n")
    summary = dict(versions=[c.summary() for c in comps],
                   judged=None if judged is None else [c.summary() for c in judged],
                   decisions=[dict(effect=s.decision.effect, accepted=s.decision.accepted,
                                   figures=s.decision.figures, values=s.decision.fit.effects,
                                   stderr=s.decision.fit.stderr) for s in steps if s.decision is not None])
    (out / "summary.json").write_text(json.dumps(summary, indent=2, default=float))
    (out / "model.yaml").write_text(yaml.safe_dump(
        (spec or first.model.spec).model_dump(mode="json") | {"effects": final.model.effects}, sort_keys=False))
    return out / "report.md"
