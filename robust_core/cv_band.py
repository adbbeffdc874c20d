"""The band of a few-sample run set through a many-sample one it is paired with (control variates).

An epistemic vertex of the validation runs m samples (about 10-20: each costs ten co-simulations)
whose aleatory draws are those of the first m of the nominal set's n (common random numbers:
sample i draws the same values in both). With m that small the order statistics cannot bound a
5 % or 95 % quantile at all (P(all m above q05) = 0.95^m is above 0.05 for m < 59), so a vertex
could never show a paper value outside its band. The pairs carry what the nominal set knows:
with the vertex's value y_i and the nominal's x_i of sample i, the regression y = a + b x + e on
the m pairs carries the nominal set's n values over to the vertex, Y = a + b X + E, X from the n
nominal values and E from the m residuals (the control-variate quantile estimator of Hesterberg &
Nelson 1998, "Control variates for probability and quantile estimation", Management Science
44(9), in its regression form). The quantiles of Y are those of the n x m values a + b x_j + e_k;
their 90 % intervals a percentile bootstrap over both sets (pairs and nominal values resampled).
Assumption: the vertex's statistic is linear in the nominal's plus noise independent of it (R²
is returned beside the band; with R² near 0 the band degrades to the residuals' own spread about
the regression, which the bootstrap then shows as wide).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from .uncertainty import BAND_CI, BAND_HIGH, BAND_LOW, band

__all__ = ["paired_band", "MIN_PAIRS", "BOOTSTRAP"]

MIN_PAIRS = 5
"""Fewer pairs than this: the set's own order statistics (robust_core.uncertainty.band)."""
BOOTSTRAP = 400
"""Bootstrap replicates of the intervals (their 5 % ends move by about 1 % of the width between
seeds at 400)."""


def _quantiles(x: np.ndarray, pairs_x: np.ndarray, pairs_y: np.ndarray, low: float) -> tuple[np.ndarray, float]:
    """(q05, median, q95) of a + b x_j + e_k (at least ``low``), and R² of the fit on the pairs."""
    sx = pairs_x.std()
    b = float(np.cov(pairs_x, pairs_y, bias=True)[0, 1] / sx**2) if sx > 0 else 0.0
    a = float(pairs_y.mean() - b * pairs_x.mean())
    e = pairs_y - (a + b * pairs_x)
    sy = pairs_y.var()
    r2 = float(1.0 - e.var() / sy) if sy > 0 else 1.0
    grid = np.maximum((a + b * x)[:, None] + e[None, :], low)
    return np.quantile(grid, (BAND_LOW, 0.5, BAND_HIGH)), r2


def paired_band(
    nominal: Sequence[float], pairs: Sequence[tuple[float, float]], seed: int = 0, low: float = -np.inf
) -> dict[str, Any]:
    """The band of :func:`robust_core.uncertainty.band` (median, p05, p95, n, p05_ci, p95_ci) of a
    set known through ``pairs`` (x_i nominal, y_i this set's, one per shared sample) and the
    nominal set's values ``nominal`` (module docstring); with ``r2`` and ``method``. ``low``: the
    statistic's lower support (0 for a magnitude: the linear carry-over must not reach below
    it). NaNs dropped; fewer than MIN_PAIRS pairs: the set's own order statistics."""
    x = np.asarray([v for v in nominal if v is not None and np.isfinite(v)], dtype=float)
    p = np.asarray([(u, v) for u, v in pairs if np.isfinite(u) and np.isfinite(v)], dtype=float).reshape(-1, 2)
    if len(p) < MIN_PAIRS or len(x) <= len(p):
        out = band([v for _, v in pairs])
        return {**out, "r2": None, "method": "order statistics of the set's own samples"}
    (q05, q50, q95), r2 = _quantiles(x, p[:, 0], p[:, 1], low)
    rng = np.random.default_rng(seed)
    boot = np.empty((BOOTSTRAP, 3))
    for k in range(BOOTSTRAP):
        pk = p[rng.integers(0, len(p), len(p))]
        boot[k], _ = _quantiles(x[rng.integers(0, len(x), len(x))], pk[:, 0], pk[:, 1], low)
    tail = (1.0 - BAND_CI) / 2
    lo, hi = np.quantile(boot, (tail, 1.0 - tail), axis=0)
    return {
        "median": float(q50),
        "p05": float(q05),
        "p95": float(q95),
        "n": int(len(p)),
        "p05_ci": [float(lo[0]), float(hi[0])],
        "p95_ci": [float(lo[2]), float(hi[2])],
        "r2": r2,
        "method": f"control variates on {len(x)} paired nominal samples ({len(p)} pairs, R² {r2:.2f})",
    }
