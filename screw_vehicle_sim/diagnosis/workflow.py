"""Model versus measurement: compare, diagnose, add + recalibrate (the report is ``report``).

Statistics, all on *standardised residuals* z = (measured mean - predicted mean) / sigma with
sigma^2 = (measurement standard error)^2 + (model seed standard error)^2, one per condition and
measured output (a DEM model run with one seed counts as one trial: ``Comparison.model_sem``):

- compare: RMSE and bias per output (in its units), chi2 = sum z^2 and chi2_red = chi2 / (N - p),
  p the model's fitted parameters; where the model fails: conditions with |z| > 3 and, per
  condition variable and level, the mean z (a systematic failure shows as a level whose mean
  z is far from 0).
- fingerprint of an effect: d(prediction)/d(parameter) over the condition grid, standardised,
  by a finite step from its off value to its ``probe`` value (some effects do nothing to
  first order at off).
- diagnose: first the fingerprints of the parameters already fitted are projected out of the
  residual and of every candidate (what they can already explain is not credited to a
  candidate); each candidate's score is the chi2 its fingerprint removes by linear least
  squares; the top few are then fitted for real (``fit``). Identifiability: two candidates whose
  projected fingerprints have |cos| > ``confound_cos`` and fits of nearly equal quality (chi2
  within 9 of each other, in units of the better fit's chi2_red where over 1) are
  indistinguishable with this data: both are reported and the condition that tells them apart
  (largest difference of their fitted predictions in noise units, among unmeasured
  conditions) is suggested; a fitted parameter at a bound and parameters of one effect that
  trade off (|correlation| > 0.95) are flagged; a candidate that cannot move any prediction by
  one sigma over its whole range is listed as unseen by this data.
- fit: Gauss-Newton within the bounds (``fit``); standard errors from a Jacobian taken afresh
  at the result (``refine``: on a stochastic model, the regression through every model the
  fit evaluated, since each value is another realisation of the beds), with the correlation
  the model's shared seeds give its errors at every condition (``parameter_covariance``).
- add: a candidate is accepted only if, all at once, (1) the error on held-out conditions
  falls (leave one level of a condition variable out: gravity if the data has several, else
  the screw; the effect refitted without that level, by one Gauss-Newton step from the full
  fit, and the held-out conditions simulated at the refitted values), (2) BIC and AIC fall,
  (3) the likelihood-ratio test is significant at 5 % after a Bonferroni correction for the
  candidates screened, and (4) it removes at least ``min_explained`` of the misfit beyond the
  noise (chi2 - dof): a candidate that absorbs a part of a misfit it does not explain is
  reported, not accepted.
"""
from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field

import numpy as np
from scipy import stats

from ..errors import ConfigError
from .measurements import MeasurementSet, condition_key, condition_label, gravity_m_s2
from .model import Model, Prediction, Predictor, mean_trace

log = logging.getLogger(__name__)


# --------------------------------------------------------------------------- compare

