"""The verdict report of ``robust verify``, built from its output folder.

First screen: the verdict table (requirement, verdict, ρ nominal, P(violation) with its interval,
worst ρ, most sensitive parameter) and the warnings the runs raised (verdict.json ``warnings``,
kind -> number of samples; counted here from the Monte Carlo points' metrics.json when an older
verdict.json has none). Then per requirement: the signal over time with its bounds and ρ(t)
beneath for the nominal run, the worst Monte Carlo sample and the counterexample (their trace
folders ``nominal/``, ``worst/<req>/``, the falsification's trace), the distribution of ρ
(``montecarlo/rho.csv``), the Sobol indices with their intervals and the replay command of each
counterexample. A stage whose output is missing is named in the report; the rest still renders.
Fields of verdict.json are read with ``.get``: folders of older versions render too.
"""

from __future__ import annotations

import csv
import json
import math
import os
from pathlib import Path
from typing import Any

from . import fmt
from .document import Document, Paragraph, Section, Table
from .html import write_html
from .pdf import write_pdf
from .provenance import provenance_table
from .verdict_figures import rho_histogram, sobol_figure, trace_figure
from .verdict_traces import local_path, requirement_trace
from .warnings_summary import warning_counts, warnings_paragraphs

__all__ = [
    "verdict_document",
    "write_verdict_report",
    "verdict_table",
    "requirement_verdict",
    "replay_command",
    "verdict_lines",
]


def requirement_verdict(r: dict[str, Any]) -> str:
    """ "holds", "violated" or "inconclusive": the engine's ``verdict``, else from ``holds``."""
    v = r.get("verdict")
    if v in ("holds", "violated", "inconclusive"):
        return v
    return "holds" if r.get("holds") else "violated"


def _worst(r: dict[str, Any]) -> float | None:
    fals = r.get("falsification") or {}
    vals = [fmt.as_number(x) for x in (r.get("worst_rho"), fals.get("min_rho"), r.get("falsification_min_rho"))]
    vals = [x for x in vals if x is not None and not math.isnan(x)]
    return min(vals) if vals else None


def _p_cell(r: dict[str, Any], confidence: Any) -> str:
    if r.get("p_violation") is None:
        return "not run"
    text = fmt.prob_interval(r["p_violation"], r.get("ci_low"), r.get("ci_high"))
    if r.get("p_upper") is not None:
        conf = fmt.as_number(r.get("confidence", confidence))
        level = f"{100 * conf:.0f} % " if conf is not None else ""
        text += f"; {level}one-sided: ≥ {fmt.prob(r.get('p_lower'))}, ≤ {fmt.prob(r['p_upper'])}"
    return text


def _interval_words(text: Any) -> str:
    text = str(text or "Clopper-Pearson")
    return text if "interval" in text else f"{text} interval"


def verdict_table(verdict: dict[str, Any]) -> Table:
    """The leading table: one row per requirement."""
    rows = []
    for name, r in (verdict.get("requirements") or {}).items():
        unit = r.get("unit", "")
        v = requirement_verdict(r)
        cell = v.upper() if v == "violated" else v
        if v == "inconclusive" and r.get("samples_needed"):
            cell += f" (about {r['samples_needed']} samples would decide)"
        rows.append(
            [
                name,
                cell,
                r.get("quantifier") or "probabilistic",
                fmt.quantity(r.get("rho_nominal"), unit),
                _p_cell(r, verdict.get("confidence")),
                fmt.quantity(_worst(r), unit),
                r.get("most_sensitive") or ("none (ρ did not vary)" if r.get("sobol_total") else "not computed"),
            ]
        )
    conf = fmt.as_number(verdict.get("confidence")) or 0.95
    return Table(
        [
            "requirement",
            "verdict",
            "quantifier",
            "ρ nominal",
            f"P(violation) [{100 * conf:.0f} % CI]",
            "worst ρ found",
            "most sensitive parameter",
        ],
        rows,
        f"P(violation): {verdict.get('samples', 'no data')} Monte Carlo samples, "
        f"{_interval_words(verdict.get('interval'))}; threshold "
        f"{fmt.prob(verdict.get('probability_threshold'))}; worst ρ: the smaller of the Monte Carlo "
        "worst and the falsification's minimum; most sensitive: largest total Sobol index; "
        "lengths in mm",
    )


