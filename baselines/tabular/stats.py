"""Means and 95% intervals over seeds (Student t), with no dependency beyond numpy.

The t quantile is exact for integer degrees of freedom: the t distribution's CDF has a
closed form then (Abramowitz & Stegun 26.7.3-4), inverted by bisection. Welch's interval
for a difference of means rounds its degrees of freedom down, which widens it slightly
(conservative).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["Interval", "curve_ci", "diff_ci", "mean_ci", "t_quantile"]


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
