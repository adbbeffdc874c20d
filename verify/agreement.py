"""Agreement requirements: a paper's number against the model's predictive band (issue 21).

A validation spec (``experiments = "paper"``, e.g. ``verify/specs/paper_validation.toml``, which
``robust validate`` runs) holds one requirement per row of the paper's Section III::

    [requirements.moving_std]
    agreement = "moving_std"        # a statistic of cosim.validation.STATISTICS

Each Monte Carlo sample runs all the set's experiments with one draw of the aleatory inputs
(cosim.validation.run_sets); the statistic's 5-95 % band over the samples, per branch and per
epistemic corner, is set beside the paper's value. The verdict, three-valued like every other
(verify.decide):

- per plausible branch, the p-box [L, H]: L the lowest 5 % quantile and H the highest 95 % over
  the branch's run sets (epistemic nominal and corners); each quantile with its distribution-free
  interval from the order statistics at the requirement's ``confidence`` (robust_core.uncertainty.band
  gives the 90 % one; a sharper confidence is not asked of it here: ``confidence`` is kept at 0.9);
- *holds* when the paper's value D lies inside every plausible branch's p-box beyond the sampling
  interval of both ends (D >= upper bound of L and D <= lower bound of H): more samples would not
  move it out; *violated* when D lies outside some plausible branch's p-box beyond the interval of
  the end it crosses; *inconclusive* otherwise (D within the sampling interval of an end, or no
  data), with an estimate of the samples that would decide it (the interval narrows as 1/sqrt(n));
- a row the calibration used (``kind = "calibrated"``) gets its verdict with ``evidence = false``:
  agreement there is the fit's, not a prediction's.

The row's ``inside`` (validation.json's contract: D inside every plausible branch's p-box) is
kept beside the verdict.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from robust_core.uncertainty import BAND_CI

from .decide import Decision

__all__ = ["AgreementRequirement", "parse_agreement", "decide_rows", "EXPERIMENT_SETS", "AGREEMENT_CONFIDENCE"]

EXPERIMENT_SETS = ("paper",)
"""Experiment sets a spec may name: "paper", the ten scans of Figs. 8-9 and the accuracy
experiment of Fig. 7 (cosim.validation.EXPERIMENTS)."""

AGREEMENT_CONFIDENCE = BAND_CI
"""The confidence of the band ends' sampling intervals (robust_core.uncertainty.band's order
statistics, robust_core.cv_band's bootstrap)."""


@dataclass(frozen=True)
class AgreementRequirement:
    statistic: str
    """cosim.validation.STATISTICS key."""
    unit: str


def parse_agreement(text: str) -> AgreementRequirement:
    """The statistic a requirement's ``agreement`` names; ValueError naming the known ones."""
    from cosim.validation import STATISTICS

    by_key = {s.key: s for s in STATISTICS}
    if text not in by_key:
        raise ValueError(f"unknown statistic {text!r}; known: {', '.join(by_key)}")
    return AgreementRequirement(text, by_key[text].unit)


def _ends(sets: list[dict[str, Any]], i: int) -> tuple[float, float, float, float, float, float] | None:
    """(L, L_lo, L_hi, H, H_lo, H_hi) of row i over run sets with data: the p-box ends and their
    sampling intervals (the lowest 5 % quantile's interval is the lowest of the ends' intervals,
    the highest 95 %'s the highest: each bound of an extreme is the extreme of the bounds)."""
    rows = [s["rows"][i] for s in sets if s["rows"][i]["n_samples"]]
    if not rows:
        return None
    lo = [r["p05"] for r in rows]
    hi = [r["p95"] for r in rows]
    return (
        min(lo),
        min(r["p05_ci90"][0] for r in rows),
        min(r["p05_ci90"][1] for r in rows),
        max(hi),
        max(r["p95_ci90"][0] for r in rows),
        max(r["p95_ci90"][1] for r in rows),
    )


