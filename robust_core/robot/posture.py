"""The one posture rule: the Panda's start posture for a scan, and its posture at a path pose.

The co-simulation starts the Panda and the MotionGenerator's internal model θm at q0 (IK of the
approach pose), and θm then follows the reference by the incremental IK of eq. (5), clamped at
the joint limits. Which IK branch q0 lies on therefore decides whether the whole reference (the
path poses pushed δz into the body) stays reachable. The rule, used by ``cosim`` for the FMUs'
q0 and by ``analysis`` for the posture it linearises at, is:

1. the reference chain: the approach pose (first path pose raised by approach_height along
   -z_U), then every path pose offset δz along z_U, with points every 5 mm between them;
2. q0 = IK of the approach pose from the Panda's ready posture Q_READY, with a nullspace pull
   towards Q_READY while it converges (so the elbow and wrist keep the ready posture's branch);
3. the chain's joint margin: follow the chain from q0 by IK, each pose seeded from the last
   (as θm does), and take the smallest distance (rad) of any joint to its limit;
4. if that margin is below POSTURE_MARGIN_RAD, a fallback: the same IK from a fixed, seeded set
   of postures spread over the joint ranges; the first with the margin is taken, else the one
   with the largest margin. Deterministic.

The posture at a path pose is the IK of that pose seeded from q0 (the minimum-norm step from
the start posture, as θm moves there).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import UserError
from ..geometry.frames import quat_error_vec, quat_from_R
from ..params import SimParams
from .panda import Q_READY, IKError, PandaModel, load_panda

__all__ = [
    "POSTURE_MARGIN_RAD",
    "CHAIN_STEP_M",
    "Posture",
    "reference_chain",
    "joint_margin",
    "chain_margin",
    "ik_near",
    "start_posture",
    "posture_at",
]

POSTURE_MARGIN_RAD = 0.15
"""A start posture is kept if following the whole reference stays this far (rad) from every joint
limit (the MotionGenerator clamps θm at the limits and fails once the reference is 5 mm away)."""

CHAIN_STEP_M = 0.005
"""Spacing (m) of the interpolated reference points between chain poses."""


@dataclass(frozen=True)
class Posture:
    """A start posture and how it was found."""

    q0_rad: np.ndarray
    """(7,) joint angles at the approach pose (rad)."""
    margin_rad: float
    """Smallest joint-limit margin over the reference chain (rad; -1 if the chain breaks)."""
    source: str
    """'ready' (IK from Q_READY) or 'search seed k' (fallback seed k)."""


def reference_chain(
    path_T: np.ndarray, delta_z_m: float, approach_height_m: float, step_m: float = CHAIN_STEP_M
) -> list[np.ndarray]:
    """Probe poses T_B_U the MotionGenerator's reference passes through: the approach pose, then
    every path pose offset by δz along z_U, with points every ``step_m`` between them (positions
    interpolated, orientation that of the pose ahead)."""
    path_T = np.asarray(path_T, dtype=float).reshape(-1, 4, 4)
    approach = path_T[0].copy()
    approach[:3, 3] -= approach_height_m * approach[:3, 2]
    refs = [approach]
    for T in path_T:
        Tr = T.copy()
        Tr[:3, 3] += delta_z_m * Tr[:3, 2]
        prev = refs[-1]
        n = int(np.ceil(np.linalg.norm(Tr[:3, 3] - prev[:3, 3]) / step_m))
        for s in np.linspace(0.0, 1.0, n + 1)[1:]:
            Ti = Tr.copy()
            Ti[:3, 3] = (1 - s) * prev[:3, 3] + s * Tr[:3, 3]
            refs.append(Ti)
    return refs


def joint_margin(robot: PandaModel, q: np.ndarray) -> np.ndarray:
    """(7,) distance (rad) of each joint of q to its nearer limit (negative outside)."""
    lo, hi = robot.model.lowerPositionLimit, robot.model.upperPositionLimit
    q = np.asarray(q, dtype=float)
    return np.minimum(q - lo, hi - q)


def chain_margin(
    robot: PandaModel, q0: np.ndarray, refs: list[np.ndarray], *, per_joint: bool = False
) -> float | np.ndarray:
    """Smallest joint-limit margin (rad) while following ``refs[1:]`` from q0 by IK, each pose
    seeded from the last; -1 if a pose cannot be reached. per_joint: the (7,) minimum per joint
    instead (all -1 if the chain breaks)."""
    q, worst = np.asarray(q0, dtype=float), joint_margin(robot, q0)
    for T in refs[1:]:
        try:
            q = robot.ik(T, q, tol_m=1e-5, tol_rad=1e-4, max_iter=200)
        except IKError:
            return np.full(robot.nq, -1.0) if per_joint else -1.0
        worst = np.minimum(worst, joint_margin(robot, q))
    return worst if per_joint else float(np.min(worst))


def ik_near(
    robot: PandaModel,
    T_B_U: np.ndarray,
    q_rest: np.ndarray,
    *,
    gain: float = 0.2,
    damping: float = 1e-4,
    max_iter: int = 2000,
) -> np.ndarray:
    """IK of T_B_U from q_rest with a nullspace pull (gain per iteration) towards q_rest, then
    polished by PandaModel.ik. Raises IKError if the pose is not reached."""
    q_rest = np.asarray(q_rest, dtype=float)
    q = q_rest.copy()
    lo, hi = robot.model.lowerPositionLimit, robot.model.upperPositionLimit
    p_t, quat_t = T_B_U[:3, 3], quat_from_R(T_B_U[:3, :3])
    eye = np.eye(robot.nq)
    # The iteration is deterministic, and once it has settled it cycles through the same states
    # (last-bit round-off; on the moving-chest path the state at step 980 is that of step 341):
    # at the first repeat the state after max_iter steps is known, so the rest is not computed.
    seen: dict[bytes, int] = {}
    history: list[np.ndarray] = []
    for k in range(max_iter):
        s = seen.setdefault(q.tobytes(), k)
        if s != k:
            q = history[s + (max_iter - s) % (k - s)]
            break
        history.append(q)
        T = robot.fk(q, "probe")
        R = T[:3, :3]
        e = np.concatenate([R.T @ (p_t - T[:3, 3]), 2.0 * quat_error_vec(quat_t, quat_from_R(R))])
        if np.linalg.norm(e) < 1e-7:
            break
        J = robot.jacobian_probe_local(q)
        J_pinv = J.T @ np.linalg.inv(J @ J.T + damping * np.eye(6))
        q = np.clip(q + J_pinv @ e + (eye - J_pinv @ J) @ (gain * (q_rest - q)), lo, hi)
    return robot.ik(T_B_U, q)


def _params_key(params: SimParams) -> tuple:
    return (params.motion.delta_z_m, params.motion.approach_height_m, params.tool)


def start_posture(params: SimParams, path_T: np.ndarray, n_seeds: int = 40) -> Posture:
    """The start posture q0 of a scan over ``path_T`` (s, 4, 4) (probe poses on the skin), by the
    rule of the module docstring. Raises UserError if the approach pose is unreachable."""
    path_T = np.asarray(path_T, dtype=float).reshape(-1, 4, 4)
    key = (path_T.tobytes(),) + _params_key(params) + (n_seeds,)
    if key in _CACHE:
        return _copy(_CACHE[key])
    robot = load_panda(params.tool)
    refs = reference_chain(path_T, params.motion.delta_z_m, params.motion.approach_height_m)
    lo, hi = robot.model.lowerPositionLimit, robot.model.upperPositionLimit
    best, last_error = None, None
    try:
        q0 = ik_near(robot, refs[0], Q_READY)
        best = Posture(q0, chain_margin(robot, q0, refs), "ready")
    except IKError as exc:
        last_error = exc
    if best is None or best.margin_rad < POSTURE_MARGIN_RAD:
        rng = np.random.default_rng(0)
        for k in range(n_seeds):
            seed = lo + (hi - lo) * rng.random(robot.nq)
            try:
                q0 = robot.ik(refs[0], seed)
            except IKError as exc:
                last_error = exc
                continue
            m = chain_margin(robot, q0, refs)
            if best is None or m > best.margin_rad:
                best = Posture(q0, m, f"search seed {k}")
            if best.margin_rad >= POSTURE_MARGIN_RAD:
                break
    if best is None:
        raise UserError(
            f"start pose above the first path point {np.round(refs[0][:3, 3], 4).tolist()} m "
            f"is unreachable: {last_error}"
        )
    _CACHE[key] = best
    return _copy(best)


def posture_at(params: SimParams, path_T: np.ndarray, index: int = 0, q0: np.ndarray | None = None) -> np.ndarray:
    """Joint angles (rad) with the probe ON path pose ``index`` (no δz), by IK seeded from the
    start posture q0 (default: :func:`start_posture` of the path): the posture the co-simulation
    has there. Raises UserError if the pose is unreachable."""
    path_T = np.asarray(path_T, dtype=float).reshape(-1, 4, 4)
    if q0 is None:
        q0 = start_posture(params, path_T).q0_rad
    try:
        return load_panda(params.tool).ik(path_T[index], q0)
    except IKError as exc:
        raise UserError(
            f"path pose {index} at {np.round(path_T[index][:3, 3], 4).tolist()} m is not "
            f"reachable from the start posture: {exc}"
        ) from None


def _copy(p: Posture) -> Posture:
    return Posture(p.q0_rad.copy(), p.margin_rad, p.source)


_CACHE: dict[tuple, Posture] = {}
"""Start postures found in this process (the chain check costs about a second; studies repeat paths)."""
