"""A campaign: many trials across screw, rpm and gravity, summarised as the paper does.

- Conditions: trials grouped by (screw, gravity, nominal rpm); mean and standard error of the
  mean (SEM, NaN for a single trial) of velocity, travel ratio and power.
- Earth fits per screw (paper Figs. 3-5): velocity vs rpm and actual vs no-slip velocity, with
  slope, intercept, R^2 and their standard errors, over all trials of the screw.
- Gravity scaling (Fig. 7): for each reduced-gravity condition (q = g / 9.81 at rpm w'), the
  prediction from the same screw on Earth at w' / sqrt(q): V' = sqrt(q) V from the Earth
  velocity fit, P' = q^1.5 P interpolated between Earth conditions; percent of prediction.
- Output (``write_outputs``): trials.csv (one row per trial, every derived figure),
  conditions.csv, summary.json, summary.md, velocity_vs_rpm.png, actual_vs_no_slip.png,
  gravity_scaling.png, the paper's figures beside ours where ``paper_reference.yaml`` is found.
"""
from __future__ import annotations

import csv
import json
import math
from collections import defaultdict
from pathlib import Path

import numpy as np

from ..dem.params import GRAVITY_PRESETS_M_S2
from .scaling import LineFit, fit_line, predicted_power_w, predicted_velocity

EARTH = GRAVITY_PRESETS_M_S2["earth"]


def _mean_sem(values) -> tuple[float, float]:
    v = np.asarray([x for x in values if x is not None and math.isfinite(x)], float)
    if v.size == 0:
        return math.nan, math.nan
    return float(v.mean()), float(v.std(ddof=1) / math.sqrt(v.size)) if v.size > 1 else math.nan


def gravity_name(g: float) -> str:
    for name, value in GRAVITY_PRESETS_M_S2.items():
        if abs(g - value) < 1e-6:
            return name
    return f"{g:g}"


def conditions(rows: list[dict]) -> list[dict]:
    """One row per (screw, gravity, nominal rpm) with means and SEMs."""
    groups: dict[tuple, list[dict]] = defaultdict(list)
    for r in rows:
        groups[(r["screw"], round(r["gravity_m_s2"], 6), round(r["rpm_setpoint"], 3))].append(r)
    out = []
    for (screw, g, rpm), rs in sorted(groups.items()):
        c = dict(screw=screw, gravity_m_s2=g, gravity=gravity_name(g), rpm_setpoint=rpm, trials=len(rs),
                 steady_trials=sum(bool(r["steady_reached"]) for r in rs))
        for key in ("velocity_m_s", "no_slip_velocity_m_s", "travel_ratio", "power_w", "screw_rpm"):
            c[key], c[key.replace("_m_s", "") + "_sem" + ("_m_s" if key.endswith("_m_s") else "")] = \
                _mean_sem(r[key] for r in rs)
        out.append(c)
    return out


def _fit_dict(f: LineFit) -> dict:
    return dict(slope=f.slope, intercept=f.intercept, r_squared=f.r_squared, slope_se=f.slope_se,
                intercept_se=f.intercept_se, n=f.n)


def earth_fits(rows: list[dict]) -> dict[str, dict]:
    """Per screw, over its Earth trials: velocity [m/s] vs rpm, and velocity vs no-slip velocity."""
    out = {}
    for screw in sorted({r["screw"] for r in rows}):
        rs = [r for r in rows if r["screw"] == screw and abs(r["gravity_m_s2"] - EARTH) < 1e-6 and r["steady_reached"]]
        if not rs:
            continue
        v = [r["velocity_m_s"] for r in rs]
        out[screw] = dict(velocity_vs_rpm=_fit_dict(fit_line([r["rpm_setpoint"] for r in rs], v)),
                          velocity_vs_no_slip=_fit_dict(fit_line([r["no_slip_velocity_m_s"] for r in rs], v)))
    return out


