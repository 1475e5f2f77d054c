"""Small, dependency-free statistics for the sweep's tables (no SciPy needed).

Student-t confidence intervals, Wilson score intervals for proportions, the Mann-Whitney U rank test (normal
approximation with tie and continuity corrections, as ``scipy.stats.
mannwhitneyu(method="asymptotic")``), the Kruskal-Wallis H test and Holm's
correction. ``tests/test_experiments.py`` checks them against SciPy when it
is installed.
"""

from __future__ import annotations

import functools
import math

import numpy as np


def _betacf(a: float, b: float, x: float) -> float:
    """Continued fraction of the incomplete beta function (Numerical Recipes)."""
    tiny, qab, qap, qam = 1e-300, a + b, a + 1.0, a - 1.0
    c, d = 1.0, 1.0 - qab * x / qap
    d = 1.0 / (d if abs(d) > tiny else tiny)
    h = d
    for m in range(1, 300):
        m2 = 2 * m
        aa = m * (b - m) * x / ((qam + m2) * (a + m2))
        d = 1.0 + aa * d
        d = 1.0 / (d if abs(d) > tiny else tiny)
        c = 1.0 + aa / c
        c = c if abs(c) > tiny else tiny
        h *= d * c
        aa = -(a + m) * (qab + m) * x / ((a + m2) * (qap + m2))
        d = 1.0 + aa * d
        d = 1.0 / (d if abs(d) > tiny else tiny)
        c = 1.0 + aa / c
        c = c if abs(c) > tiny else tiny
        de = d * c
        h *= de
        if abs(de - 1.0) < 1e-15:
            break
    return h


def betainc(a: float, b: float, x: float) -> float:
    """Regularized incomplete beta ``I_x(a, b)``."""
    if x <= 0.0:
        return 0.0
    if x >= 1.0:
        return 1.0
    lbt = math.lgamma(a + b) - math.lgamma(a) - math.lgamma(b) + a * math.log(x) \
        + b * math.log1p(-x)
    if x < (a + 1.0) / (a + b + 2.0):
        return math.exp(lbt) * _betacf(a, b, x) / a
    return 1.0 - math.exp(lbt) * _betacf(b, a, 1.0 - x) / b


def t_cdf(x: float, df: float) -> float:
    """CDF of Student's t with ``df`` degrees of freedom."""
    tail = 0.5 * betainc(df / 2.0, 0.5, df / (df + x * x))
    return 1.0 - tail if x > 0 else tail


@functools.lru_cache(maxsize=256)
def t_quantile(p: float, df: float) -> float:
    """Inverse of :func:`t_cdf` (bisection; ``0 < p < 1``)."""
    lo, hi = -1e3, 1e3
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if t_cdf(mid, df) < p:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def gammaincc(a: float, x: float) -> float:
    """Regularized upper incomplete gamma ``Q(a, x)``."""
    if x <= 0.0:
        return 1.0
    gln = math.lgamma(a)
    if x < a + 1.0:
        ap, s, d = a, 1.0 / a, 1.0 / a
        for _ in range(1000):
            ap += 1.0
            d *= x / ap
            s += d
            if abs(d) < abs(s) * 1e-15:
                break
        return 1.0 - s * math.exp(-x + a * math.log(x) - gln)
    tiny = 1e-300
    b = x + 1.0 - a
    c, d = 1.0 / tiny, 1.0 / b
    h = d
    for i in range(1, 1000):
        an = -i * (i - a)
        b += 2.0
        d = an * d + b
        d = 1.0 / (d if abs(d) > tiny else tiny)
        c = b + an / c
        c = c if abs(c) > tiny else tiny
        de = d * c
        h *= de
        if abs(de - 1.0) < 1e-15:
            break
    return math.exp(-x + a * math.log(x) - gln) * h


def norm_sf(z: float) -> float:
    """Upper tail of the standard normal."""
    return 0.5 * math.erfc(z / math.sqrt(2.0))


