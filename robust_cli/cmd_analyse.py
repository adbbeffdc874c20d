"""``robust analyse``: damping, margins, steady-state force and stiffness design.

Writes DIR/analysis.json (see analysis.report_data.analysis_summary) and PNG plots (stages.analyse): Bode of the
z_U loop, pole maps, force maps, the moving-body force, the feasible region and margins vs k_t.
"""

from __future__ import annotations

import argparse
import sys
import time

from robust_core.errors import UserError
from robust_core.params import SimParams

from .options import add_set_option, parse_sets

MAX_TISSUE_POINTS = 1000
"""Most tissue stiffnesses of the margin sweep (a loop analysis each; stated assumption: the
log-spaced curve is smooth well before that)."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from analysis.design import DesignSpec

    d = DesignSpec()
    parser.add_argument("--out", default="out/analysis", help="output folder (default: out/analysis)")
    add_set_option(parser, "the analysis")
    band = ",".join(f"{v:g}" for v in d.force_band_N)
    krange = ",".join(f"{v:g}" for v in d.tissue_stiffness_range_N_per_m)
    parser.add_argument("--band", default=band, help=f"design force band F_lo,F_hi in N (default {band})")
    parser.add_argument(
        "--tissue-range", default=krange, help=f"design tissue stiffness range in N/m (default {krange})"
    )
    parser.add_argument(
        "--reg-error-mm",
        type=float,
        default=d.registration_error_m * 1e3,
        help=f"design registration error ± (mm, default {d.registration_error_m * 1e3:g})",
    )
    parser.add_argument(
        "--motion-mm",
        type=float,
        default=d.motion_amplitude_m * 1e3,
        help=f"design body-motion amplitude (mm, default {d.motion_amplitude_m * 1e3:g})",
    )
    parser.add_argument(
        "--pm-deg",
        type=float,
        default=d.phase_margin_min_deg,
        help=f"design phase-margin floor (deg, default {d.phase_margin_min_deg:g})",
    )
    parser.add_argument(
        "--zeta", type=float, default=d.zeta_min, help=f"design damping-ratio floor (default {d.zeta_min:g})"
    )
    from analysis.report_data import TISSUE_SWEEP_N_PER_M, TISSUE_SWEEP_RANGE_N_PER_M

    lo, hi = TISSUE_SWEEP_RANGE_N_PER_M
    parser.add_argument(
        "--tissue-points",
        type=int,
        default=len(TISSUE_SWEEP_N_PER_M),
        help=f"tissue stiffnesses ({lo:g}..{hi:g} N/m, log-spaced) in the margin sweep "
        f"(default {len(TISSUE_SWEEP_N_PER_M)})",
    )


def _pair(text: str, name: str) -> tuple[float, float]:
    try:
        a, b = (float(v) for v in text.split(","))
    except ValueError:
        raise UserError(f"{name} must be two numbers 'A,B', got {text!r}") from None
    return a, b


def _params(sets: list[str]) -> SimParams:
    return SimParams().with_values(parse_sets(sets))


def run(args: argparse.Namespace) -> int:
    import numpy as np

    from analysis.design import DesignSpec
    from analysis.report_data import TISSUE_SWEEP_RANGE_N_PER_M
    from robust_core.io.outdir import check_out_dir
    from stages.analyse import analyse

    from .options import check_count

    params = _params(args.set)
    band = _pair(args.band, "--band")
    krange = _pair(args.tissue_range, "--tissue-range")
    check_count("--tissue-points", args.tissue_points, 1, MAX_TISSUE_POINTS)
    sweep = tuple(float(k) for k in np.geomspace(*TISSUE_SWEEP_RANGE_N_PER_M, args.tissue_points))
    t0 = time.time()

    def say(msg: str) -> None:
        print(f"[{time.time() - t0:5.1f} s] {msg}", file=sys.stderr, flush=True)

    spec = DesignSpec(
        force_band_N=band,
        tissue_stiffness_range_N_per_m=krange,
        registration_error_m=args.reg_error_mm * 1e-3,
        motion_amplitude_m=args.motion_mm * 1e-3,
        phase_margin_min_deg=args.pm_deg,
        zeta_min=args.zeta,
    )
    spec.validate()
    from analysis.loop import check_contact

    check_contact(
        params.contact.tissue_stiffness_N_per_m,
        params.contact.tissue_damping_N_s_per_m,
        params.motion.delta_z_m,
        params.contact.registration_error_m,
    )
    check_out_dir(args.out)
    _, written = analyse(args.out, params, spec, tissue_sweep_N_per_m=sweep, say=say)
    for p in written:
        print(p)
    return 0
