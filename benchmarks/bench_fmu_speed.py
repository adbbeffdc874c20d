"""The three FMUs on the 22 s moving-chest scan, as built from a reference commit (before the
issue-14 speed work) and as built from this tree, side by side in one run.

Both sets are built from source here: the reference one from ``git archive <base>`` of the whole
tree (its own generator, glue and build) into a temporary folder, this one by ``models.build``.
Both run the same system (same .ssp parameters, path, surface and q0) through
  1. the minimal C master benchmarks/cosim_c_master.c (dlopen, Gauss-Seidel, 20 Hz recording):
     CPU time of the stepping loop per 1 ms step (process CPU time, so the shared machine's load
     does not count), and every recorded sample of both builds compared (max |old - new| per
     signal group: forces, poses, joint angles, reference; the requirement is 1e-12);
  2. cosim.master (fmpy): CPU time (time.process_time around Master.run) and real-time factor,
     both sets through the master's one step kernel (cosim/step_kernel.c; the per-step Python
     kernel the reference master used is gone, issue 26).
Each figure is the best of --repeat runs, old and new interleaved.

    PYTHONPATH=. python benchmarks/bench_fmu_speed.py [--base COMMIT] [--repeat 3]
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from benchmarks.bench_cosim import DURATION_S, H_S, build_c_master, write_c_system  # noqa: E402
from cosim.master import Master, MasterOptions  # noqa: E402
from cosim.run import RECORD_VARS, prepare_scenario  # noqa: E402
from cosim.system import read_system  # noqa: E402
from models.build import build_fmus  # noqa: E402

BASE = "0641a29"
"""main just before the issue-14 speed work was rebased onto it (the unchanged algorithms, with
the robot-chain fidelity, FMI 3.0 / FMU-state and camera work, so the physics match)."""
FMU_NAMES = ("PandaImpedance", "MotionGenerator", "PhantomContact")


def reference_tree(base: str, tree: Path, *paths: str) -> Path:
    """A copy of commit ``base``'s tree (or of ``paths`` in it) in the new folder ``tree``."""
    tree.mkdir()
    archive = subprocess.run(["git", "-C", str(ROOT), "archive", base, *paths], check=True, capture_output=True).stdout
    subprocess.run(["tar", "-x", "-C", str(tree)], input=archive, check=True)
    return tree


def build_reference(base: str, tmp: Path) -> dict[str, Path]:
    """The FMUs of commit ``base``, built by that commit's own models.build in a copy of its tree."""
    tree = reference_tree(base, tmp / "base-tree", "models", "robust_core")
    env = dict(os.environ, PYTHONPATH=str(tree))
    code = "from models.build import build_fmus; build_fmus()"
    subprocess.run([sys.executable, "-c", code], cwd=tree, env=env, check=True, capture_output=True)
    return {n: tree / "models" / "build" / "fmus" / f"{n}.fmu" for n in FMU_NAMES}


def print_ratio(label: str, old: float, new: float, width: int, fmt: str) -> None:
    """One line: the label, the old and the new value and old / new."""
    print(f"{label:{width}s} {old:{fmt}} {new:{fmt}} {old / new:8.2f}")


def print_rows(res: dict, rows, width: int, fmt: str) -> None:
    """One line per (key, label): res["old"][key], res["new"][key] and their ratio."""
    for key, label in rows:
        print_ratio(label, res["old"][key], res["new"][key], width, fmt)


def run_c(exe: Path, system: Path, rows: Path) -> tuple[float, float]:
    out = subprocess.run([str(exe), str(system), str(rows)], check=True, capture_output=True, text=True).stdout
    vals = dict(line.split(" ", 1) for line in out.strip().splitlines())
    return float(vals["cpu_s"]), float(vals["wall_s"])


def run_fmpy(spec):
    with Master(spec, MasterOptions(record=list(RECORD_VARS), record_interval_s=0.05)) as m:
        c0 = time.process_time()
        r = m.run(DURATION_S)
        return time.process_time() - c0, r.wall_time_s, r


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--base", default=BASE, help=f"reference commit (default {BASE})")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--keep", action="store_true", help="keep the temporary folder (for perf)")
    args = ap.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="bench-fmu-speed-"))
    try:
        builds = {"old": build_reference(args.base, tmp), "new": build_fmus(names=list(FMU_NAMES))}
        exe = build_c_master(tmp)
        spec, system, cols = {}, {}, None
        for k, fmus in builds.items():
            prep = prepare_scenario("moving-chest", tmp / f"run-{k}", h=H_S, duration=DURATION_S, fmus=fmus)
            spec[k] = read_system(prep.ssp, extract_to=tmp / f"ssp-{k}")
            (tmp / k).mkdir()
            system[k], cols = write_c_system(spec[k], tmp / k, decim=int(round(0.05 / H_S)))
        best = {(k, w): np.inf for k in builds for w in ("c", "c_wall", "py", "py_wall")}
        for _ in range(args.repeat):
            for k in builds:
                cpu, wall = run_c(exe, system[k], tmp / f"rows-{k}.txt")
                best[k, "c"], best[k, "c_wall"] = min(best[k, "c"], cpu), min(best[k, "c_wall"], wall)
                cpu, wall, _ = run_fmpy(spec[k])
                best[k, "py"], best[k, "py_wall"] = min(best[k, "py"], cpu), min(best[k, "py_wall"], wall)
        rows = {k: np.loadtxt(tmp / f"rows-{k}.txt") for k in builds}
        n = int(round(DURATION_S / H_S))
        print(
            f"moving-chest, {DURATION_S:g} s at h = {1e3 * H_S:g} ms, three FMUs; reference = {args.base}; "
            f"best of {args.repeat}; CPU time (process_time / CLOCK_PROCESS_CPUTIME_ID)"
        )
        print(f"{'':52s} {'old':>10s} {'new':>10s} {'old/new':>8s}")
        for label, key, scale, unit in (
            ("C master, FMUs together", "c", 1e6 / n, "us/step"),
            ("fmpy master (C step kernel)", "py", 1e6 / n, "us/step"),
        ):
            o, w = best["old", key] * scale, best["new", key] * scale
            print(f"{label + ' (' + unit + ')':52s} {o:10.3f} {w:10.3f} {o / w:8.2f}")
        for key, label in (("c", "C master"), ("py", "fmpy master")):
            o, w = DURATION_S / best["old", key], DURATION_S / best["new", key]
            print(f"{label + ' real-time factor (CPU)':52s} {o:9.1f}x {w:9.1f}x {w / o:8.2f}")
            o, w = DURATION_S / best["old", key + "_wall"], DURATION_S / best["new", key + "_wall"]
            print(f"{label + ' real-time factor (wall, loaded)':52s} {o:9.1f}x {w:9.1f}x {w / o:8.2f}")
        diff = np.abs(rows["old"] - rows["new"])
        groups: dict[str, list[int]] = {}
        for j, c in enumerate(cols):
            groups.setdefault(c.split("[")[0], []).append(j)
        print(f"recorded samples compared: {rows['new'].shape[0]} rows x {rows['new'].shape[1]} columns")
        for g, js in groups.items():
            print(f"  max |old - new| {g:28s} {diff[:, js].max():.3g}")
        worst = float(diff.max())
        print(f"results unchanged to 1e-12: {'yes' if worst <= 1e-12 else 'NO'} (max {worst:.3g})")
        return 0 if worst <= 1e-12 else 1
    finally:
        if args.keep:
            print(f"kept {tmp}")
        else:
            shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    sys.exit(main())