def gravity_scaling(cond: list[dict], fits: dict[str, dict]) -> list[dict]:
    """Percent of the scaling-law prediction for every reduced-gravity condition."""
    out = []
    for c in cond:
        q = c["gravity_m_s2"] / EARTH
        if q >= 1.0 - 1e-9 or c["screw"] not in fits:
            continue
        f = fits[c["screw"]]["velocity_vs_rpm"]
        v_pred = predicted_velocity(LineFit(f["slope"], f["intercept"], f["r_squared"], f["n"]), c["rpm_setpoint"], q)
        earth = [e for e in cond if e["screw"] == c["screw"] and abs(e["gravity_m_s2"] - EARTH) < 1e-6]
        p_pred = predicted_power_w([e["rpm_setpoint"] for e in earth], [e["power_w"] for e in earth],
                                   c["rpm_setpoint"], q)
        out.append(dict(screw=c["screw"], gravity=c["gravity"], q=q, rpm=c["rpm_setpoint"],
                        earth_rpm=c["rpm_setpoint"] / math.sqrt(q),
                        velocity_m_s=c["velocity_m_s"], predicted_velocity_m_s=v_pred,
                        velocity_percent=100.0 * c["velocity_m_s"] / v_pred if v_pred else math.nan,
                        power_w=c["power_w"], predicted_power_w=p_pred,
                        power_percent=100.0 * c["power_w"] / p_pred if p_pred else math.nan))
    return out


def _verdict(lo: float, hi: float, tolerance: float) -> str:
    return ("within" if -tolerance <= lo and hi <= tolerance
            else "differs" if lo > tolerance or hi < -tolerance else "unresolved")


def median_interval(values, confidence: float = 0.95) -> tuple[float, float, float]:
    """(median, lo, hi): the sample median and its distribution-free ``confidence`` interval from
    order statistics, [x_(k), x_(n+1-k)] with k the largest for which P(B < k) <= (1 - confidence)
    / 2, B ~ Binomial(n, 1/2) (the sign test's interval: it holds whatever the distribution, so
    one run far from the rest moves it by one rank, not by its distance). The interval covers at
    least ``confidence``; with too few values for that (n < 6 at 95 %) it is (nan, nan)."""
    from scipy import stats

    x = np.sort(np.asarray([v for v in values if v is not None and math.isfinite(v)], float))
    n = x.size
    if n == 0:
        return math.nan, math.nan, math.nan
    k = int(stats.binom.ppf((1 - confidence) / 2, n, 0.5))  # smallest k with P(B <= k) >= alpha/2
    if stats.binom.cdf(k, n, 0.5) > (1 - confidence) / 2:
        k -= 1  # now P(B <= k) <= alpha / 2: the interval is x_(k+1) .. x_(n-k) (one-based)
    median = float(np.median(x))
    if k < 0:
        return median, math.nan, math.nan
    return median, float(x[k]), float(x[n - 1 - k])


def count_effects(flags: dict[float, dict[int, bool]], reference: float) -> list[dict]:
    """How often an event (a run tipping past some tilt, say) happens at each level against the
    reference level: per level the count and the runs, and for a non-reference level the
    two-sided p-value of Fisher's exact test on the 2 x 2 table (level/reference x event/not):
    the chance of a split at least this uneven if the level did not change the event's rate."""
    from scipy import stats

    ref = list(flags[reference].values())
    out = []
    for level in sorted(flags):
        own = list(flags[level].values())
        row = dict(level=level, events=int(sum(own)), runs=len(own), reference=level == reference)
        if level != reference and own and ref:
            table = [[sum(own), len(own) - sum(own)], [sum(ref), len(ref) - sum(ref)]]
            row["p_value"] = float(stats.fisher_exact(table).pvalue)
        out.append(row)
    return out


