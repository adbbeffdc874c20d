"""The report of a parameter sweep: the table, and heat maps of mean and minimum force, contact
loss and jugular IoU over the two first swept parameters."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from cosim.metrics import WARNING_KINDS
from cosim.sweep import read_table
from robust_core.io.run_folder import REPORT_HTML, REPORT_PDF, RunFolder

from . import fmt
from .document import Document, Figure, Paragraph, Table, figure_from_matplotlib
from .html import write_html
from .pdf import write_pdf
from .provenance import provenance_table
from .warnings_summary import kind_of_sentence

__all__ = ["sweep_document", "write_sweep_report", "heatmap_grid"]

_MAPS = [
    ("mean_force_N", "mean normal force (N)"),
    ("min_force_N", "minimum normal force (N)"),
    ("contact_loss", "contact loss (1 - contact fraction)"),
    ("iou_jugular", "jugular IoU"),
]
_OVER_OTHER_AXES = {
    "mean_force_N": ("mean", np.mean),
    "min_force_N": ("min", np.min),
    "contact_loss": ("max", np.max),
    "iou_jugular": ("mean", np.mean),
}
"""How a cell of a heat map combines the points that differ only in the third and later swept
parameters: the worst case for the minimum force and the contact loss, the mean otherwise."""


def heatmap_grid(rows: list[dict], kx: str, ky: str, metric: str):
    """(xs, ys, grid (len(ys), len(xs)) with NaN where no finished point, how) of ``metric`` over
    ``kx`` x ``ky``; points that share a cell (a third swept parameter) are combined as
    _OVER_OTHER_AXES says, and ``how`` names it ('' when every cell holds one point)."""
    xs = sorted({r[kx] for r in rows})
    ys = sorted({r[ky] for r in rows})
    cells: dict[tuple[int, int], list[float]] = {}
    for r in rows:
        v = r.get(metric)
        if isinstance(v, float) and r.get("status") == "ok":
            cells.setdefault((ys.index(r[ky]), xs.index(r[kx])), []).append(v)
    how, combine = _OVER_OTHER_AXES.get(metric, ("mean", np.mean))
    grid = np.full((len(ys), len(xs)), np.nan)
    for ij, vs in cells.items():
        grid[ij] = combine(vs)
    return xs, ys, grid, (how if any(len(vs) > 1 for vs in cells.values()) else "")


def _heatmap(rows: list[dict], kx: str, ky: str, metric: str, label: str) -> Figure | None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    xs, ys, grid, how = heatmap_grid(rows, kx, ky, metric)
    if np.all(np.isnan(grid)):
        return None
    if how:
        label = f"{label}, {how} over the other swept parameters"
    fig, ax = plt.subplots(figsize=(5.2, 3.8))
    im = ax.imshow(grid, origin="lower", aspect="auto", cmap="viridis")
    ax.set_xticks(range(len(xs)), [f"{x:.4g}" for x in xs], rotation=45)
    ax.set_yticks(range(len(ys)), [f"{y:.4g}" for y in ys])
    ax.set_xlabel(kx)
    ax.set_ylabel(ky)
    for (j, i), v in np.ndenumerate(grid):
        if np.isfinite(v):
            ax.text(i, j, fmt.sig(v, 3), ha="center", va="center", fontsize=7, color="w")
    fig.colorbar(im, ax=ax, label=label)
    ax.set_title(label)
    return figure_from_matplotlib(fig, f"{label} over {kx} x {ky}", width_frac=0.7)


def sweep_document(sweep_dir: str | os.PathLike) -> Document:
    out = Path(sweep_dir)
    meta = json.loads((out / "sweep.json").read_text())
    rows = read_table(out / "sweep.csv")
    for r in rows:
        if isinstance(r.get("contact_fraction"), float):
            r["contact_loss"] = 1.0 - r["contact_fraction"]
    keys = [a["key"] for a in meta["axes"]]
    doc = Document(f"RobUSt-sim sweep: {meta['scenario']}", f"{len(rows)} points over {', '.join(keys)}")
    _summary_section(doc.section("Summary"), rows, meta)
    _plot_sections(doc, rows, keys)
    table_cols = [
        "point",
        *keys,
        "mean_force_N",
        "std_force_N",
        "min_force_N",
        "max_force_N",
        "steady_force_N",
        "contact_fraction",
        "path_completed",
        "iou_jugular",
        "status",
        "error",
    ]
    cols = [c for c in table_cols if any(c in r for r in rows)]
    t = doc.section("All points")
    t.add(Table(cols, [[_fmt(r.get(c, "")) for c in cols] for r in rows], "sweep.csv holds every metric"))
    prov = doc.section("Reproducibility")
    prov.add(provenance_table(_fmu_checksums(out, rows)))
    return doc


def _summary_section(s, rows: list[dict], meta: dict) -> None:
    """How many points finished or failed, each kind of warning with its count, the fixed values."""
    n_ok = sum(r["status"] == "ok" for r in rows)
    s.add(
        Paragraph(
            f"{n_ok} of {len(rows)} points finished; "
            f"{sum(r['status'] == 'failed' for r in rows)} failed (their error is in the table)."
        )
    )
    kinds: dict[str, int] = {}
    for r in rows:  # sweep.csv joins a point's warning sentences with "; "
        for kind in {kind_of_sentence(w.strip()) for w in str(r.get("warnings") or "").split("; ") if w.strip()}:
            kinds[kind] = kinds.get(kind, 0) + 1
    for kind, n in sorted(kinds.items(), key=lambda kv: (-kv[1], kv[0])):
        s.add(
            Paragraph(
                f"WARNING {kind}: {n} of {len(rows)} points — "
                f"{WARNING_KINDS.get(kind, 'a warning of another kind')} (sweep.csv, column warnings)."
            )
        )
    if meta.get("fixed"):
        s.add(Paragraph("Fixed at every point: " + ", ".join(f"{k} = {v}" for k, v in meta["fixed"].items())))


def _plot_sections(doc: Document, rows: list[dict], keys: list[str]) -> None:
    """Heat maps over the first two axes, or the forces along a single axis."""
    if len(keys) >= 2:
        maps = doc.section("Heat maps")
        for metric, label in _MAPS:
            fig = _heatmap(rows, keys[0], keys[1], metric, label)
            if fig:
                maps.add(fig)
    elif keys:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        plot = doc.section("Metrics along the sweep")
        fig, ax = plt.subplots(figsize=(6, 3.5))
        ok = [r for r in rows if r["status"] == "ok"]
        for metric, label in _MAPS[:2]:
            ax.plot([r[keys[0]] for r in ok], [r.get(metric, np.nan) for r in ok], "o-", label=label)
        ax.set_xlabel(keys[0])
        ax.set_ylabel("force (N)")
        ax.grid(alpha=0.3)
        ax.legend()
        plot.add(figure_from_matplotlib(fig, f"forces over {keys[0]}", 0.7))


def _fmu_checksums(out: Path, rows: list[dict]) -> dict[str, str] | None:
    """The FMU checksums the points ran with (from their results.json); one set if they all agree,
    else the distinct sets numbered, so a sweep that spans a rebuild says so."""
    sets = []
    for r in rows:
        res = RunFolder(out / "points" / str(r.get("point"))).results_json
        if r.get("status") == "ok" and res.is_file():
            sha = json.loads(res.read_text()).get("fmu_sha256") or {}
            if sha and sha not in sets:
                sets.append(sha)
    if not sets:
        return None
    if len(sets) == 1:
        return sets[0]
    return {f"{name} (build {i + 1} of {len(sets)})": d for i, sha in enumerate(sets) for name, d in sha.items()}


def _fmt(v) -> str:
    return fmt.cell(v, 3) if not isinstance(v, str) or v.strip() else v


def write_sweep_report(sweep_dir: str | os.PathLike) -> tuple[Path, Path]:
    doc = sweep_document(sweep_dir)
    out = Path(sweep_dir)
    return write_html(doc, out / REPORT_HTML), write_pdf(doc, out / REPORT_PDF)
