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
