"""Sweep engine benchmarks on the moving-chest scan, both measured here in one run.

Default: parallel efficiency. 16 points on 2 local workers against the same 16 points run one
after another; efficiency = T_sequential / (workers x T_parallel), target >= 80 % on 2 workers.

``--rate``: runs per second through the sweep engine (cosim.sweep.run_points, 2 forked local
workers, warm caches) over N points that each draw their own camera frame (``camera.noise_seed``
= 1..N: capture, planning, start posture, co-simulation, metrics per point), in this tree and in
reference trees (``git archive``, their FMUs built by their own build), side by side; target
>= 4 runs/s on 2 cores. A reference commit has no camera.noise_seed (its points share the one
capture): it sweeps ``robot.noise_seed`` instead, and so does a second row of this tree, for the
like-for-like ratio. Wall is the sweep's (shared machine: read the CPU too); CPU per run is the
sweep process's and its workers' user + sys over N (the parent's warm-up included).

    python benchmarks/bench_sweep.py [--points-per-axis 4] [--scenario moving-chest]
    PYTHONPATH=. python benchmarks/bench_sweep.py --rate [--points 32] [--base COMMIT ...]

Each run starts from an empty folder so nothing is skipped.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RATE_TARGET = 4.0
"""Runs per second the sweep engine must reach on 2 cores (issue 14)."""
BRANCH_POINT = "348ead1"
"""main just before the start-up work (C camera kernels, no scipy.spatial on the scan path,
camera.noise_seed): the like-for-like reference of --rate."""


def efficiency(args) -> None:
    import numpy as np

    from cosim.sweep import SweepAxis, run_sweep
    from models.build import build_fmus

    n = args.points_per_axis
    axes = [
        SweepAxis("impedance.Kz", tuple(np.linspace(60.0, 150.0, n))),
        SweepAxis("motion.delta_z_m", tuple(np.linspace(0.06, 0.10, n))),
    ]
    build_fmus()
    times = {}
    with tempfile.TemporaryDirectory() as tmp:
        for label, workers in (("sequential", 1), ("parallel", args.workers)):
            t0 = time.perf_counter()
            res = run_sweep(args.scenario, axes, Path(tmp) / label, workers=workers, progress=False)
            times[label] = time.perf_counter() - t0
            print(
                f"{label:>10}: {n * n} points on {workers} worker(s) in {times[label]:7.1f} s ({res.n_failed} failed)"
            )
    eff = times["sequential"] / (args.workers * times["parallel"])
    print(
        f"speed-up {times['sequential'] / times['parallel']:.2f}x on {args.workers} workers, "
        f"parallel efficiency {100 * eff:.0f} % (target >= 80 %)"
    )


def _rate_child(key: str, n: int, workers: int) -> dict:
    """N points of ``key`` = 1..N through the sweep engine of the tree on sys.path."""
    from cosim import sweep
    from models.build import build_fmus

    build_fmus()  # built before the clock starts, as a sweep's user has them
    with tempfile.TemporaryDirectory() as tmp:
        c0, r0, t0 = time.process_time(), resource.getrusage(resource.RUSAGE_CHILDREN), time.perf_counter()
        if hasattr(sweep, "run_points"):
            res = sweep.run_points(
                "moving-chest",
                [{key: float(i + 1)} for i in range(n)],
                Path(tmp) / "sw",
                workers=workers,
                progress=False,
            )
        else:  # a tree before run_points: the same engine through a one-axis grid
            res = sweep.run_sweep(
                "moving-chest",
                [sweep.SweepAxis(key, tuple(float(i + 1) for i in range(n)))],
                Path(tmp) / "sw",
                workers=workers,
                progress=False,
            )
        wall = time.perf_counter() - t0
        r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpu = time.process_time() - c0 + (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)
    return {"wall_s": wall, "cpu_s": cpu, "failed": res.n_failed, "n": n}


def rate(args) -> None:
    sys.path.insert(0, str(ROOT))
    from benchmarks.bench_fmu_speed import BASE, reference_tree

    bases = args.base or [BRANCH_POINT, BASE]
    tmp = Path(tempfile.mkdtemp(prefix="bench-sweep-rate-"))
    try:
        rows = []
        trees = [(f"reference {b}", reference_tree(b, tmp / b), "robot.noise_seed") for b in bases]
        trees += [("this tree", ROOT, "robot.noise_seed"), ("this tree", ROOT, "camera.noise_seed")]

        def child(tree: Path, key: str, n: int) -> dict:
            env = dict(os.environ, PYTHONPATH=str(tree))
            out = subprocess.run(
                [sys.executable, str(Path(__file__).resolve()), "--rate-child", key, str(n), str(args.workers)],
                cwd=tree,
                env=env,
                check=True,
                capture_output=True,
                text=True,
            )
            return json.loads(out.stdout.strip().splitlines()[-1])

        for _, tree, key in trees:  # warm-up: FMUs built, .pyc and numba caches written, not counted
            child(tree, key, 2)
        for label, tree, key in trees:
            rows.append((label, key, child(tree, key, args.points)))
        print(
            f"moving-chest (22 s simulated) through the sweep engine: {args.points} points, {args.workers} local "
            f"workers (target >= {RATE_TARGET:g} runs/s on 2 cores)"
        )
        print(f"{'tree':28s} {'points vary':18s} {'runs/s':>7s} {'CPU s/run':>10s} {'2 / CPU':>8s} {'failed':>6s}")
        for label, key, r in rows:
            print(
                f"{label:28s} {key:18s} {r['n'] / r['wall_s']:7.2f} {r['cpu_s'] / r['n']:10.3f} "
                f"{2 * r['n'] / r['cpu_s']:8.2f} {r['failed']:6d}"
            )
        new = rows[-1][2]
        for label, key, r in rows[:-1]:
            print(
                f"ratio this tree (camera.noise_seed) / {label} ({key}): runs/s "
                f"{(new['n'] / new['wall_s']) / (r['n'] / r['wall_s']):.2f}x, CPU per run "
                f"{(r['cpu_s'] / r['n']) / (new['cpu_s'] / new['n']):.2f}x less"
            )
        met = new["n"] / new["wall_s"] >= RATE_TARGET
        print(
            f"target >= {RATE_TARGET:g} runs/s with its own camera draw per run: {'met' if met else 'NOT met'} "
            f"({new['n'] / new['wall_s']:.2f} runs/s wall, {2 * new['n'] / new['cpu_s']:.2f} on CPU)"
        )
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="moving-chest")
    ap.add_argument("--points-per-axis", type=int, default=4)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--rate", action="store_true", help="runs/s through run_points, old and new trees")
    ap.add_argument("--points", type=int, default=32, help="--rate: points per tree")
    ap.add_argument(
        "--base",
        action="append",
        default=None,
        help=f"--rate: reference commit (repeatable; default {BRANCH_POINT} and bench_fmu_speed.BASE)",
    )
    ap.add_argument("--rate-child", nargs=3, metavar=("KEY", "N", "WORKERS"), help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.rate_child:
        key, n, workers = args.rate_child
        print(json.dumps(_rate_child(key, int(n), int(workers))))
    elif args.rate:
        rate(args)
    else:
        efficiency(args)


if __name__ == "__main__":
    main()
