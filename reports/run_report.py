"""The report of one run: what a scan, its images, its reconstruction and the analysis found,
beside the paper's numbers.

It reads the run folder the stages wrote (``metrics.json``, ``params.json``, ``record.npz``,
``path.csv``, ``segmentation.json``, ``volume.nrrd``, ``analysis/analysis.json``, their PNGs,
optionally ``accuracy/accuracy.json``, ``paper/paper_experiments.json`` or a study's
``calibration.json``). It draws the ultrasound frames itself (reports.frame_figures: titled
panels in mm, the segmentation's outlines and IoU, partial coupling marked) and embeds the
path picture and the analysis plots the stages drew with labelled axes. Numbers go through
reports.fmt. A stage that did not run is said so in the report, never silently dropped.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import numpy as np

from robust_core.io.run_folder import RunFolder
from robust_core.paper_values import PAPER
from robust_core.params import (
    DELTA_Z_MOVING_M,
    KC_MOVING,
    KC_STATIC,
    ImageParams,
    ImpedanceParams,
    MotionParams,
    PlanningParams,
    SimParams,
)

from . import fmt
from .document import Document, Figure, Paragraph, Table
from .figures import force_figure, volume_slices_figure
from .html import write_html
from .pdf import write_pdf
from .provenance import provenance_table

__all__ = ["run_document", "write_run_report", "paper_comparison_rows"]


def _json(path: Path) -> dict[str, Any] | None:
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return None


def _png(path: Path, caption: str, width: float = 1.0, drawn_by: str = "") -> Figure | None:
    """A stage's own PNG; ``drawn_by``: the module that drew it with labelled matplotlib axes."""
    if not path.is_file():
        return None
    return Figure(path.read_bytes(), caption, width, [{"drawn_by": drawn_by}] if drawn_by else [])


def _f(v: Any, digits: int = 3) -> str:
    return fmt.cell(v, digits)


def _is_summary_value(v: Any) -> bool:
    """Scalars and short lists of scalars: what fits a report table cell."""
    if isinstance(v, (dict,)):
        return False
    if isinstance(v, list):
        return len(v) <= 8 and all(isinstance(x, (int, float, str)) or x is None for x in v)
    return True


def _cell(v: Any) -> str:
    return fmt.cell(v, 3)


def _moving(m: dict[str, Any], scenario: str) -> bool:
    """The scan's body moved (metrics.json's ``body_moving``; a folder from before it: the name)."""
    return bool(m["body_moving"]) if "body_moving" in m else scenario.startswith("moving")


def _static_scan(m: dict[str, Any], scenario: str) -> bool:
    """A still body scanned along a path (not a press): what the paper's static rows describe."""
    if "body_moving" in m:
        return not m["body_moving"] and not m.get("press", False)
    return scenario.startswith("static")


def _row(quantity: str, paper: str, sim: Any, diff: str = "", unit: str = "", kind: str = "input") -> list[str]:
    """One paper-table row; ``kind`` is a setting the run was given ("input"), a number a parameter was
    fitted to ("calibrated": robust_core.fitted; shown, never as agreement) or what the run produced
    without fitting to it ("predicted")."""
    shown = fmt.setting(sim) if kind == "input" else _f(sim)  # a setting exactly as given, a result rounded
    sim_s = f"{shown} {unit}".strip() if sim is not None else "not run"
    return [quantity, paper, sim_s, diff, kind]


def _stat_kind(paper_key: str) -> str:
    """'calibrated' if a fitted parameter was fitted to PAPER[paper_key].value, else 'predicted'."""
    from robust_core.fitted import is_calibrated

    return "calibrated" if is_calibrated(paper_key) else "predicted"


def _fitted_to(paper_key: str) -> str:
    from robust_core.fitted import FITTED

    keys = ", ".join(f.key for f in FITTED if paper_key in f.calibration_set)
    return f"fitted to it ({keys}): not agreement"


def _diff(sim: float | None, paper: float) -> str:
    if sim is None:
        return ""
    d = float(sim) - paper
    return f"{d:+.3g} ({100 * d / paper:+.1f} %)" if paper else f"{d:+.3g}"


def paper_comparison_rows(run: Path, params: SimParams) -> list[list[str]]:
    """The "paper vs this simulation" table: every number of the design brief's table that the
    run reproduces, with the run's value, the paper's and the difference."""
    rf = RunFolder(run)
    m = _json(rf.metrics) or {}
    cal = _json(rf.paper_experiments) or _json(rf.calibration) or {}
    return [
        *_setting_rows(params),
        *_force_rows(m, cal),
        *_loop_rows(_json(rf.analysis) or {}),
        *_logging_rows(params),
        *_accuracy_rows(_json(rf.accuracy) or {}),
        *_imaging_rows(params, _json(rf.segmentation) or {}),
        *_torque_rows(params),
    ]


