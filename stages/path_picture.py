"""The path picture stage: the camera cloud the path was planned on and the path drawn over it."""

from __future__ import annotations

import json
import os
from pathlib import Path

from robust_core.io.pointcloud import write_ply
from robust_core.io.run_folder import RunFolder
from robust_core.scene.planning import read_path_csv

__all__ = ["path_picture"]


def path_picture(run_dir: str | os.PathLike, ply: bool = True) -> tuple[Path | None, Path]:
    """Read the scan's metrics.json and path.csv; write surface_cloud.ply (B, m; not with
    ``ply=False``) and path.png: the scenario's camera cloud (its ``scenario_source``, a built-in
    name or a scenario file; folders without the key name a built-in under ``scenario``)."""
    from cosim.scenarios import resolve_scenario, scenario_cloud, scenario_world
    from reports.figures import path_figure_png

    rf = RunFolder(run_dir)
    m = json.loads(rf.metrics.read_text())
    sc = resolve_scenario(m.get("scenario_source") or m["scenario"])
    path = read_path_csv(rf.path_csv)
    points, viewpoint = scenario_cloud(sc)
    if ply:
        write_ply(rf.surface_cloud, points, viewpoint=viewpoint)
    limits = scenario_world(sc).limits_B_m
    path_figure_png(points, path, limits, rf.path_png, title=f"{sc.name}: {len(path)} planned poses")
    return (rf.surface_cloud if ply else None), rf.path_png
