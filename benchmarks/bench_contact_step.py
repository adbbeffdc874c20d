"""Cost of one 1 ms doStep of the PhantomContact FMU, from C and through fmpy, side by side.

The probe presses 5 mm into the default phantom's chest (surface file at 1 mm spacing, the
16 x 2 face samples all touching, friction active through a 20 mm/s slide), so every step
runs the full contact law. Figures (µs per step):
  C doStep          the tiny C driver benchmarks/fmu_driver.c calling fmi2DoStep in a loop
  C master cycle    setReal(13 inputs) + doStep + getReal(12 outputs) from C
  fmpy doStep       FMU2Slave.doStep
  fmpy raw cycle    fmpy's ctypes functions on preallocated arrays (set + step + get)
  fmpy cycle        FMU2Slave.setReal + doStep + getReal (lists, as a naive master does)
and each one's ratio to the C doStep and to the 1 ms real-time step.

    /work/venv/bin/python benchmarks/bench_contact_step.py [--steps N]
"""

from __future__ import annotations

import argparse
import ctypes
import math
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))

from models.build import build_fmus  # noqa: E402
from robust_core.scene.phantom import default_phantom, write_surface_file  # noqa: E402

H = 1e-3
REPEATS = 5


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=100_000, help="steps per C measurement (fmpy: a tenth)")
    args = ap.parse_args()

    import fmpy
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave, fmi2Real, fmi2ValueReference

    fmu = build_fmus(names=["PhantomContact"])["PhantomContact"]
    md = read_model_description(str(fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        ph = default_phantom()
        surface = write_surface_file(tmp / "phantom.hf", ph.surface_grid(0.001))
        x, y = 0.50, -0.08
        z = float(ph.height(x, y)) - 0.005
        inputs = {
            "p[1]": x,
            "p[2]": y,
            "p[3]": z,
            "quat[1]": 0.0,
            "quat[2]": 1.0,
            "quat[3]": 0.0,
            "quat[4]": 0.0,
            "v[1]": 0.0,
            "v[2]": 0.02,
            "v[3]": 0.0,
            "w[1]": 0.0,
            "w[2]": 0.0,
            "w[3]": 0.0,
        }
        outputs = [f"F[{i}]" for i in range(1, 7)] + ["penetration", "contact_fraction", "surface_offset", "F_normal"]
        # also the moving body, so the sinusoid is evaluated each step
        params_real = {"amp": 0.025}

        # -- C -------------------------------------------------------------------------------
        inc = Path(fmpy.__file__).parent / "c-code"
        driver = tmp / "fmu_driver"
        subprocess.run(["cc", "-O2", "-I", str(inc), "-o", str(driver), str(HERE / "fmu_driver.c"), "-ldl"], check=True)
        unzip = extract(str(fmu), unzipdir=str(tmp / "fmu"))
        so = Path(unzip) / "binaries" / "linux64" / "PhantomContact.so"
        cargs = [str(driver), str(so), md.guid, "steps", str(args.steps), f"S:{vr['surface_file']}={surface}"]
        cargs += [f"R:{vr[k]}={v!r}" for k, v in params_real.items()]
        cargs += [f"X:{vr[k]}={v!r}" for k, v in inputs.items()]
        cargs += ["OUT:" + ",".join(str(vr[o]) for o in outputs)]
        # best of REPEATS: the machine is shared, the minimum is the least disturbed figure
        c_runs = [
            list(map(float, subprocess.run(cargs, check=True, capture_output=True, text=True).stdout.split()))
            for _ in range(REPEATS)
        ]
        c_step = min(r[0] for r in c_runs)
        c_cycle = min(r[1] for r in c_runs)

        # -- fmpy ------------------------------------------------------------------------------
        n = max(args.steps // 10, 1000)
        s = FMU2Slave(guid=md.guid, unzipDirectory=unzip, modelIdentifier="PhantomContact", instanceName="bench")
        s.instantiate()
        s.setString([vr["surface_file"]], [str(surface)])
        s.setReal([vr[k] for k in params_real], list(params_real.values()))
        in_vr = [vr[k] for k in inputs]
        in_val = list(inputs.values())
        out_vr = [vr[o] for o in outputs]
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
        s.setReal(in_vr, in_val)
        s.exitInitializationMode()
        F = s.getReal([vr["F[3]"], vr["contact_fraction"]])
        assert F[0] > 0 and F[1] == 1.0, f"benchmark pose not in full contact: {F}"
        ivr = (fmi2ValueReference * len(in_vr))(*in_vr)
        ival = (fmi2Real * len(in_val))(*in_val)
        ovr = (fmi2ValueReference * len(out_vr))(*out_vr)
        oval = (fmi2Real * len(out_vr))()
        # fmpy's wrappers check each status in Python; the raw CDLL functions skip that
        lib = ctypes.CDLL(str(so))
        raw_set, raw_step, raw_get = lib.fmi2SetReal, lib.fmi2DoStep, lib.fmi2GetReal
        raw_step.argtypes = [ctypes.c_void_p, ctypes.c_double, ctypes.c_double, ctypes.c_int]
        for fn in (raw_set, raw_get):
            fn.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_size_t, ctypes.c_void_p]
        comp = ctypes.c_void_p(s.component)
        step = 0
        best = {"step": math.inf, "cycle": math.inf, "raw": math.inf}
        for _ in range(REPEATS):
            t0 = time.perf_counter()
            for _ in range(n):
                s.doStep(step * H, H)
                step += 1
            t1 = time.perf_counter()
            for _ in range(n):
                s.setReal(in_vr, in_val)
                s.doStep(step * H, H)
                s.getReal(out_vr)
                step += 1
            t2 = time.perf_counter()
            for _ in range(n):
                raw_set(comp, ivr, len(in_vr), ival)
                if raw_step(comp, step * H, H, 1) != 0:
                    raise RuntimeError("raw doStep failed")
                raw_get(comp, ovr, len(out_vr), oval)
                step += 1
            t3 = time.perf_counter()
            best["step"] = min(best["step"], t1 - t0)
            best["cycle"] = min(best["cycle"], t2 - t1)
            best["raw"] = min(best["raw"], t3 - t2)
        s.terminate()
        s.freeInstance()

    rows = [
        ("C doStep", c_step),
        ("C master cycle (set+step+get)", c_cycle),
        ("fmpy doStep", 1e6 * best["step"] / n),
        ("fmpy raw ctypes cycle", 1e6 * best["raw"] / n),
        ("fmpy cycle (setReal+doStep+getReal)", 1e6 * best["cycle"] / n),
    ]
    print(
        f"PhantomContact, 16 x 2 samples in contact, 1 mm surface grid; best of {REPEATS} runs of "
        f"{args.steps} steps (C) / {n} steps (fmpy)"
    )
    print(f"{'':38s} {'us/step':>10s} {'x C doStep':>11s} {'share of 1 ms':>14s}")
    for label, us in rows:
        print(f"{label:38s} {us:10.3f} {us / c_step:11.1f} {us / 1000.0:14.2%}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