def _setting_rows(params: SimParams) -> list[list[str]]:
    kc = params.impedance.Kc
    diag = lambda k: "diag(" + ",".join(f"{v:g}" for v in k) + ")"
    mp = MotionParams()
    return [
        _row("Kc (N/m, Nm/rad)", f"static {diag(KC_STATIC)}; moving {diag(KC_MOVING)}", diag(kc)),
        _row(
            "δz, g, switch radius",
            f"{1e3 * mp.delta_z_m:g} mm (static) / {1e3 * DELTA_Z_MOVING_M:g} mm (moving), "
            f"{1e3 * PlanningParams().g_m:g} mm, {1e3 * mp.switch_radius_m:g} mm",
            f"{1e3 * params.motion.delta_z_m:g} mm, {1e3 * params.planning.g_m:g} mm, "
            f"{1e3 * params.motion.switch_radius_m:g} mm",
        ),
    ]


def _force_rows(m: dict[str, Any], cal: dict[str, Any]) -> list[list[str]]:
    """This scan's mean force, the paper's experiments (Figs. 8-9) or a study's calibration."""
    scenario = m.get("scenario", "")
    rows: list[list[str]] = []
    p = PAPER["static_mean_force_N"]
    band = PAPER["static_surface_mean_force_range_N"]

    def inside(v: float) -> str:
        return "inside the range" if band.low <= v <= band.high else "OUTSIDE the range"

    if _static_scan(m, scenario) and "mean_force_N" in m:
        rows.append(
            _row(
                f"mean normal force, this run ({scenario})",
                f"{band.low}-{band.high} N per surface",
                m["mean_force_N"],
                inside(m["mean_force_N"]),
                "N",
                _stat_kind(band.key),
            )
        )
    for name, s in (cal.get("static_surfaces") or {}).items():
        rows.append(
            _row(
                f"mean normal force, {name}",
                f"{band.low}-{band.high} N per surface",
                s["mean_force_N"],
                inside(s["mean_force_N"]),
                "N",
                _stat_kind(band.key),
            )
        )
    if cal.get("static_overall_mean_force_N") is not None:
        kind = _stat_kind(p.key)
        mean = cal["static_overall_mean_force_N"]
        rows.append(
            _row(
                "static overall mean force (4 surfaces)",
                f"{p.value} N",
                mean,
                _fitted_to(p.key) if kind == "calibrated" else _diff(mean, p.value),
                "N",
                kind,
            )
        )
        std = cal.get("static_overall_std_force_N")
        rows.append(
            _row("static std of the force (4 surfaces)", f"{p.spread} N", std, _diff(std, p.spread), "N", "predicted")
        )
    return rows + _moving_force_rows(m, cal, scenario)


def _moving_force_rows(m: dict[str, Any], cal: dict[str, Any], scenario: str) -> list[list[str]]:
    """The moving experiment's force (Fig. 9): a study's calibration, else this scan if it moved."""
    rows: list[list[str]] = []
    moving = cal.get("moving") or {}
    if _moving(m, scenario) and not moving:
        moving = m
    pv = PAPER["moving_mean_force_N"]
    if moving.get("mean_force_N") is not None:
        sim = f"{_f(moving['mean_force_N'])} ± {_f(moving.get('std_force_N'))} N"
        rows.append(
            _row(
                "moving mean ± std force",
                f"{pv.value} ± {pv.spread} N",
                sim,
                _diff(moving["mean_force_N"], pv.value),
                kind=_stat_kind(pv.key),
            )
        )
    else:
        rows.append(_row("moving mean ± std force", f"{pv.value} ± {pv.spread} N", None, kind=_stat_kind(pv.key)))
    for key, label, stat in (
        ("moving_min_force_N", "moving min force", "min_force_N"),
        ("moving_max_force_N", "moving max force", "max_force_N"),
    ):
        pv = PAPER[key]
        rows.append(
            _row(label, f"{pv.value} N", moving.get(stat), _diff(moving.get(stat), pv.value), "N", _stat_kind(key))
        )
    return rows


