"""CPU cost of one complete moving-chest run, stage by stage, in the reference commit's tree and
in this one, side by side in one invocation; and the start-up of the whole `robust scan` process.

One run = what a verification sample needs from scratch: a camera capture of the default
phantom with its own noise draw (a new seed each run), planning over that cloud, the start
posture for that path, the co-simulation of the 22 s scan (prepare: path/surface files, .ssp;
the master; the recorder and metrics). The stages are timed with time.process_time (CPU of this
process: the shared machine's load does not count) after one warm-up run (imports, FMU build,
Pinocchio model), median of --runs runs with seeds 1..runs. The reference tree
(``git archive BASE``, FMUs built by its own build) is timed by this same script run under it in
a subprocess (``--child``), so both use the same harness.

Also: `robust scan --scenario moving-chest` as a whole process (start-up, imports and all):
CPU (user + sys of the child, resource.getrusage) and wall, and `python -X importtime` of its
imports (wall), for both trees; the least of three interleaved runs each. Once in the caller's
environment (where PYTHONDONTWRITEBYTECODE=1 and no __pycache__, every process compiles the
project's modules from source: ~0.1 s) and once with all bytecode cached (PYTHONPYCACHEPREFIX in
a temporary folder), as a normal install runs it.

    PYTHONPATH=. python benchmarks/bench_run_cost.py [--runs 3] [--base COMMIT]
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
STAGES = ("camera", "planning", "posture", "scan (files, master, metrics)")


def _child(runs: int) -> dict:
    """Time the stages in the tree on sys.path (this script's tree or the reference one)."""
    import numpy as np

    from cosim import run as run_mod
    from models.build import build_fmus
    from robust_core.params import SimParams
    from robust_core.robot import posture
    from robust_core.scene.camera import (
        DepthCamera,
        default_capture_pose,
        default_scan_region_limits,
    )
    from robust_core.scene.phantom import default_phantom
    from robust_core.scene.planning import plan_path

    fmus = build_fmus()
    params = SimParams()
    phantom = default_phantom()
    out: dict[str, list[float]] = {s: [] for s in STAGES}
    with tempfile.TemporaryDirectory() as tmp:
        for seed in range(runs + 1):  # seed 0: warm-up, not counted
            c = {}
            t = time.process_time()
            cap = DepthCamera().capture(phantom, default_capture_pose(), seed=seed + 1000)
            c["camera"] = time.process_time() - t
            t = time.process_time()
            path = plan_path(
                cap.points_B,
                default_scan_region_limits("chest"),
                params.planning.g_m,
                viewpoint=cap.viewpoint_B,
                min_neighbours=params.planning.min_normal_neighbours,
            )
            c["planning"] = time.process_time() - t
            posture._CACHE.clear()
            t = time.process_time()
            q0 = posture.start_posture(params, path.T).q0_rad
            c["posture"] = time.process_time() - t
            # the rest of the run with this path and q0: run_scenario (path and surface files, .ssp,
            # the master, the recorder, the metrics)
            orig_pp, orig_ip = run_mod._planned_path, run_mod.initial_posture
            run_mod._planned_path = lambda *a, path=path, **k: path
            run_mod.initial_posture = lambda *a, q0=q0, **k: q0
            try:
                t = time.process_time()
                run_mod.run_scenario("moving-chest", Path(tmp) / f"run{seed}", fmus=fmus)
                c["scan (files, master, metrics)"] = time.process_time() - t
            finally:
                run_mod._planned_path, run_mod.initial_posture = orig_pp, orig_ip
            if seed > 0:
                for s in STAGES:
                    out[s].append(c[s])
    return {s: float(np.median(v)) for s, v in out.items()}


def _scan_process(tree: Path, out: Path, pyc_dir: Path | None = None) -> dict:
    """The whole `robust scan` process: in the caller's environment, or (``pyc_dir``) with the
    bytecode of every module cached there, as a normal install has it (an environment with
    PYTHONDONTWRITEBYTECODE=1 and no __pycache__ compiles the project's modules in every process)."""
    env = dict(os.environ, PYTHONPATH=str(tree))
    if pyc_dir is not None:
        env.pop("PYTHONDONTWRITEBYTECODE", None)
        env["PYTHONPYCACHEPREFIX"] = str(pyc_dir)
    cmd = [sys.executable, "-m", "robust_cli", "scan", "--scenario", "moving-chest", "--out", str(out), "--no-progress"]
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t = time.perf_counter()
    subprocess.run(cmd, cwd=tree, env=env, check=True, capture_output=True)
    wall = time.perf_counter() - t
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    if pyc_dir is not None:
        return {"cpu_s": cpu, "wall_s": wall}
    imp = subprocess.run(
        [
            sys.executable,
            "-X",
            "importtime",
            "-m",
            "robust_cli",
            "scan",
            "--scenario",
            "moving-chest",
            "--out",
            str(out) + "-imp",
            "--no-progress",
        ],
        cwd=tree,
        env=env,
        check=True,
        capture_output=True,
        text=True,
    ).stderr
    total_us = sum(
        int(line.split("|")[1])
        for line in imp.splitlines()
        if line.startswith("import time:")
        and line.split("|")[2].startswith(" ")
        and not line.split("|")[2].startswith("  ")
        and line.split("|")[1].strip().isdigit()
    )
    return {"cpu_s": cpu, "wall_s": wall, "imports_s": total_us * 1e-6}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--base", default=None, help="reference commit (default: bench_fmu_speed.BASE)")
    ap.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        print(json.dumps(_child(args.runs)))
        return 0
    sys.path.insert(0, str(ROOT))
    from benchmarks.bench_fmu_speed import BASE, print_ratio, print_rows, reference_tree

    base = args.base or BASE
    tmp = Path(tempfile.mkdtemp(prefix="bench-run-cost-"))
    try:
        trees = {"old": reference_tree(base, tmp / "old"), "new": ROOT}
        stages, procs = {}, {}
        for k, tree in trees.items():
            env = dict(os.environ, PYTHONPATH=str(tree))
            res = subprocess.run(
                [sys.executable, str(Path(__file__).resolve()), "--child", "--runs", str(args.runs)],
                cwd=tree,
                env=env,
                check=True,
                capture_output=True,
                text=True,
            )
            stages[k] = json.loads(res.stdout.strip().splitlines()[-1])
        cached = {}
        for k, tree in trees.items():
            _scan_process(tree, tmp / f"warm-{k}")  # FMUs built
            _scan_process(tree, tmp / f"warm-pyc-{k}", tmp / f"pyc-{k}")  # bytecode written
        for i in range(3):  # interleaved, the least disturbed of three
            for k, tree in trees.items():
                r = _scan_process(tree, tmp / f"scan-{k}-{i}")
                procs[k] = {x: min(v, procs.get(k, r)[x]) for x, v in r.items()}
                r = _scan_process(tree, tmp / f"scan-pyc-{k}-{i}", tmp / f"pyc-{k}")
                cached[k] = {x: min(v, cached.get(k, r)[x]) for x, v in r.items()}
        print(
            f"one complete moving-chest run (22 s simulated), CPU s per stage, median of {args.runs} "
            f"(camera seeds 1001..); reference = {base}"
        )
        print(f"{'':34s} {'old':>8s} {'new':>8s} {'old/new':>8s}")
        for s in STAGES + ("total",):
            o = sum(stages["old"].values()) if s == "total" else stages["old"][s]
            n = sum(stages["new"].values()) if s == "total" else stages["new"][s]
            print_ratio(s, o, n, 34, "8.3f")
        o = sum(v for s, v in stages["old"].items() if s != "camera")
        n = sum(v for s, v in stages["new"].items() if s != "camera")
        print_ratio("total without the camera", o, n, 34, "8.3f")
        print(
            f"runs/s on 2 cores (2 / total CPU)  {2 / sum(stages['old'].values()):8.2f} "
            f"{2 / sum(stages['new'].values()):8.2f}   (an estimate; measured through the sweep engine: "
            "bench_sweep.py --rate)"
        )
        print("`robust scan --scenario moving-chest`, whole process:")
        print_rows(
            procs,
            (
                ("cpu_s", "  CPU s (user + sys)"),
                ("wall_s", "  wall s (shared machine)"),
                ("imports_s", "  imports s (-X importtime)"),
            ),
            width=34,
            fmt="8.3f",
        )
        print(
            f"  {'real-time factor on CPU':32s} {22 / procs['old']['cpu_s']:7.1f}x {22 / procs['new']['cpu_s']:7.1f}x"
            f"   (target >= 20x: CPU <= 1.1 s)"
        )
        print(
            f"  {'real-time factor on wall':32s} {22 / procs['old']['wall_s']:7.1f}x {22 / procs['new']['wall_s']:7.1f}x"
        )
        dont = os.environ.get("PYTHONDONTWRITEBYTECODE")
        print(
            f"  (above: this environment{', PYTHONDONTWRITEBYTECODE=' + dont if dont else ''}; with every module's "
            "bytecode cached, as a normal install:)"
        )
        print_rows(
            cached,
            (("cpu_s", "  CPU s (user + sys), .pyc cached"), ("wall_s", "  wall s, .pyc cached")),
            width=34,
            fmt="8.3f",
        )
        print(
            f"  {'real-time factor on CPU, cached':32s} {22 / cached['old']['cpu_s']:7.1f}x "
            f"{22 / cached['new']['cpu_s']:7.1f}x"
        )
        return 0
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    sys.exit(main())
