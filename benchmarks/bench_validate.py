"""Throughput of the validation Monte Carlo (robust validate) on local workers: time per branch
and per sample of the paper's ten full-length scans, from an empty folder.

    python benchmarks/bench_validate.py [--samples 8] [--workers 2] [--corners 0] [--one-branch]

Prints, per run set (each plausible branch at the epistemic nominal, and its epistemic corners),
the wall time and the time per sample, runs/s over the call (every co-simulated run: 10 per
sample and the 10 nominal ones; the accuracy experiments are not runs), and what ``--samples
200`` per branch over all the branches evaluated would take at that rate beside issue 21's
15-minute target. The machine is shared: run it when it is quiet and say how loaded it was (the
load average is printed).
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time

from models.build import build_fmus
from verify.validation import validate


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=8)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--corners", type=int, default=0)
    ap.add_argument("--one-branch", action="store_true", help="the default branch only")
    args = ap.parse_args()
    fmus = build_fmus()
    load0 = os.getloadavg()
    branches = {"robot.friction_link_side": True, "robot.force_offset_removed": False} if args.one_branch else None
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        res = validate(tmp, args.samples, fmus=fmus, workers=args.workers, branches=branches, corners=args.corners)
        wall = time.perf_counter() - t0
    for t in res["timing"]:
        print(
            f"{t['config']:<60} {t['role']:<6} {t['samples']:>4} samples {t['wall_time_s']:7.1f} s "
            f"{t['wall_time_s'] / t['samples']:6.2f} s/sample"
        )
    rate = res["runs_per_s"]
    n_branch = sum(1 for t in res["timing"] if t["role"] == "branch")
    per_sample = sum(t["wall_time_s"] for t in res["timing"]) / sum(t["samples"] for t in res["timing"])
    print(
        f"{res['runs_this_call']} runs on {args.workers} workers: total {wall:.1f} s, {rate:.2f} runs/s, "
        f"{per_sample:.2f} s per sample (10 scans + accuracy)"
    )
    print(
        f"200 samples x {n_branch} branch(es) would take {200 * n_branch * per_sample / 60:.1f} min (target 15 min); "
        f"load average before {load0[0]:.2f}, after {os.getloadavg()[0]:.2f} ({os.cpu_count()} CPUs)"
    )


if __name__ == "__main__":
    main()
