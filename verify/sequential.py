"""Sequential sampling (``samples = "auto"``): draw in looks until every requirement is decided.

The plan is fixed before the first sample: looks at n0, 2 n0, 4 n0, ... and ``max_samples``
(:func:`looks`). At each look every undecided requirement is judged by ``decide.decide_probabilistic``
with its error 1 - c spent equally over the K looks (a Bonferroni correction), so the chance
that any look wrongly declares "holds" (or "violated") is at most 1 - c, whatever the stopping
(a sequential Clopper-Pearson test; repeated-significance testing without the correction would
inflate it, Armitage, McPherson & Rowe, JRSS A 1969). The price is a few more samples than a fixed
n chosen with hindsight: at p = 0.01, c = 0.95 and max 1000 (K = 6 looks), zero violations decide
"holds" at the look of 512 instead of 299. tests/test_verify_decide.py measures both error rates.
"""

from __future__ import annotations

from collections.abc import Callable

from .decide import Decision, decide_probabilistic

__all__ = ["FIRST_LOOK", "looks", "sequential_decision"]

FIRST_LOOK = 32
"""Samples at the first look (fewer cannot decide any threshold below 0.09 at 95 %)."""


def looks(max_samples: int, first: int = FIRST_LOOK) -> list[int]:
    """The planned sample counts: first, 2 first, 4 first, ... below max_samples, then max_samples."""
    out = []
    n = min(first, max_samples)
    while n < max_samples:
        out.append(n)
        n *= 2
    return [*out, max_samples]


def sequential_decision(
    count: Callable[[int], int],
    threshold: float,
    confidence: float,
    max_samples: int,
    first: int = FIRST_LOOK,
    outer: int = 1,
) -> tuple[Decision, int]:
    """The decision on one requirement and the samples it took: ``count(n)`` is the number of
    violations among the first n samples (it may draw them)."""
    plan = looks(max_samples, first)
    d = None
    for n in plan:
        d = decide_probabilistic(count(n), n, threshold, confidence, looks=len(plan), outer=outer)
        if d.verdict != "inconclusive":
            return d, n
    return d, plan[-1]
