"""``robust study NAME [--out DIR]``: the verification studies of the co-simulation (cosim.studies).

NAME: ``flat`` (flat press vs closed form), ``step`` (communication-step study), ``calibrate``
(tissue stiffness for the paper's static mean force: fitted), ``predict`` (the moving scans with
nothing else changed), ``what-if`` (the same with critical damping), ``paper`` (Figs. 8-9 at the
defaults), ``armature`` (the rotor inertia 0.01-0.3 kg m² through the analysis and the FMU:
ζ, margins, stability, forces; verify.equivalence) or ``all`` (all but paper and armature).
Writes DIR/flat_press.json, DIR/step_study.json, DIR/calibration.json,
DIR/paper_experiments.json, DIR/armature_study.json and prints each result.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

STUDIES = ("flat", "step", "calibrate", "predict", "what-if", "paper", "armature", "all")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("study", choices=STUDIES, help="which study (all = every one but paper and armature)")
    parser.add_argument("--out", type=Path, default=Path("out/studies"), help="output folder (default out/studies)")
    parser.add_argument("--duration", type=float, default=4.0, help="step study: run length (s)")
    parser.add_argument(
        "--algorithm", choices=("gauss-seidel", "jacobi"), default="gauss-seidel", help="step study: master algorithm"
    )


def _show(result: dict) -> None:
    print(json.dumps(result, indent=2, default=float))


def run(args: argparse.Namespace) -> int:
    from cosim import studies
    from robust_core.io.outdir import check_out_dir

    if not (args.duration > 0):
        from robust_core.errors import UserError

        raise UserError(f"--duration must be > 0 s, got {args.duration:g}")
    name, out = args.study, check_out_dir(args.out)
    if name in ("flat", "all"):
        _show(studies.flat_press_study(out))
    if name in ("step", "all"):
        _show(studies.step_study(out, duration_s=args.duration, algorithm=args.algorithm))
    if name in ("calibrate", "all"):
        _show({k: v for k, v in studies.calibrate(out).items() if k != "rounds"})
    if name in ("predict", "all"):
        _show(studies.predict_moving(out))
    if name == "paper":
        _show(studies.paper_experiments(out))
    if name == "armature":
        from models.build import build_fmus
        from verify.equivalence import armature_study

        res = armature_study(out, fmu=build_fmus()["PandaImpedance"])
        _show({k: v for k, v in res.items() if k != "rows"})
    if name in ("what-if", "all"):
        # not the prediction: the damping designed for the real Cartesian inertia (eq. 8 is
        # critical only for unit inertia), everything else as calibrated
        _show(studies.predict_moving(out, values={"impedance.damping": "critical"}, label="critical-damping"))
    return 0