def mean_ci(x: np.ndarray, axis: int = 0, level: float = 0.95,
            bounds: tuple[float | None, float | None] = (None, None)
            ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mean and the Student-t ``level`` CI along ``axis``: (mean, low, high).

    With one sample the interval is the point itself. ``bounds`` ``(lo, hi)``
    is the range of the quantity (``None``: unbounded on that side); the
    interval is clipped to it, since a symmetric t-interval of a skewed sample
    near a bound (say captured steps of a team that rarely captures) reaches
    past values the quantity cannot take.
    """
    x = np.asarray(x, np.float64)
    n = x.shape[axis]
    m = x.mean(axis=axis)
    if n < 2:
        return m, m.copy(), m.copy()
    half = t_quantile(0.5 + level / 2, n - 1) * x.std(axis=axis, ddof=1) / math.sqrt(n)
    lo, hi = bounds
    if lo is None and hi is None:
        return m, m - half, m + half
    return m, np.clip(m - half, lo, hi), np.clip(m + half, lo, hi)


def wilson_ci(x: np.ndarray, level: float = 0.95) -> tuple[float, float, float]:
    """Fraction of ones in the 0/1 sample ``x`` and its Wilson score ``level`` interval.

    Unlike a Student-t interval on 0/1 values, the Wilson interval stays inside
    [0, 1] and is not degenerate at 0 or n successes.
    """
    x = np.asarray(x, np.float64).ravel()
    n = len(x)
    if n == 0:
        return math.nan, math.nan, math.nan
    p = float(x.mean())
    z = math.sqrt(2.0) * _erfinv(level)
    denom = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    # The interval holds p exactly (rounding at p = 0 or 1 could put an end a hair past it).
    return p, max(0.0, min(p, centre - half)), min(1.0, max(p, centre + half))


def _erfinv(y: float) -> float:
    """Inverse error function on (-1, 1) (bisection on ``math.erf``)."""
    lo, hi = -6.0, 6.0
    for _ in range(100):
        mid = 0.5 * (lo + hi)
        if math.erf(mid) < y:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def rankdata(x: np.ndarray) -> np.ndarray:
    """Ranks 1..n, ties get their average rank."""
    x = np.asarray(x, np.float64)
    order = np.argsort(x, kind="mergesort")
    ranks = np.empty(len(x))
    xs = x[order]
    i = 0
    while i < len(x):
        j = i
        while j + 1 < len(x) and xs[j + 1] == xs[i]:
            j += 1
        ranks[order[i:j + 1]] = 0.5 * (i + j) + 1.0
        i = j + 1
    return ranks


def _tie_term(x: np.ndarray) -> float:
    _, counts = np.unique(x, return_counts=True)
    return float((counts ** 3 - counts).sum())


def mann_whitney(a: np.ndarray, b: np.ndarray) -> tuple[float, float]:
    """Two-sided Mann-Whitney U test: ``(U of a, p)`` (normal approx., tie and
    continuity corrected)."""
    a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
    n1, n2 = len(a), len(b)
    n = n1 + n2
    r = rankdata(np.concatenate([a, b]))
    u1 = float(r[:n1].sum() - n1 * (n1 + 1) / 2)
    mu = n1 * n2 / 2
    var = n1 * n2 / 12 * ((n + 1) - _tie_term(np.concatenate([a, b])) / (n * (n - 1)))
    if var <= 0:
        return u1, 1.0
    z = (abs(u1 - mu) - 0.5) / math.sqrt(var)
    return u1, min(1.0, 2 * norm_sf(max(z, 0.0)))


def kruskal(*groups: np.ndarray) -> tuple[float, float]:
    """Kruskal-Wallis H test over ``groups``: ``(H, p)`` (chi-square approx.)."""
    groups = [np.asarray(g, np.float64) for g in groups]
    allx = np.concatenate(groups)
    n = len(allx)
    r = rankdata(allx)
    h, start = 0.0, 0
    for g in groups:
        h += r[start:start + len(g)].sum() ** 2 / len(g)
        start += len(g)
    h = 12.0 / (n * (n + 1)) * h - 3 * (n + 1)
    ties = 1.0 - _tie_term(allx) / (n ** 3 - n)
    if ties <= 0:
        return 0.0, 1.0
    h /= ties
    return h, gammaincc((len(groups) - 1) / 2.0, h / 2.0)


def holm(pvalues: list[float]) -> list[float]:
    """Holm-Bonferroni adjusted p-values, in the input order."""
    m = len(pvalues)
    order = sorted(range(m), key=lambda i: pvalues[i])
    out = [0.0] * m
    running = 0.0
    for rank, i in enumerate(order):
        running = max(running, min(1.0, (m - rank) * pvalues[i]))
        out[i] = running
    return out
