"""The PandaImpedance FMU alone in free space (fmpy): stability, smallest stable armature, step.

What the analysis is compared with (``verify.equivalence``, tests/test_equivalence.py); nothing
here knows the analysis, so it sits in cosim and the comparison one layer above both.

- :func:`fmu_is_stable`: the FMU, alone in free space at a pose, nudged, is stable (its fast
  motion decays), by a short run.
- :func:`fmu_min_stable_armature`: the smallest reflected rotor inertia (same on every joint)
  for which it is stable, by bisection on short runs.
- :func:`fmu_step_response`: a δ step of the reference along z_U in free space.
"""

from __future__ import annotations

import math
import shutil
import tempfile
from pathlib import Path

import numpy as np

from robust_core.params import SimParams

from .system import component_parameters

__all__ = ["PandaAlone", "fmu_is_stable", "fmu_min_stable_armature", "fmu_step_response"]


class PandaAlone:
    """One PandaImpedance instance (fmpy) with the Panda parameters ``cosim.system`` gives the
    system for ``params`` and start posture ``q0``; free space (F_ext = 0) unless set."""

    def __init__(self, fmu: str | Path, params: SimParams, q0, h: float | None = None) -> None:
        from fmpy import extract, read_model_description
        from fmpy.fmi2 import FMU2Slave

        self.h = float(h or params.impedance.control_period_s)
        md = read_model_description(str(fmu))
        self._vars = {v.name: v for v in md.modelVariables}
        self._dir = extract(str(fmu), unzipdir=tempfile.mkdtemp(prefix="robust-panda-"))
        self.fmu = FMU2Slave(
            guid=md.guid,
            unzipDirectory=self._dir,
            modelIdentifier=md.coSimulation.modelIdentifier,
            instanceName="Panda",
        )
        self.fmu.instantiate()
        self.fmu.setupExperiment(startTime=0.0)
        for name, value in component_parameters(params, np.asarray(q0, float))["Panda"].items():
            var = self._vars[name]
            if var.type == "Integer":
                self.fmu.setInteger([var.valueReference], [int(value)])
            elif var.type == "Boolean":
                self.fmu.setBoolean([var.valueReference], [bool(value)])
            elif var.type == "String":
                self.fmu.setString([var.valueReference], [str(value)])
            else:
                self.fmu.setReal([var.valueReference], [float(value)])
        self.fmu.enterInitializationMode()
        self.fmu.exitInitializationMode()
        self.t = 0.0

    def _vrs(self, base: str, n: int) -> list[int]:
        return [self._vars[f"{base}[{i}]"].valueReference for i in range(1, n + 1)]

    def get(self, base: str, n: int) -> np.ndarray:
        return np.array(self.fmu.getReal(self._vrs(base, n)))

    def set(self, base: str, values) -> None:
        self.fmu.setReal(self._vrs(base, len(values)), [float(v) for v in values])

    def step(self) -> None:
        self.fmu.doStep(self.t, self.h)
        self.t += self.h

    def free(self) -> None:
        try:
            self.fmu.terminate()
            self.fmu.freeInstance()
        finally:
            shutil.rmtree(self._dir, ignore_errors=True)


def _rot_z(quat: np.ndarray, angle: float) -> np.ndarray:
    """quat ⊗ (rotation by ``angle`` about the body z axis), (w, x, y, z)."""
    from robust_core.geometry.frames import quat_mul

    return quat_mul(quat, np.array([math.cos(angle / 2), 0.0, 0.0, math.sin(angle / 2)]))


def fmu_is_stable(fmu, params: SimParams, q0, duration_s: float = 1.0) -> bool:
    """The FMU alone in free space at ``q0``, its reference moved 1 mm along z_U and turned
    0.01 rad about z_U: stable iff the fast part of the motion (second differences of q per tick,
    where the sampled loop's instability lives, near Nyquist) has decayed 100-fold from the first
    to the last fifth of the run, and the state stayed finite. (An unstable loop does not
    diverge here: the torque-rate limit bounds it to a limit cycle, which keeps its size.)"""
    from fmpy.fmi1 import FMICallException

    r = PandaAlone(fmu, params, q0)
    try:
        p, quat = r.get("p", 3), r.get("quat", 4)
        from robust_core.geometry.frames import R_from_quat

        r.set("p_ref", p + 1e-3 * R_from_quat(quat)[:, 2])
        r.set("q_ref", _rot_z(quat, 0.01))
        n = int(round(duration_s / r.h))
        q = np.empty((n, 7))
        for k in range(n):
            r.step()
            q[k] = r.get("q", 7)
    except FMICallException:
        return False
    finally:
        r.free()
    if not np.all(np.isfinite(q)):
        return False
    d2 = np.abs(np.diff(q, 2, axis=0)).max(axis=1)
    fifth = len(d2) // 5
    early, late = d2[:fifth].max(), d2[-fifth:].max()
    return bool(late < 0.01 * early)


def fmu_min_stable_armature(
    fmu, params: SimParams, q0, lo: float = 0.0, hi: float = 0.1, tol: float = 5e-4, duration_s: float = 1.0
) -> float:
    """Smallest armature (kg m², the same on all joints) that keeps the FMU stable (bisection)."""

    def stable(a: float) -> bool:
        return fmu_is_stable(fmu, params.with_values({"impedance.joint_armature_kg_m2": (a,) * 7}), q0, duration_s)

    if stable(lo):
        return lo
    if not stable(hi):
        return math.inf
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if stable(mid) else (mid, hi)
    return hi


def fmu_step_response(
    fmu, params: SimParams, q0, amplitude_m: float = 0.005, duration_s: float = 2.5
) -> tuple[np.ndarray, np.ndarray]:
    """(t (s), displacement along the start pose's z_U / amplitude) after the reference jumps
    ``amplitude_m`` along z_U, free space."""
    from robust_core.geometry.frames import R_from_quat

    r = PandaAlone(fmu, params, q0)
    try:
        p0, quat0 = r.get("p", 3), r.get("quat", 4)
        z_axis = R_from_quat(quat0)[:, 2]
        r.set("p_ref", p0 + amplitude_m * z_axis)
        r.set("q_ref", quat0)
        n = int(round(duration_s / r.h))
        z = np.empty(n)
        for k in range(n):
            r.step()
            z[k] = z_axis @ (r.get("p", 3) - p0) / amplitude_m
    finally:
        r.free()
    return r.h * np.arange(1, n + 1), z