def replay_command(params_file: str, out_dir: str) -> str:
    return f"robust scan --params {params_file} --out {out_dir}"


def _missing(section: Section, what: str, where: str) -> None:
    section.add(Paragraph(f"MISSING: {what} ({where} not found in this folder); the rest of the report is unaffected."))


def _rho_table(out: Path) -> list[dict[str, str]] | None:
    path = out / "montecarlo" / "rho.csv"
    if not path.is_file():
        return None
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def _traces(out: Path, v: dict[str, Any], name: str, r: dict[str, Any]) -> list[tuple[str, str | None, str]]:
    """(label, recorded trace path, where it should be) of the runs to plot."""
    fals = r.get("falsification") or {}
    runs = [("nominal run", v.get("nominal_trace"), "nominal/")]
    if v.get("samples"):  # a worst sample exists only if Monte Carlo ran
        runs.append(("worst Monte Carlo sample", r.get("worst_trace"), f"worst/{name}/"))
    # the falsification's counterexample keeps its trace; the Monte Carlo ones in ``counterexamples``
    # are parameter files to replay (their bulky files are removed), listed with their commands
    if fals.get("trace") or (fals and r.get("counterexample")):
        runs.append(("counterexample (falsification)", fals.get("trace"), f"falsification/{name}/"))
    return runs


def _requirement_section(
    doc: Document, out: Path, v: dict[str, Any], name: str, r: dict[str, Any], rho_rows: list[dict[str, str]] | None
) -> None:
    unit = r.get("unit", "")
    s = doc.section(f"Requirement {name}")
    verdict = requirement_verdict(r)
    s.add(
        Paragraph(
            f"{r.get('kind', 'stl')}: {r.get('formula', 'no formula')}"
            + (f" — {r['description']}" if r.get("description") else "")
        )
    )
    if r.get("kind") == "agreement":
        s.add(
            Paragraph(
                f"Verdict: {verdict}. {r.get('reason', '')}. Paper {fmt.quantity(r.get('paper'), unit)}; the default "
                f"branch's 5-95 % band [{fmt.quantity(r.get('p05'), unit)}, {fmt.quantity(r.get('p95'), unit)}], "
                f"p-box [{fmt.quantity(r.get('pbox_p05'), unit)}, {fmt.quantity(r.get('pbox_p95'), unit)}]"
                + ("" if r.get("evidence", True) else "; calibrated to this value: not evidence")
                + ". The validation report (validation.html) shows every branch and the scores."
            )
        )
        return
    n_v, n = r.get("n_violations"), r.get("n_samples")
    s.add(
        Paragraph(
            f"Verdict: {verdict}. ρ nominal {fmt.quantity(r.get('rho_nominal'), unit)}; "
            f"P(violation) {_p_cell(r, v.get('confidence'))}"
            + (f" ({n_v} of {n} samples violated, {r.get('n_failed', 0)} failed)" if n is not None else "")
            + f"; worst ρ found {fmt.quantity(_worst(r), unit)}."
        )
    )
    if r.get("kind", "stl") == "stl":
        _trace_block(s, out, v, name, r)
    else:
        s.add(
            Paragraph(
                "An analysis requirement: evaluated on the loop analysis at each sample's parameters "
                "(no signal over time)."
            )
        )
    _distribution_block(s, out, name, r, rho_rows, v)
    _sobol_block(s, name, r, v)
    _replay_block(s, out, name, r)


def _only_trace(folder: Path) -> Path | None:
    """The one kept trace under a verify stage's folder (``nominal/points/<id>/``), for a
    verdict.json that does not record where it is; None if there is not exactly one."""
    found = [p.parent for p in folder.glob("points/*/results.npz")]
    return found[0] if len(found) == 1 else None