def _loop_rows(a: dict[str, Any]) -> list[list[str]]:
    """What the impedance-loop analysis (analysis/analysis.json) found."""
    rows: list[list[str]] = []
    zeta = a.get("damping_ratio_eq8")
    if zeta:
        rows.append(
            _row(
                "ζ_z with Kd = 2 Kc^(1/2) (eq. 8)",
                "'critically damped' (ζ = 1)",
                zeta[2],
                _diff(zeta[2], 1.0),
                kind="predicted",
            )
        )
    if a.get("steady_force_eq9_N") is not None:
        rows.append(
            _row("steady force, eq. (9) as written", "F = Kz (δz − e)", a["steady_force_eq9_N"], "", "N", "predicted")
        )
        rows.append(
            _row(
                "steady force with tissue in series",
                "(not in the paper)",
                a.get("steady_force_compliant_N"),
                "",
                "N",
                "predicted",
            )
        )
    if a.get("phase_margin_deg") is not None:
        rows.append(
            _row(
                "phase / gain / delay margin (static, in contact)",
                "(not in the paper)",
                f"{_f(a['phase_margin_deg'])}° / {_f(a.get('gain_margin_db'))} dB / {_f(a.get('delay_margin_ms'))} ms",
                kind="predicted",
            )
        )
    return rows + _loop_setting_rows(a)


def _loop_setting_rows(a: dict[str, Any]) -> list[list[str]]:
    """The analysis of this run's own setting and its linear prediction of the moving min force."""
    rows: list[list[str]] = []
    own = a.get("this_setting")
    if own:
        m_own = own["margins_contact"]
        rows.append(
            _row(
                f"this run's setting (Kz = {own['Kc'][2]:g} N/m, δz = {1e3 * own['delta_z_m']:g} mm, "
                f"{own['damping']} damping): ζ_z / phase margin / steady force",
                "(not in the paper)",
                f"{_f(own['damping_ratio_decoupled'][2])} / {_f(m_own.get('phase_margin_deg'))}° / "
                f"{_f(own['steady_force_full_robot_N'])} N",
                kind="predicted",
            )
        )
    if a.get("predicted_moving_min_force_N") is not None:
        pv = PAPER["moving_min_force_N"]
        rows.append(
            _row(
                "predicted moving min force (linear analysis)",
                f"{pv.value} N",
                a["predicted_moving_min_force_N"],
                _diff(a["predicted_moving_min_force_N"], pv.value),
                "N",
                "predicted",
            )
        )
    return rows


def _logging_rows(params: SimParams) -> list[list[str]]:
    pv = PAPER["force_log_rate_Hz"]
    return [
        _row(
            "force logging rate",
            f"{pv.value:g} Hz",
            params.image.frame_rate_Hz,
            _diff(params.image.frame_rate_Hz, pv.value),
            "Hz",
        ),
        _row(
            "force resolution",
            f"< {PAPER['force_resolution_N'].value:g} N",
            params.impedance.force_resolution_N,
            "",
            "N",
        ),
    ]


def _accuracy_rows(acc: dict[str, Any]) -> list[list[str]]:
    if acc.get("mean_error_mm") is None:
        return []
    pv = PAPER["positioning_error_mm"]
    return [
        _row(
            "positioning accuracy (20 shafts)",
            f"{pv.value} ± {pv.spread} mm",
            f"{_f(acc['mean_error_mm'])} ± {_f(acc.get('std_error_mm'))}",
            _diff(acc["mean_error_mm"], pv.value),
            "mm",
            "predicted",
        )
    ]


def _imaging_rows(params: SimParams, seg: dict[str, Any]) -> list[list[str]]:
    im = ImageParams()
    rows = [
        _row(
            "US image",
            f"{im.n_columns} × {im.n_rows} px = {1e3 * im.width_m:g} × {1e3 * im.depth_m:g} mm",
            f"{params.image.n_columns} × {params.image.n_rows} px = "
            f"{1e3 * params.image.width_m:g} × {1e3 * params.image.depth_m:g} mm",
        )
    ]
    if seg.get("iou_jugular") is not None:
        pv = PAPER["best_jugular_iou"]
        rows.append(
            _row(
                f"jugular IoU ({seg.get('setting', 'default setting')})",
                f"best {pv.value}",
                seg["iou_jugular"],
                _diff(seg["iou_jugular"], pv.value),
                kind="predicted",
            )
        )
    return rows


def _torque_rows(params: SimParams) -> list[list[str]]:
    ip = ImpedanceParams()
    return [
        _row(
            "robot torque limits",
            f"{ip.torque_limit_Nm[0]:g} Nm (joints 1-4), {ip.torque_limit_Nm[-1]:g} Nm (5-7); "
            f"{ip.torque_rate_limit_Nm_per_s:g} Nm/s",
            f"{params.impedance.torque_limit_Nm[0]:g} / {params.impedance.torque_limit_Nm[-1]:g} Nm; "
            f"{params.impedance.torque_rate_limit_Nm_per_s:g} Nm/s",
        )
    ]