@dataclass
class Comparison:
    model: Model
    measurements: MeasurementSet
    prediction: Prediction
    n_params: int = 0  # fitted parameters of the model
    pooled_scatter: bool = True

    @property
    def outputs(self) -> tuple[str, ...]:
        return self.measurements.outputs

    @property
    def model_sem(self) -> np.ndarray:
        """The prediction's standard error: its seeds' spread over sqrt(seeds); a stochastic
        model (the DEM) run with one seed is one bed's realisation, as uncertain as one trial
        of the same protocol: the measured trial scatter (an upper bound: a lab's trials
        scatter for more reasons than the bed)."""
        if self.model.stochastic and self.model.spec.seeds == 1:
            return self.measurements.trial_std(self.pooled_scatter)
        return self.prediction.sem

    @property
    def sigma(self) -> np.ndarray:
        return np.sqrt(self.measurements.sem(self.pooled_scatter) ** 2 + self.model_sem ** 2)

    def shared_bed_correlation(self, entries: np.ndarray) -> np.ndarray | None:
        """The correlation in z between the prediction errors of ``entries`` (a (conditions,
        outputs) mask; row-major order) through the seeds the model's runs share: a stochastic
        model run with the same seeds at every condition averages the same beds everywhere,
        and a bed that drives fast drives fast at every condition (12 mm grains, 4 beds: 5 of
        6 conditions alike), so the mean's error is common to all of them
        (``shared_error_correlation``). None when the seeds share nothing (a deterministic
        model, or one seed: its scatter is the trials')."""
        if not (self.model.stochastic and self.model.spec.seeds > 1):
            return None
        seeds, outputs = self.model.spec.seeds, self.outputs
        v = np.array([[[float(rs[s][o]) if s < len(rs) else np.nan for o in outputs] for rs in self.prediction.rows]
                      for s in range(seeds)])  # (seeds, conditions, outputs)
        return shared_error_correlation(v.reshape(seeds, -1)[:, entries.ravel()], self.sigma.ravel()[entries.ravel()])

    @property
    def residual(self) -> np.ndarray:
        """measured - predicted, (conditions, outputs), in the outputs' units."""
        return self.measurements.mean - self.prediction.mean

    @property
    def z(self) -> np.ndarray:
        with np.errstate(invalid="ignore", divide="ignore"):
            return self.residual / self.sigma

    @property
    def used(self) -> np.ndarray:
        """Entries measured and predicted (a prediction without steady state is NaN)."""
        return np.isfinite(self.z) & (self.measurements.n > 0)

    @property
    def missing(self) -> list[str]:
        bad = (self.measurements.n > 0) & ~np.isfinite(self.prediction.mean)
        return [f"{condition_label(self.measurements.conditions[i])} {self.outputs[j]}"
                for i, j in zip(*np.nonzero(bad))]

    @property
    def chi2(self) -> float:
        return float(np.sum(self.z[self.used] ** 2))

    @property
    def n_data(self) -> int:
        return int(self.used.sum())

    @property
    def dof(self) -> int:
        return max(1, self.n_data - self.n_params)

    @property
    def chi2_red(self) -> float:
        return self.chi2 / self.dof

    def rmse(self) -> dict[str, float]:
        r = self.residual
        return {o: float(np.sqrt(np.mean(r[self.used[:, j], j] ** 2))) if self.used[:, j].any() else math.nan
                for j, o in enumerate(self.outputs)}

    def bias(self) -> dict[str, float]:
        r = self.residual
        return {o: float(np.mean(r[self.used[:, j], j])) if self.used[:, j].any() else math.nan
                for j, o in enumerate(self.outputs)}

    def by_level(self) -> list[dict]:
        """Mean z per output, condition variable and level."""
        out = []
        for key in _condition_variables(self.measurements.conditions):
            levels = sorted({_level(c[key]) for c in self.measurements.conditions}, key=_sort_key)
            for j, o in enumerate(self.outputs):
                for lv in levels:
                    sel = np.array([_level(c[key]) == lv for c in self.measurements.conditions]) & self.used[:, j]
                    if sel.any():
                        out.append(dict(output=o, variable=key, level=lv, mean_z=float(self.z[sel, j].mean()),
                                        n=int(sel.sum())))
        return out

    def failures(self, threshold: float = 3.0) -> list[str]:
        """Where the model fails, in words (module doc)."""
        lines = []
        noise = 2.0 / math.sqrt(max(1, self.n_data))  # a level's mean z beyond ~2/sqrt(n) is not noise
        for row in self.by_level():
            lim = max(2.0 / math.sqrt(row["n"]), noise)
            if abs(row["mean_z"]) > max(lim, 1.0):
                lines.append(f"{row['output']} at {row['variable']} = {row['level']}: the model "
                             f"{'under' if row['mean_z'] > 0 else 'over'}-predicts by {abs(row['mean_z']):.1f} "
                             f"sigma on average ({row['n']} conditions)")
        z = self.z
        for i, j in zip(*np.nonzero(self.used & (np.abs(np.nan_to_num(z)) > threshold))):
            lines.append(f"{condition_label(self.measurements.conditions[i])}: {self.outputs[j]} measured "
                         f"{self.measurements.mean[i, j]:.4g}, predicted {self.prediction.mean[i, j]:.4g} "
                         f"({z[i, j]:+.1f} sigma)")
        if self.missing:
            lines.append("no steady state in the model at: " + "; ".join(self.missing))
        return lines

    def time_residuals(self) -> list[tuple[str, np.ndarray, np.ndarray]]:
        """Velocity residual through time within the runs, in sigma of the condition's steady
        velocity: (condition, times [s], z(t)) where the trials and the model both have a
        velocity trace (``analysis.trial.velocity_trace``)."""
        if "velocity_m_s" not in self.outputs:
            return []
        j = self.outputs.index("velocity_m_s")
        out = []
        for i, cond in enumerate(self.measurements.conditions):
            measured = mean_trace(self.measurements.rows_at(i))
            predicted = mean_trace(self.prediction.rows[i])
            if measured is None or predicted is None or not np.isfinite(self.sigma[i, j]):
                continue
            t = measured[0][(measured[0] >= predicted[0][0]) & (measured[0] <= predicted[0][-1])]
            if len(t) < 2:
                continue
            z = (np.interp(t, *measured) - np.interp(t, *predicted)) / self.sigma[i, j]
            out.append((condition_label(cond), t, z))
        return out

    def summary(self) -> dict:
        return dict(model=self.model.label(), chi2=self.chi2, chi2_red=self.chi2_red, n_data=self.n_data,
                    n_params=self.n_params, rmse=self.rmse(), bias=self.bias())


def shared_error_correlation(per_seed: np.ndarray, sigma: np.ndarray) -> np.ndarray:
    """Correlation in z units between entries whose predictions are means over the same S
    seeds: ``per_seed`` (S, N) the runs' values (NaN: that seed has none there), ``sigma`` (N)
    each entry's full standard error. The covariance of the mean from each seed's deviation,
    sum_s D_sk D_sl / (S (S - 1)), over sigma_k sigma_l off the diagonal; 1 on it (sigma already
    holds the diagonal). A seed without a value at an entry contributes nothing there."""
    S = per_seed.shape[0]
    if S < 2:
        return np.eye(per_seed.shape[1])
    with np.errstate(invalid="ignore"):
        mean = np.array([np.mean(c[np.isfinite(c)]) if np.isfinite(c).any() else np.nan for c in per_seed.T])
    d = np.nan_to_num(per_seed - mean)
    corr = d.T @ d / (S * (S - 1)) / np.outer(sigma, sigma)
    np.fill_diagonal(corr, 1.0)
    return corr


def parameter_covariance(J: np.ndarray, correlation: np.ndarray | None = None) -> np.ndarray:
    """The least-squares estimate's covariance from J (d z / d value, data x parameters): (J^T J)^-1
    for independent errors of unit variance in z; with their ``correlation`` R, the sandwich
    A R A^T, A = (J^T J)^-1 J^T (a shared error does not average out over the data, however many)."""
    pinv = np.linalg.pinv(J.T @ J)
    if correlation is None:
        return pinv
    A = pinv @ J.T
    return A @ correlation @ A.T


def _level(v):
    return v if isinstance(v, str) else float(v)