def level_effects(values: dict[float, dict[int, float]], reference: float, tolerance: float = 0.02,
                  confidence: float = 0.95) -> list[dict]:
    """How far one setting (bed width, coupling interval: a *level*) moves a figure that repeated
    trials measure: ``values[level][seed]``, one trial per bed seed. Per level: trials, mean and
    SEM; against the ``reference`` level: the difference as a fraction of the reference mean,
    its standard error and its ``confidence`` interval (Student t), and a verdict against
    ``tolerance`` (a fraction):

    - ``paired`` when the two levels share at least three seeds: the mean over the shared beds
      of (level - reference), so the scatter of the beds themselves cancels as far as the runs
      stay alike (``pair_correlation``: a chaotic bed decorrelates them, and the pairing then
      gains nothing);
      otherwise the two means (Welch's degrees of freedom);
    - ``within`` (the interval lies inside +-tolerance), ``differs`` (it lies wholly outside),
      else ``unresolved``, with ``beds_needed`` where the difference itself is inside: the
      trials a level that would narrow the interval to the distance from it to the tolerance;
    - paired, also the median of the beds' differences and its distribution-free interval
      (``median_difference``; ``median_interval``, from the function of that name), which one
      bed whose run went its own way (a craft rearing up on one bed only) cannot carry as it
      carries the mean.

    Non-finite trials (no steady state) are left out and counted in ``missing``."""
    from scipy import stats

    def finite(d):
        return {s: float(v) for s, v in d.items() if v is not None and math.isfinite(v)}

    ref = finite(values[reference])
    ref_mean, ref_sem = _mean_sem(ref.values())
    out = []
    for level in sorted(values):
        own = finite(values[level])
        mean, sem = _mean_sem(own.values())
        row = dict(level=level, trials=len(own), missing=len(values[level]) - len(own), mean=mean, sem=sem,
                   reference=level == reference)
        out.append(row)
        if level == reference or not own or not ref or not ref_mean:
            continue
        shared = sorted(set(own) & set(ref))
        r_pairs = math.nan
        if len(shared) >= 3:
            a, b = np.array([own[s] for s in shared]), np.array([ref[s] for s in shared])
            d = (a - b) / ref_mean
            n = len(d)
            diff, se, dof = float(d.mean()), float(d.std(ddof=1) / math.sqrt(n)), n - 1
            if a.std() > 0 and b.std() > 0:
                r_pairs = float(np.corrcoef(a, b)[0, 1])
            median, m_lo, m_hi = median_interval(d, confidence)
            row.update(median_difference=median, median_interval=(m_lo, m_hi))
        elif len(own) > 1 and len(ref) > 1:
            n = min(len(own), len(ref))
            diff, se = (mean - ref_mean) / ref_mean, math.hypot(sem, ref_sem) / abs(ref_mean)
            va, vb = sem ** 2, ref_sem ** 2  # Welch-Satterthwaite
            dof = (va + vb) ** 2 / (va ** 2 / (len(own) - 1) + vb ** 2 / (len(ref) - 1)) if va + vb > 0 else n - 1
        else:
            continue
        half = float(stats.t.ppf(0.5 + confidence / 2, max(dof, 1)) * se)
        lo, hi = diff - half, diff + half
        verdict = _verdict(lo, hi, tolerance)
        needed = math.nan
        if verdict == "unresolved" and abs(diff) < tolerance and half > 0:
            needed = math.ceil(n * (half / (tolerance - abs(diff))) ** 2)
        row.update(paired=len(shared) >= 3, shared=len(shared), pair_correlation=r_pairs, difference=diff,
                   difference_sem=se, interval=(lo, hi), verdict=verdict, beds_needed=needed)
    return out


def covariate_adjusted_effects(values: dict[float, dict[int, float]], covariate: dict[float, dict[int, float]],
                               reference: float, tolerance: float = 0.02, confidence: float = 0.95) -> list[dict]:
    """``level_effects`` split by a state the runs end in that moves the figure more than the
    level does (the craft's end pitch: nosed down it drives faster, and which attitude a run
    takes varies from bed to bed and between levels on one bed). Per non-reference level, over
    the beds both levels share (at least four): the paired differences of the figure (a fraction
    of the reference mean) regressed on those of the ``covariate``, dy = a + b dx (least squares):

    - ``adjusted_difference`` = a, with its interval (Student t, n - 2) and verdict against
      ``tolerance``: the level's effect on runs that end in the same state;
    - ``covariate_shift`` = mean dx, with its interval (t, n - 1): whether the level changes the
      state itself, and ``via_covariate`` = b mean dx, the part of the plain paired difference
      that goes through the state (a + b mean dx is that difference, exactly);
    - ``differences`` and ``covariate_differences``: the pairs (dy, dx) themselves, bed by bed.

    The state is an outcome of the run, not a setting: the adjusted difference answers the first
    question only; the plain difference stays the answer to "does the level move the figure"."""
    from scipy import stats

    half = lambda se, dof: float(stats.t.ppf(0.5 + confidence / 2, dof) * se)  # noqa: E731
    ref = values[reference]
    ref_values = [v for v in ref.values() if v is not None and math.isfinite(v)]
    ref_mean = float(np.mean(ref_values)) if ref_values else math.nan
    out = []
    for level in sorted(values):
        if level == reference:
            continue
        own, x_own, x_ref = values[level], covariate.get(level, {}), covariate.get(reference, {})
        shared = sorted(s for s in set(own) & set(ref) & set(x_own) & set(x_ref)
                        if all(math.isfinite(v) for v in (own[s], ref[s], x_own[s], x_ref[s])))
        n = len(shared)
        dy = np.array([own[s] - ref[s] for s in shared]) / ref_mean
        dx = np.array([x_own[s] - x_ref[s] for s in shared])
        if n < 4 or not math.isfinite(ref_mean) or dx.std() == 0:
            continue
        design = np.column_stack([np.ones(n), dx])
        (a, b), *_ = np.linalg.lstsq(design, dy, rcond=None)
        resid = dy - design @ (a, b)
        cov = float(resid @ resid) / (n - 2) * np.linalg.inv(design.T @ design)
        se_a = math.sqrt(cov[0, 0])
        h = half(se_a, n - 2)
        shift, shift_se = float(dx.mean()), float(dx.std(ddof=1) / math.sqrt(n))
        hs = half(shift_se, n - 1)
        out.append(dict(level=level, shared=n, slope=float(b), slope_sem=math.sqrt(cov[1, 1]),
                        residual_sd=math.sqrt(float(resid @ resid) / (n - 2)),
                        adjusted_difference=float(a), adjusted_sem=se_a, adjusted_interval=(a - h, a + h),
                        adjusted_verdict=_verdict(a - h, a + h, tolerance),
                        covariate_shift=shift, covariate_shift_interval=(shift - hs, shift + hs),
                        via_covariate=float(b) * shift, plain_difference=float(dy.mean()),
                        differences=dy.tolist(), covariate_differences=dx.tolist()))
    return out