def _trace_block(s: Section, out: Path, v: dict[str, Any], name: str, r: dict[str, Any]) -> None:
    runs = []
    for label, recorded, where in _traces(out, v, name, r):
        folder = local_path(out, recorded) or _only_trace(out / where)
        if folder is None:
            _missing(s, f"the trace of the {label}", where)
            continue
        try:
            runs.append((label, requirement_trace(r["formula"], folder)))
        except Exception as exc:  # a damaged trace is reported, the others still drawn
            s.add(Paragraph(f"The trace of the {label} ({where}) could not be read: {exc}."))
    if runs:
        s.add(trace_figure(name, r["formula"], r.get("unit", ""), runs))


def _distribution_block(s: Section, out: Path, name: str, r: dict[str, Any], rows, v: dict[str, Any]) -> None:
    if not v.get("samples"):
        s.add(Paragraph("Monte Carlo: not run (samples = 0)."))
        return
    if rows is None:
        _missing(s, "the Monte Carlo samples' ρ", "montecarlo/rho.csv")
        return
    key = f"rho_{name}"
    finite, n_inf, n_failed = [], 0, 0
    for row in rows:
        x = fmt.as_number(row.get(key))
        if x is None or math.isnan(x):
            n_failed += 1
        elif math.isinf(x):
            n_inf += 1
        else:
            finite.append(x)
    s.add(rho_histogram(name, finite, r.get("unit", ""), r.get("rho_nominal"), n_inf, n_failed))


def _sobol_block(s: Section, name: str, r: dict[str, Any], v: dict[str, Any]) -> None:
    total = r.get("sobol_total")
    if not total:
        if (v.get("sensitivity") or {}).get("sobol_n"):
            s.add(Paragraph("Sobol indices: not computed for this requirement."))
        return
    fig = sobol_figure(name, r)
    if fig:
        s.add(fig)
    first, fc, tc = r.get("sobol_first") or {}, r.get("sobol_first_conf") or {}, r.get("sobol_total_conf") or {}
    if "sobol_unresolved" in r:
        unresolved = set(r.get("sobol_unresolved") or [])
    else:  # an older verdict.json: unresolved where the total index's interval reaches 0
        unresolved = {k for k in total if (fmt.as_number(tc.get(k)) or 0.0) >= abs(fmt.as_number(total[k]) or 0.0)}
    rows = [
        [
            k,
            f"{fmt.sig(first.get(k), 2)} ± {fmt.sig(fc.get(k), 2)}",
            f"{fmt.sig(total.get(k), 2)} ± {fmt.sig(tc.get(k), 2)}",
            "yes" if k in unresolved else "no",
        ]
        for k in total
    ]
    sens = v.get("sensitivity") or {}
    s.add(
        Table(
            ["parameter", "first order S1 ± 95 %", "total ST ± 95 %", "unresolved"],
            rows,
            f"SALib Saltelli design, base N = {sens.get('sobol_n', 'no data')} "
            f"({sens.get('cost_runs', 'no data')} runs); unresolved: the interval is too wide to rank "
            "the parameter (more samples needed)",
        )
    )


def _replay_block(s: Section, out: Path, name: str, r: dict[str, Any]) -> None:
    cexs = list(r.get("counterexamples") or ([r["counterexample"]] if r.get("counterexample") else []))
    rows = [["counterexample", c, replay_command(c, f"out/replay_{name}_cex{i}")] for i, c in enumerate(cexs)]
    for i, w in enumerate(r.get("worst_params_files") or []):
        rows.append([f"worst Monte Carlo sample {i + 1}", w, replay_command(w, f"out/replay_{name}_worst{i}")])
    if rows:
        s.add(
            Table(["run", "parameter file", "replay command"], rows, "each parameter file replays its run bit for bit")
        )
    elif (r.get("falsification") or {}).get("n_evaluations"):
        s.add(
            Paragraph(f"No counterexample: the falsification found none in {r['falsification']['n_evaluations']} runs.")
        )


