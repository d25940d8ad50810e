"""Summary statistics with 95% confidence intervals (Student's t), no SciPy needed."""

from __future__ import annotations

import math
from typing import Sequence

__all__ = ["summary", "t_975"]

# t_{0.975, df} for df = 1 .. 30
_T975 = (12.7062, 4.3027, 3.1824, 2.7764, 2.5706, 2.4469, 2.3646, 2.3060, 2.2622, 2.2281,
         2.2010, 2.1788, 2.1604, 2.1448, 2.1314, 2.1199, 2.1098, 2.1009, 2.0930, 2.0860,
         2.0796, 2.0739, 2.0687, 2.0639, 2.0595, 2.0555, 2.0518, 2.0484, 2.0452, 2.0423)


def t_975(df: int) -> float:
    """The two-sided 95% Student t quantile; a Cornish-Fisher expansion beyond the table."""
    if df < 1:
        return math.nan
    if df <= len(_T975):
        return _T975[df - 1]
    z = 1.959963984540054
    return z + (z ** 3 + z) / (4 * df) + (5 * z ** 5 + 16 * z ** 3 + 3 * z) / (96 * df ** 2)


def summary(values: Sequence[float]) -> dict[str, float | list[float]]:
    """mean, sample std and the 95% CI of the mean; std and the CI are NaN (null in results.json)
    with fewer than 2 values. Values are scaled by the largest before squaring, so returns near
    the float range (huge penalties) do not overflow."""
    n = len(values)
    mean = math.fsum(values) / n if n else math.nan
    if n < 2:
        return {"mean": mean, "std": math.nan, "ci95": [math.nan, math.nan], "n": n}
    scale = max(abs(v - mean) for v in values) or 1.0
    std = scale * math.sqrt(math.fsum(((v - mean) / scale) ** 2 for v in values) / (n - 1))
    half = t_975(n - 1) * std / math.sqrt(n)
    return {"mean": mean, "std": std, "ci95": [mean - half, mean + half], "n": n}
