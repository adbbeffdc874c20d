"""Benchmark of the co-simulation master: the 22 s moving-chest scan, three FMUs, h = 1 ms.

Measured side by side in one run, on one core (taskset if available):
1. cosim's master (fmpy FMU2Slave, raw FMI functions, 20 Hz recording): wall time and the
   real-time factor (target: >= 40x);
2. the same three FMU binaries driven by a minimal C master (benchmarks/cosim_c_master.c:
   dlopen, same parameters, same initialisation, same Gauss-Seidel loop and recording): the
   ratio fmpy-master / C-master, and their last recorded samples side by side (same numbers =
   same loop);
3. the share of the Python master's wall time inside the FMUs (doStep), exchanging values
   (fmi2Get/SetReal through ctypes) and in the master's own Python, from perf_counter_ns
   around every call on a sample of steps (timer overhead measured and removed);
4. for reference, the same loop through fmpy's convenience methods (getReal/setReal with
   lists, doStep) on a sample of steps.

Run: python benchmarks/bench_cosim.py [--repeat 3] [--json out.json]
"""

from __future__ import annotations

import argparse
import json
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

from cosim.master import Master, MasterOptions  # noqa: E402
from cosim.run import RECORD_VARS, prepare_scenario  # noqa: E402
from cosim.system import read_system  # noqa: E402

DURATION_S = 22.0
H_S = 1e-3


def _pin_one_core() -> str:
    try:
        cpu = sorted(os.sched_getaffinity(0))[0]
        os.sched_setaffinity(0, {cpu})
        return f"pinned to CPU {cpu}"
    except (AttributeError, OSError):
        return "not pinned"


def run_python(spec, repeat: int):
    best, result = None, None
    for _ in range(repeat):
        with Master(spec, MasterOptions(record=list(RECORD_VARS), record_interval_s=0.05)) as m:
            r = m.run(DURATION_S)
        if best is None or r.wall_time_s < best:
            best, result = r.wall_time_s, r
    return best, result


def build_c_master(tmp: Path) -> Path:
    import fmpy

    inc = Path(fmpy.__file__).parent / "c-code"
    exe = tmp / "cosim_c_master"
    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        raise SystemExit("no C compiler (cc/gcc) on PATH")
    subprocess.run(
        [
            cc,
            "-O2",
            "-Wall",
            "-Wextra",
            "-Werror",
            f"-I{inc}",
            str(ROOT / "benchmarks" / "cosim_c_master.c"),
            "-ldl",
            "-o",
            str(exe),
        ],
        check=True,
    )
    return exe


def write_c_system(spec, tmp: Path, decim: int) -> tuple[Path, list[str]]:
    """The system for the C master, from the same .ssp (same FMUs, parameters, connections)."""
    from fmpy import extract, read_model_description

    order = list(spec.loop_order)
    idx = {n: i for i, n in enumerate(order)}
    lines = [f"h {H_S!r}", f"steps {int(round(DURATION_S / H_S))}", f"decim {decim}"]
    variables = {}
    for name in order:
        comp = spec.components[name]
        md = read_model_description(str(comp.fmu_path), validate=False)
        d = Path(extract(str(comp.fmu_path), unzipdir=tmp / f"c-{name}"))
        so = d / "binaries" / "linux64" / f"{md.coSimulation.modelIdentifier}.so"
        lines.append(f"fmu {so} {name} {md.guid} {(d / 'resources').as_uri()}")
        variables[name] = {v.name: v for v in md.modelVariables}
    for name in order:
        for pname, (kind, value) in spec.components[name].parameters.items():
            vr = variables[name][pname].valueReference
            val = repr(float(value)) if kind == "Real" else str(int(value)) if kind in ("Integer", "Boolean") else value
            lines.append(f"param {idx[name]} {kind[0]} {vr} {val}")
    for a, sa, b, sb in spec.connections:
        lines.append(f"conn {idx[a]} {variables[a][sa].valueReference} {idx[b]} {variables[b][sb].valueReference}")
    # recorded columns in the C master's order: per FMU (loop order), Real, then Integer, then Boolean
    cols = []
    for name in order:
        for kind in ("Real", "Integer", "Boolean"):
            for comp, var in RECORD_VARS:
                if comp != name:
                    continue
                names = [var] if var in variables[name] else [n for n in variables[name] if n.startswith(var + "[")]
                for n in names:
                    if variables[name][n].type == kind:
                        lines.append(f"rec {idx[name]} {kind[0]} {variables[name][n].valueReference}")
                        cols.append(f"{name}.{n}")
    lines.append("order " + " ".join(str(idx[n]) for n in spec.loop_order))
    lines.append("init " + " ".join(str(idx[n]) for n in spec.init_order))
    path = tmp / "system.txt"
    path.write_text("\n".join(lines) + "\n")
    return path, cols


def run_c(exe: Path, system: Path, repeat: int) -> tuple[float, list[float]]:
    best, last = None, []
    for _ in range(repeat):
        out = subprocess.run([str(exe), str(system)], check=True, capture_output=True, text=True).stdout
        vals = dict(line.split(" ", 1) for line in out.strip().splitlines())
        wall = float(vals["wall_s"])
        last = [float(x) for x in vals.get("last", "").split()]
        best = wall if best is None else min(best, wall)
    return best, last


