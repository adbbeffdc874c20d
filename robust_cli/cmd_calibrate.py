"""``robust calibrate``: hand-eye and pivot calibration from simulated pose pairs (Section II.A).

Simulates a hand-eye data set (camera on the flange viewing a target on the bed) and a pivot
data set (probe tip in a divot), runs every cv2.calibrateHandEye method and the least-squares
pivot fit, and prints errors against the true ToolParams and the residuals. ``--out FILE.json``
also writes them.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

MAX_POSES = 10_000
"""Most simulated views per calibration (stated assumption: the errors stop falling with
1/sqrt(n) far below that, and cv2.calibrateHandEye is O(n^2) in memory for some methods)."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from robust_core.robot import calibration as cal

    parser.add_argument(
        "--poses", type=int, default=cal.HAND_EYE_POSES, help=f"hand-eye views (default {cal.HAND_EYE_POSES})"
    )
    parser.add_argument(
        "--pivot-poses", type=int, default=cal.PIVOT_POSES, help=f"pivot orientations (default {cal.PIVOT_POSES})"
    )
    cam = (cal.CAMERA_NOISE_M * 1e3, cal.CAMERA_NOISE_DEG)
    rob = (cal.ROBOT_NOISE_M * 1e3, cal.ROBOT_NOISE_DEG)
    parser.add_argument(
        "--camera-noise",
        type=float,
        nargs=2,
        default=cam,
        metavar=("MM", "DEG"),
        help=f"1-sigma noise of the camera's target pose per axis (default {cam[0]:g} mm {cam[1]:g} deg)",
    )
    parser.add_argument(
        "--robot-noise",
        type=float,
        nargs=2,
        default=rob,
        metavar=("MM", "DEG"),
        help=f"1-sigma noise of the flange pose per axis (default {rob[0]:g} mm {rob[1]:g} deg)",
    )
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", metavar="FILE.json", help="also write the results as JSON")


def calibrate(n_poses: int, n_pivot: int, camera_noise, robot_noise, seed: int = 0) -> dict:
    """Run both calibrations on simulated data (noise as (mm, deg) pairs); a JSON-able dict in
    mm and degrees."""
    from robust_core.errors import UserError
    from robust_core.params import ToolParams
    from robust_core.robot.calibration import (
        compare_hand_eye_methods,
        pivot_calibration,
        simulate_hand_eye_data,
        simulate_pivot_data,
    )

    for name, v in (("--camera-noise", camera_noise), ("--robot-noise", robot_noise)):
        if any(not (x >= 0) for x in v):
            raise UserError(f"{name} must be >= 0, got {list(v)}")
    if n_poses < 3 or n_pivot < 3:
        raise UserError(f"--poses and --pivot-poses must be >= 3, got {n_poses} and {n_pivot}")
    tool = ToolParams()
    he = simulate_hand_eye_data(
        tool,
        n_poses,
        seed,
        robot_noise_deg=robot_noise[1],
        robot_noise_m=robot_noise[0] * 1e-3,
        camera_noise_deg=camera_noise[1],
        camera_noise_m=camera_noise[0] * 1e-3,
    )
    T, _ = simulate_pivot_data(tool, n_pivot, seed, robot_noise_deg=robot_noise[1], robot_noise_m=robot_noise[0] * 1e-3)
    piv = pivot_calibration(T)
    return {
        "truth": {"p_F_C_mm": [v * 1e3 for v in tool.p_F_C_m], "p_F_U_mm": [v * 1e3 for v in tool.p_F_U_m]},
        "hand_eye": [
            {
                "method": r.method,
                "p_F_C_mm": (r.T_F_C[:3, 3] * 1e3).tolist(),
                "rot_error_deg": r.rot_error_deg,
                "trans_error_mm": r.trans_error_m * 1e3,
                "residual_rot_deg": r.residual_rot_deg,
                "residual_trans_mm": r.residual_trans_m * 1e3,
            }
            for r in compare_hand_eye_methods(he)
        ],
        "pivot": {
            "p_F_U_mm": (piv.p_F_U * 1e3).tolist(),
            "error_mm": float(((piv.p_F_U - tool.p_F_U_m) ** 2).sum() ** 0.5 * 1e3),
            "residual_rms_mm": piv.rms_m * 1e3,
            "residual_max_mm": float(piv.residuals_m.max() * 1e3),
        },
    }


def run(args: argparse.Namespace) -> int:
    from robust_core.io.atomic import atomic_write_text
    from robust_core.io.outdir import check_out_file

    from .options import check_count

    check_count("--poses", args.poses, 3, MAX_POSES)
    check_count("--pivot-poses", args.pivot_poses, 3, MAX_POSES)
    if args.out:
        check_out_file(args.out)
    res = calibrate(args.poses, args.pivot_poses, tuple(args.camera_noise), tuple(args.robot_noise), args.seed)
    print(
        f"hand-eye T_F_C from {args.poses} simulated views (truth p_F_C = "
        f"{', '.join(f'{v:.1f}' for v in res['truth']['p_F_C_mm'])} mm):"
    )
    print(f"  {'method':<11} {'rot err':>9} {'pos err':>9} {'resid rot':>10} {'resid pos':>10}")
    for r in res["hand_eye"]:
        print(
            f"  {r['method']:<11} {r['rot_error_deg']:7.3f} ° {r['trans_error_mm']:6.3f} mm "
            f"{r['residual_rot_deg']:8.3f} ° {r['residual_trans_mm']:7.3f} mm"
        )
    p = res["pivot"]
    print(
        f"pivot p_F_U from {args.pivot_poses} orientations: "
        f"({', '.join(f'{v:.3f}' for v in p['p_F_U_mm'])}) mm, error {p['error_mm']:.3f} mm, "
        f"residual RMS {p['residual_rms_mm']:.3f} mm (max {p['residual_max_mm']:.3f} mm)"
    )
    if args.out:
        print(atomic_write_text(Path(args.out), json.dumps(res, indent=2)))
    return 0
