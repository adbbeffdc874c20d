"""The validation report: the Monte Carlo's table against the paper (each row calibrated or
predicted), the fitted parameters with their calibration set, the uncertainty table with its
sources, the error budget, and Figs. 8 and 9 with the predicted bands. Reads a
``robust validate`` folder (``validation.json``, ``bands.npz``); the run report embeds the same
sections when its run folder holds ``validation/``."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

from robust_core.io.outdir import read_json
from robust_core.io.run_folder import (
    VALIDATION_BANDS_NPZ,
    VALIDATION_HTML,
    VALIDATION_JSON,
    VALIDATION_PDF,
)
from robust_core.paper_values import PAPER

from .document import Document, Paragraph, Table
from .figures import band_figure
from .html import write_html
from .pdf import write_pdf

__all__ = ["add_validation_sections", "load_validation", "validation_document", "write_validation_report"]


def load_validation(directory: str | os.PathLike) -> dict[str, Any]:
    return read_json(Path(directory) / VALIDATION_JSON, f"run robust validate --out {directory}")


def _g(v: Any) -> str:
    return "n/a" if v is None or (isinstance(v, float) and not np.isfinite(v)) else f"{float(v):.3g}"


def _describe(u: dict[str, Any]) -> str:
    if u.get("nature") == "branch":
        return " | ".join(f"{b['value']}{'' if b['plausible'] else ' (implausible)'}" for b in u["branches"])
    if u.get("nature") == "epistemic":
        return f"[{_g(u['low'])}, {_g(u['high'])}], nominal {_g(u.get('nominal'))}"
    return f"{u['distribution']}({u['a']:.4g}, {u['b']:.4g}) on [{_g(u.get('low'))}, {_g(u.get('high'))}]"


def _paper_lines(name: str) -> list[tuple[float, str, str]]:
    if name.startswith("static"):
        p, r = PAPER["static_mean_force_N"], PAPER["static_surface_mean_force_range_N"]
        return [
            (p.value, f"paper mean {p.value} N (calibrated)", "-"),
            (p.value - p.spread, f"paper ± std {p.spread} N", ":"),
            (p.value + p.spread, "", ":"),
            (r.low, f"paper per-surface means {r.low}-{r.high} N", "--"),
            (r.high, "", "--"),
        ]
    p = PAPER["moving_mean_force_N"]
    return [
        (p.value, f"paper mean {p.value} N", "-"),
        (p.value - p.spread, f"paper ± std {p.spread} N", ":"),
        (p.value + p.spread, "", ":"),
        (PAPER["moving_min_force_N"].value, "paper min / max", "--"),
        (PAPER["moving_max_force_N"].value, "", "--"),
    ]


def _panels(bands: dict[str, np.ndarray], names: list[str]) -> list[dict]:
    panels = []
    for name in names:
        if f"{name}/t_s" not in bands:
            continue
        p = {k.split("/", 1)[1]: v for k, v in bands.items() if k.startswith(f"{name}/")}
        p["name"] = name
        p["paper_lines"] = [x for x in _paper_lines(name)]
        panels.append(p)
    return panels


def add_validation_sections(doc: Document, directory: str | os.PathLike) -> None:
    """The validation sections of a ``robust validate`` folder, appended to ``doc``."""
    vdir = Path(directory)
    v = load_validation(vdir)
    s = doc.section("Validation against the paper (Monte Carlo)")
    s.add(
        Paragraph(
            f"{v['complete_samples']} complete Monte Carlo samples of {v['samples']} per branch (seed {v['seed']}); each "
            "runs the paper's ten scans (4 static surfaces, 4 moving chest and 2 moving neck runs) and the 20-shaft "
            "accuracy experiment. Only aleatory inputs are drawn; each branch (a modelling choice the sources do "
            "not settle) is a run set of its own with the epistemic inputs at their nominal values, and its p-box "
            "adds the epistemic corners. 'calibrated' rows are reproduced by construction (a parameter was fitted "
            "to them): they are not agreement. 'predicted' rows use no data of their own. 'inside': the "
            "paper's value inside the p-box of every plausible branch; the verdict (the verify engine's, as in "
            "verdict.json): 'holds' when it is inside beyond the 90 % order-statistic interval of each p-box end, "
            "'violated' when it is outside one beyond it, 'inconclusive' when the samples cannot decide."
        )
    )
    if v.get("envelope_method"):
        s.add(Paragraph("Epistemic design: " + v["envelope_method"] + "."))
    _rows_tables(s, v)
    _branch_tables(s, v)
    if v.get("closing_note"):
        s.add(Paragraph("Closing note: " + v["closing_note"]))
    if v.get("failures"):
        s.add(
            Paragraph(
                f"{len(v['failures'])} sample(s) incomplete (a run failed) and left out: "
                + "; ".join(f"sample {f['sample']}: {', '.join(f['runs'])}" for f in v["failures"][:10])
            )
        )
    _screening_section(doc, v)
    _vv_section(doc, v)
    _fitted_section(doc, v)
    _uncertain_section(doc, v)
    _budget_section(doc, v)
    _figures_section(doc, vdir)


def _rows_tables(s, v: dict) -> None:
    """The rows of the default branch against the paper, and their definitions."""
    rows = [
        [
            r["statistic"],
            r["kind"],
            f"{_g(r['paper'])} {r['unit']}",
            _g(r["median"]),
            f"{_g(r['p05'])} - {_g(r['p95'])}",
            f"{_g(r.get('pbox_p05'))} - {_g(r.get('pbox_p95'))}",
            _g(r.get("width_rel")),
            f"{_g(r.get('interval_score'))} / {_g(r.get('baseline_interval_score'))}",
            "yes" if r["inside"] else "NO",
            r.get("verdict", "n/a") + ("" if r.get("evidence", True) else " (calibrated)"),
            r["note"],
        ]
        for r in v["rows"]
    ]
    s.add(
        Table(
            [
                "statistic",
                "kind",
                "paper",
                "median",
                "5-95 % band",
                "p-box",
                "width / paper",
                "interval score / baseline",
                "inside",
                "verdict",
                "note",
            ],
            rows,
            "default branch: "
            + ", ".join(f"{k} = {x}" for b in v.get("branches", [])[:1] for k, x in b["settings"].items())
            + "; interval score of the 5-95 % band, alpha = 0.1 (lower is better); baseline: "
            + str(v.get("baseline", "")),
        )
    )
    s.add(
        Table(
            ["statistic", "definition (as the paper's)"], [[r["statistic"], r.get("definition", "")] for r in v["rows"]]
        )
    )


def _branch_tables(s, v: dict) -> None:
    """One table per branch, and the envelope over them."""
    for b in v.get("branches", []):
        name = ", ".join(f"{k} = {x}" for k, x in b["settings"].items()) or "(no branch inputs)"
        s.add(
            Table(
                ["statistic", "paper", "median", "5-95 % band", "p-box", "inside (nominal / p-box)", "interval score"],
                [
                    [
                        r["statistic"],
                        _g(r["paper"]),
                        _g(r["median"]),
                        f"{_g(r['p05'])} - {_g(r['p95'])}",
                        f"{_g(r.get('pbox_p05'))} - {_g(r.get('pbox_p95'))}",
                        f"{'yes' if r['inside'] else 'no'} / {'yes' if r.get('inside_pbox') else 'no'}",
                        _g(r.get("interval_score")),
                    ]
                    for r in b["rows"]
                ],
                f"branch {name} ({'plausible' if b['plausible'] else 'implausible'}); contact lost in "
                f"{b['contact_loss']['moving']['samples_with_loss']} of {b['contact_loss']['moving']['samples']} "
                "samples' moving runs",
            )
        )
    if v.get("envelope"):
        s.add(
            Table(
                ["statistic", "paper", "envelope 5 % - 95 %", "inside"],
                [
                    [r["statistic"], _g(r["paper"]), f"{_g(r['p05'])} - {_g(r['p95'])}", "yes" if r["inside"] else "no"]
                    for r in v["envelope"]
                ],
                v.get("envelope_method", ""),
            )
        )


def _screening_section(doc: Document, v: dict) -> None:
    """The screened design's one-at-a-time effects (default branch) and the vertices they chose."""
    scr = v.get("screening") or {}
    if not scr.get("effects"):
        return
    table = next(iter(scr["effects"].values()))
    keys = [r["key"] for r in v["rows"]]
    s = doc.section("Epistemic screening (one input at a time, default branch)")
    s.add(
        Table(
            ["input", *keys],
            [
                [name]
                + [
                    "-" if (e := eff[k])["effect"] is None else f"{_g(e['effect'])}{'*' if e['matters'] else ''}"
                    for k in keys
                ]
                for name, eff in table.items()
            ],
            "effect = mean over samples of S(input at its high end) - S(input at its low end), paper units; "
            "* the effect exceeds 2 standard errors (the input matters and its vertex end is set by the sign)",
        )
    )
    s.add(
        Paragraph(
            f"{len(scr.get('vertices') or [])} vertices run in every branch"
            + (
                f"; {len(scr['dropped'])} (branch, statistic, direction) targets left without their vertex by the cap"
                if scr.get("dropped")
                else ""
            )  # fmt: skip
            + "."
        )
    )


