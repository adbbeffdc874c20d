"""Benchmark: the master's two step kernels side by side in one process, on the same system.

``MasterOptions(kernel="c")`` runs the steps between two recording points inside
cosim/step_kernel.c; ``kernel="python"`` makes the same FMI calls from cosim/master.py's
``_run_stages``. Per scenario (prepared once: path, q0, system.ssp) it prints the best of
--repeat runs of each kernel (wall seconds and microseconds per communication step), their
ratio, and whether the two runs recorded the same samples bit for bit.

    python benchmarks/bench_step_kernel.py [--repeat N] [--scenario NAME ...] [--duration S]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from cosim.master import Master, MasterOptions  # noqa: E402
from cosim.run import RECORD_VARS, prepare_scenario  # noqa: E402
from cosim.system import read_system  # noqa: E402


def _run(ssp: Path, kernel: str, stop: float):
    spec = read_system(ssp)
    opts = MasterOptions(record=list(RECORD_VARS), record_interval_s=0.05, kernel=kernel)
    try:
        with Master(spec, opts) as m:
            t = time.perf_counter()
            res = m.run(stop)
            return time.perf_counter() - t, res
    finally:
        spec.cleanup()


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--scenario", nargs="*", default=["flat-press", "static-neck"])
    ap.add_argument("--duration", type=float, default=6.0, help="simulated seconds per run")
    a = ap.parse_args(argv)
    print(f"{'scenario':14s} {'kernel':7s} {'wall s':>8s} {'us/step':>8s}")
    with tempfile.TemporaryDirectory() as d:
        for name in a.scenario:
            prep = prepare_scenario(name, Path(d) / name, duration=a.duration)
            best, results = {}, {}
            for _ in range(a.repeat):
                for kernel in ("c", "python"):
                    wall, res = _run(prep.ssp, kernel, a.duration)
                    best[kernel] = min(best.get(kernel, float("inf")), wall)
                    results[kernel] = res
            for kernel in ("c", "python"):
                n = results[kernel].n_steps
                print(f"{name:14s} {kernel:7s} {best[kernel]:8.3f} {best[kernel] / n * 1e6:8.1f}")
            same = all(np.array_equal(results["c"].data[k], results["python"].data[k]) for k in results["c"].data)
            print(f"{name:14s} python / c = {best['python'] / best['c']:.2f}; same samples bit for bit: {same}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