def _force_section(doc: Document, rf: RunFolder, scenario: str) -> None:
    from robust_core.io.record import ScanRecord

    s = doc.section("Contact force")
    try:
        rec = ScanRecord.load(rf.root)
    except Exception as exc:  # the report says what is missing rather than failing
        s.add(Paragraph(f"No scan record: {exc}"))
        return
    fz = np.abs(rec.frame_force_U_N[:, 2])
    try:
        m = json.loads(rf.metrics.read_text())
    except (OSError, ValueError):
        m = {}
    moving = _moving(m, scenario)
    band = PAPER["static_surface_mean_force_range_N"]
    probe_z = rec.frame_T_B_U[:, 2, 3] if moving else None
    s.add(
        force_figure(
            rec.frame_t_s,
            fz,
            probe_z_m=probe_z,
            title=f"normal force along z_U, {scenario}",
            band_N=None if moving else (band.low, band.high),
        )
    )


def _scan_sections(doc: Document, rf: RunFolder, m: dict[str, Any], scenario: str) -> None:
    s = doc.section("Scan metrics")
    if m:
        s.add(Table(["metric", "value"], [[k, _f(v, 3)] for k, v in m.items() if _is_summary_value(v)]))
    else:
        s.add(Paragraph(f"The scan did not run (no {rf.metrics.name})."))
    _force_section(doc, rf, scenario)

    s = doc.section("Path over the camera cloud")
    fig = _png(
        rf.path_png,
        "planned probe poses (Fig. 3) over the simulated camera cloud (mm, base frame B)",
        drawn_by="reports.figures",
    )
    s.add(fig or Paragraph(f"No path picture ({rf.path_png.name}) in this run."))


def _imaging_section(doc: Document, rf: RunFolder, params: SimParams) -> None:
    from .frame_figures import Coupling, example_frame_files, frame_panels_figure, segmentation_figure, split_panels

    s = doc.section("Ultrasound images, volume and segmentation")
    seg = _json(rf.segmentation)
    frames = example_frame_files(rf.images_dir)
    rec = _record(rf)
    image = params.image
    for i, (k, path) in enumerate(frames):
        panels = split_panels(path.read_bytes(), image)
        t_s = float(rec.frame_t_s[k]) if rec is not None and k < rec.n_frames else None
        coupling = Coupling(rec.column_contact(image.n_columns)[k] if rec is not None and k < rec.n_frames else None)
        if panels is None:
            s.add(
                Paragraph(
                    f"Frame {k} ({path.name}) is not the documented four-panel layout of "
                    f"{image.n_columns} x {image.n_rows} px; shown as the imaging stage wrote it."
                )
            )
            s.add(Figure(path.read_bytes(), f"frame {k} as written by the imaging stage (no axes)", 0.9))
            continue
        s.add(frame_panels_figure(k, t_s, panels, image, coupling))
        if 0 < i < len(frames) - 1 or len(frames) <= 2:  # the middle examples: scanning over the vessel
            s.add(segmentation_figure(k, t_s, panels, image, coupling))
    if not frames:
        s.add(
            Paragraph(
                f"MISSING: no example frames ({rf.images_dir.name}/frame_*.png): the imaging stage did not "
                "run or wrote none."
            )
        )
    if rf.volume.is_file():
        import nrrd

        vol, hdr = nrrd.read(str(rf.volume))
        spacing = np.linalg.norm(np.asarray(hdr.get("space directions"), dtype=float), axis=1)
        s.add(
            volume_slices_figure(
                vol, spacing, "reconstructed volume: three central slices (axes in mm from the volume's corner)"
            )
        )
    else:
        s.add(Paragraph(f"MISSING: no reconstructed volume ({rf.volume.name})."))
    if seg:
        s.add(Table(["segmentation", "value"], [[k, _cell(v)] for k, v in seg.items() if _is_summary_value(v)]))
    else:
        s.add(Paragraph(f"MISSING: reconstruction and segmentation did not run (no {rf.segmentation.name})."))


def _record(rf: RunFolder):
    from robust_core.io.record import ScanRecord

    try:
        return ScanRecord.load(rf.root)
    except Exception:  # no record: the figures say the coupling is unknown
        return None


