"""Significance tests of the report: one-tailed "row better than baseline", Welch's t-test over runs and a
paired t-test over the seeds both rows have (common random numbers)."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

__all__ = ["HIGHER_IS_BETTER", "better", "paired_less", "welch_less"]

HIGHER_IS_BETTER = frozenset({"return", "length", "walking_time", "distance", "mean_speed", "stairs_climbed",
                              "success", "min_clearance"})
"""Metrics where larger is better; every other metric is an error, a time or a cost (lower is better)."""


def welch_less(a: Sequence[float], b: Sequence[float]) -> float:
    """One-tailed Welch p-value for mean(a) < mean(b); NaN with fewer than two values on a side."""
    from scipy import stats  # deferred: slow to import, and only the report's tests of significance need it

    if len(a) < 2 or len(b) < 2:
        return math.nan
    return float(stats.ttest_ind(a, b, equal_var=False, alternative="less").pvalue)


def paired_less(a: dict[int, float], b: dict[int, float]) -> tuple[float, float, int]:
    """Paired t-test over the seeds both have: ``(mean difference a − b, one-tailed p for a < b, n)``."""
    from scipy import stats  # deferred: slow to import, and only the report's tests of significance need it

    common = sorted(set(a) & set(b))
    if len(common) < 2:
        return math.nan, math.nan, len(common)
    x, y = np.array([a[s] for s in common]), np.array([b[s] for s in common])
    if np.allclose(x, y):
        return float(np.mean(x - y)), math.nan, len(common)
    return float(np.mean(x - y)), float(stats.ttest_rel(x, y, alternative="less").pvalue), len(common)


def better(metric: str, a: dict[int, float], b: dict[int, float]) -> tuple[float, tuple[float, float, int]]:
    """One-tailed "a better than b" in the metric's direction (:data:`HIGHER_IS_BETTER`): the Welch p-value
    and the paired ``(mean difference a − b, p, n)`` over common seeds."""
    if metric in HIGHER_IS_BETTER:
        neg = lambda d: {k: -v for k, v in d.items()}  # noqa: E731
        p = welch_less(list(neg(a).values()), list(neg(b).values()))
        diff, pp, n = paired_less(neg(a), neg(b))
        return p, (-diff, pp, n)
    return welch_less(list(a.values()), list(b.values())), paired_less(a, b)
