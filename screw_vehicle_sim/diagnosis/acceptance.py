"""Add + recalibrate: accept a fitted effect or not (``add_effect``).

A candidate is accepted only if, all at once, (1) the error on held-out conditions falls
(leave one level of a condition variable out: gravity if the data has several, else the screw,
else, one screw at one gravity, the rpm set-point;
the effect refitted without that level, by one Gauss-Newton step from the full fit, and the
held-out conditions simulated at the refitted values), (2) BIC and AIC fall, (3) the
likelihood-ratio test is significant at 5 % after a Bonferroni correction for the candidates
screened, and (5) what remains is noise (``Comparison.at_noise``: chi2_red against F(dof, noise dof)).
(4), the share of the misfit beyond noise (chi2 - dof) it removes, is reported beside them. A
candidate that passes (1)-(3) but fails (5) *explains part; something else remains*
(status ``partial``): reported, not accepted, and kept while the loop looks for the rest. An
accepted one-parameter effect's 95 % interval is its profile-likelihood interval
(``fit.profile_interval``).
"""
from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import numpy as np
from scipy import stats

from ..errors import ConfigError
from .compare import GOF_ALPHA, Comparison
from .fit import FitResult, fit, profile_interval, refine
from .measurements import MeasurementSet
from .model import Model, Predictor, predict_with

log = logging.getLogger(__name__)


@dataclass
class Decision:
    effect: str
    accepted: bool
    criteria: dict[str, bool]
    figures: dict[str, float]
    fit: FitResult
    before: Comparison
    holdout_variable: str
    status: str = ""  # "accepted", "partial" (explains part; something else remains), "rejected"

    STATUS_TEXT = {"accepted": "accepted", "partial": "explains part; something else remains",
                   "rejected": "not accepted", "indistinguishable": "not accepted: a look-alike fits as well"}

    @property
    def verdict(self) -> str:
        return self.STATUS_TEXT.get(self.status, self.status)

    @property
    def model(self) -> Model:
        return self.fit.comparison.model if self.accepted else self.before.model

    def reasons(self) -> str:
        f = self.figures
        return (f"held-out RMS z {f['holdout_before']:.2f} -> {f['holdout_after']:.2f}, "
                f"chi2 {f['chi2_before']:.1f} -> {f['chi2_after']:.1f}, delta BIC {f['delta_bic']:+.1f}, "
                f"delta AIC {f['delta_aic']:+.1f}, LR p = {f['p_value']:.2g} (Bonferroni x{f['n_candidates']:g}), "
                f"explains {f['explained']:.0%} of the misfit beyond noise, what remains p = {f['fit_p_value']:.2g} "
                f"against noise")


def holdout_variable(measurements: MeasurementSet) -> str:
    gravities = {c["gravity"] for c in measurements.conditions}
    if len(gravities) > 1:
        return "gravity"
    screws = {c["screw"] for c in measurements.conditions}
    if len(screws) > 1:
        return "screw"
    if len({c["rpm"] for c in measurements.conditions}) > 1:  # one screw at one gravity: its speeds
        return "rpm"
    raise ConfigError("measurements: held-out checks need two gravities, two screws or two rpm set-points")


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
        pred = predict_with(predictor, after.comparison.model.with_effects(values), sub.conditions, sub.outputs,
                            after.comparison.windows_at(held))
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
               holdout: str | None = None, refit_existing: bool = False, gof_alpha: float = GOF_ALPHA) -> Decision:
    """Fit ``effect`` into the model (or take ``fitted``) and accept it or not (module doc);
    ``refit_existing``: fit the model's effects again together with it (from their values and
    the new one's fit, if given)."""
    meas = before.measurements
    if refit_existing and any(n != effect for n in before.model.effects):
        names = [n for n in before.model.effects if n != effect] + [effect]
        f = fit(before, predictor, names, initial=fitted.effects if fitted is not None else None)
    else:
        f = refine(fitted, predictor) if fitted is not None else fit(before, predictor, [effect])
    f = profile_interval(f, predictor)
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
                   holdout_before=h_before, holdout_after=h_after, explained=explained,
                   fit_p_value=after.fit_p_value())
    criteria = dict(holdout_falls=h_after < h_before, bic_falls=figures["delta_bic"] < 0,
                    aic_falls=figures["delta_aic"] < 0, significant=p_value * n_candidates < alpha,
                    explains_most=explained >= min_explained, fits_to_noise=figures["fit_p_value"] >= gof_alpha)
    evidence = all(criteria[k] for k in ("holdout_falls", "bic_falls", "aic_falls", "significant"))
    # (4) is reported, not required: (5) asks what (4) asked, whether what remains is noise,
    # with its noise (a small misfit's share is noise itself: a second round's 69 % that left
    # p = 0.08 was a right pair)
    status = "accepted" if evidence and criteria["fits_to_noise"] else "partial" if evidence else "rejected"
    return Decision(effect, status == "accepted", criteria, figures, f, before, variable, status)
