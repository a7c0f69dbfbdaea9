"""The paper's reproduction: the Earth rpm sweeps and the low-gravity runs, then the report.

    python -m screw_vehicle_sim.reproduce run [--config run_coarse] [--out DIR] [CASE ...]
    python -m screw_vehicle_sim.reproduce width [--case P6:60:earth] [--widths 0.16 0.20 0.26]
    python -m screw_vehicle_sim.reproduce coupling [--case P6:60:earth] [--divisors 1 2]
    python -m screw_vehicle_sim.reproduce report [--out DIR]

A CASE is SCREW:RPM:GRAVITY (e.g. P6:60:earth, P6:30:moon); without cases, all of
``DEFAULT_CASES`` in order. Each run goes to DIR/runs/<case>/ (run.json, run.png, run.npz) and
is skipped when already there, so an interrupted campaign resumes. Low-gravity runs last
duration_s x sqrt(9.81 / g), the paper's time scaling. ``report`` fits velocity against rpm
and against the no-slip velocity per screw, sets them beside paper_reference.yaml, computes
the scaling-law percentages and writes DIR/report.md and DIR/velocity_vs_rpm.png. Where a
run's series (run.npz) are present, its steady state is found again with the current
analysis code, so a change of the criterion reaches every run.
"""
from __future__ import annotations

import argparse
import json
import logging
import math
import sys
from pathlib import Path

import numpy as np

from .analysis.pipeline import load_paper_reference
from .analysis.scaling import fit_line, gravity_ratio, predicted_power_w, predicted_velocity
from .analysis.steady import SteadyParams
from .dem.params import GRAVITY_PRESETS_M_S2
from .runs import format_summary, load_run_config, parse_gravity, run, steady_figures

log = logging.getLogger(__name__)

EARTH_RPM = {"P4": (45, 60, 90, 120), "P6": (30, 60, 90, 120), "P8": (30, 60, 90, 120)}  # P4 stalls at 30 (paper)
PAPER_GRAVITY_RPM = {"moon": (12, 30, 45), "ceres": (5, 12, 20)}
# in order of what the figures need most: the P6 sweep and one lunar point, the other screws, the rest
DEFAULT_CASES = ([f"P6:{r}:earth" for r in EARTH_RPM["P6"]] + ["P6:30:moon"]
                 + ["P8:60:earth", "P4:60:earth", "P8:120:earth", "P4:120:earth"]
                 + ["P8:30:earth", "P8:90:earth", "P4:45:earth", "P4:90:earth"]
                 + ["P6:12:moon", "P6:45:moon", "P6:12:ceres", "P6:5:ceres", "P6:20:ceres"])
DEFAULT_OUT = Path("docs") / "reproduction"


def parse_case(text: str) -> tuple[str, float, str]:
    try:
        screw, rpm, gravity = text.split(":")
        return screw, float(rpm), parse_gravity(gravity)
    except ValueError:
        raise SystemExit(f"case {text!r}: expected SCREW:RPM:GRAVITY, e.g. P6:60:earth") from None


def case_dir(out: Path, screw: str, rpm: float, gravity: str) -> Path:
    return out / "runs" / f"{screw}_{rpm:g}rpm_{gravity}"


def run_cases(config_name: str, cases: list[str], out: Path) -> None:
    base = load_run_config(config_name)
    for text in cases:
        screw, rpm, gravity = parse_case(text)
        target = case_dir(out, screw, rpm, gravity)
        if (target / "run.json").is_file():
            log.info("%s: done already (%s)", text, target)
            continue
        cfg = base.with_overrides(screw=screw, rpm=rpm, gravity=gravity)
        cfg = cfg.with_overrides(duration_s=base.run.duration_s * math.sqrt(GRAVITY_PRESETS_M_S2["earth"]
                                                                            / cfg.run.gravity_m_s2))
        result = run(cfg)
        result.save(target)
        print(format_summary(result.summary), flush=True)


def run_width_check(config_name: str, case: str, widths: list[float], out: Path) -> None:
    """The paper's bed-size check: the same run on beds of several widths (a bed is wide
    enough once the velocity stops changing with width)."""
    base = load_run_config(config_name)
    screw, rpm, gravity = parse_case(case)
    for w in widths:
        target = out / "width" / f"{screw}_{rpm:g}rpm_{gravity}_w{1e3 * w:.0f}mm"
        if (target / "run.json").is_file():
            continue
        data = base.with_overrides(screw=screw, rpm=rpm, gravity=gravity).model_dump()
        data["bed"]["width_m"] = w
        result = run(type(base).model_validate(data))
        result.save(target)
        print(format_summary(result.summary), flush=True)


