"""Exact (Clopper-Pearson) bounds of a binomial proportion: the one implementation behind
robust verify's verdicts and robust validate's contact-loss probability.

Clopper & Pearson (Biometrika 26, 1934): with k events in n trials, the bounds are beta
quantiles, lower = B⁻¹(α; k, n - k + 1) (0 when k = 0) and upper = B⁻¹(1 - α; k + 1, n - k) (1 when
k = n); a two-sided interval at confidence c takes α = (1 - c) / 2 at each end, a one-sided bound
α = 1 - c.
"""

from __future__ import annotations

from scipy.special import betaincinv

__all__ = ["one_sided_bounds", "clopper_pearson"]


def one_sided_bounds(k: int, n: int, confidence: float = 0.95) -> tuple[float, float]:
    """(lower, upper), each a one-sided bound at ``confidence``: P(p >= lower) >= confidence and
    P(p <= upper) >= confidence. With k = 0 the upper bound is 1 - (1 - confidence)^(1/n), the
    "rule of three" 3/n at 95 %. No trial: (0, 1)."""
    if n <= 0:
        return 0.0, 1.0
    a = 1.0 - confidence
    lower = 0.0 if k <= 0 else float(betaincinv(k, n - k + 1, a))
    upper = 1.0 if k >= n else float(betaincinv(k + 1, n - k, confidence))
    return lower, upper


def clopper_pearson(k: int, n: int, confidence: float = 0.95) -> tuple[float, float]:
    """The two-sided exact interval at ``confidence``: the one-sided bounds at (1 + confidence) / 2."""
    return one_sided_bounds(k, n, (1.0 + confidence) / 2.0)
