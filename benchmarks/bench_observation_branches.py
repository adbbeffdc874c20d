"""The observation branches' saving (issue 21's benchmark): the paper's ten scans for N Monte
Carlo samples, run once per combination of the observation-only parameters
(robust_core.params.OBSERVATION_BRANCH_KEYS, 4 runs a scan) and once shared (1 run a scan whose
PandaImpedance.F_zU_obs reports all four), side by side in one process.

Each sample draws the aleatory entries of robust_core.uncertainty.UNCERTAIN as the validation
does (draw_sample, draw_run; seed 0), the epistemic ones at their nominal values; the scans are
cosim.experiments' STATIC_SCENARIOS and MOVING_RUNS at their full built-in length. Per sample the
shared run and the four separate runs alternate scan by scan (the shared one first on even
samples, last on odd ones), so the machine's load falls on both alike; one untimed run of each scan
first fills what a scan's first run caches (its planned path and surface), which neither side pays. Prints both walls (sum of the runs' wall times, setup and metrics included), their ratio,
the time 200 samples of all four branches would take either way on one worker, and how many of
the shared run's per-branch metrics (cosim.metrics.metrics_as_branch) differ from the separate
runs' (0: bit for bit).

    PYTHONPATH=. python benchmarks/bench_observation_branches.py [--samples 2]
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from cosim.experiments import MOVING_RUNS, STATIC_SCENARIOS  # noqa: E402
from cosim.metrics import BRANCH_FORCE_KEYS, metrics_as_branch, observation_branch_slug  # noqa: E402
from cosim.run import run_scenario  # noqa: E402
from models.build import build_fmus  # noqa: E402
from robust_core.params import OBSERVATION_BRANCHES, SimParams  # noqa: E402
from robust_core.uncertainty import active_entries, draw_run, draw_sample  # noqa: E402

SEED = 0
SCANS = [(name, None) for name in STATIC_SCENARIOS] + list(MOVING_RUNS)
"""(scenario, nominal motion phase) of the ten scans; the drawn phase replaces the nominal one."""


def scan_values(index: int, run: int, moving: bool) -> dict:
    """The aleatory draws of sample ``index``, run ``run`` (the validation's draws, seed SEED)."""
    entries = [u for u in active_entries(SimParams().flat())[0] if u.applies("moving" if moving else "static")]
    q = {**draw_sample(entries, SEED, index), **draw_run(entries, SEED, index, run)}
    return {u.key: u.value(q[u.key]) for u in entries if u.key in q}


def timed_run(name: str, out: Path, values: dict, fmus: dict) -> tuple[dict, float]:
    t0 = time.perf_counter()
    m = run_scenario(name, out, values, fmus=fmus)
    return m, time.perf_counter() - t0


def compare(shared: dict, separate: dict[str, dict]) -> int:
    """How many BRANCH_FORCE_KEYS values of the shared run's branches differ from their own runs'."""
    bad = 0
    for b in OBSERVATION_BRANCHES:
        mine, own = metrics_as_branch(shared, b), separate[observation_branch_slug(b)]
        bad += sum(1 for k in BRANCH_FORCE_KEYS if mine[k] != own[k] and not (mine[k] != mine[k] and own[k] != own[k]))
    return bad


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--samples", type=int, default=2, help="Monte Carlo samples of the ten scans")
    args = ap.parse_args()
    fmus = build_fmus()
    load0 = os.getloadavg()
    wall = {"separate": 0.0, "shared": 0.0}
    runs = {"separate": 0, "shared": 0}
    differ = 0
    with tempfile.TemporaryDirectory() as tmp:
        for r, (name, _) in enumerate(SCANS):
            timed_run(name, Path(tmp) / f"warm-r{r}", scan_values(0, r, name.startswith("moving")), fmus)
        for i in range(args.samples):
            for r, (name, _) in enumerate(SCANS):
                values = scan_values(i, r, name.startswith("moving"))
                base = Path(tmp) / f"s{i}-r{r}"
                order = ["shared", *OBSERVATION_BRANCHES] if i % 2 == 0 else [*OBSERVATION_BRANCHES, "shared"]
                separate = {}
                for b in order:
                    if b == "shared":
                        shared, w = timed_run(name, base / "shared", values, fmus)
                        key = "shared"
                    else:
                        slug = observation_branch_slug(b)
                        separate[slug], w = timed_run(name, base / slug.replace(",", "+"), {**values, **b}, fmus)
                        key = "separate"
                    wall[key] += w
                    runs[key] += 1
                differ += compare(shared, separate)
    n = args.samples
    print(f"{n} sample(s) x {len(SCANS)} scans, all {len(OBSERVATION_BRANCHES)} observation branches, one worker")
    print(f"{'':34s} {'runs':>6s} {'wall s':>9s} {'s/sample':>9s} {'200 samples':>12s}")
    for k, label in (("separate", "one run per branch"), ("shared", "one shared run (F_zU_obs)")):
        print(f"{label:34s} {runs[k]:6d} {wall[k]:9.2f} {wall[k] / n:9.2f} {200 * wall[k] / n / 60:9.1f} min")
    print(f"{'ratio separate / shared':34s} {'':6s} {wall['separate'] / wall['shared']:9.2f}")
    print(f"per-branch metrics differing from their own runs: {differ} (of {n * len(SCANS) * 4 * 6})")
    print(f"load average before {load0[0]:.2f}, after {os.getloadavg()[0]:.2f} ({os.cpu_count()} CPUs)")
    return 1 if differ else 0


if __name__ == "__main__":
    sys.exit(main())
