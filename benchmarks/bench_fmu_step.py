"""Cost of one 1 ms doStep of the PandaImpedance and MotionGenerator FMUs, from C and through
fmpy, side by side with a Python loop stepping the same Panda with Pinocchio's ``pin.aba``.

Figures (µs per 1 ms step; best of several runs, the machine is shared):
  C  PandaImpedance (eq. 8)     fmi2DoStep from the C harness bench_fmu_step_harness.c: one
                                controller tick + one plant step (the robot moving)
  C  PandaImpedance (critical)  the same, damping_mode 1 (Λ(q) and two 6x6 eigensolves)
  C  ... plant_step 0.125 ms    both again with eight plant substeps per 1 ms step (the step
                                study's setting; the controller still updates once per 1 ms)
  C  MotionGenerator            fmi2DoStep with the reference moving (IK of eq. 5 each step)
  C  loop MG + Panda            one master cycle of both FMUs, values exchanged, from C
  fmpy PandaImpedance           FMU2Slave.doStep
  fmpy MotionGenerator          FMU2Slave.doStep
  fmpy loop MG + Panda          getReal/setReal/doStep of both through FMU2Slave
  Python + pin.aba              per step: pin.aba(q, dq, tau) and a semi-implicit Euler update
                                (no controller at all: the plant's dynamics alone)
and each one's ratio to the Python pin.aba loop and its share of the 1 ms real-time step.
The requirement checked here (and printed): PandaImpedance < 10 µs per step from C at the
default plant_step = 1 ms (the 0.125 ms figures are reported, not held to it).

    /work/venv/bin/python benchmarks/bench_fmu_step.py [--steps N]
"""

from __future__ import annotations

import argparse
import math
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))

from models.build import VARS_DIR, build_fmus  # noqa: E402
from robust_core.geometry.frames import quat_from_R, quat_mul  # noqa: E402
from robust_core.robot.panda import Q_READY, load_panda  # noqa: E402
from robust_core.scene.planning import CSV_HEADER  # noqa: E402

H = 1e-3
REPEATS = 5
BUDGET_US = 10.0


def _far_path(path: Path) -> Path:
    """One pose 25 cm away and turned 20 degrees: the slow reference never gets there."""
    T = load_panda().fk(Q_READY)
    p = T[:3, 3] + np.array([0.15, 0.15, -0.12])
    q = quat_mul(quat_from_R(T[:3, :3]), [math.cos(0.17), 0.0, 0.0, math.sin(0.17)])
    path.write_text(CSV_HEADER + "\n0,0," + ",".join(f"{v:.12g}" for v in (*p, *q)) + "\n")
    return path