def profile_shares(spec, n_steps: int = 4000) -> dict[str, float]:
    with Master(spec, MasterOptions()) as m:
        m.profile_steps(500)  # warm up past the first steps
        p = m.profile_steps(n_steps)
    py = p["wall_s"] - p["do_step_s"] - p["exchange_s"] - p["timer_overhead_s"]
    net = p["wall_s"] - p["timer_overhead_s"]
    return {
        "steps": n_steps,
        "us_per_step": 1e6 * net / n_steps,
        "inside_fmus_pct": 100 * p["do_step_s"] / net,
        "exchange_pct": 100 * p["exchange_s"] / net,
        "master_python_pct": 100 * py / net,
        "timer_overhead_removed_us_per_step": 1e6 * p["timer_overhead_s"] / n_steps,
    }


def fmpy_methods_us_per_step(spec, n_steps: int = 2000) -> float:
    """The same Gauss-Seidel loop through fmpy's convenience methods (lists, per-call conversions)."""
    with Master(spec, MasterOptions()) as m:
        comps = m.comps
        conns = [
            (comps[a], comps[a].var(sa).valueReference, comps[b], comps[b].var(sb).valueReference)
            for a, sa, b, sb in spec.connections
        ]
        outs = {n: [vr for ca, vr, cb, _ in conns if ca.name == n] for n in comps}
        ins = {n: [(ca.name, va, vb) for ca, va, cb, vb in conns if cb.name == n] for n in comps}
        values = {n: dict(zip(outs[n], comps[n].fmu.getReal(outs[n]))) for n in comps}
        t0 = time.perf_counter()
        for k in range(n_steps):
            t = k * m.h
            for n in spec.loop_order:
                fmu = comps[n].fmu
                fmu.setReal([vb for _, _, vb in ins[n]], [values[s][va] for s, va, _ in ins[n]])
                fmu.doStep(t, m.h)
                values[n] = dict(zip(outs[n], fmu.getReal(outs[n])))
        return 1e6 * (time.perf_counter() - t0) / n_steps


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args()
    pin = _pin_one_core()
    tmp = Path(tempfile.mkdtemp(prefix="bench-cosim-"))
    try:
        prep = prepare_scenario("moving-chest", tmp / "run", h=H_S, duration=DURATION_S)
        spec = read_system(prep.ssp, extract_to=tmp / "ssp")
        py_wall, res = run_python(spec, args.repeat)
        exe = build_c_master(tmp)
        system, cols = write_c_system(spec, tmp, decim=int(round(0.05 / H_S)))
        c_wall, c_last = run_c(exe, system, args.repeat)
        shares = profile_shares(spec)
        methods = fmpy_methods_us_per_step(spec)
        py_last = []
        for col in cols:
            comp, var = col.split(".", 1)
            base = var.split("[")[0]
            arr = res.data[f"{comp}.{base}"]
            py_last.append(float(arr[-1] if arr.ndim == 1 else arr[-1, int(var.split("[")[1][:-1]) - 1]))
        same = np.allclose(py_last, c_last, rtol=0, atol=1e-12) if len(c_last) == len(py_last) else False
        steps = int(round(DURATION_S / H_S))
        out = {
            "scenario": "moving-chest",
            "duration_s": DURATION_S,
            "h_s": H_S,
            "cpu": pin,
            "python_master_wall_s": py_wall,
            "python_real_time_factor": DURATION_S / py_wall,
            "python_us_per_step": 1e6 * py_wall / steps,
            "c_master_wall_s": c_wall,
            "c_real_time_factor": DURATION_S / c_wall,
            "c_us_per_step": 1e6 * c_wall / steps,
            "ratio_python_over_c": py_wall / c_wall,
            "fmpy_methods_us_per_step": methods,
            "ratio_fmpy_methods_over_raw": methods / (1e6 * py_wall / steps),
            "shares": shares,
            "last_sample_identical_to_c": bool(same),
            "max_last_sample_difference": float(np.max(np.abs(np.subtract(py_last, c_last))))
            if same or len(c_last) == len(py_last)
            else None,
        }
        print(f"moving-chest, {DURATION_S:g} s at h = {1e3 * H_S:g} ms, three FMUs ({pin})")
        print(
            f"  fmpy master (raw FMI calls): {py_wall:7.3f} s wall  {DURATION_S / py_wall:6.1f}x real time  "
            f"{out['python_us_per_step']:5.1f} us/step   target >= 40x: {'met' if DURATION_S / py_wall >= 40 else 'NOT met'}"
        )
        print(
            f"  C master (dlopen):           {c_wall:7.3f} s wall  {DURATION_S / c_wall:6.1f}x real time  "
            f"{out['c_us_per_step']:5.1f} us/step"
        )
        print(f"  ratio fmpy-master / C-master: {py_wall / c_wall:.2f}")
        print(
            f"  fmpy convenience methods:    {methods:5.1f} us/step ({out['ratio_fmpy_methods_over_raw']:.2f}x the raw-call master)"
        )
        print(
            f"  time shares of the fmpy master ({shares['steps']} sampled steps, {shares['us_per_step']:.1f} us/step): "
            f"inside FMUs {shares['inside_fmus_pct']:.1f} %, exchanging values {shares['exchange_pct']:.1f} %, "
            f"master Python {shares['master_python_pct']:.1f} %"
        )
        print(f"  last 20 Hz sample identical in both masters: {same}")
        if args.json:
            args.json.write_text(json.dumps(out, indent=2))
        spec.cleanup()
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
