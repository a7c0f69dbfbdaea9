"""Measurement sets: conditions, the mean of each measured output per condition, its
trial-to-trial scatter and the number of trials.

Sources (one shape for all):
- a trial table (CSV or rows): one row per trial with the condition columns (``screw``,
  ``rpm`` [set-point], ``gravity`` [preset name or m/s^2], and any dotted configuration field
  the model can set) and measured outputs (``velocity_m_s``, ``power_w``, ``screw_rpm``);
- recordings (MCAP, real or simulated) through the analysis pipeline (``analysis.pipeline``'s
  rows are trial rows);
- the paper's experimental figures (``paper_reference.yaml``): the paper reports the fitted
  lines, not the points, so the set is the best-fit velocity at each protocol set-point of
  each design, with the paper's largest standard error (1.9 mm/s) as every point's.

Scatter: with a few trials per condition each condition's own standard deviation is a poor
estimate of the noise (3 trials: 2 degrees of freedom), so by default the scatter is pooled
over conditions with a variance model s^2 = a^2 + (b y)^2 (an absolute floor and a relative
part), fitted by maximum likelihood to the per-condition sample variances.
"""
from __future__ import annotations

import csv
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..dem.params import GRAVITY_PRESETS_M_S2
from ..errors import ConfigError

OUTPUTS = {"velocity_m_s": "velocity [m/s]", "power_w": "mechanical power of both screws [W]",
           "screw_rpm": "screw speed from the encoders [rpm]",
           # the bulk tests' (studies.bulk; a targets file, ``MeasurementSet.from_targets``)
           "repose_angle_deg": "angle of repose, lifted cylinder [deg]",
           "drain_angle_deg": "angle of the crater of a draining box [deg]",
           "packing_fraction": "packing fraction of a prepared bed [-]",
           "plate_sinkage_m": "sinkage of a plate under the test's pressure [m]",
           # a trial's: the tracked point's drop from its first frame to its last (analysis.trial);
           # the bulk test craft_at_rest's: the centre of mass's at rest
           "sinkage_m": "sinkage of the craft [m]",
           "towed_thrust_n": "thrust of a loaded towed screw [N]",
           "towed_sinkage_m": "sinkage of a loaded towed screw [m]"}
# The paper's lab "examined both depth and lateral travel distances and found them negligible",
# and its craft "did not sink while stationary" (section 2.1): as a measurement, no sinkage with
# a standard error of 2.5 mm (5 mm at two standard errors, against 50 mm screws).
PAPER_SINKAGE_SEM_M = 2.5e-3
PAPER_OUTPUTS = ("velocity_m_s", "sinkage_m")
CONDITION_KEYS = ("screw", "rpm", "gravity")


def gravity_m_s2(g) -> float:
    return GRAVITY_PRESETS_M_S2[g] if isinstance(g, str) else float(g)


def _gravity_label(g) -> str | float:
    """A preset name for a preset's magnitude, else the magnitude."""
    if isinstance(g, str):
        if g not in GRAVITY_PRESETS_M_S2:
            try:
                g = float(g)
            except ValueError:
                raise ConfigError(f"gravity: a preset {sorted(GRAVITY_PRESETS_M_S2)} or m/s^2 (got {g!r})") from None
        else:
            return g
    for name, value in GRAVITY_PRESETS_M_S2.items():
        if abs(float(g) - value) < 5e-3:
            return name
    return float(g)


def condition_of(row: dict, extra_keys=()) -> dict:
    """The condition a trial row was taken at: screw, rpm set-point, gravity, extras."""
    try:
        cond = {"screw": str(row["screw"]), "rpm": round(float(row.get("rpm", row.get("rpm_setpoint"))), 6),
                "gravity": _gravity_label(row.get("gravity", row.get("gravity_m_s2", "earth")))}
    except (KeyError, TypeError, ValueError) as err:
        raise ConfigError(f"trial row {row}: needs screw, rpm (or rpm_setpoint) and gravity ({err})") from None
    for k in extra_keys:
        cond[k] = row[k]
    return cond


def condition_key(cond: dict) -> str:
    return json.dumps(cond, sort_keys=True)


def condition_label(cond: dict) -> str:
    if "test" in cond or "screw" not in cond or "rpm" not in cond:  # a bulk test's: its settings
        return " ".join(f"{k}={v}" for k, v in cond.items())
    g = cond.get("gravity", "earth")
    extra = "".join(f" {k}={v}" for k, v in cond.items() if k not in CONDITION_KEYS)
    return f"{cond['screw']} {cond['rpm']:g} rpm {g if isinstance(g, str) else f'{g:g} m/s2'}{extra}"


