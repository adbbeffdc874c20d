"""Rare events: P(violation) far below 1 / samples, by subset simulation (OpenTURNS).

Plain Monte Carlo needs n >= ln(1 - c) / ln(1 - p) clean samples for an upper bound p at
confidence c: 29 956 runs for 1e-4 at 95 %. Subset simulation (Au & Beck, Prob. Eng. Mech. 16,
2001; ``openturns.SubsetSampling``) writes the small probability as a product of conditional ones,
P(ρ < 0) = P(ρ < b1) P(ρ < b2 | ρ < b1) ..., each about ``conditional_probability`` (0.1), each
estimated from ``samples_per_level`` runs drawn by a Markov chain inside the previous level: about
N (1 + (1 - p0) L) runs for L levels, some 4 600 for 1e-4 at N = 1000.

The aleatory parameters are searched in standard normal space: z ~ N(0, I), x = F⁻¹(Φ(z)) through
each parameter's truncated quantile function (``Parameter.ppf``), so the estimate is of the spec's
distributions. A failed run counts as a violation (ρ = -SURROGATE_BIG), an infinite ρ is clipped
to ±SURROGATE_BIG (``methods.surrogate``).

The interval comes from OpenTURNS' coefficient of variation δ of the estimate (which accounts
for the correlation along each level's chains, its γ factors), taken as lognormal (the estimate is
positive and right-skewed): p exp(±z sqrt(ln(1 + δ²))). It is approximate, unlike the exact
binomial bounds of plain Monte Carlo, and says so in ``interval``: measured here on the 1e-4
Gaussian tail of tests/test_verify_verdicts.py over 100 seeds at N = 1000 per level, each
one-sided 95 % bound held in 90 % of the runs (a normal interval: upper 84 %, lower 95 %); the
estimate's spread was δ = 0.32 where OpenTURNS reported 0.29. Chains run in blocks of 100: with
one block of 1000 the reported δ (0.31) was less than half the measured spread (0.75).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy import stats

from .distributions import Parameter
from .methods import surrogate

__all__ = ["RareEventResult", "subset_simulation", "plain_mc_runs_for_bound"]


@dataclass
class RareEventResult:
    requirement: str
    p_violation: float
    p_lower: float
    p_upper: float
    confidence: float
    coefficient_of_variation: float
    n_evaluations: int
    levels: int
    thresholds: list[float]
    """ρ threshold of each level (the last is 0)."""
    interval: str = (
        "lognormal approximation from OpenTURNS' coefficient of variation (approximate: "
        "one-sided coverage measured 0.90 at a nominal 0.95)"
    )


def plain_mc_runs_for_bound(p: float, confidence: float = 0.95) -> int:
    """Clean Monte Carlo runs whose exact one-sided upper bound reaches ``p``: ln(1 - c) / ln(1 - p)."""
    return int(np.floor(np.log(1.0 - confidence) / np.log1p(-p))) + 1


def subset_simulation(
    params: list[Parameter],
    evaluate,
    name: str,
    folder: Path | None,
    *,
    seed: int = 0,
    samples_per_level: int = 1000,
    conditional_probability: float = 0.1,
    max_levels: int = 8,
    confidence: float = 0.95,
    batch: int = 100,
) -> RareEventResult:
    """P(ρ_name < 0) over the aleatory ``params`` by subset simulation; ``evaluate`` is a verify
    evaluator (a batch of points in, Samples out), called with ``batch`` points at a time."""
    import openturns as ot

    aleatory = [p for p in params if not p.epistemic]
    dim = len(aleatory)
    n_eval = 0
    calls = 0

    def g(z) -> np.ndarray:
        nonlocal n_eval, calls
        u = stats.norm.cdf(np.asarray(z, dtype=float))
        cols = [p.ppf(u[:, j]) for j, p in enumerate(aleatory)]
        new = [{p.key: float(c[i]) for p, c in zip(aleatory, cols)} for i in range(u.shape[0])]
        # one folder per block: a rerun with the same seed draws the same blocks and skips them
        samples = evaluate(new, None if folder is None else folder / f"block{calls:05d}")
        calls += 1
        n_eval += len(new)
        rho = [surrogate(-np.inf if s.rho is None else s.rho[name]) for s in samples]
        return np.asarray(rho, dtype=float).reshape(-1, 1)

    block = max(1, min(batch, 100, samples_per_level))  # see the module doc: longer blocks misreport δ
    fn = ot.PythonFunction(dim, 1, func_sample=g)
    event = ot.ThresholdEvent(ot.CompositeRandomVector(fn, ot.RandomVector(ot.Normal(dim))), ot.Less(), 0.0)
    ot.RandomGenerator.SetSeed(int(seed))
    algo = ot.SubsetSampling(event)
    algo.setMaximumOuterSampling(int(np.ceil(samples_per_level / block)))
    algo.setBlockSize(block)
    algo.setConditionalProbability(conditional_probability)
    algo.setMinimumProbability(conditional_probability**max_levels)
    algo.run()
    res = algo.getResult()
    p = float(res.getProbabilityEstimate())
    cov = float(res.getCoefficientOfVariation()) if p > 0 else float("inf")
    z = float(stats.norm.ppf(confidence))
    s_log = float(np.sqrt(np.log1p(cov**2))) if np.isfinite(cov) else np.inf
    lower = p * float(np.exp(-z * s_log)) if np.isfinite(s_log) else 0.0
    upper = min(1.0, p * float(np.exp(z * s_log))) if np.isfinite(s_log) else 1.0
    thresholds = [float(t) for t in algo.getThresholdPerStep()]
    return RareEventResult(name, p, lower, upper, confidence, cov, n_eval, int(algo.getStepsNumber()), thresholds)
