"""The analysis stage: damping, margins, steady-state force and stiffness design of the impedance
loop (analysis.report_data.analysis_summary) into analysis.json and its plots."""

from __future__ import annotations

import json
import os
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from robust_core.io.atomic import atomic_write_text
from robust_core.io.run_folder import ANALYSIS_JSON
from robust_core.params import KC_STATIC, SimParams

__all__ = ["analyse", "PLOT_FILES"]

PLOT_FILES = (
    "bode_z.png",
    "poles.png",
    "force_maps.png",
    "moving_force.png",
    "feasible_region.png",
    "margins_vs_tissue.png",
)
"""The plots the stage writes beside analysis.json, in this order."""


def analyse(
    out_dir: str | os.PathLike,
    params: SimParams = SimParams(),
    design=None,
    tissue_sweep_N_per_m: tuple[float, ...] | None = None,
    say: Callable[[str], None] | None = None,
) -> tuple[dict[str, Any], list[Path]]:
    """Analyse the loop at ``params`` against ``design`` (analysis.design.DesignSpec; default its
    defaults) into out_dir/analysis.json and PLOT_FILES. The spec's inertia (the Cartesian z
    inertia at the neck scan pose), motion period, tissue damping and control period come from
    ``params``. Returns the summary and the files written (plots, then analysis.json)."""
    from analysis.design import DesignSpec
    from analysis.loop import build_loop
    from analysis.poses import scan_pose
    from analysis.report_data import TISSUE_SWEEP_N_PER_M, analysis_summary

    lam = build_loop(scan_pose("neck", params).q_rad, Kc=KC_STATIC, contact=False, params=params).Lambda[2, 2]
    spec = replace(
        design or DesignSpec(),
        inertia_kg=(float(lam),),
        motion_period_s=params.contact.motion_period_s,
        tissue_damping_N_s_per_m=params.contact.tissue_damping_N_s_per_m,
        control_period_s=params.impedance.control_period_s,
    ).validate()
    sweep = TISSUE_SWEEP_N_PER_M if tissue_sweep_N_per_m is None else tissue_sweep_N_per_m
    summary = analysis_summary(params, progress=say, spec=spec, tissue_sweep=sweep)
    out = Path(out_dir)
    written = _plots(summary, spec, params, out)
    if say:
        say("plots written")
    atomic_write_text(out / ANALYSIS_JSON, json.dumps(summary, indent=2, allow_nan=False, default=_json_default))
    return summary, written + [out / ANALYSIS_JSON]


def _json_default(o):
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, np.bool_):
        return bool(o)
    raise TypeError(f"not JSON serialisable: {type(o)}")


def _plots(summary: dict, spec, params: SimParams, out: Path) -> list[Path]:
    from analysis import plots
    from analysis.damping import axis_modes
    from analysis.loop import build_loop, kd_critical, kd_eq8, loop_broken_at_force
    from analysis.poses import scan_pose
    from analysis.report_data import STATIC_DELTA_Z_M

    sp = scan_pose("neck", params)
    Lam = build_loop(sp.q_rad, Kc=KC_STATIC, contact=False, params=params).Lambda
    loops, modes = {}, {}
    for dname, Kd in (("eq8", kd_eq8(KC_STATIC)), ("critical", kd_critical(KC_STATIC, Lam))):
        for contact in (False, True):
            lm = build_loop(sp.q_rad, Kc=KC_STATIC, Kd=Kd, contact=contact, delta_z_m=STATIC_DELTA_Z_M, params=params)
            where = "contact" if contact else "free"
            loops[f"{dname}, {where}"] = loop_broken_at_force(lm)
            if contact:
                modes[f"{dname}"] = axis_modes(lm)
                modes[f"{dname} sampled"] = axis_modes(lm, discrete=True)
    paper_band = (
        summary["paper"]["static_surface_mean_force_range_N"]["low"],
        summary["paper"]["static_surface_mean_force_range_N"]["high"],
    )
    bode, poles, force_maps, moving, feasible, margins = (out / name for name in PLOT_FILES)
    return [
        plots.plot_bode(loops, bode),
        plots.plot_poles(modes, params.impedance.control_period_s, poles),
        plots.plot_force_maps(summary["steady_force"], paper_band, force_maps),
        plots.plot_moving(summary["moving"], summary["paper"], params.contact.motion_period_s, moving),
        plots.plot_feasible(spec, summary["design"]["optimum"], summary["design"]["paper_settings"], feasible),
        plots.plot_margins_vs_tissue(summary["margins_table"], margins),
    ]
