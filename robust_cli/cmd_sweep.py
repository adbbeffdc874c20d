"""``robust sweep``: a parameter grid over one scenario, local processes or a Dask cluster."""

from __future__ import annotations

import argparse
from pathlib import Path

from .options import add_set_option, parse_sets


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--scenario", required=True, help="a built-in scenario (robust scenarios list) or a scenario file")
    p.add_argument(
        "--param",
        action="append",
        default=[],
        metavar="KEY=START:STOP:N",
        help="a swept parameter (dotted key of the parameter set, SI units as its name "
        "says), N values from START to STOP; or KEY=V1,V2,...; repeatable",
    )
    add_set_option(p, "every point of the sweep")
    p.add_argument(
        "--out",
        required=True,
        type=Path,
        help="sweep folder (a rerun skips finished points; sweep.csv lists every point as ok, failed or pending)",
    )
    p.add_argument("--workers", type=int, default=2, help="local worker processes (default 2)")
    p.add_argument(
        "--scheduler",
        default=None,
        metavar="tcp://HOST:PORT",
        help="send the points to this Dask distributed scheduler instead",
    )
    p.add_argument("--imaging", action="store_true", help="also reconstruct and segment each point (adds iou_jugular)")
    p.add_argument(
        "--duration",
        type=float,
        default=None,
        metavar="S",
        help="run length of every point in seconds (default: the scenario's)",
    )
    p.add_argument("--no-report", action="store_true", help="skip the HTML/PDF sweep report")


def run(args: argparse.Namespace) -> int:
    from cosim.sweep import parse_axis, run_sweep
    from robust_core.errors import UserError
    from stages.reconstruct import reconstruct_run

    axes = [parse_axis(s) for s in args.param]
    fixed = parse_sets(args.set)
    if args.duration is not None and not (args.duration > 0):
        raise UserError(f"--duration must be > 0 s, got {args.duration:g}")
    result = run_sweep(
        args.scenario,
        axes,
        args.out,
        workers=args.workers,
        scheduler=args.scheduler,
        fixed=fixed,
        imaging=args.imaging,
        imaging_stage=reconstruct_run,
        duration_s=args.duration,
    )
    print(result.table_path)
    if not args.no_report:
        from reports.sweep_report import write_sweep_report

        for path in write_sweep_report(args.out):
            print(path)
    if any(r["status"] == "pending" for r in result.rows):
        return 1  # a point that did not run is never success
    return 1 if result.n_failed and result.n_failed == result.n_run else 0
