"""``robust phantom --out DIR``: the default phantom as files other tools read.

Writes ``DIR/surface_cloud.ply`` (what the simulated 3D camera sees from the default capture
pose, in B, metres, RGB, with a ``comment viewpoint x y z`` line), ``DIR/surface.hfield`` (the
default phantom's skin for the PhantomContact FMU) and ``DIR/gelatin.hfield`` (the gelatin
positioning phantom of Fig. 7). Prints each path, one per line.
"""

from __future__ import annotations

import argparse
from pathlib import Path


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", metavar="DIR", required=True, help="output folder (created if missing)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the camera's noise and dropouts (default 0)")
    parser.add_argument(
        "--spacing", type=float, default=1.0, metavar="MM", help="grid spacing of the surface files in mm (default 1)"
    )
    parser.add_argument("--ascii", action="store_true", help="write the PLY as ASCII instead of binary")


def write_phantom_files(out: Path, seed: int = 0, spacing_m: float = 0.001, binary: bool = True) -> dict[str, Path]:
    """Capture and write the three files; returns name -> path."""
    from robust_core.errors import UserError
    from robust_core.io.outdir import check_out_dir
    from robust_core.io.pointcloud import write_ply
    from robust_core.io.run_folder import SURFACE_CLOUD_PLY
    from robust_core.scene.camera import DepthCamera, default_capture_pose
    from robust_core.scene.phantom import (
        default_phantom,
        gelatin_phantom,
        write_surface_file,
    )

    if not (spacing_m > 0):
        raise UserError(f"--spacing must be > 0 mm, got {spacing_m * 1e3:g}")
    ph = default_phantom()
    try:  # everything computed (and bounded) before the first file is written
        surface, gelatin = ph.surface_grid(spacing_m), gelatin_phantom().surface_grid(spacing_m)
    except UserError as exc:
        raise UserError(f"--spacing: {exc}") from None
    out = check_out_dir(out)
    cap = DepthCamera().capture(ph, default_capture_pose(), seed=seed)
    return {
        "surface_cloud": write_ply(
            out / SURFACE_CLOUD_PLY, cap.points_B, cap.colors, viewpoint=cap.viewpoint_B, binary=binary
        ),
        "surface": write_surface_file(out / "surface.hfield", surface),
        "gelatin": write_surface_file(out / "gelatin.hfield", gelatin),
    }


def run(args: argparse.Namespace) -> int:
    files = write_phantom_files(Path(args.out), args.seed, args.spacing * 1e-3, binary=not args.ascii)
    for path in files.values():
        print(path)
    return 0