def _sort_key(v):
    """Numbers and gravity presets by magnitude, other names alphabetically after them."""
    from ..dem.params import GRAVITY_PRESETS_M_S2

    if isinstance(v, str):
        return (0, GRAVITY_PRESETS_M_S2[v], "") if v in GRAVITY_PRESETS_M_S2 else (1, 0.0, v)
    return (0, float(v), "")


def _condition_variables(conditions: list[dict]) -> list[str]:
    """The condition variables that vary over the data."""
    keys = list(dict.fromkeys(k for c in conditions for k in c))
    return [k for k in keys if len({str(c.get(k)) for c in conditions}) > 1]


def compare(model: Model, measurements: MeasurementSet, predictor: Predictor, n_params: int = 0) -> Comparison:
    """Run ``model`` at every measured condition and compare (module doc)."""
    pred = predictor.predict(model, measurements.conditions, measurements.outputs)
    return Comparison(model, measurements, pred, n_params)


# --------------------------------------------------------------------------- fit

@dataclass
class FitResult:
    """Fitted values of some effects' parameters, with standard errors (covariance scaled by
    max(1, chi2_red)), correlations and the fitted model's comparison."""

    effects: dict[str, dict[str, float]]
    stderr: dict[str, dict[str, float]]
    correlation: np.ndarray
    comparison: Comparison
    jacobian: np.ndarray  # d prediction / d value / sigma, (used data, parameters): as a fingerprint
    names: list[tuple[str, str]]  # (effect, parameter) per column
    used: np.ndarray  # the entries (conditions, outputs) the Jacobian's rows are: the start's used data
    at_bound: list[str] = field(default_factory=list)
    n_evaluations: int = 0
    jacobian_final: bool = False  # taken afresh at the fitted values (``refine``), not the fit's secant
    # every model the fit evaluated: (parameter values in ``names`` order, prediction mean), the
    # start's first; a stochastic model's Jacobian is the regression through them (``refine``)
    evaluated: list[tuple[np.ndarray, np.ndarray]] = field(default_factory=list)

    def interval95(self, effect: str, parameter: str) -> tuple[float, float]:
        v, s = self.effects[effect][parameter], self.stderr[effect][parameter]
        return v - 1.96 * s, v + 1.96 * s


def fit(start: Comparison, predictor: Predictor, effects: list[str], jacobian: np.ndarray | None = None,
        initial: dict[str, dict[str, float]] | None = None, max_evaluations: int = 4,
        final_jacobian: bool = True) -> FitResult:
    """Fit the parameters of ``effects`` from the model of ``start`` (their current values, off
    if absent) within their bounds: Gauss-Newton on the standardised residuals with Broyden
    updates of the Jacobian, steps halved when chi2 does not fall, the best model evaluated
    kept. ``jacobian``: the effects' fingerprints at the start (``fingerprint``; computed if not
    given); ``initial``: the values to try first (a screening's estimate); ``final_jacobian``:
    take the standard errors from a fresh Jacobian at the result (``refine``). Steps are large
    (of the order of the probe values), so the jitter a steady-state estimate has from run to
    run does not steer them, as it would a small finite difference."""
    model, meas = start.model, start.measurements
    names, params = [], []
    for name in effects:
        for p in model.registry[name].parameters:
            names.append((name, p.name))
            params.append(p)
    lo = np.array([min(p.lower, p.upper) for p in params])
    hi = np.array([max(p.lower, p.upper) for p in params])
    theta = np.array([model.effects.get(n, model.registry[n].off_values())[pn] for n, pn in names], float)
    used = start.used
    sigma = start.sigma
    J = jacobian if jacobian is not None else np.hstack([fingerprint(model, n, predictor, start) for n in effects])
    first = None if initial is None else np.array([initial.get(n, {}).get(pn, th) for (n, pn), th
                                                   in zip(names, theta)], float)
    n_params = start.n_params + sum(1 for n, _ in names if n not in model.effects)  # refitted ones count once

    def values_of(th):
        out: dict[str, dict[str, float]] = {}
        for (name, pname), v in zip(names, th):
            out.setdefault(name, {})[pname] = float(v)
        return out

    def z_of(c: Comparison) -> np.ndarray:
        z = np.nan_to_num(c.residual / sigma)
        return z[used]

    best_c, best_theta = start, theta.copy()
    evaluated = [(theta.copy(), start.prediction.mean)]
    z = z_of(start)
    evaluations = 0
    shrink = 1.0
    while evaluations < max_evaluations:
        step, *_ = np.linalg.lstsq(J, z, rcond=None)
        if first is not None:  # the screening's estimate first
            step, first = first - theta, None
        new = np.clip(theta + shrink * step, lo, hi)
        delta = new - theta
        if not np.any(np.abs(delta) > 1e-12 * (1.0 + np.abs(theta))):
            break
        c = compare(model.with_effects(values_of(new)), meas, predictor, n_params)
        evaluations += 1
        evaluated.append((new.copy(), c.prediction.mean))
        if np.any(used & ~c.used):  # the model lost a steady state the data have: not a better fit
            shrink *= 0.5
            continue
        z_new = z_of(c)
        # Broyden: the prediction moved by J delta (z by -J delta) to first order
        J = J + np.outer((z - z_new) - J @ delta, delta) / (delta @ delta)
        if c.chi2 < best_c.chi2:
            best_c, best_theta = c, new.copy()
            theta, z, shrink = new, z_new, 1.0
            if np.all(np.abs(delta) < 0.05 * np.abs(step) + 1e-12):
                break
        else:
            shrink *= 0.5
    if best_c is start:  # the start itself is the best: its comparison with the parameters counted
        best_c = Comparison(start.model, meas, start.prediction, n_params, start.pooled_scatter)
    result = _fit_result(values_of(best_theta), best_c, J, names, evaluations, final=False, used=used,
                         evaluated=evaluated)
    return refine(result, predictor) if final_jacobian else result