def summarise(rows: list[dict]) -> dict:
    cond = conditions(rows)
    fits = earth_fits(rows)
    return dict(trials=len(rows), conditions=cond, earth_fits=fits, gravity_scaling=gravity_scaling(cond, fits))


def _write_csv(path: Path, rows: list[dict]) -> None:
    keys = list(dict.fromkeys(k for r in rows for k in r))
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=keys)
        w.writeheader()
        w.writerows(rows)


def read_trials_csv(path) -> list[dict]:
    """trials.csv back into rows (numbers as floats, booleans as bool)."""
    def value(v: str):
        if v in ("True", "False"):
            return v == "True"
        try:
            return float(v)
        except ValueError:
            return v

    with open(path, newline="") as f:
        return [{k: value(v) for k, v in r.items()} for r in csv.DictReader(f)]


def format_summary(summary: dict) -> str:
    lines = [f"{summary['trials']} trials in {len(summary['conditions'])} conditions", "",
             "| screw | gravity | rpm | trials | velocity [mm/s] | SEM | travel ratio | power [W] |",
             "|---|---|---|---|---|---|---|---|"]
    for c in summary["conditions"]:
        lines.append(f"| {c['screw']} | {c['gravity']} | {c['rpm_setpoint']:g} | {c['trials']} | "
                     f"{1e3 * c['velocity_m_s']:.2f} | {1e3 * c['velocity_sem_m_s']:.2f} | "
                     f"{c['travel_ratio']:.3f} | {c['power_w']:.3g} |")
    if summary["earth_fits"]:
        lines += ["", "| screw | slope [(mm/s)/rpm] | SE | intercept [mm/s] | R^2 | actual / no-slip slope | SE |",
                  "|---|---|---|---|---|---|---|"]
        for screw, f in summary["earth_fits"].items():
            a, b = f["velocity_vs_rpm"], f["velocity_vs_no_slip"]
            lines.append(f"| {screw} | {1e3 * a['slope']:.3f} | {1e3 * a['slope_se']:.3f} | {1e3 * a['intercept']:.2f} "
                         f"| {a['r_squared']:.4f} | {b['slope']:.3f} | {b['slope_se']:.3f} |")
    if summary["gravity_scaling"]:
        lines += ["", "| screw | gravity | rpm | velocity % of prediction | power % of prediction |", "|---|---|---|---|---|"]
        for s in summary["gravity_scaling"]:
            lines.append(f"| {s['screw']} | {s['gravity']} | {s['rpm']:g} | {s['velocity_percent']:.1f} | "
                         f"{s['power_percent']:.1f} |")
    return "\n".join(lines)


