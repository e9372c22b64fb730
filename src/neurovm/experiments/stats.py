"""Summary statistics of trial records (means, standard errors, rates); standard library only."""

from __future__ import annotations

import math


def mean(xs: list[float]) -> float | None:
    return sum(xs) / len(xs) if xs else None


def standard_error(xs: list[float]) -> float | None:
    """Standard error of the mean (sample standard deviation / sqrt(n)); 0 for one value."""
    n = len(xs)
    if n < 2:
        return 0.0 if n == 1 else None
    m = sum(xs) / n
    return math.sqrt(sum((x - m) ** 2 for x in xs) / (n - 1) / n)


def rate(counts: list[int], seconds: list[float]) -> float | None:
    """Total count per total second (e.g. ticks/s over many episodes)."""
    s = sum(seconds)
    return sum(counts) / s if s > 0 else None


# two-sided 95 % quantiles of Student's t for 1..30 degrees of freedom
_T975 = (12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179,
         2.160, 2.145, 2.131, 2.120, 2.110, 2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064,
         2.060, 2.056, 2.052, 2.048, 2.045, 2.042)


def t_quantile_975(df: int) -> float:
    """The 0.975 quantile of Student's t with ``df`` degrees of freedom (a table to 30, then
    the Cornish-Fisher expansion around the normal's 1.95996, within 1e-4 there)."""
    if df < 1:
        return math.inf
    if df <= len(_T975):
        return _T975[df - 1]
    z = 1.959963984540054
    return (z + (z**3 + z) / (4 * df) + (5 * z**5 + 16 * z**3 + 3 * z) / (96 * df**2)
            + (3 * z**7 + 19 * z**5 + 17 * z**3 - 15 * z) / (384 * df**3))


def mean_ci(xs: list[float]) -> dict:
    """Mean, standard error and the 95 % t interval of ``xs`` (e.g. paired differences)."""
    n = len(xs)
    m = mean(xs)
    se = standard_error(xs)
    if m is None or se is None:
        return {"n": n, "mean": None, "se": None, "ci_low": None, "ci_high": None}
    if n < 2:  # one value: no interval
        return {"n": n, "mean": m, "se": None, "ci_low": None, "ci_high": None}
    half = t_quantile_975(n - 1) * se
    return {"n": n, "mean": m, "se": se, "ci_low": m - half, "ci_high": m + half}


def json_finite(x):
    """``x`` (nested dicts, lists, tuples) with NaN and infinities as None: what a summary
    file writes, so it stays strict JSON (a diagnostic with nothing to compare, a rate whose
    sum overflowed)."""
    if isinstance(x, float) and not math.isfinite(x):
        return None
    if isinstance(x, dict):
        return {k: json_finite(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [json_finite(v) for v in x]
    return x