def _vv_section(doc: Document, v: dict) -> None:
    """ASME V&V 20's comparison error and V&V 40's credibility factors, if computed."""
    if not any(r.get("vv20") for r in v["rows"]):
        return
    s = doc.section("Comparison error (ASME V&V 20) and credibility (ASME V&V 40)")
    s.add(
        Table(
            ["statistic", "E = S - D", "u_num (of it: step)", "u_input", "u_D", "u_val", "verdict"],
            [
                [
                    r["statistic"],
                    _g(r["vv20"].get("E")),
                    f"{_g(r['vv20'].get('u_num'))} ({_g(r['vv20'].get('u_num_step'))})",
                    _g(r["vv20"].get("u_input")),
                    _g(r["vv20"].get("u_D")),
                    _g(r["vv20"].get("u_val")),
                    r["vv20"].get("verdict", ""),
                ]
                for r in v["rows"]
                if r.get("vv20")
            ],
            v.get("vv20_method", ""),
        )
    )
    s.add(
        Table(
            ["V&V 40 factor", "evidence held", "gaps"],
            [[c["factor"], c["evidence"], c["gaps"]] for c in v.get("credibility", [])],
        )
    )


def _fitted_section(doc: Document, v: dict) -> None:
    """Each fitted parameter with its calibration set."""
    s = doc.section("Fitted parameters and their calibration set")
    s.add(
        Table(
            ["parameter", "value", "calibration set", "method", "posterior 5-95 %", "date"],
            [
                [
                    f["key"],
                    f"{f['value']:g} {f['unit']}",
                    "; ".join(
                        f"{c['paper_key']} = {c['value']} {c['unit']} ({c['where']})" for c in f["calibration_set"]
                    ),
                    f["method"],
                    f"{_g((f.get('posterior') or {}).get('p05'))} - {_g((f.get('posterior') or {}).get('p95'))}",
                    f["date"],
                ]
                for f in v["fitted"]
            ],
        )
    )


