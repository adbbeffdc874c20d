"""Reference metrics of every built-in scenario, to show a refactor leaves behaviour unchanged.

``python tests/data/make_reference_metrics.py`` runs every scenario of ``cosim.scenarios.SCENARIOS``
at its full built-in duration (FMI 2.0, Gauss-Seidel, h = 1 ms; plus flat-press with FMI 3.0 and
with Jacobi, so the other master paths are covered) and writes one JSON file per run into
``tests/data/reference_metrics/``: the run's metrics.json less the wall-clock keys, and for every
recorded signal of results.npz its first, last, minimum, maximum and mean value and the sample
count. tests/test_reference_metrics.py runs the same and compares (its docstring says with
which tolerance and why; JSON round-trips a float64 exactly, so 0 is a bit-for-bit comparison).

The references were made on the base of the `structure` branch (issue 26) before its refactor.
Regenerate them (this script) only after a deliberate change of behaviour, and say so in the
commit: they are not to be refreshed to make a failing comparison pass.

``--new-keys-only`` adds what a fresh run has and a reference lacks (a new metric, a new recorded
signal) and leaves every value the reference holds as it is: for an addition that changes no
existing output (the observation branches' F_zU_obs and observation_branches were added so).
"""

from __future__ import annotations

import json
import sys
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from cosim.scenarios import SCENARIOS

REF_DIR = Path(__file__).resolve().parent / "reference_metrics"
WALL_CLOCK_KEYS = ("wall_time_s", "real_time_factor")
"""Metrics that measure this machine, not the simulation: left out of the references."""
RUNS: tuple[tuple[str, int, str], ...] = (
    *((name, 2, "gauss-seidel") for name in SCENARIOS),
    ("flat-press", 3, "gauss-seidel"),
    ("flat-press", 2, "jacobi"),
)
"""(scenario, FMI version, algorithm) of every reference run."""


def run_key(name: str, fmi_version: int, algorithm: str) -> str:
    return f"{name}_fmi{fmi_version}_{algorithm}"


def _signal_summary(npz: Path) -> dict[str, Any]:
    out = {}
    with np.load(npz) as z:
        for key in sorted(z.files):
            if key in ("signal_names",):
                continue
            a = np.asarray(z[key], dtype=float)
            out[key] = {
                "n": int(a.shape[0]),
                "first": a[0].tolist(),
                "last": a[-1].tolist(),
                "min": a.min(axis=0).tolist(),
                "max": a.max(axis=0).tolist(),
                "mean": a.mean(axis=0).tolist(),
            }
    return out


def reference_run(name: str, fmi_version: int, algorithm: str, fmus: dict | None = None) -> dict[str, Any]:
    """Run one reference scenario in a temporary folder; its comparable metrics and signal summary."""
    from cosim.run import run_scenario
    from robust_core.io.run_folder import RunFolder

    with tempfile.TemporaryDirectory() as d:
        metrics = run_scenario(name, d, algorithm=algorithm, fmus=fmus, fmi_version=fmi_version)
        signals = _signal_summary(RunFolder(Path(d)).results_npz)
    metrics = {k: v for k, v in metrics.items() if k not in WALL_CLOCK_KEYS}
    return {
        "run": {"scenario": name, "fmi_version": fmi_version, "algorithm": algorithm},
        "metrics": json.loads(json.dumps(metrics)),
        "signals": signals,
    }


def with_new_keys(ref: Any, new: Any) -> Any:
    """``ref`` with the keys of ``new`` it lacks added, at any depth; its own values kept."""
    if not (isinstance(ref, dict) and isinstance(new, dict)):
        return ref
    return {**new, **{k: with_new_keys(v, new.get(k)) for k, v in ref.items()}}


def main(argv: list[str]) -> int:
    new_keys_only = "--new-keys-only" in argv
    REF_DIR.mkdir(parents=True, exist_ok=True)
    for name, version, algorithm in RUNS:
        ref = reference_run(name, version, algorithm)
        path = REF_DIR / f"{run_key(name, version, algorithm)}.json"
        if new_keys_only:
            ref = with_new_keys(json.loads(path.read_text()), ref)
        path.write_text(json.dumps(ref, indent=1, sort_keys=True) + "\n")
        print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