def _fit_result(values, comparison: Comparison, J: np.ndarray, names, evaluations: int, final: bool,
                used: np.ndarray, evaluated=()) -> FitResult:
    """Standard errors from J (``parameter_covariance`` x max(1, chi2_red), with the errors'
    correlation through shared seeds, ``Comparison.shared_bed_correlation``) and bound warnings."""
    registry = comparison.model.registry
    params = [next(p for p in registry[n].parameters if p.name == pn) for n, pn in names]
    cov = parameter_covariance(J, comparison.shared_bed_correlation(used)) * max(1.0, comparison.chi2_red)
    se = np.sqrt(np.maximum(np.diag(cov), 0.0))
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov / np.outer(se, se)
    stderr: dict[str, dict[str, float]] = {}
    at_bound = []
    for (name, pname), p, sd in zip(names, params, se):
        v = values[name][pname]
        stderr.setdefault(name, {})[pname] = float(sd)
        for bound in (p.lower, p.upper):
            if abs(v - bound) < 0.01 * abs(p.upper - p.lower):
                at_bound.append(f"{name}.{pname} = {v:.4g} {p.unit}: " +
                                ("fitted at its off value (the data show none of it)" if bound == p.off
                                 else f"at its bound {bound:g} (the data want more than its range allows)"))
    return FitResult(values, stderr, corr, comparison, J, names, used, at_bound, evaluations, final,
                     list(evaluated))


def refine(result: FitResult, predictor: Predictor) -> FitResult:
    """``result`` with its Jacobian taken afresh at the fitted values, so that the standard
    errors do not rest on the fit's secant updates. A deterministic model: a finite step of a
    quarter of each parameter's probe distance (inward from a bound). A stochastic one (the
    DEM): a chaotic bed makes every parameter value another realisation (12 mm grains, 4 beds:
    a step of 0.0125 in a gear ratio moved velocities by as much in either direction, and
    the finite-difference slopes, noise, made the standard error 3x too small), so one step of
    the whole probe distance and then, per prediction, the least-squares slope through every
    model the fit evaluated (a response surface: the noise averages over them; at least two
    more evaluations than parameters, else the finite difference). One evaluation of every
    condition per parameter."""
    if result.jacobian_final:
        return result
    c = result.comparison
    stochastic = c.model.stochastic
    theta = np.array([result.effects[n][pn] for n, pn in result.names], float)
    evaluated = list(result.evaluated)
    cols = []
    for k, (name, pname) in enumerate(result.names):
        p = next(p for p in c.model.registry[name].parameters if p.name == pname)
        v = result.effects[name][pname]
        h = (1.0 if stochastic else 0.25) * (p.probe - p.off)
        if not (min(p.lower, p.upper) <= v + h <= max(p.lower, p.upper)):
            h = -h
        pred = predictor.predict(c.model.with_effects({name: {pname: v + h}}), c.measurements.conditions,
                                 c.measurements.outputs)
        at = theta.copy()
        at[k] += h
        evaluated.append((at, pred.mean))
        cols.append(np.nan_to_num((pred.mean - c.prediction.mean) / c.sigma)[result.used] / h)
    J = np.column_stack(cols)
    if stochastic and len(evaluated) >= len(theta) + 2:
        J = regression_jacobian(evaluated, theta, c.sigma, result.used, fallback=J)
    return _fit_result(result.effects, c, J, result.names, result.n_evaluations + len(cols), final=True,
                       used=result.used, evaluated=evaluated)


def regression_jacobian(evaluated, theta: np.ndarray, sigma: np.ndarray, used: np.ndarray,
                         fallback: np.ndarray) -> np.ndarray:
    """d prediction / d value over sigma at the used entries: per entry, the least-squares
    plane through (values, prediction) of the evaluated models with a value there (``refine``);
    ``fallback``'s row where fewer than parameters + 2 have one."""
    X = np.column_stack([np.ones(len(evaluated)), np.array([t for t, _ in evaluated]) - theta])
    Y = np.array([m.ravel() for _, m in evaluated])[:, used.ravel()]
    sig = sigma.ravel()[used.ravel()]
    J = fallback.copy()
    for i in range(Y.shape[1]):
        ok = np.isfinite(Y[:, i])
        if ok.sum() >= X.shape[1] + 1 and np.linalg.matrix_rank(X[ok]) == X.shape[1]:
            coef, *_ = np.linalg.lstsq(X[ok], Y[ok, i], rcond=None)
            J[i] = coef[1:] / sig[i]
    return J


@dataclass
class Candidate:
    name: str
    acts_on: str
    meaning: str
    fingerprint: np.ndarray  # ``fingerprint``, with the fitted parameters' projected out
    screening_delta_chi2: float  # chi2 its quadratic response removes at its best value (``_screen``)
    screening_values: dict[str, float]  # that value
    seen: bool  # can move some prediction by 1 sigma within its bounds
    fit: FitResult | None = None
    raw_fingerprint: np.ndarray | None = None  # before the projection
    response: Response | None = None

    @property
    def delta_chi2(self) -> float:
        return self.screening_delta_chi2 if self.fit is None else self._fitted_delta

    _fitted_delta: float = math.nan


@dataclass
class Diagnosis:
    comparison: Comparison
    candidates: list[Candidate]  # ranked, best first
    confounded: list[dict]
    warnings: list[str]
    unseen: list[str]
    verdict: str
    structure: list[str]


