"""``robust reconstruct --run DIR [--setting NAME]``: images, 3D reconstruction and segmentation
of a scan's record (Section II.D, Figs. 5, 6, 10).

Reads DIR/record.npz (robust_core.io.record.ScanRecord), forms the B-mode image of every frame
with the scanner setting NAME ('setting1' | 'setting2' | 'setting3', or 'all' for the three
of Fig. 10: the volume and clouds are then those of setting1), and writes

- DIR/volume.nrrd       voxel volume (NRRD, RAS, mm; PLUS-style compounding and hole filling)
- DIR/us_cloud.ply      3D intensity point cloud in B (m), grey as RGB
- DIR/multimodal.ply    skin surface cloud (RGB) + US cloud in one frame, one file (Fig. 5c)
- DIR/segmentation.ply  the US cloud coloured by class: lumen red, wall green, tissue blue (Fig. 6d)
- DIR/segmentation.json iou_jugular (paper's pipeline), iou_jugular_improved, per-setting
                        results, n_frames, n_points, zero_columns_dropped, ...
- DIR/images/*.png      a few frames: B-mode | EPF | segmentation | ground truth; and
                        volume_slices.png: the volume cut at mid y (x-z) and mid x (y-z)
- DIR/segmentation_frame_*.png  two of those frames, for the run report

The work is stages.reconstruct.reconstruct_run (the sweeps call it too).

``--demo`` first writes DIR/record.npz from a straight sweep over the neck region (poses given
directly, contact computed from the phantom's skin), so this runs without the co-simulation.
"""

from __future__ import annotations

import argparse
import os

import numpy as np

from robust_core.errors import UserError


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from robust_core.imaging.reconstruction import CLOUD_STRIDE, VOXEL_SPACING_M

    parser.add_argument("--run", metavar="DIR", required=True, help="scan folder holding record.npz")
    parser.add_argument(
        "--setting", default="setting1", help="scanner setting: setting1, setting2, setting3 or all (default setting1)"
    )
    parser.add_argument(
        "--spacing-mm",
        type=float,
        default=VOXEL_SPACING_M * 1e3,
        help=f"voxel size (default {VOXEL_SPACING_M * 1e3:g} mm)",
    )
    parser.add_argument(
        "--cloud-stride",
        type=int,
        default=CLOUD_STRIDE,
        help=f"keep every n-th row and column in the PLY clouds (default {CLOUD_STRIDE}: "
        "~40 MB per cloud for 440 frames)",
    )
    parser.add_argument(
        "--demo", action="store_true", help="first write DIR/record.npz from a sweep over the neck (no co-simulation)"
    )
    parser.add_argument(
        "--demo-frames", type=int, default=440, help="frames of the --demo sweep (default 440: 22 s at 20 Hz)"
    )
    parser.add_argument(
        "--no-ply",
        action="store_true",
        help="skip us_cloud.ply, multimodal.ply and segmentation.ply (most of the disk)",
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress on stderr")
    parser.add_argument(
        "--compress-jugular",
        action="store_true",
        help="image a living neck: the jugular collapses under the recorded force (tube law); "
        "default: the paper's anthropomorphic phantom, whose vessels stay open",
    )


MIN_VOXEL_SPACING_MM = 0.05
"""Finest voxel (mm): a third of the image's 0.15 mm lateral pixel (38 mm / 256 columns); finer
voxels only add empty ones (stated assumption), and 0.001 mm would ask for terabytes."""
MAX_DEMO_FRAMES = 20_000
"""Most frames of --demo (1000 s at 20 Hz; ~1.3 GB of uint8 images at 256 x 256)."""


def run(args: argparse.Namespace) -> int:
    from robust_core.imaging.ultrasound import get_settings
    from robust_core.io.outdir import check_out_dir
    from robust_core.io.run_folder import RunFolder
    from robust_core.scene.sweeps import demo_neck_record
    from stages.reconstruct import reconstruct_run

    from .options import check_count

    if not (np.isfinite(args.spacing_mm) and args.spacing_mm > 0):
        raise UserError(f"--spacing-mm must be > 0, got {args.spacing_mm:g}")
    if args.spacing_mm < MIN_VOXEL_SPACING_MM:
        raise UserError(f"--spacing-mm {args.spacing_mm:g} is below the limit of {MIN_VOXEL_SPACING_MM:g} mm")
    if args.cloud_stride < 1:
        raise UserError(f"--cloud-stride must be >= 1, got {args.cloud_stride}")
    if args.setting != "all":
        get_settings(args.setting)  # a bad name fails before any work
    if args.demo:
        check_count("--demo-frames", args.demo_frames, 2, MAX_DEMO_FRAMES)
    elif not RunFolder(args.run).record.is_file():
        raise UserError(
            f"--run {args.run}: no {RunFolder(args.run).record.name} there (run `robust scan` first, or --demo)"
        )
    out = check_out_dir(args.run, "--run")
    if args.demo:
        demo_neck_record(args.demo_frames).save(out)
    summary = reconstruct_run(
        out,
        args.setting,
        spacing_m=args.spacing_mm * 1e-3,
        cloud_stride=args.cloud_stride,
        ply=not args.no_ply,
        progress=not args.no_progress,
        compress_jugular=args.compress_jugular,
        workers=os.cpu_count() or 1,
    )
    iou = "n/a" if summary["iou_jugular"] is None else f"{summary['iou_jugular']:.3f}"
    print(
        f"{args.run}: {summary['n_frames']} frames, {summary['n_points']} points, "
        f"{summary['zero_columns_dropped']} zero columns dropped, IoU jugular {iou} ({summary['setting']})"
    )
    return 0
