"""The band of a few-sample set through its paired many-sample set (robust_core.cv_band), against
the known quantiles of a linear-Gaussian pair: Y = 1 + 2 X + E, X ~ N(0, 1), E ~ N(0, 0.5²), so
Y ~ N(1, 4.25) and q95(Y) = 1 + 1.645 √4.25 (scipy)."""

from __future__ import annotations

import math

import numpy as np
from scipy import stats

from robust_core.cv_band import paired_band
from robust_core.uncertainty import band

Q95 = 1.0 + stats.norm.ppf(0.95) * math.sqrt(4.25)
Q05 = 1.0 - stats.norm.ppf(0.95) * math.sqrt(4.25)


def _draw(rng, n=200, m=15):
    x = rng.normal(0.0, 1.0, n)
    y = 1.0 + 2.0 * x[:m] + rng.normal(0.0, 0.5, m)
    return x, list(zip(x[:m], y))


def test_fifteen_pairs_bound_the_quantiles_the_fifteen_alone_cannot():
    x, pairs = _draw(np.random.default_rng(0))
    own = band([y for _, y in pairs])
    assert own["p95_ci"][1] == math.inf and own["p05_ci"][0] == -math.inf  # 15 < 59 samples
    got = paired_band(x, pairs)
    assert got["p05_ci"][0] <= got["p05"] <= got["p05_ci"][1] and math.isfinite(got["p95_ci"][1])
    assert got["r2"] > 0.9 and "control variates" in got["method"]


def test_the_intervals_cover_the_true_quantiles_about_as_often_as_they_say():
    """90 % percentile-bootstrap intervals: measured coverage over 150 repetitions at least 80 %
    at both ends (the bootstrap is approximate at 15 pairs; 3 binomial sigmas below 90 % is 82 %)."""
    rng = np.random.default_rng(1)
    hit95 = hit05 = 0
    n = 150
    for k in range(n):
        x, pairs = _draw(rng)
        b = paired_band(x, pairs, seed=k)
        hit95 += b["p95_ci"][0] <= Q95 <= b["p95_ci"][1]
        hit05 += b["p05_ci"][0] <= Q05 <= b["p05_ci"][1]
    assert hit95 / n >= 0.80 and hit05 / n >= 0.80, (hit05 / n, hit95 / n)


def test_too_few_pairs_fall_back_to_the_sets_own_order_statistics():
    x, pairs = _draw(np.random.default_rng(2), m=4)
    got = paired_band(x, pairs)
    assert got["r2"] is None and got["n"] == 4 and got["p95_ci"][1] == math.inf


def test_a_magnitude_is_not_carried_below_its_support():
    """y = |x| - 1 + noise crosses 0 in the linear carry-over; with low = 0 no quantile or bound is below 0."""
    rng = np.random.default_rng(3)
    x = rng.normal(0.0, 1.0, 200)
    pairs = [(u, max(0.0, 0.5 * u + 0.2 + rng.normal(0.0, 0.3))) for u in x[:15]]
    free = paired_band(x, pairs)
    clipped = paired_band(x, pairs, low=0.0)
    assert free["p05"] < 0.0 and clipped["p05"] >= 0.0 and clipped["p05_ci"][0] >= 0.0
    assert clipped["p95"] == free["p95"]  # the upper quantile is untouched
