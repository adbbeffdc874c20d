"""Samples per second of ``robust verify``'s Monte Carlo on the moving chest, 2 local workers, and
the runs a rare-event bound costs by subset simulation against plain Monte Carlo.

    python benchmarks/bench_verify.py [--samples 1000] [--workers 2] [--out DIR] [--rare-only]

Issue 20's targets: >= 10 samples/s end to end (set-up, nominal run, the worst samples' replay and
the verdict files amortised over the samples; the floor is about 15/s on 2 cores at ~0.13 s of CPU
a moving-chest sample), and a 1e-4 bound in far fewer runs than plain Monte Carlo's 29 956.

The spec is examples/verify_moving_chest.toml's scenario and four uncertain parameters with its
STL requirements only (no falsification, no Sobol, no analysis requirement: those add their own
runs, or 0.3 s of loop analysis per sample), so the number is the throughput of the sampling
path itself: co-simulation + RTAMT monitoring + the files of a point. Target (issue 12): 1000
samples within 10 minutes on this machine. The machine's load average is printed beside the
result, and the CPU seconds the run and its workers used: the 2 cores are shared, so the wall
time on 2 free cores is projected as CPU time / 2.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

SPEC = """
scenario = "moving-chest"
samples = {samples}
seed = 7
workers = {workers}
[parameters."contact.tissue_stiffness_N_per_m"]
distribution = "uniform"
low = 300.0
high = 1500.0
[parameters."contact.registration_error_m"]
distribution = "triangular"
mode = 0.0
low = -0.005
high = 0.005
[parameters."contact.motion_amplitude_m"]
distribution = "uniform"
low = 0.020
high = 0.030
[parameters."contact.motion_period_s"]
distribution = "uniform"
low = 2.5
high = 3.5
[requirements.min_force]
stl = "always[scan] (F_zU >= 3.0)"
[requirements.force_band]
stl = "always[scan] (F_zU >= 3.0 and F_zU <= 10.0)"
[requirements.contact]
stl = "always[scan] contact"
[requirements.reflex]
stl = "always (F_zU < 20.0)"
"""


def _cpu_s() -> float:
    """CPU seconds (user + system) of this process and its finished children (the pool's workers)."""
    import resource

    own, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime


def main() -> None:
    from models.build import build_fmus
    from verify.engine import run_verify
    from verify.spec import spec_from_text

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=1000)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", type=Path, default=None, help="keep the run here (default: a temporary folder)")
    ap.add_argument("--rare-only", action="store_true", help="only the rare-event comparison")
    args = ap.parse_args()
    rare_event_runs()
    if args.rare_only:
        return
    fmus = build_fmus()
    spec = spec_from_text(SPEC.format(samples=args.samples, workers=args.workers), "bench_verify")
    load0 = os.getloadavg()
    cpu0 = _cpu_s()
    with tempfile.TemporaryDirectory() as tmp:
        out = args.out or Path(tmp) / "verify"
        t0 = time.perf_counter()
        v = run_verify(spec, out, progress=False, fmus=fmus)
        total = time.perf_counter() - t0
    cpu = _cpu_s() - cpu0
    mc = v["timings"]["montecarlo_s"]
    rate = args.samples / mc
    print(
        f"Monte Carlo: {args.samples} samples of moving-chest on {args.workers} workers in {mc:.1f} s "
        f"= {rate:.2f} samples/s ({v['montecarlo']['n_failed']} failed); whole verify {total:.1f} s"
    )
    print(
        f"end to end: {args.samples / total:.2f} samples/s (target >= 10), set-up, nominal, replays and "
        f"files amortised over {args.samples} samples"
    )
    print(f"1000 samples would take {1000 / rate / 60:.1f} min (target <= 10 min)")
    print(f"load average before / after: {load0[0]:.2f} / {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    print(
        f"CPU: {cpu:.1f} s for the whole verify ({cpu / (args.samples + 1):.3f} s a run, parent + workers); "
        f"on {args.workers} free cores 1000 samples would take {cpu / (args.samples + 1) * 1000 / args.workers / 60:.1f} min"
    )
    for name, r in v["requirements"].items():
        print(
            f"  {name}: {r['verdict']}, P(violation) = {r['p_violation']:.4f}, one-sided bounds "
            f"[{r['p_lower']:.4f}, {r['p_upper']:.4f}], worst rho {r['worst_rho']}"
        )


def rare_event_runs(seeds: int = 10) -> None:
    """Runs for a 1e-4 bound: subset simulation of a known 1e-4 Gaussian tail (closed form) against
    plain Monte Carlo's clean runs for the same upper bound, ln(0.05) / ln(1 - 1e-4)."""
    import math

    import numpy as np
    from scipy import stats

    from verify.distributions import Parameter
    from verify.evaluate import FunctionEvaluator
    from verify.rare import plain_mc_runs_for_bound, subset_simulation

    beta = float(stats.norm.isf(1e-4))
    ps = [Parameter(k, "normal", -9.0, 9.0, {"mean": 0.0, "std": 1.0}) for k in ("a", "b")]
    ev = FunctionEvaluator(lambda p: {"r": beta - (p["a"] + p["b"]) / math.sqrt(2)})
    runs = [subset_simulation(ps, ev, "r", None, seed=s) for s in range(seeds)]
    n = np.array([r.n_evaluations for r in runs])
    plain = plain_mc_runs_for_bound(1e-4)
    upper = float(np.mean([r.p_upper for r in runs]))
    same = plain_mc_runs_for_bound(upper)
    print(
        f"rare event P = 1e-4 (Gaussian tail), {seeds} seeds: subset simulation {n.mean():.0f} runs an estimate "
        f"(mean estimate {np.mean([r.p_violation for r in runs]):.3g}, mean one-sided 95 % upper bound {upper:.3g})"
    )
    print(
        f"  plain Monte Carlo: {plain} clean runs for an upper bound of 1e-4, {same} for {upper:.3g} "
        f"(best case: no violation seen): {same / n.mean():.1f}x the subset simulation's runs for the same bound"
    )


if __name__ == "__main__":
    main()