_ANALYSIS_CAPTIONS = {
    "bode_z.png": "Bode plot of the z loop broken at the z_U force command (1 kHz, zero-order hold, one-cycle "
    "delay): |L| in dB and phase in degrees over ω (rad/s)",
    "poles.png": "closed-loop poles: the continuous controller (s-plane, rad/s) and the sampled loop (z-plane)",
    "force_maps.png": "steady normal force F_zU (N) over δz, the registration error and the tissue stiffness, "
    "at the static setting, with the paper's band",
    "moving_force.png": "linear prediction of the normal force F_zU (N) over time on the moving body",
    "feasible_region.png": "feasible (Kz, δz) region: the force stays in the design band over the tissue range",
    "margins_vs_tissue.png": "phase margin (deg) and delay margin (ms) over the tissue stiffness k_t (N/m)",
}
"""Captions of analysis/*.png (stages.analyse.PLOT_FILES, drawn by analysis.plots)."""


def _analysis_section(doc: Document, rf: RunFolder) -> None:
    s = doc.section("Impedance loop analysis")
    a = _json(rf.analysis)
    where = rf.analysis.relative_to(rf.root).as_posix()
    if a:
        for p in sorted(rf.analysis_dir.glob("*.png")):
            s.add(_png(p, _ANALYSIS_CAPTIONS.get(p.name, p.stem.replace("_", " ")), 0.8, drawn_by="analysis.plots"))
        s.add(
            Table(
                ["quantity", "value"],
                [[k, _cell(v)] for k, v in a.items() if _is_summary_value(v)],
                f"the scalar entries of {where} (the file holds the full tables)",
            )
        )
    else:
        s.add(Paragraph(f"The analysis did not run (no {where})."))


def _run_params(rf: RunFolder) -> SimParams:
    pj = _json(rf.params)
    return SimParams.from_dict(pj["params"] if pj and "params" in pj else pj) if pj else SimParams()


def _warnings_section(doc: Document, rf: RunFolder, m: dict[str, Any], params: SimParams) -> None:
    from .warnings_summary import kinds_of

    s = doc.section("Warnings")
    warnings = m.get("warnings") or []
    for kind, w in zip(kinds_of(m), warnings):
        s.add(Paragraph(f"WARNING: {w} (kind: {kind})."))
    if not warnings:
        done = " and the path was completed" if m.get("path_completed") else ""
        s.add(
            Paragraph(
                f"No warnings: the force stayed within safety.max_force_N = {params.safety.max_force_N:g} N, "
                f"the probe touched the surface while scanning{done}."
                if m
                else f"Not checked: no {rf.metrics.name} (the scan did not run)."
            )
        )
    reached, planned = m.get("path_poses_reached"), m.get("path_poses")
    if m and not m.get("path_completed", True) and "path-incomplete" not in kinds_of(m) and planned:
        s.add(
            Paragraph(
                f"Note: this fixed-duration run ended at {fmt.seconds(m.get('sim_time_s'))} with "
                f"{reached} of {planned} path poses reached (the scenario runs for a set time, not to the "
                "end of its path; not a warning)."
            )
        )


def run_document(run_dir: str | os.PathLike) -> Document:
    rf = RunFolder(run_dir)
    m = _json(rf.metrics) or {}
    params = _run_params(rf)
    scenario = m.get("scenario", "unknown scenario")
    doc = Document("RobUSt-sim run report", f"scenario {scenario} — {rf.root.resolve()}")

    _warnings_section(doc, rf, m, params)
    s = doc.section("Paper vs this simulation")
    s.add(
        Table(
            ["quantity", "paper", "this simulation", "difference", "kind"],
            paper_comparison_rows(rf.root, params),
            "Šuligoj et al., IEEE Access 9 (2021), Section III; 'not run' = this run did not compute it; kind: "
            "input = a setting of the run, calibrated = a parameter was fitted to it (robust_core.fitted; "
            "not agreement), predicted = nothing was fitted to it",
        )
    )
    if rf.validation.is_file():  # robust validate --out RUN/validation: the Monte Carlo's bands
        from .validation_report import add_validation_sections

        add_validation_sections(doc, rf.validation_dir)
    _scan_sections(doc, rf, m, scenario)
    _imaging_section(doc, rf, params)
    _analysis_section(doc, rf)

    s = doc.section("Parameters")
    s.add(
        Table(
            ["parameter", "value"],
            [
                [k, _f(v, 6) if not isinstance(v, tuple) else ", ".join(f"{x:g}" for x in v)]
                for k, v in params.flat().items()
            ],
        )
    )
    s = doc.section("Reproducibility")
    s.add(provenance_table((_json(rf.results_json) or {}).get("fmu_sha256")))
    return doc


def write_run_report(run_dir: str | os.PathLike) -> tuple[Path, Path]:
    rf = RunFolder(run_dir)
    doc = run_document(rf.root)
    return write_html(doc, rf.report_html), write_pdf(doc, rf.report_pdf)