def _time_loop(fn, n: int) -> float:
    best = math.inf
    for _ in range(REPEATS):
        t0 = time.perf_counter()
        fn(n)
        best = min(best, time.perf_counter() - t0)
    return 1e6 * best / n


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=20_000, help="steps per C measurement (Python: a fifth)")
    args = ap.parse_args()

    import fmpy
    import pinocchio as pin
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    fmus = build_fmus(names=["PandaImpedance", "MotionGenerator"])
    md = {k: read_model_description(str(v)) for k, v in fmus.items()}
    vr = {k: {v.name: v.valueReference for v in m.modelVariables} for k, m in md.items()}

    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        path = _far_path(tmp / "path.csv")
        unzip = {k: extract(str(v), unzipdir=str(tmp / k)) for k, v in fmus.items()}
        so = {k: Path(unzip[k]) / "binaries" / "linux64" / f"{k}.so" for k in fmus}

        # -- C --------------------------------------------------------------------------------
        harness = tmp / "harness"
        inc = Path(fmpy.__file__).parent / "c-code"
        vr_inc = [f"-I{VARS_DIR / k}" for k in ("PandaImpedance", "MotionGenerator")]  # generated <FMU>_vr.h
        subprocess.run(
            ["cc", "-O2", "-I", str(inc), *vr_inc, "-o", str(harness), str(HERE / "bench_fmu_step_harness.c"), "-ldl"],
            check=True,
        )
        cmd = [
            str(harness),
            str(so["PandaImpedance"]),
            md["PandaImpedance"].guid,
            str(so["MotionGenerator"]),
            md["MotionGenerator"].guid,
            str(path),
            str(args.steps),
        ]
        c_best: dict[str, float] = {}
        for _ in range(REPEATS):
            out = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout
            for line in out.splitlines():
                label, us = line.split()
                c_best[label] = min(c_best.get(label, math.inf), float(us))

        # -- fmpy -----------------------------------------------------------------------------
        n_py = max(args.steps // 5, 1000)

        def slave(name):
            s = FMU2Slave(guid=md[name].guid, unzipDirectory=unzip[name], modelIdentifier=name, instanceName=name)
            s.instantiate()
            if name == "MotionGenerator":
                s.setString([vr[name]["path_file"]], [str(path)])
                s.setReal([vr[name]["v_max"], vr[name]["w_max"]], [0.002, 0.01])
            s.setupExperiment(startTime=0.0)
            s.enterInitializationMode()
            s.exitInitializationMode()
            return s

        def vec(name, base, n):
            return [vr[name][f"{base}[{i}]"] for i in range(1, n + 1)]

        pa, mg = slave("PandaImpedance"), slave("MotionGenerator")
        p = pa.getReal(vec("PandaImpedance", "p", 3))
        pa.setReal(vec("PandaImpedance", "p_ref", 3), [p[0] + 0.05, p[1] + 0.05, p[2] - 0.05])
        mg.setReal(
            vec("MotionGenerator", "p", 3) + vec("MotionGenerator", "quat", 4),
            mg.getReal(vec("MotionGenerator", "p_ref", 3) + vec("MotionGenerator", "q_ref", 4)),
        )
        clock = {"pa": 0, "mg": 0}

        def step_panda(n):
            k = clock["pa"]
            for i in range(k, k + n):
                pa.doStep(i * H, H)
            clock["pa"] = k + n

        def step_motion(n):
            k = clock["mg"]
            for i in range(k, k + n):
                mg.doStep(i * H, H)
            clock["mg"] = k + n

        ref_vr = vec("MotionGenerator", "p_ref", 3) + vec("MotionGenerator", "q_ref", 4)
        pin_vr = vec("PandaImpedance", "p_ref", 3) + vec("PandaImpedance", "q_ref", 4)
        pose_vr = vec("PandaImpedance", "p", 3) + vec("PandaImpedance", "quat", 4)
        mgin_vr = vec("MotionGenerator", "p", 3) + vec("MotionGenerator", "quat", 4)

        def step_loop(n):
            k = clock["pa"]
            for i in range(n):
                t = (k + i) * H
                pa.setReal(pin_vr, mg.getReal(ref_vr))
                pa.doStep(t, H)
                mg.setReal(mgin_vr, pa.getReal(pose_vr))
                mg.doStep((clock["mg"] + i) * H, H)
            clock["pa"] = k + n
            clock["mg"] += n

        py_panda = _time_loop(step_panda, n_py)
        py_motion = _time_loop(step_motion, n_py)
        py_loop = _time_loop(step_loop, n_py)
        pa.terminate(), pa.freeInstance(), mg.terminate(), mg.freeInstance()

    # -- Python + Pinocchio's ABA: the plant alone, same 1 ms semi-implicit Euler ------------------
    panda = load_panda()
    model, data = panda.model, panda.data
    state = {"q": Q_READY.copy(), "dq": np.zeros(7)}
    tau = pin.computeGeneralizedGravity(model, data, Q_READY) + 0.5

    def step_pin(n):
        q, dq = state["q"], state["dq"]
        for _ in range(n):
            ddq = pin.aba(model, data, q, dq, tau)
            dq = dq + H * ddq
            q = q + H * dq
        state["q"], state["dq"] = Q_READY.copy(), np.zeros(7)

    py_pin = _time_loop(step_pin, n_py)

    rows = [
        ("C  PandaImpedance doStep (eq. 8)", c_best["panda_eq8"]),
        ("C  PandaImpedance doStep (critical)", c_best["panda_critical"]),
        ("C  Panda doStep (eq. 8), plant 0.125 ms", c_best["panda_eq8_ps125"]),
        ("C  Panda doStep (crit.), plant 0.125 ms", c_best["panda_critical_ps125"]),
        ("C  MotionGenerator doStep", c_best["motion"]),
        ("C  loop MG + Panda (one cycle)", c_best["loop"]),
        ("fmpy PandaImpedance doStep", py_panda),
        ("fmpy MotionGenerator doStep", py_motion),
        ("fmpy loop MG + Panda (one cycle)", py_loop),
        ("Python loop: pin.aba + Euler update", py_pin),
    ]
    print(f"1 ms steps; best of {REPEATS} runs of {args.steps} steps (C) / {n_py} steps (Python)")
    print(f"{'':40s} {'us/step':>9s} {'x pin.aba loop':>15s} {'share of 1 ms':>14s}")
    for label, us in rows:
        print(f"{label:40s} {us:9.3f} {us / py_pin:15.3f} {us / 1000.0:14.2%}")
    ok = c_best["panda_eq8"] < BUDGET_US and c_best["panda_critical"] < BUDGET_US
    print(f"PandaImpedance from C under {BUDGET_US:g} us per 1 ms step (plant_step 1 ms): {'yes' if ok else 'NO'}")
    print(
        f"plant_step 0.125 ms costs {c_best['panda_eq8_ps125'] / c_best['panda_eq8']:.2f}x (eq. 8) and "
        f"{c_best['panda_critical_ps125'] / c_best['panda_critical']:.2f}x (critical) the 1 ms plant step"
    )
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
