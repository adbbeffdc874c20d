"""The three questions asked of every requirement over the uncertain parameters.

- :func:`monte_carlo`: P(violation) from N independent samples of the parameters' distributions,
  with its exact 95 % Clopper-Pearson interval; the worst samples.
- :func:`falsify`: a global optimiser (nevergrad) over the parameters' box [low, high] minimising
  ρ; the smallest ρ found and its point (the counterexample when ρ < 0).
- :func:`sobol`: first-order and total Sobol indices of ρ (SALib: Saltelli's design on the
  Sobol' sequence, Jansen/Saltelli estimators), for the parameters' distributions; it costs
  N (D + 2) evaluations for D parameters and base N.

Each takes an evaluator (``verify.evaluate``): a batch of points in, one Sample per point out.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .distributions import Parameter, clopper_pearson, sample_unit, to_points
from .evaluate import Sample, rho_or_nan, violated
from .spec import DEFAULT_OPTIMIZER

__all__ = [
    "McResult",
    "monte_carlo",
    "FalsificationResult",
    "falsify",
    "surrogate",
    "start_points",
    "SobolResult",
    "sobol",
    "mc_points",
    "sobol_points",
    "epistemic_corners",
]


@dataclass
class McResult:
    n: int
    n_violations: int
    n_failed: int
    p_violation: float
    ci_low: float
    ci_high: float
    worst: list[Sample]
    """The worst samples, lowest ρ first (failed samples first of all)."""
    rhos: list[float]


def mc_points(params: list[Parameter], n: int, seed: int) -> list[dict[str, float]]:
    """N independent samples of the aleatory parameters (inverse CDF of seeded uniforms); the
    first m of N are the m samples of the same seed (a sequential plan extends its prefix)."""
    params = [p for p in params if not p.epistemic]
    return to_points(params, sample_unit(n, len(params), seed)) if params else [{} for _ in range(n)]


def epistemic_corners(params: list[Parameter]) -> list[dict[str, float]]:
    """Every corner of the epistemic parameters' box ([{}] without any): the outer loop's design."""
    import itertools

    epi = [p for p in params if p.epistemic]
    return [
        {p.key: (p.low, p.high)[b] for p, b in zip(epi, bits)} for bits in itertools.product((0, 1), repeat=len(epi))
    ]


def monte_carlo(samples: list[Sample], names, n_worst: int = 3, failures: str = "violation") -> dict[str, McResult]:
    """P(violation) of each requirement in ``names`` over evaluated Monte Carlo ``samples``, with
    the two-sided 95 % Clopper-Pearson interval (the verdict's one-sided bounds are ``verify.decide``'s).
    A failed sample counts as a violation (``failures`` = "violation") or is left out of n ("exclude")."""
    out = {}
    n_failed = sum(s.rho is None for s in samples)
    counted = samples if failures == "violation" else [s for s in samples if s.rho is not None]
    n = len(counted)
    for name in names:
        k = sum(violated(s, name) for s in counted)
        lo, hi = clopper_pearson(k, n)
        order = sorted(samples, key=lambda s: -math.inf if s.rho is None else s.rho[name])
        out[name] = McResult(
            n, k, n_failed, k / n if n else math.nan, lo, hi, order[:n_worst], [rho_or_nan(s, name) for s in samples]
        )
    return out


@dataclass
class FalsificationResult:
    requirement: str
    budget: int
    n_evaluations: int
    min_rho: float
    """Smallest ρ found (-inf: a failed co-simulation was found)."""
    best: Sample | None
    falsified: bool
    history: list[float] = field(default_factory=list)
    restarts: int = 1
    stopped_by: str = "budget"
    """'budget', 'violation' (stop_at_violation) or 'wall time'."""


SURROGATE_BIG = 1e12
"""|ρ| given to the optimiser for an infinite ρ: +inf (no crossover, a window with no sample) is a
very good point, -inf or a failed run a very bad one; finite and ordered, as optimisers need."""


def surrogate(rho: float) -> float:
    """The finite cost the optimiser minimises for ρ: ρ itself, ±SURROGATE_BIG for ±inf, and
    -SURROGATE_BIG for NaN (a failed run, which counts as a violation found)."""
    if math.isnan(rho):
        return -SURROGATE_BIG
    return max(-SURROGATE_BIG, min(SURROGATE_BIG, rho))


def start_points(
    params: list[Parameter], budget: int, start: dict[str, float] | None, worst: list[dict[str, float]] = ()
) -> list[np.ndarray]:
    """The searches' first candidates in the unit cube: the nominal point, the worst Monte Carlo
    samples, and the box's corners: all 2^D of them when they take at most half the budget (ρ is
    often monotone in a parameter, so its extremes sit in corners; Breach and S-TaLiRo seed
    likewise), else the corners nearest the worst samples (each coordinate rounded to its end)."""
    import itertools

    lo = np.array([p.low for p in params])
    span = np.array([p.high - p.low for p in params])
    unit = lambda v: np.clip((np.array([v[p.key] for p in params]) - lo) / span, 0.0, 1.0)
    seeds = [0.5 * np.ones(len(params)) if start is None else unit(start)]
    seeds += [unit(w) for w in worst]
    if 2 ** len(params) <= budget // 2:
        seeds += [np.array(c, dtype=float) for c in itertools.product((0.0, 1.0), repeat=len(params))]
    else:
        seeds += [np.round(unit(w)) for w in worst]
    out: list[np.ndarray] = []
    for s_ in seeds:
        if not any(np.array_equal(s_, o) for o in out):
            out.append(s_)
    return out


def falsify(
    params: list[Parameter],
    evaluate,
    name: str,
    budget: int,
    folder: Path | None,
    *,
    optimizer: str = DEFAULT_OPTIMIZER,
    seed: int = 0,
    stop_at_violation: bool = True,
    batch: int = 2,
    start: dict[str, float] | None = None,
    restarts: int = 1,
    max_wall_s: float | None = None,
    worst: list[dict[str, float]] = (),
) -> FalsificationResult:
    """Minimise requirement ``name``'s ρ over the box of ``params`` with nevergrad.

    ``restarts`` independent searches of ``budget`` evaluations each (seeds ``seed``, ``seed`` + 1,
    ...), in the unit cube (x = low + u (high - low)), ``batch`` candidates at a time (the workers).
    The first search starts from :func:`start_points` (nominal, worst Monte Carlo samples, corners);
    the optimiser proposes the rest. ρ reaches it through :func:`surrogate`. With
    ``stop_at_violation`` the searches end after the batch that found ρ < 0; with ``max_wall_s``
    after the batch that passed that wall time."""
    import time

    lo = np.array([p.low for p in params])
    hi = np.array([p.high for p in params])
    # CMA-ES warns that a suggested (injected) point is not one it would have sampled: that is the intent
    warnings.filterwarnings("ignore", message=r"(?s).*orphanated injected solution")
    points: list[dict[str, float]] = []
    best: Sample | None = None
    best_rho = math.inf
    history: list[float] = []
    t0 = time.perf_counter()
    stopped = "budget"
    for restart in range(restarts):
        seeds = start_points(params, budget, start, worst) if restart == 0 else []
        opt = unit_box_optimizer(optimizer, len(params), seeds, seed + restart, budget, batch)
        asked = 0
        while asked < budget and stopped == "budget":
            k = min(batch, budget - asked)
            cands = ask_batch(opt, k, seeds)
            asked += k
            points.extend(
                {p.key: float(lo[i] + np.clip(c.value[i], 0, 1) * (hi[i] - lo[i])) for i, p in enumerate(params)}
                for c in cands
            )
            results = evaluate(points, folder, True)[-k:]
            best, best_rho = _tell(opt, cands, results, name, history, best, best_rho)
            if best_rho < 0 and stop_at_violation:
                stopped = "violation"
            elif max_wall_s is not None and time.perf_counter() - t0 > max_wall_s:
                stopped = "wall time"
        if stopped != "budget":
            break
    return FalsificationResult(name, budget, len(points), best_rho, best, best_rho < 0, history, restarts, stopped)


def unit_box_optimizer(optimizer: str, n: int, seeds: list, seed: int, budget: int, batch: int):
    """A nevergrad optimiser of ``n`` values in the unit box, started at the first seed point."""
    import nevergrad as ng

    # sigma 1/6: the unit box spans 6 sigma, as nevergrad advises for bounded arrays
    par = ng.p.Array(init=seeds[0] if seeds else 0.5 * np.ones(n)).set_mutation(sigma=1.0 / 6.0)
    par.set_bounds(0.0, 1.0)
    par.random_state = np.random.RandomState(seed)
    return ng.optimizers.registry[optimizer](parametrization=par, budget=budget, num_workers=max(1, batch))


def ask_batch(opt, k: int, seeds: list) -> list:
    """``k`` candidates, each after the next seed point (taken from ``seeds``) is suggested."""
    cands = []
    for _ in range(k):
        if seeds:
            opt.suggest(seeds.pop(0))
        cands.append(opt.ask())
    return cands


def _tell(opt, cands: list, results: list, name: str, history: list[float], best, best_rho: float):
    """Each candidate's ρ (a failed run: -inf) told to the optimiser through :func:`surrogate`
    and appended to ``history``: returns the best sample and its ρ so far."""
    for c, s in zip(cands, results):
        r = -math.inf if s.rho is None else s.rho[name]
        history.append(r)
        opt.tell(c, surrogate(r))
        if best is None or r < best_rho:
            best, best_rho = s, r
    return best, best_rho


@dataclass
class SobolResult:
    names: list[str]
    first: dict[str, float]
    total: dict[str, float]
    first_conf: dict[str, float]
    """Half-width of the 95 % bootstrap interval of each first-order index (SALib's S1_conf)."""
    total_conf: dict[str, float]
    n_base: int
    n_evaluations: int
    n_failed: int
    unresolved: list[str] = field(default_factory=list)
    """Parameters whose indices the design cannot resolve (see :func:`sobol`)."""
    n_base_needed: int | None = None
    """A base N that would resolve them (the interval shrinks as 1 / sqrt(N))."""


SOBOL_CONF_MAX = 0.1
"""An index is resolved when its 95 % interval's half-width is at most this (indices lie in [0, 1])."""


def sobol_points(params: list[Parameter], n_base: int, seed: int) -> tuple[dict, list[dict[str, float]]]:
    """SALib's problem on the unit cube and Saltelli's N (D + 2) points mapped through the inverse
    CDFs (an epistemic interval taken as uniform: for the ranking of influence only)."""
    from SALib.sample import sobol as sobol_sample

    problem = {"num_vars": len(params), "names": [p.key for p in params], "bounds": [[0.0, 1.0]] * len(params)}
    u = sobol_sample.sample(problem, n_base, calc_second_order=False, seed=seed)
    return problem, to_points(params, u)


def _bootstrap_seed(seed: int) -> int:
    """A non-zero seed derived from ``seed``: SALib seeds its bootstrap only for a truthy seed (0
    would leave it on numpy's global, unseeded generator)."""
    return int(np.random.SeedSequence(seed).generate_state(1)[0]) | 1


def sobol(problem: dict, samples: list[Sample], names, n_base: int, seed: int = 0) -> dict[str, SobolResult]:
    """Sobol indices of each requirement's ρ from the evaluated Saltelli samples, with their 95 %
    bootstrap intervals (SALib, 1000 resamples, seeded from ``seed``: the same for every seed's rerun).

    A failed sample takes the mean ρ of the others and an infinite ρ (a margin without crossover)
    the largest finite one, so the estimators stay defined; both are counted in ``n_failed``.
    A parameter is ``unresolved`` when an interval's half-width exceeds SOBOL_CONF_MAX, or the
    estimates contradict the definitions beyond their intervals (S1 > ST, or an index below 0);
    ``n_base_needed`` is the power of 2 that would bring the widest interval to SOBOL_CONF_MAX."""
    from SALib.analyze import sobol as sobol_analyze

    out = {}
    for name in names:
        y = np.array([rho_or_nan(s, name) for s in samples], dtype=float)
        bad = ~np.isfinite(y)
        finite = y[~bad]
        if finite.size == 0:
            continue
        y = np.where(np.isnan(y), finite.mean(), y)
        y = np.where(np.isposinf(y), finite.max(), y)
        y = np.where(np.isneginf(y), finite.min(), y)
        keys = problem["names"]
        if np.ptp(y) == 0:
            zero = {k: 0.0 for k in keys}
            out[name] = SobolResult(keys, zero, dict(zero), dict(zero), dict(zero), n_base, len(y), int(bad.sum()))
            continue
        si = sobol_analyze.analyze(
            problem, y, calc_second_order=False, print_to_console=False, seed=_bootstrap_seed(seed)
        )
        r = SobolResult(
            keys,
            _d(keys, si["S1"]),
            _d(keys, si["ST"]),
            _d(keys, si["S1_conf"]),
            _d(keys, si["ST_conf"]),
            n_base,
            len(y),
            int(bad.sum()),
        )
        r.unresolved = [k for k in keys if _unresolved(r, k)]
        if r.unresolved:
            widest = max(max(r.first_conf[k], r.total_conf[k]) for k in r.unresolved)
            need = n_base * max(1.0, (widest / SOBOL_CONF_MAX) ** 2)
            r.n_base_needed = 2 ** math.ceil(math.log2(max(need, 2 * n_base)))
        out[name] = r
    return out


def _unresolved(r: SobolResult, k: str) -> bool:
    s1, st, c1, ct = r.first[k], r.total[k], r.first_conf[k], r.total_conf[k]
    return (
        not (math.isfinite(c1) and math.isfinite(ct))
        or max(c1, ct) > SOBOL_CONF_MAX
        or s1 - c1 > st + ct
        or s1 + c1 < 0
        or st + ct < 0
    )


def _d(keys, arr) -> dict[str, float]:
    return {k: float(v) for k, v in zip(keys, np.asarray(arr, dtype=float))}