def _project(J0: np.ndarray | None, A: np.ndarray) -> np.ndarray:
    if J0 is None or J0.size == 0:
        return A
    Q, _ = np.linalg.qr(J0)
    return A - Q @ (Q.T @ A)


def _linear_gain(F: np.ndarray, r: np.ndarray) -> tuple[float, np.ndarray]:
    """chi2 removed by a linear least-squares step along the columns of F, and the step."""
    if not np.any(F):
        return 0.0, np.zeros(F.shape[1])
    step, *_ = np.linalg.lstsq(F, r, rcond=None)
    return float(r @ r - np.sum((r - F @ step) ** 2)), step


@dataclass
class Response:
    """How an effect moves the predictions, in sigma units, over the used data: ``linear``
    (data, parameters) per unit of each parameter, the secant from its current value to its
    probe (its *fingerprint*); for a one-parameter effect also the quadratic through a second
    point twice as far (or at the bound), change = ``tangent`` h + ``quadratic`` h^2, so that
    the screening sees a curving response (a drawbar-pull curve steepens as the load grows)."""

    linear: np.ndarray
    tangent: np.ndarray | None  # (data,) per unit at the current value
    quadratic: np.ndarray | None  # (data,) per unit squared
    current: np.ndarray  # the parameters' current values

    def slope(self, delta: float) -> np.ndarray:
        """d prediction / d value (sigma units) ``delta`` away from the current value, (data, 1)."""
        if self.quadratic is None:
            return self.linear[:, :1]
        return (self.tangent + 2.0 * self.quadratic * delta)[:, None]


def response(model: Model, name: str, predictor: Predictor, comparison: Comparison,
             quadratic: bool = True) -> Response:
    """``Response`` of effect ``name`` about ``comparison``'s model (two runs of every
    condition per parameter for one-parameter effects with ``quadratic``, one otherwise)."""
    cls = model.registry[name]
    meas = comparison.measurements
    current = model.effects.get(name, cls.off_values())

    def change(values) -> np.ndarray:
        pred = predictor.predict(model.with_effects({name: values}), meas.conditions, meas.outputs)
        return np.nan_to_num((pred.mean - comparison.prediction.mean) / comparison.sigma)[comparison.used]

    cols, tangent, quad = [], None, None
    for p in cls.parameters:
        h1 = (p.probe if current[p.name] != p.probe else p.off) - current[p.name]
        d1 = change(current | {p.name: current[p.name] + h1})  # at the probe (or off)
        cols.append(d1 / h1)
        if quadratic and len(cls.parameters) == 1:
            v2 = float(np.clip(current[p.name] + 2.0 * h1, min(p.lower, p.upper), max(p.lower, p.upper)))
            h2 = v2 - current[p.name]
            if abs(h2) > abs(h1) * 1.05:
                d2 = change(current | {p.name: v2})
                quad = (d2 / h2 - d1 / h1) / (h2 - h1)  # d = a h + b h^2 through both points
                tangent = d1 / h1 - quad * h1
    return Response(np.column_stack(cols), tangent, quad, np.array([current[p.name] for p in cls.parameters]))


def fingerprint(model: Model, name: str, predictor: Predictor, comparison: Comparison) -> np.ndarray:
    """d prediction / d value over sigma, per parameter of ``name`` (``Response.linear``)."""
    return response(model, name, predictor, comparison, quadratic=False).linear


def _screen(resp: Response, r: np.ndarray, J0, params) -> tuple[float, np.ndarray]:
    """chi2 a candidate removes from the (projected) residual ``r`` and the parameter change
    that does it: along the quadratic response over a grid of its range (one parameter), by
    linear least squares otherwise."""
    if resp.quadratic is None or len(params) != 1:
        return _linear_gain(_project(J0, resp.linear), r)
    p = params[0]
    deltas = np.linspace(min(p.lower, p.upper), max(p.lower, p.upper), 401) - resp.current[0]
    a, b = _project(J0, resp.tangent[:, None])[:, 0], _project(J0, resp.quadratic[:, None])[:, 0]
    rest = r[None, :] - deltas[:, None] * a[None, :] - (deltas ** 2)[:, None] * b[None, :]
    chi = np.sum(rest ** 2, axis=1)
    k = int(np.argmin(chi))
    return float(r @ r - chi[k]), np.array([deltas[k]])


