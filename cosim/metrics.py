"""Scan metrics from the 20 Hz samples of a run (the paper's Figs. 8-9 numbers).

Definitions (documented here once; metrics.json carries them):

- normal force |F_zU|: the z_U component of the wrench the robot reports (Panda ``F_meas``, in
  U), as the paper's Fig. 8-9 forces from the built-in torque sensors: with
  ``robot.force_estimate = 'torque-sensors'`` the Panda's estimate pinv(Jᵀ)(τ_model - τ_J) with
  the sensors' noise, bias and resolution, the joint friction the model lacks and the robot's
  tool-model error, quantised to the force resolution; absolute value as the paper's |Fz|.
  ``true_*`` statistics use the contact FMU's wrench rotated into U instead (the ground truth:
  no quantisation, no estimation).
- scanning window: the paper logs the forces "during ultrasound scanning", i.e. while the path
  is executed; the window starts at the first sample at which the MotionGenerator has moved on
  from the first pose (``index`` >= 1: the probe has approached, pressed in by δz and reached
  pose 0) and ends with the run. A one-pose path (the flat press) has no such sample; its
  window starts at the first touch.
- in contact: a 20 Hz sample at which any part of the probe face touches the skin
  (Contact ``contact_fraction`` > 0). The force statistics (mean, std, min, max) are over the
  in-contact samples of the scanning window: the forces exerted on the surface while scanning.
- contact_fraction: share of the samples of the scanning window that are in contact;
  ``mean_face_contact_fraction``: mean share of the face touching over the window.
- tracking error: distance from the probe origin to the path polyline (segments between the
  planned poses) measured in the tangent plane of the nearest segment's pose, i.e. with the
  component along that pose's z_U removed (the δz offset and the body's motion act along the
  normal by design). ``max_tracking_error_mm`` is the largest over the scanning window.
- path_completed: the MotionGenerator reported ``done`` by the end of the run.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from robust_core.params import PANDA_REFLEX_FORCE_N

from .recorder import force_in_U, probe_poses

__all__ = [
    "classified_warnings",
    "WARNING_KINDS",
    "scan_metrics",
    "scan_window_start",
    "scan_force_samples",
    "normal_forces",
    "tangent_tracking_error",
    "flat_press_metrics",
    "expected_flat_force",
    "DEFINITIONS",
]

DEFINITIONS = {
    "force": "|F_zU| of the robot-reported wrench (Panda.F_meas[3], in U; its joint-torque-sensor estimate) "
    "at 20 Hz, over in-contact samples",
    "true_force": "true_*: |F_zU| of the contact's wrench on the probe, rotated into U (ground truth)",
    "scanning_window": "from the first sample with Motion.index >= 1 (pose 0 reached after the press-in) "
    "to the end; one-pose paths: from the first touch",
    "in_contact": "a sample where Contact.contact_fraction > 0 (any part of the probe face touches)",
    "contact_fraction": "share of the scanning window's samples that are in contact",
    "tracking_error": "distance to the path polyline in the tangent plane of the nearest segment's pose, "
    "over the scanning window",
}


def tangent_tracking_error(p: np.ndarray, path_T: np.ndarray) -> np.ndarray:
    """(n,) tangent-plane distance (m) of positions p (n, 3) to the polyline through the path
    poses path_T (s, 4, 4); the normal of a segment is z_U of its start pose."""
    P = path_T[:, :3, 3]
    if len(P) == 1:
        d = p - P[0]
        n = path_T[0, :3, 2]
        return np.linalg.norm(d - np.outer(d @ n, n), axis=1)
    best = np.full(len(p), np.inf)
    for i in range(len(P) - 1):
        a, b = P[i], P[i + 1]
        ab = b - a
        L2 = float(ab @ ab)
        s = np.clip(((p - a) @ ab) / L2, 0.0, 1.0) if L2 > 0 else np.zeros(len(p))
        d = p - (a + np.outer(s, ab))
        n = path_T[i, :3, 2]
        dt = np.linalg.norm(d - np.outer(d @ n, n), axis=1)
        full = np.linalg.norm(d, axis=1)
        # nearest segment by full distance; its error measured in its tangent plane
        closer = full < best
        best = np.where(closer, full, best)
        if i == 0:
            err = dt.copy()
        else:
            err = np.where(closer, dt, err)
    return err


def scan_window_start(index: np.ndarray, touching: np.ndarray, n_poses: int) -> int:
    """First sample of the scanning window (see the module docstring); len(index) if none."""
    if n_poses > 1:
        moved = np.asarray(index) >= 1
        return int(np.argmax(moved)) if moved.any() else len(index)
    return int(np.argmax(touching)) if np.any(touching) else len(index)


def _touching_and_window(data: dict[str, np.ndarray], n_poses: int) -> tuple[np.ndarray, np.ndarray, int]:
    """(contact_fraction, in-contact mask, first sample of the scanning window) of a run."""
    frac = np.asarray(data["Contact.contact_fraction"], dtype=float)
    touching = frac > 0
    idx = np.asarray(data.get("Motion.index", np.zeros(len(frac), dtype=int)))
    return frac, touching, scan_window_start(idx, touching, n_poses)


def scan_force_samples(data: dict[str, np.ndarray], n_poses: int, true: bool = False) -> np.ndarray:
    """The robot-reported (``true``: the true contact) |F_zU| of the in-contact samples of the
    scanning window (N)."""
    meas, true_f = normal_forces(data)
    _, touching, first = _touching_and_window(data, n_poses)
    return (true_f if true else meas)[first:][touching[first:]]


def _stats(x: np.ndarray, prefix: str) -> dict[str, float]:
    if x.size == 0:
        nan = float("nan")
        return {
            f"{prefix}mean_force_N": nan,
            f"{prefix}std_force_N": nan,
            f"{prefix}min_force_N": nan,
            f"{prefix}max_force_N": nan,
        }
    return {
        f"{prefix}mean_force_N": float(np.mean(x)),
        f"{prefix}std_force_N": float(np.std(x)),
        f"{prefix}min_force_N": float(np.min(x)),
        f"{prefix}max_force_N": float(np.max(x)),
    }


def normal_forces(data: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """(|F_zU| reported by the robot, |F_zU| true from the contact) at every sample (N)."""
    T = probe_poses(data["Panda.p"], data["Panda.quat"])
    true = np.abs(force_in_U(T, data["Contact.F"])[:, 2])
    meas = np.abs(data["Panda.F_meas"][:, 2]) if "Panda.F_meas" in data else true
    return meas, true


def scan_metrics(
    t: np.ndarray, data: dict[str, np.ndarray], path_T: np.ndarray, wall_time_s: float, sim_time_s: float
) -> dict[str, Any]:
    """The metrics of metrics.json (see the module docstring) from 20 Hz samples."""
    meas, true = normal_forces(data)
    frac, touching, first = _touching_and_window(data, len(path_T))
    idx = np.asarray(data.get("Motion.index", np.zeros(len(t), dtype=int)))
    after = slice(first, None)
    window = np.zeros(len(t), dtype=bool)
    window[after] = True
    out: dict[str, Any] = {}
    out.update(_stats(meas[touching & window], ""))
    out.update(_stats(true[touching & window], "true_"))
    n_after = max(len(t) - first, 0)
    out["contact_fraction"] = float(touching[after].mean()) if n_after else 0.0
    out["contact_loss"] = 1.0 - out["contact_fraction"]
    out["mean_face_contact_fraction"] = float(frac[after].mean()) if n_after else 0.0
    out["first_contact_s"] = float(t[int(np.argmax(touching))]) if touching.any() else None
    out["scan_start_s"] = float(t[first]) if first < len(t) else None
    out["n_force_samples"] = int((touching & window).sum())
    done = np.asarray(data.get("Motion.done", np.zeros(len(t), dtype=bool)), dtype=bool)
    out["path_completed"] = bool(done[-1]) if len(done) else False
    out["path_poses"] = int(len(path_T))
    out["path_poses_reached"] = int(idx.max()) + 1 if len(idx) else 0
    err = tangent_tracking_error(data["Panda.p"][after], path_T) if n_after else np.zeros(0)
    out["max_tracking_error_mm"] = float(err.max() * 1e3) if err.size else float("nan")
    out["mean_tracking_error_mm"] = float(err.mean() * 1e3) if err.size else float("nan")
    out["sim_time_s"] = float(sim_time_s)
    out["wall_time_s"] = float(wall_time_s)
    out["real_time_factor"] = float(sim_time_s / wall_time_s) if wall_time_s > 0 else float("inf")
    out["definitions"] = DEFINITIONS
    return out


WARNING_KINDS = {
    "reflex": "the normal force exceeded safety.max_force_N and the Panda's collision reflex threshold "
    "(params.PANDA_REFLEX_FORCE_N): the real robot would have stopped the scan",
    "force-limit": "the normal force exceeded safety.max_force_N, a limit set below the Panda's reflex threshold",
    "contact-loss": "the probe never touched the surface during the scanning window",
    "path-incomplete": "a scenario that ends when its path is done ended before the last pose",
}
"""The machine-readable kind of each warning sentence (metrics.json ``warning_kinds``, one per
entry of ``warnings``, same order); tools count these, people read the sentences."""


def classified_warnings(m: dict[str, Any], max_force_N: float, *, path_must_complete: bool) -> list[tuple[str, str]]:
    """(kind, sentence) per problem of the run (empty when all is well), kinds of WARNING_KINDS:
    a normal force above ``max_force_N`` (params.SafetyParams), ``reflex`` if it is above the
    Panda's reflex threshold too, else ``force-limit``; no contact in the scanning window; a path
    not completed by the end of the run (``path_must_complete``: scenarios that end when the path
    is done; a fixed-duration run that ends first is not a problem of the run)."""
    out = []
    peaks = [v for v in (m.get("max_force_N"), m.get("true_max_force_N")) if v is not None and np.isfinite(v)]
    if peaks and max(peaks) > max_force_N:
        peak = max(peaks)
        if peak > PANDA_REFLEX_FORCE_N:
            out.append(
                (
                    "reflex",
                    f"force above the limit: the normal force reached {peak:.1f} N, above "
                    f"safety.max_force_N = {max_force_N:g} N (the Panda's collision reflex would "
                    "stop the scan)",
                )
            )
        else:
            out.append(
                (
                    "force-limit",
                    f"force above the limit: the normal force reached {peak:.1f} N, above "
                    f"safety.max_force_N = {max_force_N:g} N (below the Panda's "
                    f"{PANDA_REFLEX_FORCE_N:g} N collision reflex)",
                )
            )
    if m.get("n_force_samples", 0) == 0:
        out.append(("contact-loss", "no contact: the probe never touched the surface during the scanning window"))
    if path_must_complete and not m.get("path_completed", False):
        out.append(
            (
                "path-incomplete",
                f"path not completed: {m.get('path_poses_reached', 0)} of "
                f"{m.get('path_poses', 0)} poses reached when the run ended at "
                f"{m.get('sim_time_s', 0.0):.1f} s",
            )
        )
    return out


def expected_flat_force(Kz: float, k_t: float, delta_z: float, e: float) -> float:
    """Steady normal force of the impedance spring Kz in series with the tissue k_t (N):
    F = Kz k_t (δz - e)/(Kz + k_t) (eq. 9 with tissue compliance; e = registration error)."""
    return Kz * k_t * (delta_z - e) / (Kz + k_t)


def flat_press_metrics(
    t: np.ndarray, data: dict[str, np.ndarray], Kz: float, k_t: float, delta_z: float, e: float, window_s: float = 0.5
) -> dict[str, Any]:
    """Steady force (mean true |F_zU| over the last ``window_s``) against the closed form."""
    _, true = normal_forces(data)
    last = t >= t[-1] - window_s
    steady = float(np.mean(true[last]))
    expected = expected_flat_force(Kz, k_t, delta_z, e)
    return {
        "steady_force_N": steady,
        "steady_force_std_N": float(np.std(true[last])),
        "expected_force_N": expected,
        "force_error_pct": 100.0 * (steady - expected) / expected if expected != 0 else None,
        "Kz_N_per_m": Kz,
        "tissue_stiffness_N_per_m": k_t,
        "delta_z_m": delta_z,
        "registration_error_m": e,
    }