def _branch_verdict(paper: float, ends, n: int) -> tuple[str, int | None]:
    """'inside', 'outside' or 'undecided' for one branch's p-box; samples that would decide it."""
    if ends is None:
        return "undecided", None
    L, L_lo, L_hi, H, H_lo, H_hi = ends
    if paper < L_lo or paper > H_hi:
        return "outside", None
    if L_hi <= paper <= H_lo:
        return "inside", None
    # D within an end's interval: its half-width shrinks as 1/sqrt(n); enough when it no longer reaches D
    gaps = []
    for edge, lo_b, hi_b in ((L, L_lo, L_hi), (H, H_lo, H_hi)):
        if lo_b <= paper <= hi_b:
            half = max(hi_b - edge, edge - lo_b)
            gap = abs(paper - edge)
            gaps.append(math.inf if gap == 0 else (half / gap) ** 2)
    factor = max(gaps, default=1.0)
    return "undecided", (None if not math.isfinite(factor) else max(n + 1, math.ceil(n * factor)))


def decide_rows(
    rows: list[dict[str, Any]],
    branches: list[dict[str, Any]],
    sets: list[dict[str, Any]],
    unrun: frozenset[str] | set[str] = frozenset(),
) -> dict[str, Decision]:
    """Every row's verdict against the branches' p-boxes (module docstring), written into the row
    (``inside``, ``inside_nominal``, ``inside_branches``, ``verdict``, ``verdict_reason``,
    ``evidence``); returns statistic key -> Decision. ``unrun``: the vertex targets the design left
    without their vertex (cosim.validation.vertex_target); a value outside a branch's p-box on the
    side whose vertex was not run is undecided, not outside: that vertex might take it in."""
    from cosim.validation import branch_slug, vertex_target

    out: dict[str, Decision] = {}
    for i, row in enumerate(rows):
        per, needed = [], []
        for b in branches:
            own = [s for s in sets if s["config"].settings == b["config"].settings]
            ends = _ends(own, i)
            call, n_more = _branch_verdict(row["paper"], ends, b["rows"][i]["n_samples"])
            side = "max" if ends is not None and row["paper"] > ends[3] else "min"
            if call == "outside" and vertex_target(branch_slug(b["config"].settings), row["key"], side) in unrun:
                call = "unsearched"
            per.append(
                {
                    "settings": b["config"].settings,
                    "plausible": b["config"].plausible,
                    "inside_nominal": b["rows"][i]["inside"],
                    "inside_pbox": b["rows"][i]["inside_pbox"],
                    "decided": call if ends is not None else "no data",
                }
            )
            if b["config"].plausible and n_more is not None:
                needed.append(n_more)
        row["inside_branches"] = per
        row["inside_nominal"] = row["inside"]
        plaus = [p for p in per if p["plausible"]]
        row["inside"] = bool(plaus) and all(p["inside_pbox"] for p in plaus)
        d = _decision(row, plaus, needed)
        row.update(verdict=d.verdict, verdict_reason=d.reason, evidence=row["kind"] != "calibrated")
        out[row["key"]] = d
    return out


def _decision(row: dict[str, Any], plaus: list[dict[str, Any]], needed: list[int]) -> Decision:
    from cosim.validation import branch_slug

    D = f"the paper's {row['paper']:g} {row['unit']}"

    def name(p: dict[str, Any]) -> str:
        return branch_slug(p["settings"]) or "default"

    out = [name(p) for p in plaus if p["decided"] == "outside"]
    unsearched = [name(p) for p in plaus if p["decided"] == "unsearched"]
    undecided = [name(p) for p in plaus if p["decided"] == "undecided"]
    empty = [name(p) for p in plaus if p["decided"] == "no data"]
    if not plaus:
        return Decision("inconclusive", None, None, None, "no plausible branch was evaluated")
    if out:
        return Decision(
            "violated", None, None, None, f"{D} lies outside the p-box of {'; '.join(out)} beyond its sampling interval"
        )
    if empty:
        return Decision(
            "inconclusive", None, None, None, f"no data in {'; '.join(empty)} ({row.get('note') or 'no sample'})"
        )
    if unsearched:
        return Decision(
            "inconclusive",
            None,
            None,
            None,
            f"{D} lies outside the p-box of {'; '.join(unsearched)}, whose vertex on that side the design left "
            "unrun (screening.dropped): it might take it in",
        )
    if undecided:
        return Decision(
            "inconclusive",
            None,
            None,
            max(needed) if needed else None,
            f"{D} lies within the {AGREEMENT_CONFIDENCE:.0%} sampling interval of a p-box end in "
            f"{'; '.join(undecided)}: the samples cannot decide",
        )
    return Decision(
        "holds", None, None, None, f"{D} lies inside every plausible branch's p-box beyond its sampling interval"
    )
