"""The verdict of a requirement: ``holds``, ``violated`` or ``inconclusive``, and how many samples
would decide it.

Probabilistic requirement "P(violation) <= p" (the default quantifier), from k violations in n
samples and the exact one-sided bounds at the requirement's confidence c
(``distributions.one_sided_bounds``):

- violated when the lower bound exceeds p: with probability >= c, P(violation) > p;
- holds when the upper bound is below p: with probability >= c, P(violation) < p;
- inconclusive otherwise, with the number of samples that would decide it at the observed rate
  (zero violations: n >= ln(1 - c) / ln(1 - p), 299 for p = 0.01 at 95 %).

Two corrections keep the error rate of the decision at 1 - c when one decision rests on several
bounds (Bonferroni): a sequential plan with K looks spends (1 - c) / K at each look, and an
epistemic outer loop over m points (the verdict is on the upper probability max_j P_j) takes the
lower bounds at (1 - c) / m, since a violated verdict needs only one of them to be right, while the
upper bound of the worst point alone bounds max_j P_j.

Worst-case requirement "for every admissible parameter": violated by any counterexample found
(nominal, a Monte Carlo sample, the falsifier); holds when none is found and the box was searched
(a falsification budget > 0, or no uncertain parameter at all: then the nominal run is the only
admissible point); inconclusive otherwise. Sampling cannot prove a worst-case property: "holds"
means "no counterexample in the stated search", and the verdict says so in ``reason``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .distributions import one_sided_bounds

__all__ = [
    "QUANTIFIERS",
    "Decision",
    "decide_probabilistic",
    "decide_worst_case",
    "samples_needed",
    "combine_outer",
    "exit_code",
]

QUANTIFIERS = ("probabilistic", "worst-case")
MAX_SAMPLES_NEEDED = 10_000_000
"""Beyond this many samples a rate at the threshold is called undecidable (samples_needed null)."""


@dataclass(frozen=True)
class Decision:
    verdict: str
    p_lower: float
    p_upper: float
    samples_needed: int | None
    """Total samples that would decide an inconclusive requirement at the observed rate; None when
    decided, or when no finite number would (the observed rate sits on the threshold)."""
    reason: str


def decide_probabilistic(
    k: int, n: int, threshold: float, confidence: float, *, looks: int = 1, outer: int = 1
) -> Decision:
    """Verdict on P(violation) <= ``threshold`` from ``k`` violations in ``n`` samples."""
    alpha_up, alpha_lo = (1.0 - confidence) / looks, (1.0 - confidence) / (looks * outer)
    lo = one_sided_bounds(k, n, 1.0 - alpha_lo)[0]
    up = one_sided_bounds(k, n, 1.0 - alpha_up)[1]
    c_txt = f"{100 * confidence:g} %"
    if n == 0:
        return Decision(
            "inconclusive", 0.0, 1.0, samples_needed(0, 0, threshold, confidence), "no sample to judge it by"
        )
    if lo > threshold:
        return Decision(
            "violated",
            lo,
            up,
            None,
            f"P(violation) > {threshold:g} with {c_txt} confidence (lower bound {lo:.3g}; {k}/{n} samples violate it)",
        )
    if up < threshold:
        return Decision(
            "holds",
            lo,
            up,
            None,
            f"P(violation) < {threshold:g} with {c_txt} confidence (upper bound {up:.3g}; {k}/{n} samples violate it)",
        )
    need = samples_needed(k, n, threshold, 1.0 - alpha_up)
    more = (
        "no finite number of samples decides it at the observed rate"
        if need is None
        else f"about {need} samples would decide it at the observed rate"
    )
    return Decision(
        "inconclusive",
        lo,
        up,
        need,
        f"{k}/{n} samples violate it: the one-sided {c_txt} bounds [{lo:.3g}, {up:.3g}] straddle {threshold:g}; {more}",
    )


def samples_needed(k: int, n: int, threshold: float, confidence: float) -> int | None:
    """The smallest total N at which the observed violation rate k/n (0 when n = 0) would decide
    P(violation) against ``threshold`` at ``confidence``; None when the rate is the threshold
    (no N decides it) or N would exceed MAX_SAMPLES_NEEDED."""
    rate = k / n if n else 0.0
    if rate == 0.0:  # closed form: 1 - (1 - c)^(1/N) < p
        need = math.floor(math.log(1.0 - confidence) / math.log1p(-threshold)) + 1
        return need if need <= MAX_SAMPLES_NEEDED else None
    if rate == threshold:
        return None
    toward_holds = rate < threshold

    def decided(N: int) -> bool:
        kk = round(rate * N)
        lo, up = one_sided_bounds(kk, N, confidence)
        return up < threshold if toward_holds else lo > threshold

    hi = max(n, 1)
    while not decided(hi):
        hi *= 2
        if hi > MAX_SAMPLES_NEEDED:
            return None
    lo = hi // 2
    while hi - lo > 1:  # decided() is monotone up to the rounding of k: bisect to the first N
        mid = (lo + hi) // 2
        lo, hi = (lo, mid) if decided(mid) else (mid, hi)
    return max(hi, n + 1)


def decide_worst_case(counterexamples: int, searched: bool, search_text: str, bounds: tuple[float, float]) -> Decision:
    """Verdict on "for every admissible parameter" from the number of counterexamples found."""
    lo, up = bounds
    if counterexamples:
        return Decision("violated", lo, up, None, f"{counterexamples} counterexample(s) found ({search_text})")
    if searched:
        return Decision("holds", lo, up, None, f"no counterexample found ({search_text}); a search, not a proof")
    return Decision(
        "inconclusive",
        lo,
        up,
        None,
        "a worst-case requirement needs the box searched: set "
        "[falsification] budget > 0 (no counterexample among the samples)",
    )


def combine_outer(decisions: list[Decision]) -> Decision:
    """The verdict over an epistemic outer loop: that of the worst outer point (the upper
    probability). Violated if any point is, holds only if every point holds; the bounds are those of
    the point with the largest upper bound (lower: the largest lower bound)."""
    if len(decisions) == 1:
        return decisions[0]
    lo = max(d.p_lower for d in decisions)
    up = max(d.p_upper for d in decisions)
    for verdict in ("violated", "inconclusive"):
        hit = [d for d in decisions if d.verdict == verdict]
        if hit:
            worst = max(hit, key=lambda d: d.p_lower if verdict == "violated" else d.p_upper)
            needs = [d.samples_needed for d in hit if d.samples_needed is not None]
            need = max(needs) if needs and len(needs) == len(hit) else None
            return Decision(
                verdict,
                lo,
                up,
                need if verdict == "inconclusive" else None,
                f"{len(hit)} of {len(decisions)} epistemic corners {verdict}; worst: {worst.reason}",
            )
    return Decision(
        "holds",
        lo,
        up,
        None,
        f"holds at every one of the {len(decisions)} epistemic corners (upper probability <= {up:.3g})",
    )


def exit_code(verdicts: list[str]) -> int:
    """0 all hold, 1 some violated, 3 some inconclusive and none violated (the CLI's codes)."""
    if "violated" in verdicts:
        return 1
    return 3 if "inconclusive" in verdicts else 0
