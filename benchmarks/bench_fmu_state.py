"""Benchmark of branching from a saved FMU state (cosim.branch): a Monte Carlo over the tissue
of the flat press (stiffness k ~ U(400, 1500) N/m, damping c ~ U(5, 25) N s/m: tunable
parameters of PhantomContact), h = 1 ms, recording Contact.F, Panda.q and Motion.p_ref.

1. fresh: every sample is a new master run from t = 0 (prepare the .ssp once per sample is NOT
   counted: the tissue is set before initialisation of one shared .ssp instead, so both sides
   pay the same FMU loading per run);
2. branched: one run to the branch point (50 ms before the probe first touches the skin,
   cosim.branch.first_contact_time), the system state saved once, then per sample restore,
   set the tissue, run on.

Reported: wall time of each side, speedup (also without the fresh runs' FMU loading and
initialisation, which branching saves too), the part of the run the samples share, and the
largest difference between the two sides' records after the branch point (must be 0: the
tissue cannot act before contact).

Run: python benchmarks/bench_fmu_state.py [--samples 16] [--duration 4] [--fmi 2] [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from cosim.branch import first_contact_time, run_branches  # noqa: E402
from cosim.master import Master, MasterOptions  # noqa: E402
from cosim.run import prepare_scenario  # noqa: E402
from cosim.system import read_system  # noqa: E402
from models.build import build_fmus  # noqa: E402

H = 1e-3
RECORD = [("Contact", "F"), ("Panda", "q"), ("Motion", "p_ref")]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=16)
    ap.add_argument("--duration", type=float, default=4.0, help="run length (s)")
    ap.add_argument("--fmi", type=int, choices=(2, 3), default=2)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--json", metavar="FILE")
    args = ap.parse_args()
    rng = np.random.default_rng(args.seed)
    samples = [
        {"Contact": {"k": float(rng.uniform(400, 1500)), "c": float(rng.uniform(5, 25))}} for _ in range(args.samples)
    ]
    fmus = build_fmus(fmi_version=args.fmi)
    with tempfile.TemporaryDirectory() as tmp:
        prep = prepare_scenario("flat-press", tmp, h=H, duration=args.duration, fmus=fmus)
        spec = read_system(prep.ssp)
        try:
            t_b = first_contact_time(spec)
            opts = MasterOptions(record=RECORD)
            w0 = time.perf_counter()
            fresh, init_s = [], 0.0
            for s in samples:  # the tissue set in initialisation mode's place: before the first step
                with Master(spec, opts) as m:
                    init_s += m.init_time_s
                    m.set_tunable("Contact", s["Contact"])
                    fresh.append(m.run())
            t_fresh = time.perf_counter() - w0
            w0 = time.perf_counter()
            branched = run_branches(spec, t_b, samples, opts)
            t_branched = time.perf_counter() - w0
        finally:
            spec.cleanup()
    k0 = int(round(t_b / H))
    diff = max(float(np.max(np.abs(b.data[key] - f.data[key][k0:]))) for b, f in zip(branched, fresh) for key in b.data)
    out = {
        "samples": args.samples,
        "duration_s": args.duration,
        "fmi_version": args.fmi,
        "branch_time_s": t_b,
        "shared_fraction": t_b / args.duration,
        "fresh_wall_s": t_fresh,
        "branched_wall_s": t_branched,
        "speedup": t_fresh / t_branched,
        # without loading and initialising the FMUs per fresh run (what branching saves besides
        # the shared steps); the shared steps alone would give 1 / (1 - shared_fraction)
        "fresh_init_wall_s": init_s,
        "speedup_steps_only": (t_fresh - init_s) / t_branched,
        "ideal_steps_only": 1.0 / (1.0 - t_b / args.duration),
        "max_abs_difference_after_branch": diff,
        "steady_force_range_N": [
            float(min(f.data["Contact.F"][-1, 2] for f in fresh)),
            float(max(f.data["Contact.F"][-1, 2] for f in fresh)),
        ],
    }
    for k, v in out.items():
        print(f"{k:32s} {v}")
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=2))
    return 0 if diff == 0.0 else 1


if __name__ == "__main__":
    sys.exit(main())
