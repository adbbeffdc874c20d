"""The poses the analysis linearises at: the first path pose of a scan region, and its joint angles.

The path pose is the probe frame U ON the skin (no δz offset), as the planner's contract gives
it. Its joint angles follow the co-simulation's posture rule (``robust_core.robot.posture``): the
start posture q0 of the scan (IK of the approach pose from the ready posture, checked over the
whole reference chain), then IK of the first path pose seeded from q0 — the posture the
co-simulation's robot has at that pose, so analysis and co-simulation linearise and simulate
the same posture. ``analytic_first_pose`` computes the first pose directly from the analytic
phantom with the planner's conventions (z_U = inward normal, y_U along the first row,
x_U = y_U × z_U): an independent check of the planner's pose, not a substitute for it.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from robust_core.errors import UserError
from robust_core.params import SimParams
from robust_core.robot.posture import posture_at, start_posture
from robust_core.scene import phantom as ph
from robust_core.scene import planning
from robust_core.scene.camera import capture_default_cloud

__all__ = ["ScanPose", "scan_path", "analytic_first_pose", "scan_pose"]


@dataclass(frozen=True)
class ScanPose:
    """A linearisation pose: probe pose T_B_U (4x4, m) on the skin, its joint angles q (rad)."""

    region: str
    T_B_U: np.ndarray
    q_rad: np.ndarray
    source: str
    """Where T_B_U comes from: 'planner' (the Fig. 3 planner over the default camera cloud)."""
    q0_rad: np.ndarray | None = None
    """Start posture of the scan (rad) that q_rad was reached from (robust_core.robot.posture)."""


@functools.lru_cache(maxsize=1)
def _default_cloud():
    return capture_default_cloud()


def _region(region: str) -> ph.ScanRegion:
    if region not in ph.SCAN_REGIONS:
        raise UserError(f"scan region {region!r} unknown; known: {', '.join(ph.SCAN_REGIONS)}")
    return ph.SCAN_REGIONS[region]


def analytic_first_pose(region: str) -> np.ndarray:
    """T_B_U at the first limit point of ``region`` from the analytic phantom's height and normal."""
    lim = np.asarray(_region(region).limits_B_m, dtype=float)
    body = ph.default_phantom()
    x, y = lim[0, 0], lim[0, 1]
    p = np.array([x, y, float(body.height(x, y))])
    z = -np.asarray(body.normal(x, y), dtype=float)
    row = lim[1] - lim[0]
    yv = row - (row @ z) * z
    if np.linalg.norm(yv) < 1e-9:
        raise UserError(f"scan region {region!r}: first row is parallel to the surface normal")
    yv /= np.linalg.norm(yv)
    xv = np.cross(yv, z)
    T = np.eye(4)
    T[:3, :3] = np.column_stack([xv, yv, z])
    T[:3, 3] = p
    return T


def scan_path(region: str = "neck", params: SimParams | None = None) -> tuple[np.ndarray, str]:
    """((s, 4, 4) path poses T_B_U of ``region``, 'planner'): the planner's path over the default
    camera cloud, as the co-simulation plans it."""
    params = params or SimParams()
    _region(region)
    points, viewpoint = _default_cloud()
    path = planning.plan_path(
        points,
        np.asarray(ph.SCAN_REGIONS[region].limits_B_m),
        params.planning.g_m,
        viewpoint=viewpoint,
        min_neighbours=params.planning.min_normal_neighbours,
    )
    return np.asarray(path.T, dtype=float), "planner"


@functools.lru_cache(maxsize=16)
def _scan_pose_cached(region: str, params_json: str) -> ScanPose:
    params = SimParams.from_dict(__import__("json").loads(params_json))
    path, source = scan_path(region, params)
    try:
        q0 = start_posture(params, path).q0_rad
        q = posture_at(params, path, 0, q0)
    except UserError as exc:
        raise UserError(f"scan region {region!r}: first pose not reachable by the Panda ({exc})") from None
    return ScanPose(region, path[0].copy(), q, source, q0)


def scan_pose(region: str = "neck", params: SimParams | None = None) -> ScanPose:
    """The first path pose of ``region`` (probe on the skin) and its joint angles by the shared
    posture rule (IK seeded from the scan's start posture, as in the co-simulation)."""
    params = params or SimParams()
    sp = _scan_pose_cached(region, params.to_json())
    return ScanPose(sp.region, sp.T_B_U.copy(), sp.q_rad.copy(), sp.source, sp.q0_rad.copy())