def _spec_section(doc: Document, v: dict[str, Any]) -> None:
    spec = doc.section("Specification")
    duration = v.get("duration_s")
    spec.add(
        Paragraph(
            f"Scenario {v.get('scenario', 'no data')}"
            + (f", run length {fmt.seconds(duration)}" if duration else "")
            + f"; seed {v.get('seed', 'no data')}; spec sha256 {str(v.get('spec_sha256', ''))[:16]}…"
        )
    )
    if v.get("fixed"):
        spec.add(Paragraph("Fixed: " + ", ".join(f"{k} = {fmt.cell(val)}" for k, val in v["fixed"].items())))
    params = v.get("parameters") or []
    if params:
        base = ("key", "distribution", "low", "high", "nominal")
        spec.add(
            Table(
                ["parameter", "distribution", "low", "high", "shape", "nominal"],
                [
                    [
                        p.get("key"),
                        p.get("distribution"),
                        fmt.cell(p.get("low")),
                        fmt.cell(p.get("high")),
                        ", ".join(f"{k} = {fmt.cell(p[k])}" for k in p if k not in base) or "none",
                        fmt.cell(p.get("nominal")),
                    ]
                    for p in params
                ],
                "uncertain parameters (SI units as the keys say)",
            )
        )


def verdict_document(out_dir: str | os.PathLike) -> Document:
    out = Path(out_dir)
    path = out / "verdict.json"
    try:
        v = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        doc = Document("RobUSt-sim verification", str(out.resolve()))
        _missing(doc.section("Verdict"), f"the verdict ({exc.__class__.__name__})", "verdict.json")
        return doc
    reqs = v.get("requirements") or {}
    n_hold = sum(requirement_verdict(r) == "holds" for r in reqs.values())
    doc = Document(
        f"RobUSt-sim verification: {v.get('scenario', 'no data')}",
        f"{Path(str(v.get('spec', 'spec'))).name} — {n_hold} of {len(reqs)} requirements hold",
    )
    s = doc.section("Verdict")
    s.add(verdict_table(v))
    for p in warnings_paragraphs(*warning_counts(v, out)):
        s.add(p)
    if v.get("rule"):
        s.add(Paragraph(f"Rule: {v['rule']}."))
    if v.get("exit_code") is not None:
        s.add(Paragraph(f"Exit code of robust verify: {v['exit_code']}."))
    rho_rows = _rho_table(out)
    for name, r in reqs.items():
        _requirement_section(doc, out, v, name, r, rho_rows)
    _spec_section(doc, v)
    prov = doc.section("Reproducibility")
    prov.add(
        Paragraph(
            "Timings: " + (", ".join(f"{k} {fmt.sig(t)}" for k, t in (v.get("timings") or {}).items()) or "no data")
        )
    )
    prov.add(provenance_table(None))
    return doc


def verdict_lines(verdict: dict[str, Any], out_dir: str | os.PathLike | None = None) -> list[str]:
    """The verdict as text lines for a terminal (``robust verify``'s output), rounded as the
    report rounds: one line per requirement, then one per warning kind of the runs
    (verdict.json ``warnings``, else counted from ``out_dir``'s Monte Carlo points)."""
    lines = []
    for name, r in (verdict.get("requirements") or {}).items():
        unit, v = r.get("unit", ""), requirement_verdict(r)
        lines.append(
            f"{'PASS' if v == 'holds' else 'FAIL'} {name}: {v}; rho nominal "
            f"{fmt.quantity(r.get('rho_nominal'), unit)}, P(violation) "
            f"{_p_cell(r, verdict.get('confidence'))}, worst rho {fmt.quantity(_worst(r), unit)}"
        )
    counts, n, noun, _ = warning_counts(verdict, None if out_dir is None else Path(out_dir))
    of = f" of {n}" if isinstance(n, int) and n > 0 else ""
    for kind, k in sorted((counts or {}).items(), key=lambda kv: (-kv[1], kv[0])):
        lines.append(f"warning {kind}: {k}{of} {noun}")
    return lines


def write_verdict_report(out_dir: str | os.PathLike) -> tuple[Path, Path]:
    """DIR/verdict.html and DIR/verdict.pdf from the verify output folder DIR."""
    doc = verdict_document(out_dir)
    out = Path(out_dir)
    return write_html(doc, out / "verdict.html"), write_pdf(doc, out / "verdict.pdf")