def write_outputs(rows: list[dict], out, paper: dict | None = None) -> dict:
    """Tables, summary and plots into ``out`` (module doc); returns the summary."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    summary = summarise(rows)
    _write_csv(out / "trials.csv", rows)
    _write_csv(out / "conditions.csv", summary["conditions"])
    (out / "summary.json").write_text(json.dumps(summary, indent=2, default=float))
    (out / "summary.md").write_text(format_summary(summary) + "\n")
    plot_campaign(rows, summary, out, paper)
    return summary


def plot_campaign(rows: list[dict], summary: dict, out: Path, paper: dict | None = None) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    earth = [c for c in summary["conditions"] if abs(c["gravity_m_s2"] - EARTH) < 1e-6]
    screws = sorted({c["screw"] for c in earth})
    exp = (paper or {}).get("earth_results", {}).get("experiment_velocity_slope_mm_s_per_rpm", {})
    fig, ax = plt.subplots(figsize=(6, 4.5))
    for k, screw in enumerate(screws):
        cs = [c for c in earth if c["screw"] == screw]
        rpm = np.array([c["rpm_setpoint"] for c in cs])
        ax.errorbar(rpm, [1e3 * c["velocity_m_s"] for c in cs], yerr=[1e3 * np.nan_to_num(c["velocity_sem_m_s"])
                    for c in cs], fmt="o", color=f"C{k}", label=f"{screw}")
        f = summary["earth_fits"].get(screw, {}).get("velocity_vs_rpm")
        if f and math.isfinite(f["slope"]):
            x = np.linspace(0, rpm.max() * 1.05, 2)
            ax.plot(x, 1e3 * (f["slope"] * x + f["intercept"]), color=f"C{k}",
                    label=f"{screw} fit {1e3 * f['slope']:.3f} (mm/s)/rpm, R^2 {f['r_squared']:.4f}")
        if screw in exp:
            x = np.linspace(0, 125, 2)
            ax.plot(x, exp[screw] * x, ls=":", color=f"C{k}", label=f"{screw} paper experiment {exp[screw]:.3f}")
    _save(plt, fig, ax, "screw speed [rpm]", "craft velocity [mm/s]", "velocity vs rpm (Earth)",
          out / "velocity_vs_rpm.png")

    fig, ax = plt.subplots(figsize=(5, 5))
    top = 0.0
    for k, screw in enumerate(screws):
        rs = [r for r in rows if r["screw"] == screw and abs(r["gravity_m_s2"] - EARTH) < 1e-6 and r["steady_reached"]]
        x = np.array([1e3 * r["no_slip_velocity_m_s"] for r in rs])
        ax.plot(x, [1e3 * r["velocity_m_s"] for r in rs], "o", color=f"C{k}", label=screw)
        top = max(top, x.max(initial=0.0))
        f = summary["earth_fits"].get(screw, {}).get("velocity_vs_no_slip")
        if f and math.isfinite(f["slope"]):
            xs = np.linspace(0, top, 2)
            ax.plot(xs, f["slope"] * xs + 1e3 * f["intercept"], color=f"C{k}", label=f"{screw} slope {f['slope']:.3f}")
    xs = np.linspace(0, max(top, 1.0), 2)
    ax.plot(xs, xs, "k--", label="no slip")
    slope_exp = (paper or {}).get("earth_results", {}).get("experiment_slip_slope_all")
    if slope_exp:
        ax.plot(xs, slope_exp * xs, "k:", label=f"paper experiment {slope_exp:.3f}")
    _save(plt, fig, ax, "no-slip velocity [mm/s]", "craft velocity [mm/s]", "actual vs no-slip velocity (Earth)",
          out / "actual_vs_no_slip.png")

    gs = summary["gravity_scaling"]
    if gs:
        fig, ax = plt.subplots(figsize=(6, 4))
        labels = [f"{s['screw']} {s['gravity']} {s['rpm']:g}" for s in gs]
        x = np.arange(len(gs))
        ax.bar(x - 0.2, [s["velocity_percent"] for s in gs], 0.4, label="velocity")
        ax.bar(x + 0.2, [s["power_percent"] for s in gs], 0.4, label="power")
        ref = (paper or {}).get("gravity_scaling", {})
        for offset, key, fill, name in ((-0.2, "velocity_percent_of_prediction", "k", "velocity"),
                                        (0.2, "power_percent_of_prediction", "none", "power")):
            pts = [(k + offset, ref[s["gravity"]][key][ref[s["gravity"]]["rpm"].index(s["rpm"])])
                   for k, s in enumerate(gs) if s["rpm"] in ref.get(s["gravity"], {}).get("rpm", [])]
            if pts:
                ax.plot(*zip(*pts), "D", color="k", mfc=fill, ls="none", label=f"paper EDEM {name}")
        ax.axhline(100.0, color="k", lw=0.8)
        ax.set_xticks(x, labels, rotation=30, fontsize=8)
        ax.set_ylabel("% of scaling-law prediction")
        ax.legend()
        fig.tight_layout()
        fig.savefig(out / "gravity_scaling.png", dpi=110)
        plt.close(fig)


def _save(plt, fig, ax, xlabel: str, ylabel: str, title: str, path: Path) -> None:
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
