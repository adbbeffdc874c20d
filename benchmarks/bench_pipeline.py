"""`robust run` (every stage it has: scan, path picture, reconstruction, the paper's ten
experiment scans, accuracy, analysis, report) of a reference commit's tree and of this one, one
after the other in one invocation: wall time (the requirement: <= 60 s on this machine), CPU time
of the process tree (resource.getrusage of the children) and each stage's wall time from the
run folder's stages.json.

The reference tree comes from ``git archive <base>`` (its FMUs built by its own build before it
is timed, so neither run pays for compiling); the default, BASE, is the main this work started
from, whose run has every stage this one has (0641a29, the FMU benchmarks' reference, formed
the images once: no jugular-compression pass). The machine is shared: compare the two columns,
measured minutes apart, the CPU figures and the load averages printed beside them. In this
tree the paper experiments, accuracy and analysis run beside the scan and the reconstruction
(robust_cli.pipeline), so its stage times overlap and add up to more than its wall time.

    PYTHONPATH=. python benchmarks/bench_pipeline.py [--base COMMIT]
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
sys.path.insert(0, str(ROOT))

from benchmarks.bench_fmu_speed import (  # noqa: E402
    print_ratio,
    print_rows,
    reference_tree,
)

BASE = "348ead1"
"""main when the issue-14 pipeline work started: the same stages, run one after the other."""


def _run(tree: Path, out: Path) -> dict:
    env = dict(os.environ, PYTHONPATH=str(tree))
    subprocess.run(
        [sys.executable, "-c", "from models.build import build_fmus; build_fmus()"],
        cwd=tree,
        env=env,
        check=True,
        capture_output=True,
    )
    load = os.getloadavg()[0]
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t = time.perf_counter()
    proc = subprocess.run(
        [sys.executable, "-m", "robust_cli", "run", "--out", str(out)],
        cwd=tree,
        env=env,
        capture_output=True,
        text=True,
        check=False,
    )
    wall = time.perf_counter() - t
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if proc.returncode != 0:
        raise SystemExit(f"robust run failed in {tree}:\n{proc.stderr[-3000:]}")
    stages = json.loads((out / "stages.json").read_text())
    stages = {k: v for k, v in stages.items() if isinstance(v, (int, float)) and not isinstance(v, bool)}
    return {
        "wall_s": wall,
        "cpu_s": (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime),
        "stages": stages,
        "load_before": load,
        "load_after": os.getloadavg()[0],
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--base", default=BASE, help=f"reference commit (default {BASE})")
    args = ap.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="bench-pipeline-"))
    try:
        res = {"old": _run(reference_tree(args.base, tmp / "old"), tmp / "run-old"), "new": _run(ROOT, tmp / "run-new")}
        print(f"robust run (default scenario, every stage); reference = {args.base}; {os.cpu_count()} CPUs, shared")
        print(f"{'':28s} {'old':>9s} {'new':>9s} {'old/new':>8s}")
        print_rows(res, (("wall_s", "wall s (target <= 60)"), ("cpu_s", "CPU s (all processes)")), width=28, fmt="9.1f")
        print(f"{'1-min load average before':28s} {res['old']['load_before']:9.2f} {res['new']['load_before']:9.2f}")
        print(f"{'1-min load average after':28s} {res['old']['load_after']:9.2f} {res['new']['load_after']:9.2f}")
        print("stage wall s (stages.json):")
        for name in res["old"]["stages"]:
            new = res["new"]["stages"].get(name, float("nan"))
            print_ratio(f"  {name}", res["old"]["stages"][name], new, 28, "9.1f")
        return 0
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    sys.exit(main())