def diagnose(comparison: Comparison, predictor: Predictor, candidates: list[str] | None = None,
             known: np.ndarray | None = None, top: int = 3, confound_delta_chi2: float = 9.0,
             discriminating_conditions: list[dict] | None = None,
             responses: dict[str, Response] | None = None, min_explained: float = 0.8) -> Diagnosis:
    """Rank candidate effects by how much of the misfit each explains (module doc); ``known``:
    the fingerprints of the parameters already fitted (``FitResult.jacobian``, stacked);
    ``responses``: candidates' responses taken before (by name; a later round reuses the first
    round's: the effects are small perturbations of the model, and the real fits are always
    fresh)."""
    model = comparison.model
    names = candidates if candidates is not None else [n for n in model.registry.names(model.backend)
                                                       if n not in model.effects]
    z = np.nan_to_num(comparison.z)[comparison.used]
    J0 = known
    r = _project(J0, z)
    cands = []
    for name in names:
        cls = model.registry[name]
        resp = responses[name] if responses and name in responses else response(model, name, predictor, comparison)
        F = resp.linear
        gain, step = _screen(resp, r, J0, cls.parameters)
        span = np.array([abs(p.upper - p.lower) for p in cls.parameters])
        seen = bool(np.max(np.abs(F) * span[None, :]) >= 1.0) if F.size else False
        values = {p.name: float(np.clip(model.effects.get(name, cls.off_values())[p.name] + s, p.lower, p.upper))
                  for p, s in zip(cls.parameters, step)}
        cands.append(Candidate(name, cls.acts_on, cls.meaning(), _project(J0, F), gain, values, seen,
                               raw_fingerprint=F, response=resp))
    cands.sort(key=lambda c: -c.screening_delta_chi2)
    for c in [c for c in cands if c.seen][:top]:
        delta = np.array([c.screening_values[p.name] for p in model.registry[c.name].parameters]) - c.response.current
        f = fit(comparison, predictor, [c.name], jacobian=c.response.slope(float(delta[0])) if len(delta) == 1
                else c.raw_fingerprint, initial={c.name: c.screening_values}, final_jacobian=False)
        c.fit = f
        c._fitted_delta = comparison.chi2 - f.comparison.chi2
    cands.sort(key=lambda c: (c.fit is None, -c.delta_chi2))
    warnings = [w for c in cands if c.fit is not None for w in c.fit.at_bound]
    for c in cands:
        if c.fit is not None and c.fingerprint.shape[1] > 1:
            corr = c.fit.correlation
            for i in range(corr.shape[0]):
                for j in range(i + 1, corr.shape[0]):
                    if abs(corr[i, j]) > 0.95:
                        warnings.append(f"{c.name}: parameters {c.fit.names[i][1]} and {c.fit.names[j][1]} "
                                        f"trade off (correlation {corr[i, j]:+.2f})")
    confounded = _confounded(cands, comparison, predictor, confound_delta_chi2, discriminating_conditions,
                             min_explained)
    unseen = [c.name for c in cands if not c.seen]
    best = cands[0] if cands else None
    structure = residual_structure(comparison)
    if best is None or best.delta_chi2 <= 0:
        verdict = "none of the candidates explains this"
    else:
        excess = comparison.chi2 - comparison.dof
        share = best.delta_chi2 / excess if excess > 0 else 0.0
        verdict = (f"{best.name} explains most ({share:.0%}) of the misfit beyond noise" if share >= min_explained else
                   f"none of the candidates explains this (the best, {best.name}, removes {share:.0%} of the "
                   f"misfit beyond noise)")
        if confounded and confounded[0]["pair"][0] == best.name:
            verdict += f"; indistinguishable from {confounded[0]['pair'][1]} with these data"
    return Diagnosis(comparison, cands, confounded, warnings, unseen, verdict, structure)


def _confounded(cands, comparison, predictor, confound_delta_chi2, discriminating_conditions,
                min_explained) -> list[dict]:
    """Pairs of fitted candidates that both remove most (``min_explained``) of the misfit
    beyond noise and whose fits differ in chi2 by less than ``confound_delta_chi2`` times the
    dispersion, the better fit's chi2_red where over 1: these data cannot tell them apart.

    The dispersion, as ``refine``'s errors take it: z's scale comes from three trials' scatter,
    so even the true model's chi2 runs to 2-3 x its degrees of freedom, and a chi2 difference
    between two fits is larger by as much as its noise is (the quasi-likelihood test's scaling).
    Unscaled, a gear ratio 4 % off was once told from a grain drag by a chi2 gap of 12 that the
    noise had made, and the wrong one accepted (docs/diagnosis.md)."""
    excess = comparison.chi2 - comparison.dof
    fitted = [c for c in cands if c.fit is not None and excess > 0 and c.delta_chi2 >= min_explained * excess]
    out = []
    for i, a in enumerate(fitted):
        for b in fitted[i + 1:]:
            dispersion = max(1.0, min(a.fit.comparison.chi2_red, b.fit.comparison.chi2_red))
            limit = confound_delta_chi2 * dispersion
            if abs(a.delta_chi2 - b.delta_chi2) >= limit:
                continue
            fa, fb = a.raw_fingerprint.ravel(), b.raw_fingerprint.ravel()
            norm = np.linalg.norm(fa) * np.linalg.norm(fb)
            entry = dict(pair=(a.name, b.name), cos=float(fa @ fb / norm) if norm > 0 else math.nan,
                         chi2_after=(a.fit.comparison.chi2, b.fit.comparison.chi2), dispersion=dispersion,
                         chi2_gap_limit=limit)
            entry.update(discriminating_condition(a, b, comparison, predictor, discriminating_conditions))
            out.append(entry)
    return out


