"""Velocity-rpm fits and the granular gravity scaling laws (paper section 3).

Scaling (Slonaker et al. 2017, with the geometric factors r = s = 1 as the paper uses them):
at gravity g' = q g the same craft at rpm' = sqrt(q) rpm should travel at V' = sqrt(q) V and
draw P' = q^1.5 P, where V and P are its Earth velocity and power at rpm. The prediction for
a low-gravity run at rpm' therefore needs the Earth craft at rpm'/sqrt(q), read here off the
Earth runs (linear fit for velocity, linear interpolation for power).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class LineFit:
    slope: float
    intercept: float
    r_squared: float
    n: int
    slope_se: float = math.nan  # standard errors of the least-squares estimates (NaN under 3 points)
    intercept_se: float = math.nan

    def __call__(self, x):
        return self.slope * np.asarray(x, float) + self.intercept


def fit_line(x, y) -> LineFit:
    """Least-squares line y = slope x + intercept, with R^2 and the standard errors
    (``scipy.stats.linregress``); NaN where there are too few points."""
    from scipy.stats import linregress

    x, y = np.asarray(x, float), np.asarray(y, float)
    ok = np.isfinite(x) & np.isfinite(y)
    x, y = x[ok], y[ok]
    if x.shape[0] < 2 or np.ptp(x) == 0:
        return LineFit(math.nan, math.nan, math.nan, int(x.shape[0]))
    r = linregress(x, y)
    se = x.shape[0] > 2
    return LineFit(float(r.slope), float(r.intercept), float(r.rvalue**2), int(x.shape[0]),
                   float(r.stderr) if se else math.nan, float(r.intercept_stderr) if se else math.nan)


def gravity_ratio(g_m_s2: float, g_earth_m_s2: float = 9.81) -> float:
    return g_m_s2 / g_earth_m_s2


def earth_equivalent_rpm(rpm: float, q: float) -> float:
    return rpm / math.sqrt(q)


def predicted_velocity(earth_fit: LineFit, rpm: float, q: float) -> float:
    """Scaling-law velocity at rpm under gravity q g from the Earth velocity-rpm fit (in its units)."""
    return math.sqrt(q) * float(earth_fit(earth_equivalent_rpm(rpm, q)))


def predicted_power_w(earth_rpm, earth_power_w, rpm: float, q: float) -> float:
    """Scaling-law power at rpm under gravity q g, interpolating the Earth runs' power; NaN
    outside their rpm range (no extrapolation)."""
    x = earth_equivalent_rpm(rpm, q)
    order = np.argsort(earth_rpm)
    r, p = np.asarray(earth_rpm, float)[order], np.asarray(earth_power_w, float)[order]
    if r.shape[0] == 0 or x < r[0] - 1e-9 or x > r[-1] + 1e-9:
        return math.nan
    return q**1.5 * float(np.interp(x, r, p))
