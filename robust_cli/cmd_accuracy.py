"""``robust accuracy --out DIR``: the positioning-accuracy experiment on the gelatin phantom
(Fig. 7). Writes DIR/accuracy.json (mean_error_mm, std_error_mm, n_points, the paper's
1.19 +- 0.76 mm beside them, the error model's parameters) and DIR/accuracy_images.png (the
four B-mode images of the first repeat). Millimetres and degrees at this edge only.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from robust_core.errors import UserError
from robust_core.io.run_folder import ACCURACY_JSON

MAX_REPEATS = 1000
"""Most repeats of the experiment (each a calibration and 4 images; stated assumption: the mean
error's standard error is settled to < 1 % long before)."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", metavar="DIR", required=True, help="output folder")
    parser.add_argument(
        "--repeats",
        type=int,
        default=10,
        help="experiments pooled, each with its own calibration and noise (default 10)",
    )
    parser.add_argument("--seed", type=int, default=0, help="seed of the first repeat (default 0)")
    parser.add_argument(
        "--pose-noise-mm", type=float, default=0.3, help="robot pose noise, sigma per axis (default 0.3)"
    )
    parser.add_argument(
        "--pose-noise-deg", type=float, default=0.05, help="robot rotation noise, sigma per axis (default 0.05)"
    )
    parser.add_argument(
        "--calibration",
        default="foundation",
        choices=("foundation", "sigma", "none"),
        help="T_F_U used for eq. 2: simulated pivot + hand-eye calibration (default), "
        "a random error of --calib-mm/--calib-deg, or exact",
    )
    parser.add_argument(
        "--calib-mm", type=float, default=0.5, help="calibration error sigma per axis for --calibration sigma"
    )
    parser.add_argument(
        "--calib-deg", type=float, default=0.3, help="calibration rotation error sigma per axis for --calibration sigma"
    )
    parser.add_argument(
        "--speed-of-sound",
        type=float,
        default=1520.0,
        help="true speed of sound in the gelatin, m/s (the scanner assumes 1540)",
    )
    parser.add_argument("--setting", default="setting1", help="scanner setting (default setting1)")


def run(args: argparse.Namespace) -> int:
    from robust_core.accuracy import AccuracyParams
    from stages.accuracy import accuracy

    for name in ("pose_noise_mm", "pose_noise_deg", "calib_mm", "calib_deg"):
        v = getattr(args, name)
        if not (np.isfinite(v) and v >= 0):
            raise UserError(f"--{name.replace('_', '-')} must be >= 0, got {v}")
    p = AccuracyParams(
        pose_noise_m=args.pose_noise_mm * 1e-3,
        pose_noise_rad=float(np.deg2rad(args.pose_noise_deg)),
        calib_error_m=args.calib_mm * 1e-3,
        calib_error_rad=float(np.deg2rad(args.calib_deg)),
        speed_of_sound_m_per_s=args.speed_of_sound,
        calibration=args.calibration,
        seed=args.seed,
        settings=args.setting,
    ).validate()
    from robust_core.io.outdir import check_out_dir

    from .options import check_count

    check_count("--repeats", args.repeats, 1, MAX_REPEATS)
    out = check_out_dir(args.out)
    res = accuracy(out, p, repeats=args.repeats)
    print(
        f"{Path(args.out) / ACCURACY_JSON}: {res['mean_error_mm']:.2f} +- {res['std_error_mm']:.2f} mm over "
        f"{res['n_points']} points (paper {res['paper_mean_error_mm']:.2f} +- {res['paper_std_error_mm']:.2f} mm)"
    )
    return 0
