"""Means and 95% intervals over seeds, with no dependency beyond numpy.

Means of unbounded quantities (rewards, steps) get Student's t interval. The t quantile is
exact for integer degrees of freedom: the t distribution's CDF has a closed form then
(Abramowitz & Stegun 26.7.3-4), inverted by bisection. Welch's interval for a difference of
means rounds its degrees of freedom down, which widens it slightly (conservative).

Rates (a proportion per seed, in [0, 1]: a rescue rate, a success) get the Wilson score
interval with one trial per seed (:func:`wilson_ci`), which stays inside [0, 1] where a t
interval does not (0.0 and 0.2 at two seeds: t gives [-1.17, 1.37]). With ``n`` seeds of
mean ``p`` it uses the variance ``p (1 - p) / n``, the largest any ``n`` values in [0, 1]
with that mean can have (the Bhatia-Davis inequality), so it is never narrower than the
normal interval from the seeds' own spread would be.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["Interval", "curve_ci", "diff_ci", "mean_ci", "normal_quantile", "t_quantile", "wilson_ci"]


def _t_cdf(t: float, df: int) -> float:
    """P(T <= t) for Student's t with integer ``df``."""
    theta = math.atan2(t, math.sqrt(df))
    s, c = math.sin(theta), math.cos(theta)
    if df % 2 == 1:
        term, acc = c, c if df > 1 else 0.0
        for k in range(3, df - 1, 2):  # c + (2/3) c^3 + (2*4)/(3*5) c^5 + ...
            term *= c * c * (k - 1) / k
            acc += term
        a = 2.0 / math.pi * (theta + s * acc) if df > 1 else 2.0 * theta / math.pi
    else:
        term, acc = 1.0, 1.0
        for k in range(2, df - 1, 2):  # 1 + (1/2) c^2 + (1*3)/(2*4) c^4 + ...
            term *= c * c * (k - 1) / k
            acc += term
        a = s * acc
    return 0.5 + 0.5 * a  # a = P(-t < T < t) carries the sign of t


def t_quantile(p: float, df: int) -> float:
    """The ``p`` quantile of Student's t with ``df >= 1`` degrees of freedom."""
    if df < 1:
        raise ValueError(f"t_quantile: df must be >= 1, got {df}")
    if not 0.0 < p < 1.0:
        raise ValueError(f"t_quantile: p must be in (0, 1), got {p}")
    lo, hi = -1e6, 1e6
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if _t_cdf(mid, df) < p:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


@dataclass(frozen=True)
class Interval:
    mean: float
    lo: float
    hi: float
    n: int

    def __str__(self) -> str:
        return f"{self.mean:.1f} [{self.lo:.1f}, {self.hi:.1f}]"


def mean_ci(values: np.ndarray | list[float], level: float = 0.95) -> Interval:
    """Mean and t interval; with one value the interval is just the value (no spread known)."""
    x = np.asarray(values, dtype=np.float64)
    n = len(x)
    if n == 0:
        raise ValueError("mean_ci: no values")
    m = float(x.mean())
    if n == 1:
        return Interval(m, m, m, 1)
    half = t_quantile(0.5 + level / 2, n - 1) * float(x.std(ddof=1)) / math.sqrt(n)
    return Interval(m, m - half, m + half, n)


def normal_quantile(p: float) -> float:
    """The ``p`` quantile of the standard normal distribution (bisection on ``math.erf``)."""
    if not 0.0 < p < 1.0:
        raise ValueError(f"normal_quantile: p must be in (0, 1), got {p}")
    lo, hi = -40.0, 40.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if 0.5 * (1.0 + math.erf(mid / math.sqrt(2.0))) < p:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def wilson_ci(values: np.ndarray | list[float], level: float = 0.95) -> Interval:
    """Mean of rates in [0, 1] (one per seed) and the Wilson score interval with one trial per
    seed: ``(p + z^2 / 2n +- z sqrt(p (1 - p) / n + z^2 / 4n^2)) / (1 + z^2 / n)``."""
    x = np.asarray(values, dtype=np.float64)
    n = len(x)
    if n == 0:
        raise ValueError("wilson_ci: no values")
    if np.any((x < 0.0) | (x > 1.0)) or np.any(np.isnan(x)):
        raise ValueError(f"wilson_ci: rates must be in [0, 1], got {x.tolist()}")
    p = float(x.mean())
    z = normal_quantile(0.5 + level / 2)
    z2 = z * z
    denom = 1.0 + z2 / n
    centre = (p + z2 / (2 * n)) / denom
    half = z / denom * math.sqrt(p * (1.0 - p) / n + z2 / (4 * n * n))
    # At p = 0 (or 1) the bound is exact; rounding would leave it 1e-17 off.
    lo = 0.0 if p == 0.0 else max(0.0, centre - half)
    hi = 1.0 if p == 1.0 else min(1.0, centre + half)
    return Interval(p, lo, hi, n)


def diff_ci(a: np.ndarray | list[float], b: np.ndarray | list[float], level: float = 0.95) -> Interval:
    """Mean of ``a`` minus mean of ``b`` with Welch's interval (independent samples)."""
    x, y = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    if len(x) < 2 or len(y) < 2:
        d = float(x.mean() - y.mean())
        return Interval(d, d, d, min(len(x), len(y)))
    vx, vy = x.var(ddof=1) / len(x), y.var(ddof=1) / len(y)
    d = float(x.mean() - y.mean())
    se = math.sqrt(vx + vy)
    if se == 0.0:
        return Interval(d, d, d, min(len(x), len(y)))
    df = (vx + vy) ** 2 / (vx**2 / (len(x) - 1) + vy**2 / (len(y) - 1))
    half = t_quantile(0.5 + level / 2, max(1, math.floor(df))) * se
    return Interval(d, d - half, d + half, min(len(x), len(y)))


def curve_ci(curves: np.ndarray, level: float = 0.95) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per-column mean and t interval of ``curves`` (seeds x points)."""
    c = np.asarray(curves, dtype=np.float64)
    m = c.mean(axis=0)
    n = c.shape[0]
    if n < 2:
        return m, m.copy(), m.copy()
    half = t_quantile(0.5 + level / 2, n - 1) * c.std(axis=0, ddof=1) / math.sqrt(n)
    return m, m - half, m + half
