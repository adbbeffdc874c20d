"""``robust scan``: co-simulate a scenario: one of the paper's scan experiments (Figs. 8-9), the
flat press, or a scenario file of the user's (cosim/scenario_file.py has the format).

``robust scan --list`` lists the built-in scenarios; ``robust scan --scenario NAME|FILE --out DIR
[--set KEY=VALUE ...] [--h MS] [--duration S]`` runs one and writes DIR/metrics.json (and the
results, the .ssp, the scan record). Millimetres and milliseconds only here, at the edge.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from robust_core.errors import UserError
from robust_core.io.run_folder import RunFolder

from .options import add_set_option, add_strict_option, parse_sets, report_warnings


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--list", action="store_true", help="list the built-in scenarios and exit")
    p.add_argument(
        "--scenario",
        metavar="NAME|FILE",
        help="a built-in scenario (see --list, robust scenarios list) or a scenario file (TOML; "
        "robust scenarios show NAME prints one to start from)",
    )
    p.add_argument("--out", type=Path, metavar="DIR", help="output folder")
    p.add_argument(
        "--params",
        type=Path,
        metavar="FILE",
        default=None,
        help="replay a parameter file robust verify wrote (worst samples, counterexamples): its "
        "scenario, run length, step and every parameter, bit for bit; --set applies on top",
    )
    add_set_option(p, "the scenario")
    p.add_argument(
        "--h",
        "--step-ms",
        dest="h",
        type=float,
        default=None,
        metavar="MS",
        help="communication step in ms (default: cosim.run.DEFAULT_STEP_S, 1 ms): a multiple or a divisor of the Panda's "
        "1 ms torque-loop period (the controller stays at 1 kHz either way)",
    )
    p.add_argument(
        "--duration",
        type=float,
        default=None,
        metavar="S",
        help="run length in s (default: the scenario's; static scans end when the path is done)",
    )
    p.add_argument(
        "--algorithm",
        choices=("gauss-seidel", "jacobi"),
        default="gauss-seidel",
        help="master algorithm (default gauss-seidel)",
    )
    p.add_argument(
        "--fmi", choices=("2", "3"), default="2", help="FMI version of the FMUs the system is built from (default 2)"
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_strict_option(p)


def run(args: argparse.Namespace) -> int:
    from cosim.scenarios import SCENARIOS

    if args.list:
        width = max(map(len, SCENARIOS))
        for name, sc in SCENARIOS.items():
            print(f"{name:<{width}}  {sc.description}")
        return 0
    from cosim.run import DEFAULT_STEP_S, check_run_args, run_scenario
    from robust_core.io.outdir import check_out_dir

    values, duration, h_default = _from_params_file(args, DEFAULT_STEP_S)
    if not args.scenario:
        raise UserError("--scenario NAME|FILE is required (or --list)")
    if args.out is None:
        raise UserError("--out DIR is required")

    h_s = h_default if args.h is None else args.h * 1e-3
    if not (h_s > 0):
        raise UserError(f"--h must be > 0 ms, got {args.h:g}")
    if duration is not None and not (duration > 0):
        raise UserError(f"--duration must be > 0 s, got {duration:g}")
    values = {**values, **parse_sets(args.set)}
    try:  # every argument and the folder before any work
        check_run_args(args.scenario, values, h=h_s, duration=duration, algorithm=args.algorithm)
    except UserError as exc:
        raise UserError(str(exc).replace("communication step h", "--h", 1)) from None
    check_out_dir(args.out)
    metrics = run_scenario(
        args.scenario,
        args.out,
        values,
        h=h_s,
        duration=duration,
        algorithm=args.algorithm,
        progress=not args.no_progress,
        fmi_version=int(args.fmi),
    )
    print(json.dumps({k: metrics[k] for k in _SHOWN if k in metrics}, indent=2))
    print(RunFolder(args.out).metrics)
    return report_warnings("scan", metrics.get("warnings", []), args.strict)


_SHOWN = (
    "mean_force_N",
    "std_force_N",
    "min_force_N",
    "max_force_N",
    "contact_fraction",
    "path_completed",
    "max_tracking_error_mm",
    "steady_force_N",
    "expected_force_N",
    "force_error_pct",
    "sim_time_s",
    "wall_time_s",
    "real_time_factor",
)
"""The metrics ``robust scan`` prints (metrics.json keys)."""


def _from_params_file(args: argparse.Namespace, default_step_s: float):
    """The values, run length (s) and default step (s) of ``--params`` (a verify counterexample's
    params.json), its scenario into ``args.scenario``; none without it."""
    if args.params is None:
        return {}, args.duration, default_step_s
    from verify.evaluate import read_params_file

    doc = read_params_file(args.params)
    if args.scenario and args.scenario not in (doc["scenario"], doc.get("scenario_source")):
        raise UserError(
            f"--scenario {args.scenario} differs from the scenario {doc['scenario']!r} of --params {args.params}"
        )
    args.scenario = doc.get("scenario_source") or doc["scenario"]
    duration = doc.get("duration_s") if args.duration is None else args.duration
    return dict(doc["values"]), duration, doc.get("step_size_s") or default_step_s