def _uncertain_section(doc: Document, v: dict) -> None:
    """The uncertain inputs, and those not in this build."""
    s = doc.section("Uncertain parameters")
    s.add(
        Table(
            ["parameter", "nature", "distribution / interval / branches", "scope", "source"],
            [
                [u["key"], u.get("nature", ""), _describe(u), f"{u['scope']} ({u['applies_to']})", u["source"]]
                for u in v["uncertain"]
            ],
        )
    )
    if v.get("inactive_uncertain"):
        s.add(Paragraph("Not in this build (inactive): " + ", ".join(u["key"] for u in v["inactive_uncertain"])))


def _budget_section(doc: Document, v: dict) -> None:
    """The error budget: variance shares per effect."""
    s = doc.section("Error budget")
    effects = sorted({e for r in v["rows"] for e in (r.get("variance_shares") or {})})
    s.add(
        Table(
            ["statistic", *effects, "R²"],
            [
                [
                    r["statistic"],
                    *[_g((r.get("variance_shares") or {}).get(e)) for e in effects],
                    _g(r.get("variance_r2")),
                ]
                for r in v["rows"]
            ],
            v["budget_method"],
        )
    )


def _figures_section(doc: Document, vdir: Path) -> None:
    """Figs. 8 and 9 from bands.npz."""
    try:
        with np.load(vdir / VALIDATION_BANDS_NPZ) as z:
            bands = {k: z[k] for k in z.files}
    except OSError:
        bands = {}
    s = doc.section("Figs. 8 and 9 reproduced")
    static = _panels(bands, ["static-neck", "static-chest", "static-clavicle", "static-sternum"])
    moving = _panels(bands, ["moving-chest-1", "moving-neck-1"])
    if static:
        s.add(
            band_figure(
                static,
                "Fig. 8: static surfaces",
                "force along z_U and probe height over time, four static scans: Monte Carlo 5-95 % band, "
                "median and the nominal run, with the paper's statistics",
            )
        )
    if moving:
        s.add(
            band_figure(
                moving,
                "Fig. 9: moving body",
                "force along z_U and probe height, first moving chest and neck run (the band mixes "
                "the runs' random start phases), with the paper's statistics over its 6 runs",
            )
        )
    if not (static or moving):
        s.add(Paragraph("No bands (bands.npz missing or empty)."))


def validation_document(directory: str | os.PathLike) -> Document:
    doc = Document("RobUSt-sim validation", f"Monte Carlo of the paper's experiments — {Path(directory).resolve()}")
    add_validation_sections(doc, directory)
    return doc


def write_validation_report(directory: str | os.PathLike) -> tuple[Path, Path]:
    d = Path(directory)
    doc = validation_document(d)
    return write_html(doc, d / VALIDATION_HTML), write_pdf(doc, d / VALIDATION_PDF)
