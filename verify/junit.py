"""The verdict as JUnit XML (one test case per requirement), for CI dashboards.

A violated requirement is a ``<failure>``, an inconclusive one ``<skipped>`` with the samples
that would decide it, one that holds a plain test case; each carries the verdict's reason.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from typing import Any

__all__ = ["junit_xml"]


def _fmt(x: Any) -> str:
    return "n/a" if x is None else (f"{x:.6g}" if isinstance(x, float) else str(x))


def junit_xml(verdict: dict[str, Any]) -> str:
    """``<testsuite name="robust verify">`` with a ``<testcase>`` per requirement."""
    reqs = verdict["requirements"]
    failures = sum(r.get("verdict") == "violated" for r in reqs.values())
    skipped = sum(r.get("verdict") == "inconclusive" for r in reqs.values())
    suite = ET.Element(
        "testsuite",
        name="robust verify",
        tests=str(len(reqs)),
        failures=str(failures),
        errors="0",
        skipped=str(skipped),
        time=f"{verdict['timings'].get('total_s', 0.0):.3f}",
    )
    props = ET.SubElement(suite, "properties")
    for k in ("spec", "spec_sha256", "scenario", "samples", "seed", "probability_threshold", "confidence"):
        ET.SubElement(props, "property", name=k, value=_fmt(verdict.get(k)))
    for name, r in reqs.items():
        case = ET.SubElement(suite, "testcase", classname=f"verify.{verdict['scenario']}", name=name)
        text = (
            _agreement_text(r)
            if r["kind"] == "agreement"
            else (
                f"{r['kind']} ({r.get('quantifier')}): {r['formula']}; verdict {r.get('verdict')}: {r.get('reason')}; "
                f"rho nominal {_fmt(r['rho_nominal'])} {r['unit']}; P(violation) {_fmt(r['p_violation'])}, one-sided "
                f"{_fmt(r.get('confidence'))} bounds [{_fmt(r.get('p_lower'))}, {_fmt(r.get('p_upper'))}] against "
                f"{_fmt(r.get('probability_threshold'))}; worst rho {_fmt(r['worst_rho'])}; falsification min rho "
                f"{_fmt(r.get('falsification_min_rho'))}"
            )
        )
        if r.get("verdict") == "violated":
            ET.SubElement(case, "failure", message=str(r.get("reason")), type="RequirementViolated").text = text
        elif r.get("verdict") == "inconclusive":
            need = r.get("samples_needed")
            msg = f"inconclusive: {r.get('reason')}" + ("" if need is None else f" (samples needed: {need})")
            ET.SubElement(case, "skipped", message=msg).text = text
        else:
            ET.SubElement(case, "system-out").text = text
    ET.indent(suite)
    return '<?xml version="1.0" encoding="utf-8"?>\n' + ET.tostring(suite, encoding="unicode") + "\n"


def _agreement_text(r: dict[str, Any]) -> str:
    """An agreement requirement's case text: the paper's value against the band and the p-box."""
    return (
        f"agreement: {r['formula']}; verdict {r.get('verdict')}: {r.get('reason')}; paper {_fmt(r.get('paper'))} "
        f"{r['unit']}; default branch 5-95 % [{_fmt(r.get('p05'))}, {_fmt(r.get('p95'))}], p-box "
        f"[{_fmt(r.get('pbox_p05'))}, {_fmt(r.get('pbox_p95'))}]; {r.get('row_kind')}"
        + ("" if r.get("evidence", True) else " (calibrated: not evidence)")
    )