def candidate_conditions(measurements: MeasurementSet) -> list[dict]:
    """Unmeasured conditions worth suggesting: every measured (screw, rpm) at the gravity
    presets not measured (at the rpm the scaling laws pair with it, sqrt(q) rpm) and at rpm
    half and one and a half of the measured range's ends."""
    from ..dem.params import GRAVITY_PRESETS_M_S2

    conds = measurements.conditions
    seen = {condition_key(c) for c in conds}
    gravities = {c["gravity"] for c in conds}
    out = []
    base = [c for c in conds if c["gravity"] == "earth"] or conds
    screws = sorted({c["screw"] for c in base})
    rpms = sorted({c["rpm"] for c in base})
    mid = rpms[len(rpms) // 2]
    for g, value in GRAVITY_PRESETS_M_S2.items():
        if g in gravities:
            continue
        q = value / GRAVITY_PRESETS_M_S2["earth"]
        for s in screws:
            out.append({"screw": s, "rpm": round(mid * math.sqrt(q), 3), "gravity": g})
    for s in screws:
        for rpm in (round(0.5 * rpms[0], 3), round(min(1.5 * rpms[-1], 150.0), 3)):
            c = {"screw": s, "rpm": rpm, "gravity": base[0]["gravity"]}
            if rpm > 0 and condition_key(c) not in seen:
                out.append(c)
    return [c for c in out if condition_key(c) not in seen]


def discriminating_condition(a: Candidate, b: Candidate, comparison: Comparison, predictor: Predictor,
                             conditions: list[dict] | None = None) -> dict:
    """The unmeasured condition where the two fitted alternatives differ most, in units of the
    noise expected there (the pooled scatter model at the predicted value, over sqrt of the
    data's typical number of trials), and how many trials there would put them 3 sigma apart."""
    meas = comparison.measurements
    conds = conditions if conditions is not None else candidate_conditions(meas)
    if not conds:
        return dict(suggest=None, separation_sigma=math.nan)
    model = comparison.model
    pa = predictor.predict(model.with_effects(a.fit.effects), conds, meas.outputs)
    pb = predictor.predict(model.with_effects(b.fit.effects), conds, meas.outputs)
    rel = np.nanmedian(meas.sem() / np.abs(meas.mean), axis=0)  # noise as a fraction of the value
    with np.errstate(invalid="ignore", divide="ignore"):
        sep = np.abs(pa.mean - pb.mean) / (rel[None, :] * 0.5 * np.abs(pa.mean + pb.mean))
    sep = np.nan_to_num(sep, nan=-1.0)
    i, j = np.unravel_index(np.argmax(sep), sep.shape)
    # the noise of a mean falls as 1/sqrt(trials): the trials there that put the two 3 sigma apart
    trials = float(np.median(meas.n[:, j]))
    needed = math.ceil(trials * (3.0 / sep[i, j]) ** 2) if sep[i, j] > 0 else None
    return dict(suggest=conds[i], suggest_output=meas.outputs[j], separation_sigma=float(sep[i, j]),
                suggest_predictions=(float(pa.mean[i, j]), float(pb.mean[i, j])), trials_for_3_sigma=needed)


def residual_structure(comparison: Comparison) -> list[str]:
    """What remains, in words: per output, the trend of z against each numeric condition
    variable and the levels of each categorical one whose mean z is beyond noise."""
    lines = []
    meas = comparison.measurements
    z = comparison.z
    for j, o in enumerate(comparison.outputs):
        used = comparison.used[:, j]
        if used.sum() < 3:
            continue
        for key in _condition_variables(meas.conditions):
            vals = [c[key] for c in meas.conditions]
            if key == "gravity":
                x = np.array([gravity_m_s2(v) for v in vals], float)
            elif all(isinstance(v, (int, float)) for v in vals):
                x = np.array(vals, float)
            else:
                continue
            xs, zs = x[used], z[used, j]
            if np.ptp(xs) == 0:
                continue
            slope, intercept, rvalue, pvalue, _ = stats.linregress(xs, zs)
            if pvalue < 0.01:
                lines.append(f"{o}: residual {'grows' if slope > 0 else 'falls'} with {key} "
                             f"({slope * np.ptp(xs):+.1f} sigma across {xs.min():g}..{xs.max():g}, p = {pvalue:.2g})")
        mean = float(np.mean(z[used, j]))
        if abs(mean) > 3.0 / math.sqrt(used.sum()):
            lines.append(f"{o}: the model {'under' if mean > 0 else 'over'}-predicts on average by "
                         f"{abs(mean):.1f} sigma")
    for row in comparison.by_level():  # categorical variables (numeric ones: the trends above)
        numeric = row["variable"] in ("rpm", "gravity") or not isinstance(row["level"], str)
        if not numeric and abs(row["mean_z"]) > 3.0 / math.sqrt(row["n"]):
            lines.append(f"{row['output']}: at {row['variable']} = {row['level']} mean residual "
                         f"{row['mean_z']:+.1f} sigma")
    return lines


# --------------------------------------------------------------------------- add + recalibrate

@dataclass
class Decision:
    effect: str
    accepted: bool
    criteria: dict[str, bool]
    figures: dict[str, float]
    fit: FitResult
    before: Comparison
    holdout_variable: str

    @property
    def model(self) -> Model:
        return self.fit.comparison.model if self.accepted else self.before.model

    def reasons(self) -> str:
        f = self.figures
        return (f"held-out RMS z {f['holdout_before']:.2f} -> {f['holdout_after']:.2f}, "
                f"chi2 {f['chi2_before']:.1f} -> {f['chi2_after']:.1f}, delta BIC {f['delta_bic']:+.1f}, "
                f"delta AIC {f['delta_aic']:+.1f}, LR p = {f['p_value']:.2g} (Bonferroni x{f['n_candidates']:g}), "
                f"explains {f['explained']:.0%} of the misfit beyond noise")


def holdout_variable(measurements: MeasurementSet) -> str:
    gravities = {c["gravity"] for c in measurements.conditions}
    if len(gravities) > 1:
        return "gravity"
    screws = {c["screw"] for c in measurements.conditions}
    if len(screws) > 1:
        return "screw"
    raise ConfigError("measurements: held-out checks need two gravities or two screws")


def holdout_error(before: Comparison, after: FitResult, predictor: Predictor, variable: str) -> tuple[float, float]:
    """RMS of z on held-out conditions, before and after adding the fitted effect (module doc)."""
    meas = before.measurements
    used = after.comparison.used & before.used
    z_after_all = []
    z_before_all = []
    idx_used = np.flatnonzero(after.used.ravel())  # the Jacobian's rows
    J = -after.jacobian  # d z / d value
    z_fit = np.nan_to_num(after.comparison.residual / before.sigma).ravel()[idx_used]
    levels = sorted({str(c[variable]) for c in meas.conditions})
    for lv in levels:
        held = np.array([str(c[variable]) == lv for c in meas.conditions])
        rows_held = np.repeat(held[:, None], len(meas.outputs), axis=1).ravel()[idx_used]
        train = ~rows_held
        if not rows_held.any() or not train.any():
            continue
        # one Gauss-Newton step from the full fit on the training rows only
        step, *_ = np.linalg.lstsq(J[train], -z_fit[train], rcond=None)
        values = {}
        for (name, pname), s in zip(after.names, step):
            p = next(p for p in after.comparison.model.registry[name].parameters if p.name == pname)
            v = float(np.clip(after.effects[name][pname] + s, p.lower, p.upper))
            values.setdefault(name, {})[pname] = v
        sub = meas.subset(held)
        pred = predictor.predict(after.comparison.model.with_effects(values), sub.conditions, sub.outputs)
        sig = before.sigma[held]
        za = (sub.mean - pred.mean) / sig
        zb = before.z[held]
        ok = used[held] & np.isfinite(za)
        z_after_all.append(za[ok])
        z_before_all.append(zb[ok])
    if not z_after_all or not sum(len(z) for z in z_after_all):
        log.warning("held-out check: no %s level leaves conditions with finite predictions on both sides",
                    variable)
        return math.nan, math.nan  # no held-out evidence: the criterion fails
    za, zb = np.concatenate(z_after_all), np.concatenate(z_before_all)
    return float(np.sqrt(np.mean(zb ** 2))), float(np.sqrt(np.mean(za ** 2)))


def add_effect(before: Comparison, effect: str, predictor: Predictor, fitted: FitResult | None = None,
               n_candidates: int = 1, min_explained: float = 0.8, alpha: float = 0.05,
               holdout: str | None = None, refit_existing: bool = False) -> Decision:
    """Fit ``effect`` into the model (or take ``fitted``) and accept it or not (module doc);
    ``refit_existing``: fit the model's effects again together with it (from their values and
    the new one's fit, if given)."""
    meas = before.measurements
    if refit_existing and any(n != effect for n in before.model.effects):
        names = [n for n in before.model.effects if n != effect] + [effect]
        f = fit(before, predictor, names, initial=fitted.effects if fitted is not None else None)
    else:
        f = refine(fitted, predictor) if fitted is not None else fit(before, predictor, [effect])
    after = f.comparison
    k = max(1, after.n_params - before.n_params)  # parameters added (refitted ones are not new)
    n = before.n_data
    d_chi2 = before.chi2 - after.chi2
    variable = holdout or holdout_variable(meas)
    h_before, h_after = holdout_error(before, f, predictor, variable)
    p_value = float(stats.chi2.sf(max(d_chi2, 0.0), k))
    excess = before.chi2 - before.dof
    explained = d_chi2 / excess if excess > 0 else 0.0
    figures = dict(chi2_before=before.chi2, chi2_after=after.chi2, delta_bic=-d_chi2 + k * math.log(n),
                   delta_aic=-d_chi2 + 2 * k, p_value=p_value, n_candidates=n_candidates,
                   holdout_before=h_before, holdout_after=h_after, explained=explained)
    criteria = dict(holdout_falls=h_after < h_before, bic_falls=figures["delta_bic"] < 0,
                    aic_falls=figures["delta_aic"] < 0, significant=p_value * n_candidates < alpha,
                    explains_most=explained >= min_explained)
    return Decision(effect, all(criteria.values()), criteria, figures, f, before, variable)


@dataclass
class Step:
    """One round of the loop: the comparison, its diagnosis and what was decided."""

    comparison: Comparison
    diagnosis: Diagnosis | None
    decision: Decision | None


def improve(model: Model, measurements: MeasurementSet, predictor: Predictor, max_effects: int = 3,
            candidates: list[str] | None = None, top: int = 3, min_explained: float = 0.8,
            discriminating_conditions: list[dict] | None = None, final_diagnosis: bool = True,
            refit_existing: bool = False) -> list[Step]:
    """compare -> diagnose -> add the best candidate if accepted, until none is or
    ``max_effects`` were added (then, with ``final_diagnosis``, the final model is diagnosed
    once more). Returns the steps; the last one's comparison is the final model's."""
    steps = []
    comparison = compare(model, measurements, predictor)
    known = None  # fingerprints of the accepted effects' parameters (``diagnose`` projects them out)
    prints: dict[str, Response] = {}
    while True:
        if len(steps) == max_effects and not final_diagnosis:
            steps.append(Step(comparison, None, None))
            break
        pool = [c for c in (candidates if candidates is not None else comparison.model.registry.names(model.backend))
                if c not in comparison.model.effects]
        diag = diagnose(comparison, predictor, candidates=pool, known=known, top=top,
                        discriminating_conditions=discriminating_conditions, responses=prints,
                        min_explained=min_explained)
        prints.update({c.name: c.response for c in diag.candidates})
        best = next((c for c in diag.candidates if c.fit is not None), None)
        if best is None or len(steps) == max_effects:
            steps.append(Step(comparison, diag, None))
            break
        n_screened = sum(1 for c in diag.candidates if c.seen)
        decision = add_effect(comparison, best.name, predictor, fitted=best.fit, n_candidates=max(1, n_screened),
                              min_explained=min_explained, refit_existing=refit_existing)
        if any(best.name in e["pair"] for e in diag.confounded):
            decision.criteria["distinguishable"] = False
            decision.accepted = False
        steps.append(Step(comparison, diag, decision))
        if not decision.accepted:
            break
        comparison = decision.fit.comparison
        J = decision.fit.jacobian
        known = J if known is None or known.shape[0] != J.shape[0] else np.hstack([known, J])
    return steps