@dataclass
class MeasurementSet:
    """Per condition (rows) and output (columns): mean, sample standard deviation across
    trials and number of trials (0 where the output was not measured)."""

    name: str
    conditions: list[dict]
    outputs: tuple[str, ...]
    mean: np.ndarray
    std: np.ndarray
    n: np.ndarray
    source: str = ""
    trials: list[dict] = field(default_factory=list)
    # pooled_std, fitted once: a comparison asks for sigma at every residual it forms, and a
    # set's arrays are not changed after it is made (subset makes a new set)
    _pooled_std: np.ndarray | None = field(default=None, init=False, repr=False, compare=False)
    _windows: list | None = field(default=None, init=False, repr=False, compare=False)

    def __post_init__(self):
        for o in self.outputs:
            if o not in OUTPUTS:
                raise ConfigError(f"outputs: {o!r} is not one of {sorted(OUTPUTS)}")
        shape = (len(self.conditions), len(self.outputs))
        for name in ("mean", "std", "n"):
            if np.shape(getattr(self, name)) != shape:
                raise ConfigError(f"measurements {self.name}: {name} must be {shape}")

    def __len__(self) -> int:
        return len(self.conditions)

    @classmethod
    def from_trials(cls, rows: list[dict], outputs=("velocity_m_s", "power_w"), name: str = "trials",
                    extra_keys=(), source: str = "") -> "MeasurementSet":
        """Group trial rows by condition; NaN outputs (a trial without steady state) are left out."""
        groups: dict[str, list[dict]] = {}
        conds: dict[str, dict] = {}
        for r in rows:
            c = condition_of(r, extra_keys)
            k = condition_key(c)
            groups.setdefault(k, []).append(r)
            conds[k] = c
        keys = sorted(groups, key=lambda k: (conds[k]["screw"], gravity_m_s2(conds[k]["gravity"]), conds[k]["rpm"]))
        mean = np.full((len(keys), len(outputs)), np.nan)
        std = np.full_like(mean, np.nan)
        n = np.zeros(mean.shape, int)
        for i, k in enumerate(keys):
            for j, o in enumerate(outputs):
                v = np.array([float(r[o]) for r in groups[k] if r.get(o) not in (None, "")], float)
                v = v[np.isfinite(v)]
                n[i, j] = len(v)
                if len(v):
                    mean[i, j] = v.mean()
                    std[i, j] = v.std(ddof=1) if len(v) > 1 else np.nan
        return cls(name, [conds[k] for k in keys], tuple(outputs), mean, std, n, source or name, list(rows))

    @classmethod
    def from_csv(cls, path, outputs=("velocity_m_s", "power_w"), extra_keys=()) -> "MeasurementSet":
        path = Path(path)
        try:
            with path.open(newline="") as f:
                rows = list(csv.DictReader(f))
        except OSError as err:
            raise ConfigError(f"measurements: cannot read {path}: {err}") from None
        if not rows:
            raise ConfigError(f"measurements: {path} has no trial rows")
        present = [o for o in outputs if o in rows[0]]
        if not present:
            raise ConfigError(f"measurements: {path} has none of the outputs {list(outputs)} "
                              f"(columns: {list(rows[0])})")
        return cls.from_trials(rows, present, name=path.stem, extra_keys=extra_keys, source=str(path))

    @classmethod
    def from_recordings(cls, paths, outputs=("velocity_m_s", "power_w"), mapping="sim_node",
                        conditions: dict | None = None) -> "MeasurementSet":
        """Recordings (MCAP files or rosbag2 folders, real or simulated) through the analysis
        pipeline (``analysis.pipeline.analyze_one``: the same figures either way); the
        conditions come from each recording's metadata or ``conditions``."""
        from ..analysis.pipeline import analyze_one

        from ..analysis.pipeline import steady_params_of
        from ..analysis.recording import read_recording, topic_roles
        from ..analysis.trial import velocity_trace

        rows = []
        for p in paths:
            row = analyze_one(p, mapping, conditions)
            row["gravity"] = row["gravity_m_s2"]
            rec = read_recording(p, topic_roles(mapping) if isinstance(mapping, str) else mapping)
            t, v = velocity_trace(rec, row["rpm_setpoint"], steady_params_of(rec, None))
            row.update(trace_t_s=t.tolist(), trace_velocity_m_s=v.tolist())
            rows.append(row)
        return cls.from_trials(rows, outputs, name="recordings", source=", ".join(map(str, paths)))

    @classmethod
    def from_paper(cls, reference: dict, outputs=("velocity_m_s",)) -> "MeasurementSet":
        """The paper's experiments at Earth gravity (module doc): the velocity and, if asked for,
        the sinkage (none, within ``PAPER_SINKAGE_SEM_M``); other outputs it does not give."""
        outputs = tuple(o for o in PAPER_OUTPUTS if o in outputs) or ("velocity_m_s",)
        earth = reference["earth_results"]
        protocol = reference["protocol"]
        sem = {"velocity_m_s": earth["largest_standard_error_mm_s"] * 1e-3, "sinkage_m": PAPER_SINKAGE_SEM_M}
        trials = int(protocol["trials_per_point"])
        conds, mean = [], []
        for screw, slope in earth["experiment_velocity_slope_mm_s_per_rpm"].items():
            lo, hi = protocol["rpm_range"][screw]
            for rpm in protocol["rpm_setpoints"]:
                if lo <= rpm <= hi:
                    conds.append({"screw": screw, "rpm": float(rpm), "gravity": "earth"})
                    mean.append([slope * rpm * 1e-3 if o == "velocity_m_s" else 0.0 for o in outputs])
        m = np.array(mean)
        std = np.tile([sem[o] * math.sqrt(trials) for o in outputs], (len(conds), 1))
        source = "paper_reference.yaml earth_results (best-fit lines)"
        if "sinkage_m" in outputs:
            source += f"; sinkage: none (paper 2.1), +- {1e3 * PAPER_SINKAGE_SEM_M:g} mm"
        return cls("paper_experiments", conds, outputs, m, std, np.full(m.shape, trials), source=source)

    @classmethod
    def from_targets(cls, path) -> "MeasurementSet":
        """A targets file (YAML): measured figures from the literature or a lab's bulk tests,
        each one determination with its tolerance (one standard deviation)::

            name: glass_beads
            targets:
              - condition: {test: repose}       # the test and its settings (studies.bulk.workflow)
                output: repose_angle_deg
                value: 23.0
                tolerance: 1.0
                source: Pouliquen & Forterre 2002

        Entries with the same condition share a row. A bare name is looked up in the package's
        configuration folder (``config.load_yaml``)."""
        import yaml

        from ..config import load_yaml

        path = Path(path)
        try:
            doc = load_yaml(path)
        except yaml.YAMLError as err:
            raise ConfigError(f"targets: cannot read {path}: {' '.join(str(err).split())}") from None
        entries = doc.get("targets")
        if not entries:
            raise ConfigError(f"targets: {path} has no 'targets' list")
        conds, outputs, rows = [], [], []
        for k, e in enumerate(entries):
            where = f"targets[{k}] of {path.name}"
            if not isinstance(e, dict) or not isinstance(e.get("condition"), dict):
                raise ConfigError(f"{where}: needs a condition mapping, output, value and tolerance")
            out = e.get("output")
            if out not in OUTPUTS:
                raise ConfigError(f"{where}.output: one of {sorted(OUTPUTS)} (got {out!r})")
            try:
                value, tol = float(e["value"]), float(e["tolerance"])
            except (KeyError, TypeError, ValueError):
                raise ConfigError(f"{where}: value and tolerance must be numbers") from None
            if not (math.isfinite(value) and math.isfinite(tol) and tol > 0):
                raise ConfigError(f"{where}: value finite and tolerance > 0 (got {value}, {tol})")
            cond = dict(e["condition"])
            if cond not in conds:
                conds.append(cond)
            if out not in outputs:
                outputs.append(out)
            rows.append((conds.index(cond), out, value, tol, str(e.get("source", ""))))
        mean = np.full((len(conds), len(outputs)), np.nan)
        std = np.full_like(mean, np.nan)
        n = np.zeros(mean.shape, int)
        for i, out, value, tol, _ in rows:
            j = outputs.index(out)
            if n[i, j]:
                raise ConfigError(f"targets: {path.name} gives {out} at {condition_label(conds[i])} twice")
            mean[i, j], std[i, j], n[i, j] = value, tol, 1
        sources = "; ".join(dict.fromkeys(r[4] for r in rows if r[4]))
        return cls(str(doc.get("name", path.stem)), conds, tuple(outputs), mean, std, n,
                   source=f"{path.name}" + (f" ({sources})" if sources else ""))

    # ------------------------------------------------------------------ noise

    def trial_std(self, pooled: bool = True) -> np.ndarray:
        """One trial's scatter at each condition: pooled (module doc) or each condition's own."""
        return self.pooled_std() if pooled else self.std

    def sem(self, pooled: bool = True) -> np.ndarray:
        """Standard error of each condition's mean: the (pooled, module doc) trial scatter over
        sqrt(trials)."""
        with np.errstate(invalid="ignore", divide="ignore"):
            return self.trial_std(pooled) / np.sqrt(np.maximum(self.n, 1))

    def pooled_std(self) -> np.ndarray:
        """Trial scatter from the variance model s^2 = a^2 + (b y)^2 per output (module doc),
        fitted by maximum likelihood to the conditions' sample variances (each a scaled chi2
        with n - 1 degrees of freedom); the two-part model only where it beats the better
        one-part model by the Akaike criterion."""
        if self._pooled_std is None:
            self._pooled_std = self._fit_pooled_std()
        return self._pooled_std

    def _fit_pooled_std(self) -> np.ndarray:
        from scipy.optimize import minimize

        out = np.full(self.mean.shape, np.nan)
        for j in range(len(self.outputs)):
            ok = (self.n[:, j] > 1) & np.isfinite(self.std[:, j]) & np.isfinite(self.mean[:, j])
            if not ok.any():
                out[:, j] = self.std[:, j]
                continue
            dof = (self.n[ok, j] - 1).astype(float)
            s2, y2 = self.std[ok, j] ** 2, self.mean[ok, j] ** 2

            def nll(a2, b2):
                var = np.maximum(a2 + b2 * y2, 1e-300)
                return float(np.sum(dof * (np.log(var) + s2 / var)))

            a2 = np.sum(dof * s2) / np.sum(dof)  # the one-part ML estimates
            b2 = np.sum(dof * s2 / y2) / np.sum(dof) if np.all(y2 > 0) else 0.0
            best = min([(nll(a2, 0.0), a2, 0.0)] + ([(nll(0.0, b2), 0.0, b2)] if b2 > 0 else []))
            if ok.sum() > 2 and b2 > 0 and a2 > 0:
                res = minimize(lambda x: nll(math.exp(x[0]), math.exp(x[1])),
                               [math.log(0.5 * a2), math.log(0.5 * b2)], method="Nelder-Mead")
                if res.fun + 2.0 < best[0]:  # AIC: one parameter more
                    best = (res.fun, math.exp(res.x[0]), math.exp(res.x[1]))
            out[:, j] = np.sqrt(best[1] + best[2] * self.mean[:, j] ** 2)
        return out

    def steady_windows(self) -> list | None:
        """Per condition, the steady window (start, end) [s, the marker stamps' clock] the lab's
        criterion chose on its trials (the median of their ``steady_start_s`` and
        ``steady_end_s``), None where no trial there reports one; None if none does (a table
        without the columns: the paper's lines)."""
        if self._windows is None:
            out = []
            for i in range(len(self.conditions)):
                ends = []
                for r in self.rows_at(i):
                    try:
                        a, b = float(r.get("steady_start_s", "nan")), float(r.get("steady_end_s", "nan"))
                    except (TypeError, ValueError):
                        continue
                    if math.isfinite(a) and math.isfinite(b) and b > a:
                        ends.append((a, b))
                out.append((float(np.median([e[0] for e in ends])), float(np.median([e[1] for e in ends])))
                           if ends else None)
            self._windows = out if any(w is not None for w in out) else []
        return self._windows or None

    def rows_at(self, i: int) -> list[dict]:
        """The trial rows of condition ``i``."""
        key = condition_key(self.conditions[i])
        extra = [k for k in self.conditions[i] if k not in CONDITION_KEYS]
        return [r for r in self.trials if condition_key(condition_of(r, extra)) == key]

    def subset(self, keep) -> "MeasurementSet":
        keep = np.asarray(keep, bool)
        return MeasurementSet(self.name, [c for c, k in zip(self.conditions, keep) if k], self.outputs,
                              self.mean[keep], self.std[keep], self.n[keep], self.source)

    def table(self) -> list[dict]:
        rows = []
        for i, c in enumerate(self.conditions):
            row = dict(c)
            for j, o in enumerate(self.outputs):
                row[o] = self.mean[i, j]
                row[f"{o}_std"] = self.std[i, j]
                row[f"{o}_n"] = int(self.n[i, j])
            rows.append(row)
        return rows