def run_coupling_study(config_name: str, case: str, divisors: list[int], out: Path) -> None:
    """The same run at coupling intervals coupling_steps / k for each k: the steady velocity
    must not move with the interval beyond the runs' own scatter."""
    base = load_run_config(config_name)
    screw, rpm, gravity = parse_case(case)
    for k in divisors:
        steps = max(1, base.run.coupling_steps // k)
        target = out / "coupling" / f"{screw}_{rpm:g}rpm_{gravity}_c{steps}"
        if not (target / "run.json").is_file():
            run(base.with_overrides(screw=screw, rpm=rpm, gravity=gravity, coupling_steps=steps)).save(target)
        s = json.loads((target / "run.json").read_text())
        print(f"coupling_steps={steps} interval_s={s['info']['coupling_interval_s']:.4g} "
              f"V_mm_s={1e3 * s['summary']['steady_velocity_m_s']:.2f} "
              f"sem_mm_s={1e3 * s['summary']['steady_velocity_sem_m_s']:.2f}", flush=True)


def load_summaries(out: Path, sub: str = "runs") -> list[dict]:
    """The summaries of the runs under ``out/sub/*/run.json`` (a reproduction's or the width
    check's), each with its bed and folder name; steady figures re-analysed where the series are."""
    rows = []
    for f in sorted((out / sub).glob("*/run.json")):
        doc = json.loads(f.read_text())
        row = doc["summary"] | {"config_bed": doc["config"]["bed"], "dir": f.parent.name}
        if (f.parent / "run.npz").is_file():  # the series are here: analyse them with today's code
            row |= _steady_fields(f.parent / "run.npz", row, doc)
        rows.append(row)
    return sorted(rows, key=lambda r: (r["screw"], -r["gravity_m_s2"], r["rpm"]))


def _steady_fields(npz: Path, row: dict, doc: dict) -> dict:
    with np.load(npz) as z:
        series = {k: z[k] for k in ("time_s", "position_m", "orientation", "screw_power_w", "screw_rpm", "yaw_rad")}
    pitch = row["no_slip_velocity_m_s"] * 60.0 / abs(row["rpm"]) if row["rpm"] else 0.0
    return steady_figures(series, row["rpm"], pitch, doc["info"]["craft_mass_kg"], row["gravity_m_s2"],
                          SteadyParams(**doc["config"]["run"]["steady"]))[1]


def report(out: Path) -> str:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = load_summaries(out)
    paper = load_paper_reference()
    earth = [r for r in rows if abs(r["gravity_m_s2"] - GRAVITY_PRESETS_M_S2["earth"]) < 1e-6 and r["steady_reached"]]
    lines = ["| screw | rpm | gravity [m/s^2] | V [mm/s] | V no-slip [mm/s] | V/V_ns | power [W] | yaw drift [deg] "
             "| sinkage [mm] | wall s per sim s |", "|" + "---|" * 10]
    for r in rows:
        if not r["steady_reached"]:
            lines.append(f"| {r['screw']} | {r['rpm']:g} | {r['gravity_m_s2']:g} | no steady state: {r['steady_note']} | "
                         f"{1e3 * r['no_slip_velocity_m_s']:.2f} | - | - | {math.degrees(r['yaw_drift_rad']):.2f} | "
                         f"{1e3 * r['sinkage_m']:.1f} | {r['wall_s_per_sim_s']:.3g} |")
            continue
        lines.append(f"| {r['screw']} | {r['rpm']:g} | {r['gravity_m_s2']:g} | {1e3 * r['steady_velocity_m_s']:.2f} | "
                     f"{1e3 * r['no_slip_velocity_m_s']:.2f} | {r['travel_ratio']:.3f} | {r['steady_power_w']:.3f} | "
                     f"{math.degrees(r['yaw_drift_rad']):.2f} | {1e3 * r['sinkage_m']:.1f} | {r['wall_s_per_sim_s']:.3g} |")
    text = ["## Runs", "", *lines, ""]
    fig, ax = plt.subplots(1, 2, figsize=(11, 4.5))
    fits = {}
    text += ["## Earth: velocity vs rpm and vs no-slip velocity (slopes with intercept)", "",
             "| screw | runs | slope [(mm/s)/rpm] | R^2 | paper experiment | V vs V_ns slope | paper simulation |",
             "|---|---|---|---|---|---|---|"]
    for k, screw in enumerate(("P4", "P6", "P8")):
        rs = sorted((r for r in earth if r["screw"] == screw), key=lambda r: r["rpm"])
        if not rs:
            continue
        rpm = np.array([r["rpm"] for r in rs])
        v = np.array([1e3 * r["steady_velocity_m_s"] for r in rs])
        vns = np.array([1e3 * r["no_slip_velocity_m_s"] for r in rs])
        f, fs = fit_line(rpm, v), fit_line(vns, v)
        fits[screw] = (f, rpm, np.array([r["steady_power_w"] for r in rs]))
        exp = paper["earth_results"]["experiment_velocity_slope_mm_s_per_rpm"][screw] if paper else math.nan
        sim = paper["earth_results"]["simulation_slip_slope"][screw] if paper else math.nan
        text.append(f"| {screw} | {len(rs)} | {f.slope:.3f} | {f.r_squared:.4f} | {exp:.3f} | {fs.slope:.3f} | {sim:.3f} |")
        c = f"C{k}"
        ax[0].plot(rpm, v, "o", color=c, label=f"{screw} (slope {f.slope:.3f})")
        grid = np.linspace(0, 125, 2)
        if f.n >= 2:
            ax[0].plot(grid, f(grid), "-", color=c, lw=0.8)
        ax[0].plot(grid, exp * grid, ":", color=c, lw=1.2, label=f"{screw} paper experiment ({exp:.3f})")
        ax[1].plot(vns, v, "o", color=c, label=f"{screw} (slope {fs.slope:.3f})")
    if paper:
        g = np.linspace(0, 170, 2)
        ax[1].plot(g, paper["earth_results"]["experiment_slip_slope_all"] * g, "k:", label="paper experiment (0.657)")
        ax[1].plot(g, paper["earth_results"]["simulation_slip_slope_all"] * g, "k--", label="paper EDEM (0.761)")
    ax[1].plot([0, 170], [0, 170], color="0.7", lw=0.8, label="no slip")
    ax[0].set_xlabel("screw speed [rpm]")
    ax[0].set_ylabel("craft velocity [mm/s]")
    ax[1].set_xlabel("no-slip velocity pitch x rev/s [mm/s]")
    ax[1].set_ylabel("craft velocity [mm/s]")
    for a in ax:
        a.legend(fontsize=7)
        a.grid(alpha=0.3)
    fig.suptitle("Earth gravity: this model (points, solid fits) beside the paper (dotted, dashed)")
    fig.tight_layout()
    fig.savefig(out / "velocity_vs_rpm.png", dpi=110)
    plt.close(fig)
    low = [r for r in rows if r["gravity_m_s2"] < GRAVITY_PRESETS_M_S2["earth"] - 1e-6]
    if low:
        text += ["", "## Low gravity: percent of the scaling-law prediction", "",
                 "| screw | gravity | rpm | Earth-equivalent rpm | V % of prediction | P % of prediction | paper V % | paper P % |",
                 "|---|---|---|---|---|---|---|---|"]
        for r in low:
            q = gravity_ratio(r["gravity_m_s2"])
            if r["screw"] not in fits:
                continue
            f, rpm, power = fits[r["screw"]]
            v_pred = predicted_velocity(f, r["rpm"], q) * 1e-3  # fit is in mm/s
            p_pred = predicted_power_w(rpm, power, r["rpm"], q)
            name = next((k for k, v in GRAVITY_PRESETS_M_S2.items() if abs(v - r["gravity_m_s2"]) < 1e-9), "")
            pv = pp = "-"
            if paper and name in paper["gravity_scaling"] and r["rpm"] in paper["gravity_scaling"][name]["rpm"]:
                i = paper["gravity_scaling"][name]["rpm"].index(r["rpm"])
                pv = f"{paper['gravity_scaling'][name]['velocity_percent_of_prediction'][i]:.1f}"
                pp = f"{paper['gravity_scaling'][name]['power_percent_of_prediction'][i]:.1f}"
            text.append(f"| {r['screw']} | {name or r['gravity_m_s2']} | {r['rpm']:g} | {r['rpm'] / math.sqrt(q):.1f} | "
                        f"{100 * r['steady_velocity_m_s'] / v_pred:.1f} | {100 * r['steady_power_w'] / p_pred:.1f} | {pv} | {pp} |")
    widths = load_summaries(out, "width")
    if widths:
        text += ["", "## Bed-width check (wall effects)", "", "| screw | rpm | bed width [mm] | V [mm/s] | V/V_ns |",
                 "|---|---|---|---|---|"]
        for r in sorted(widths, key=lambda r: r["config_bed"]["width_m"]):
            text.append(f"| {r['screw']} | {r['rpm']:g} | {1e3 * r['config_bed']['width_m']:.0f} | "
                        f"{1e3 * r['steady_velocity_m_s']:.2f} | {r['travel_ratio']:.3f} |")
    md = "\n".join(text) + "\n"
    (out / "report.md").write_text(md)
    return md


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m screw_vehicle_sim.reproduce", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="verb", required=True)
    r = sub.add_parser("run")
    r.add_argument("--config", default="run_coarse")
    r.add_argument("--out", type=Path, default=DEFAULT_OUT)
    r.add_argument("cases", nargs="*", default=DEFAULT_CASES)
    w = sub.add_parser("width", help="velocity vs bed width for one case")
    w.add_argument("--config", default="run_coarse")
    w.add_argument("--out", type=Path, default=DEFAULT_OUT)
    w.add_argument("--case", default="P6:60:earth")
    w.add_argument("--widths", type=float, nargs="+", default=[0.16, 0.20, 0.26])
    c = sub.add_parser("coupling", help="steady velocity vs coupling interval for one case")
    c.add_argument("--config", default="run_coarse")
    c.add_argument("--out", type=Path, default=DEFAULT_OUT)
    c.add_argument("--case", default="P6:60:earth")
    c.add_argument("--divisors", type=int, nargs="+", default=[1, 2])
    rep = sub.add_parser("report")
    rep.add_argument("--out", type=Path, default=DEFAULT_OUT)
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    if args.verb == "run":
        run_cases(args.config, args.cases, args.out)
    elif args.verb == "width":
        run_width_check(args.config, args.case, args.widths, args.out)
    elif args.verb == "coupling":
        run_coupling_study(args.config, args.case, args.divisors, args.out)
    else:
        print(report(args.out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
