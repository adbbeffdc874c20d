"""Parameter synthesis: for which values of one design parameter does a requirement hold with
probability >= 1 - p?

The verdict machinery (``decide``) is run at each value: a first grid of ``points`` values over
[low, high], then ``refine`` bisections of every interval whose ends differ in verdict (a value that
holds beside one that does not, or is inconclusive). The answer is each maximal run of
consecutive values that hold, as an interval with its uncertainty: ``inner`` = [first, last value
that holds] (shown to hold at those values; between grid values it is interpolated, which assumes
P(violation) has no spike narrower than the final spacing), ``outer`` = out to the nearest values
that do not hold (the boundary lies somewhere in outer \\ inner).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from .decide import Decision

__all__ = ["SynthesisResult", "synthesize"]


@dataclass
class SynthesisResult:
    parameter: str
    requirement: str
    points: list[dict] = field(default_factory=list)
    """Every value judged, ascending: value, verdict, p_lower, p_upper."""
    intervals: list[dict] = field(default_factory=list)
    """Each region that holds: inner [a, b] and outer [a', b'] (None at the search's ends)."""


def synthesize(
    decide_at: Callable[[float], Decision],
    parameter: str,
    requirement: str,
    low: float,
    high: float,
    points: int = 5,
    refine: int = 3,
) -> SynthesisResult:
    """Search [low, high] for the values of ``parameter`` at which ``decide_at(value)`` holds."""
    judged: dict[float, Decision] = {}

    def judge(values) -> None:
        for v in values:
            v = float(v)
            if v not in judged:
                judged[v] = decide_at(v)

    judge(np.linspace(low, high, points))
    for _ in range(refine):
        xs = sorted(judged)
        mids = [
            0.5 * (a + b)
            for a, b in zip(xs, xs[1:])
            if (judged[a].verdict == "holds") != (judged[b].verdict == "holds")
        ]
        if not mids:
            break
        judge(mids)
    xs = sorted(judged)
    res = SynthesisResult(
        parameter,
        requirement,
        [
            {"value": x, "verdict": judged[x].verdict, "p_lower": judged[x].p_lower, "p_upper": judged[x].p_upper}
            for x in xs
        ],
    )
    i = 0
    while i < len(xs):
        if judged[xs[i]].verdict != "holds":
            i += 1
            continue
        j = i
        while j + 1 < len(xs) and judged[xs[j + 1]].verdict == "holds":
            j += 1
        res.intervals.append(
            {"inner": [xs[i], xs[j]], "outer": [xs[i - 1] if i > 0 else None, xs[j + 1] if j + 1 < len(xs) else None]}
        )
        i = j + 1
    return res
