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
- observation_branches: the reported-force statistics (``BRANCH_FORCE_KEYS``) the run would have
  given with each combination of the observation-only parameters
  (robust_core.params.OBSERVATION_BRANCH_KEYS) set instead of its own, from Panda ``F_zU_obs``
  (the same noise draw, rounding and offset logic as ``F_meas``; one trajectory serves them all,
  as none of those parameters acts on it), keyed by :func:`observation_branch_slug`
  (``"force_offset_removed=false,friction_link_side=true"``); :func:`metrics_as_branch` gives a
  run's metrics as that branch's run would have them.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from robust_core.errors import UserError
from robust_core.params import OBSERVATION_BRANCH_KEYS, OBSERVATION_BRANCHES, PANDA_REFLEX_FORCE_N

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
    "BRANCH_FORCE_KEYS",
    "observation_branch_slug",
    "metrics_as_branch",
    "branch_normal_forces",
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
    "observation_branches": "the force statistics with each combination of the observation-only parameters "
    "set (Panda.F_zU_obs: the same run's report under that branch), keyed 'name=value,...' (sorted)",
}

BRANCH_FORCE_KEYS = ("n_force_samples", "mean_force_N", "std_force_N", "min_force_N", "max_force_N", "contact_fraction")
"""The metrics of the reported force that ``observation_branches`` holds per branch (what the
validation's pooling reads: robust_core.uncertainty.pool_runs, cosim.validation's
statistics_of_sample). The sample count and the contact fraction follow from the contact, the
same in every branch; they are there so that a branch's entry pools on its own."""


def observation_branch_slug(settings: dict[str, bool]) -> str:
    """``"force_offset_removed=false,friction_link_side=true"``: the key of ``observation_branches``
    of the settings (dotted keys of OBSERVATION_BRANCH_KEYS -> bool), sorted, booleans lowercase."""
    return ",".join(f"{k.split('.', 1)[-1]}={str(bool(v)).lower()}" for k, v in sorted(settings.items()))


def _branch_index(settings: dict[str, Any]) -> int:
    """The element of Panda.F_zU_obs (0-based) reporting ``settings``; UserError naming a key
    that is not an observation branch, one that is missing or a value that is not a bool."""
    for k, v in settings.items():
        if k not in OBSERVATION_BRANCH_KEYS:
            raise UserError(
                f"{k}: not an observation branch (those are {', '.join(OBSERVATION_BRANCH_KEYS)}); it changes "
                "the co-simulation itself, so its value needs a run of its own"
            )
        if not isinstance(v, (bool, np.bool_)):
            raise UserError(f"{k}: an observation branch is true or false, got {v!r}")
    missing = [k for k in OBSERVATION_BRANCH_KEYS if k not in settings]
    if missing:
        raise UserError(
            f"{missing[0]}: missing from the observation branch's settings (all of "
            f"{', '.join(OBSERVATION_BRANCH_KEYS)} are needed)"
        )
    return OBSERVATION_BRANCHES.index({k: bool(settings[k]) for k in OBSERVATION_BRANCH_KEYS})


def branch_normal_forces(data: dict[str, np.ndarray], settings: dict[str, bool]) -> np.ndarray:
    """|F_zU| (N) at every sample as the robot would have reported it with the observation
    branch ``settings`` (dotted keys -> bool, all of OBSERVATION_BRANCH_KEYS) set: Panda.F_zU_obs.
    UserError as :func:`metrics_as_branch`, or when the run did not record Panda.F_zU_obs."""
    i = _branch_index(settings)
    if "Panda.F_zU_obs" not in data:
        raise UserError("Panda.F_zU_obs not recorded: the run's FMUs predate the observation branches (robust build)")
    return np.abs(np.asarray(data["Panda.F_zU_obs"])[:, i])


def metrics_as_branch(metrics: dict[str, Any], settings: dict[str, bool]) -> dict[str, Any]:
    """A run's metrics (scan_metrics, or metrics.json read back) with the reported-force
    statistics (BRANCH_FORCE_KEYS) replaced by those of the observation branch ``settings``
    (dotted keys -> bool, every key of OBSERVATION_BRANCH_KEYS), as a run with those values set
    would give them; ``observation_branch`` says which. Everything else is the run's: the true
    force, the contact and the path are the same in every branch; ``warnings`` stay those of the
    run as set (they read its reported peak). UserError naming a key that is not an observation
    branch or is missing, or when the metrics have no ``observation_branches``."""
    _branch_index(settings)
    branches = metrics.get("observation_branches")
    if not branches:
        raise UserError("metrics without observation_branches: the run predates them (robust build, run again)")
    slug = observation_branch_slug(settings)
    out = dict(metrics)
    out.update(branches[slug])
    out["observation_branch"] = slug
    return out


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


def _observation_branches(F_obs: np.ndarray, in_window: np.ndarray, run: dict[str, Any]) -> dict[str, Any]:
    """slug -> BRANCH_FORCE_KEYS of each observation branch, from the (n, 4) Panda.F_zU_obs, the
    in-contact samples of the scanning window and the run's own contact metrics."""
    out = {}
    for i, settings in enumerate(OBSERVATION_BRANCHES):
        stats = _stats(np.abs(np.asarray(F_obs)[:, i])[in_window], "")
        stats.update({k: run[k] for k in ("n_force_samples", "contact_fraction")})
        out[observation_branch_slug(settings)] = {k: stats[k] for k in BRANCH_FORCE_KEYS}
    return out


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
    if "Panda.F_zU_obs" in data:
        out["observation_branches"] = _observation_branches(data["Panda.F_zU_obs"], touching & window, out)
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
