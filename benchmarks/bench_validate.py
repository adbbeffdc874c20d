"""Throughput of the validation (robust validate) on local workers, from an empty folder: the time
per run set and per co-simulated sample of the paper's ten full-length scans, by role.

    python benchmarks/bench_validate.py [--samples 8] [--workers 2] [--corners 8] [--one-branch]

Prints, per run set, its role (branch: a branch at the epistemic nominal; screen: one epistemic
input at one end; corner: a vertex), its samples, the runs it co-simulated and its wall time (a set
that reads another's runs, ``runs_of``, costs only the reading); runs/s over the call (every
co-simulated run: 10 per sample, the nominal and half-step ones; the accuracy experiments are
not runs); and what ``--samples 200`` over every branch would take with this design, measured
side by side in this one call: 200 x the branch's time per sample + the screening (its sets have
min(4, samples) samples whatever ``--samples`` is) + the vertices x 20 samples x their time per
sample, against issue 21's 15-minute target. The machine is shared: run it when it is quiet (the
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
    ap.add_argument("--corners", type=int, default=8)
    ap.add_argument("--one-branch", action="store_true", help="the default branch only")
    args = ap.parse_args()
    fmus = build_fmus()
    load0 = os.getloadavg()
    branches = {"robot.friction_link_side": True, "robot.force_offset_removed": False} if args.one_branch else None
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        res = validate(tmp, args.samples, fmus=fmus, workers=args.workers, branches=branches, corners=args.corners)
        wall = time.perf_counter() - t0
    by_role: dict[str, list[dict]] = {}
    for t in res["timing"]:
        print(
            f"{t['config']:<66} {t['role']:<6} {t['samples']:>4} samples {t['runs_this_call']:>5} runs "
            f"{t['wall_time_s']:7.1f} s" + (f"  (reads {t['runs_of']})" if t.get("runs_of") else "")
        )
        if t["runs_this_call"]:
            by_role.setdefault(t["role"], []).append(t)

    def per_sample(role: str) -> float:
        ts = by_role.get(role, [])
        return sum(t["wall_time_s"] for t in ts) / max(1, sum(t["samples"] for t in ts))

    n_vertex = len((res.get("screening") or {}).get("vertices") or [])
    screen_s = sum(t["wall_time_s"] for t in by_role.get("screen", []))
    projected = 200 * per_sample("branch") + screen_s + n_vertex * 20 * per_sample("corner")
    print(
        f"{res['runs_this_call']} runs on {args.workers} workers: total {wall:.1f} s, {res['runs_per_s']:.2f} runs/s; "
        f"{per_sample('branch'):.2f} s per branch sample (10 scans + accuracy), screening {screen_s:.1f} s, "
        f"{n_vertex} vertices at {per_sample('corner'):.2f} s per sample"
    )
    print(
        f"200 samples, every branch: {projected / 60:.1f} min projected (target 15 min); load average before "
        f"{load0[0]:.2f}, after {os.getloadavg()[0]:.2f} ({os.cpu_count()} CPUs)"
    )


if __name__ == "__main__":
    main()
