"""The warnings of runs, for people: metrics.json's ``warnings`` sentences with their
``warning_kinds`` (cosim.metrics.WARNING_KINDS), and how many samples of a verification raised
each kind.

metrics.json written before ``warning_kinds`` existed has sentences only; their kind is read
from the sentence's opening words, which cosim.metrics has always written.
"""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

from cosim.metrics import WARNING_KINDS
from robust_core.params import PANDA_REFLEX_FORCE_N

from .document import Paragraph

__all__ = ["kinds_of", "kind_of_sentence", "count_sample_warnings", "warning_counts", "warnings_paragraphs"]

_OPENINGS = (
    ("force above the limit", "force-limit"),
    ("no contact", "contact-loss"),
    ("path not completed", "path-incomplete"),
)


def kind_of_sentence(text: str) -> str:
    """The kind of one warning sentence of cosim.metrics (\"other\" if it is none of theirs)."""
    for opening, kind in _OPENINGS:
        if text.startswith(opening):
            if kind == "force-limit":  # the older sentence named the reflex whatever the limit: the peak decides
                peak = re.search(r"reached ([0-9.]+) N", text)
                return "reflex" if peak and float(peak.group(1)) > PANDA_REFLEX_FORCE_N else kind
            return kind
    return "other"


def kinds_of(metrics: dict[str, Any]) -> list[str]:
    """One kind per entry of ``metrics['warnings']``: ``warning_kinds`` when it matches them,
    else read from the sentences."""
    sentences = list(metrics.get("warnings") or [])
    kinds = metrics.get("warning_kinds")
    if isinstance(kinds, list) and len(kinds) == len(sentences):
        return [str(k) for k in kinds]
    return [kind_of_sentence(str(w)) for w in sentences]


def count_sample_warnings(points_dir: Path) -> tuple[dict[str, int], int] | None:
    """(kind -> number of sample folders under ``points_dir`` whose metrics.json has it, number
    of sample folders read); None if there are none to count."""
    if not points_dir.is_dir():
        return None
    counts: dict[str, int] = {}
    seen = 0
    for m_path in sorted(points_dir.glob("*/metrics.json")):
        try:
            m = json.loads(m_path.read_text())
        except (OSError, ValueError):
            continue
        seen += 1
        for kind in set(kinds_of(m)):
            counts[kind] = counts.get(kind, 0) + 1
    return (counts, seen) if seen else None


def warning_counts(verdict: dict[str, Any], out: Path | None) -> tuple[dict[str, int] | None, int | None, str, str]:
    """(kind -> runs, runs looked at, what a run is, where the counts come from) of a verify
    folder: verdict.json's ``warnings`` over its ``n_runs_seen`` runs (verify.engine), else counted
    here from the Monte Carlo points' metrics.json (an older verdict.json)."""
    if verdict.get("warnings") is not None:
        return (
            verdict["warnings"],
            verdict.get("n_runs_seen"),
            "runs",
            "verdict.json: every run of the verification, nominal, Monte Carlo, falsification and Sobol",
        )
    found = None if out is None else count_sample_warnings(out / "montecarlo" / "points")
    if found is None:
        return None, None, "runs", ""
    return found[0], found[1], "Monte Carlo samples", "montecarlo/points/*/metrics.json (an older verdict.json)"


def warnings_paragraphs(counts: dict[str, int] | None, n_total: Any, noun: str, source: str) -> list[Paragraph]:
    """The first screen's lines on the runs' warnings (``counts``: kind -> runs of ``n_total``)."""
    if counts is None:
        return [
            Paragraph("Warnings of the runs: no data (neither verdict.json nor the Monte Carlo points record them).")
        ]
    if not counts:
        return [Paragraph(f"Warnings of the runs: none ({source}).")]
    of = f" of {n_total}" if isinstance(n_total, int) and n_total > 0 else ""
    out = []
    for kind, n in sorted(counts.items(), key=lambda kv: (-kv[1], kv[0])):
        what = WARNING_KINDS.get(kind, "a warning of another kind")
        out.append(Paragraph(f"WARNING {kind}: {n}{of} {noun} — {what}."))
    out.append(Paragraph(f"(counted from {source}; each run's sentences are in its metrics.json)"))
    return out
