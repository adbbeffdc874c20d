"""``robust plan``: plan a scan path over a point cloud (Fig. 3, eqs. 3-4).

    robust plan --cloud FILE.ply --limits "x,y,z;x,y,z;x,y,z;x,y,z" --g MM --out PATH.csv
                [--viewpoint x,y,z] [--region NAME]

Limits and the viewpoint are in millimetres in the cloud's frame; g in millimetres. The
viewpoint defaults to the PLY's ``comment viewpoint`` line, else the cloud frame's origin.
Without ``--cloud`` it plans over the default phantom's camera cloud (in B); without
``--limits`` it uses the scan region ``--region`` of the default phantom (default: neck).
PATH.csv: ``index,row,x_m,y_m,z_m,qw,qx,qy,qz``, the probe frame U on the surface, metres.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np

from robust_core.errors import UserError


def parse_points_mm(text: str, flag: str, count: int | None = None) -> np.ndarray:
    """'x,y,z;x,y,z;...' in mm -> (k, 3) in metres; UserError naming ``flag``."""
    groups = [g for g in str(text).split(";") if g.strip()]
    pts = []
    for k, g in enumerate(groups, start=1):
        parts = [p for p in g.replace(" ", "").split(",")]
        try:
            vals = [float(p) for p in parts]
        except ValueError:
            raise UserError(f"{flag}: point {k} {g.strip()!r} is not three numbers 'x,y,z' (mm)") from None
        if len(vals) != 3 or not all(math.isfinite(v) for v in vals):
            raise UserError(f"{flag}: point {k} {g.strip()!r} must be three finite numbers 'x,y,z' (mm)")
        pts.append(vals)
    if count is not None and len(pts) != count:
        raise UserError(f"{flag}: expected {count} point{'s' if count > 1 else ''} 'x,y,z' (mm), got {len(pts)}")
    return np.array(pts, dtype=float).reshape(-1, 3) * 1e-3


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--cloud", metavar="FILE.ply", help="point cloud (metres); default: the default phantom's camera cloud in B"
    )
    parser.add_argument(
        "--limits",
        metavar="X,Y,Z;...",
        help="the four limit points in mm, in the order row 1 start, row 1 end, last row end, last row start",
    )
    parser.add_argument(
        "--region",
        metavar="NAME",
        help="use the default phantom's scan region NAME (neck, chest, clavicle, sternum) as limits (B frame)",
    )
    parser.add_argument(
        "--g",
        type=float,
        metavar="MM",
        default=None,
        help="largest spacing between neighbouring path points and radius of the normal "
        "estimate, mm (default: planning.g_m = 30 mm)",
    )
    parser.add_argument(
        "--viewpoint",
        metavar="X,Y,Z",
        help="where the cloud was seen from, mm (default: the PLY's viewpoint comment, else the origin)",
    )
    parser.add_argument(
        "--min-neighbours",
        type=int,
        default=None,
        help="fewest cloud points within g for a normal (default: planning.min_normal_neighbours)",
    )
    parser.add_argument("--out", metavar="PATH.csv", required=True, help="path file to write")


def resolve_limits(limits: str | None, region: str | None) -> tuple[np.ndarray, str]:
    from robust_core.scene.phantom import SCAN_REGIONS

    if limits is not None and region is not None:
        raise UserError("give either --limits or --region, not both")
    if limits is not None:
        return parse_points_mm(limits, "--limits", 4), "--limits"
    name = region or "neck"
    if name not in SCAN_REGIONS:
        raise UserError(f"--region: unknown region {name!r}; choose from {', '.join(SCAN_REGIONS)}")
    return np.array(SCAN_REGIONS[name].limits_B_m), f"region {name}"


def plan_from_args(
    cloud: str | None,
    limits: str | None,
    region: str | None,
    g_mm: float | None,
    viewpoint: str | None,
    min_neighbours: int | None,
    seed: int = 0,
):
    """The work of ``robust plan``: returns (points, viewpoint_m, ScanPath, source name)."""
    from robust_core.io.pointcloud import read_ply
    from robust_core.params import PlanningParams
    from robust_core.scene.camera import capture_default_cloud
    from robust_core.scene.planning import plan_path

    defaults = PlanningParams()
    g_m = defaults.g_m if g_mm is None else float(g_mm) * 1e-3
    if not (math.isfinite(g_m) and g_m > 0):
        raise UserError(f"--g: must be > 0 mm, got {g_mm}")
    min_nb = defaults.min_normal_neighbours if min_neighbours is None else min_neighbours
    L, _ = resolve_limits(limits, region)
    if cloud is not None:
        pc = read_ply(cloud, min_points=min_nb)
        if pc.n_dropped:
            import sys

            print(f"robust plan: dropped {pc.n_dropped} non-finite points of {cloud}", file=sys.stderr)
        points, vp, source = pc.points, pc.viewpoint, str(cloud)
    else:
        points, vp = capture_default_cloud(seed=seed)
        source = "the default phantom's camera cloud"
    if viewpoint is not None:
        vp = parse_points_mm(viewpoint, "--viewpoint", 1)[0]
    path = plan_path(points, L, g_m, viewpoint=vp, min_neighbours=min_nb, source=source)
    return points, (np.zeros(3) if vp is None else np.asarray(vp)), path, source


def run(args: argparse.Namespace) -> int:
    from robust_core.io.outdir import check_out_file

    check_out_file(args.out)
    _, _, path, source = plan_from_args(
        args.cloud, args.limits, args.region, args.g, args.viewpoint, args.min_neighbours
    )
    out = path.to_csv(Path(args.out))
    print(f"planned {len(path)} poses ({path.n_rows} rows x {path.n_cols}) over {source} -> {out}")
    return 0
