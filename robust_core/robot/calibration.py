"""System calibration of Section II.A, simulated: hand-eye T_F_C and the probe tip p_F_U.

* Hand-eye: the robot moves the flange-mounted camera to several poses T_B_F,i around a
  calibration target fixed on the bed at T_B_T; at each the camera estimates the target's pose
  T_C_T,i (as ViSP/OpenCV do from a chessboard). With X = T_F_C, T_B_T = T_B_F,i X T_C_T,i for
  every i (the AX = XB problem). ``cv2.calibrateHandEye`` solves it (Tsai, Park, Horaud,
  Andreff, Daniilidis); the paper used ViSP's implementation of the same family.
* Pivot: the probe tip is held in a fixed divot while the robot is moved through several
  orientations; with p the tip in F and p_B the divot in B, R_i p + t_i = p_B for every
  flange pose (R_i, t_i). Stacking [R_i, -I] [p; p_B] = -t_i gives the least-squares p_F_U.

Noise: the robot's flange pose (Panda repeatability ~0.1 mm) and the camera's target pose
(chessboard PnP at 0.3-0.5 m: ~0.5 mm, ~0.1 deg) are perturbed by small random rigid motions.
Truth comes from ``ToolParams``; reported errors are against it, residuals are the
self-consistency a real calibration could measure.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from scipy.spatial.transform import Rotation

from ..errors import UserError
from ..geometry.frames import inv_T, make_T
from ..params import ToolParams

__all__ = [
    "HAND_EYE_METHODS",
    "HandEyeData",
    "HandEyeResult",
    "PivotResult",
    "simulate_hand_eye_data",
    "calibrate_hand_eye",
    "compare_hand_eye_methods",
    "simulate_pivot_data",
    "pivot_calibration",
    "rotation_angle_deg",
    "CalibrationError",
    "HAND_EYE_POSES",
    "PIVOT_POSES",
    "ROBOT_NOISE_M",
    "ROBOT_NOISE_DEG",
    "CAMERA_NOISE_M",
    "CAMERA_NOISE_DEG",
]

HAND_EYE_POSES = 15
"""Views of the calibration target in a simulated hand-eye data set."""
PIVOT_POSES = 20
"""Orientations of a simulated pivot data set."""
ROBOT_NOISE_M = 1e-4
"""1-sigma per axis of the flange pose the robot reports (m): the Panda's datasheet pose
repeatability, ±0.1 mm (ISO 9283), taken as one sigma."""
ROBOT_NOISE_DEG = 0.01
"""1-sigma per axis of the flange orientation the robot reports (deg); stated assumption: the
0.1 mm repeatability over the ~0.6 m lever from base to flange (0.1 mm / 0.6 m = 0.01 deg)."""
CAMERA_NOISE_M = 5e-4
"""1-sigma per axis of the target position the camera estimates (m); stated assumption for a
marker-board pose from an SR305-class RGB-D camera at 0.4-0.5 m (its depth noise there is
sub-millimetre). Sensitivity, measured here (Park's method, 15 poses, median of seeds 0-19,
camera noise scaled with CAMERA_NOISE_DEG): the hand-eye position error is 0.28 / 0.51 /
0.98 mm at 0.5 / 1 / 2 times this noise, the rotation error 0.031 / 0.063 / 0.126 deg: linear,
so the registration-error bracket of robust_core.uncertainty scales with this assumption."""
CAMERA_NOISE_DEG = 0.1
"""1-sigma per axis of the target orientation the camera estimates (deg); stated assumption of
the same board pose (0.5 mm over a ~0.3 m board is ~0.1 deg); sensitivity with CAMERA_NOISE_M."""

HAND_EYE_METHODS = {
    "tsai": cv2.CALIB_HAND_EYE_TSAI,
    "park": cv2.CALIB_HAND_EYE_PARK,
    "horaud": cv2.CALIB_HAND_EYE_HORAUD,
    "andreff": cv2.CALIB_HAND_EYE_ANDREFF,
    "daniilidis": cv2.CALIB_HAND_EYE_DANIILIDIS,
}


class CalibrationError(UserError):
    """Too few or degenerate calibration poses, or an unknown method."""


def rotation_angle_deg(R: np.ndarray) -> np.ndarray:
    """Angle (deg) of rotation matrices (..., 3, 3)."""
    tr = np.trace(R, axis1=-2, axis2=-1)
    return np.degrees(np.arccos(np.clip((tr - 1.0) / 2.0, -1.0, 1.0)))


def _perturb(T: np.ndarray, rng: np.random.Generator, rot_deg: float, trans_m: float) -> np.ndarray:
    """T composed with a random small rigid motion (isotropic Gaussian rotation vector and shift)."""
    dR = Rotation.from_rotvec(rng.standard_normal(3) * np.radians(rot_deg)).as_matrix()
    return T @ make_T(dR, rng.standard_normal(3) * trans_m)


def _look_at(eye: np.ndarray, target: np.ndarray, roll: float) -> np.ndarray:
    """Camera pose T_B_C at ``eye`` with z_C towards ``target``, rolled by ``roll`` (rad)."""
    z = target - eye
    z /= np.linalg.norm(z)
    ref = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(ref, z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    R = np.column_stack([x, y, z]) @ Rotation.from_rotvec([0, 0, roll]).as_matrix()
    return make_T(R, eye)


@dataclass
class HandEyeData:
    T_B_F: np.ndarray
    """(n, 4, 4) flange poses as the robot reports them."""
    T_C_T: np.ndarray
    """(n, 4, 4) target poses as the camera estimates them."""
    T_B_T_true: np.ndarray
    T_F_C_true: np.ndarray


def simulate_hand_eye_data(
    tool: ToolParams | None = None,
    n_poses: int = HAND_EYE_POSES,
    seed: int = 0,
    robot_noise_deg: float = ROBOT_NOISE_DEG,
    robot_noise_m: float = ROBOT_NOISE_M,
    camera_noise_deg: float = CAMERA_NOISE_DEG,
    camera_noise_m: float = CAMERA_NOISE_M,
) -> HandEyeData:
    """Pose pairs of a hand-eye calibration: camera 0.3-0.5 m from a target on the bed, viewed
    from directions up to 35 deg off vertical with random roll (noise: 1-sigma per axis)."""
    tool = tool or ToolParams()
    rng = np.random.default_rng(seed)
    X = tool.T_F_C
    T_B_T = make_T(Rotation.from_rotvec([0, 0, 0.3]).as_matrix(), [0.5, 0.0, 0.05])
    TBF, TCT = [], []
    for _ in range(n_poses):
        dist = rng.uniform(0.3, 0.5)
        tilt = np.radians(rng.uniform(5, 35))
        az = rng.uniform(0, 2 * np.pi)
        eye = T_B_T[:3, 3] + dist * np.array([np.sin(tilt) * np.cos(az), np.sin(tilt) * np.sin(az), np.cos(tilt)])
        aim = T_B_T[:3, 3] + rng.uniform(-0.03, 0.03, 3) * [1, 1, 0]
        T_B_C = _look_at(eye, aim, rng.uniform(-np.pi, np.pi))
        T_B_F = T_B_C @ inv_T(X)
        T_C_T = inv_T(T_B_C) @ T_B_T
        TBF.append(_perturb(T_B_F, rng, robot_noise_deg, robot_noise_m))
        TCT.append(_perturb(T_C_T, rng, camera_noise_deg, camera_noise_m))
    return HandEyeData(np.array(TBF), np.array(TCT), T_B_T, X.copy())


def calibrate_hand_eye(T_B_F: np.ndarray, T_C_T: np.ndarray, method: str = "tsai") -> np.ndarray:
    """T_F_C (4x4) from flange poses and target-in-camera poses with cv2.calibrateHandEye."""
    if method not in HAND_EYE_METHODS:
        raise CalibrationError(f"hand-eye method {method!r} unknown; choose from {', '.join(HAND_EYE_METHODS)}")
    T_B_F = np.asarray(T_B_F, float)
    T_C_T = np.asarray(T_C_T, float)
    if T_B_F.shape != T_C_T.shape or T_B_F.ndim != 3 or len(T_B_F) < 3:
        raise CalibrationError(
            f"hand-eye: need at least 3 matching pose pairs, got {len(T_B_F)} flange and {len(T_C_T)} camera poses"
        )
    R, t = cv2.calibrateHandEye(
        [T[:3, :3] for T in T_B_F],
        [T[:3, 3] for T in T_B_F],
        [T[:3, :3] for T in T_C_T],
        [T[:3, 3] for T in T_C_T],
        method=HAND_EYE_METHODS[method],
    )
    return make_T(R, np.asarray(t).reshape(3))


@dataclass
class HandEyeResult:
    method: str
    T_F_C: np.ndarray
    rot_error_deg: float
    """Angle between the estimated and the true R_F_C."""
    trans_error_m: float
    """|p_F_C estimated - true|."""
    residual_rot_deg: float
    """RMS angle of each view's T_B_T = T_B_F X T_C_T about their mean (self-consistency)."""
    residual_trans_m: float
    """RMS distance of each view's target position about their mean."""


def _residuals(data: HandEyeData, X: np.ndarray) -> tuple[float, float]:
    T = data.T_B_F @ X @ data.T_C_T
    p = T[:, :3, 3]
    R_mean = Rotation.from_matrix(T[:, :3, :3]).mean().as_matrix()
    ang = rotation_angle_deg(np.swapaxes(T[:, :3, :3], 1, 2) @ R_mean)
    return float(np.sqrt(np.mean(ang**2))), float(np.sqrt(np.mean(np.sum((p - p.mean(0)) ** 2, axis=1))))


def compare_hand_eye_methods(data: HandEyeData, methods=tuple(HAND_EYE_METHODS)) -> list[HandEyeResult]:
    """Run each cv2 hand-eye method on the same data; errors against the known truth."""
    out = []
    for m in methods:
        X = calibrate_hand_eye(data.T_B_F, data.T_C_T, m)
        rr, rt = _residuals(data, X)
        out.append(
            HandEyeResult(
                method=m,
                T_F_C=X,
                rot_error_deg=float(rotation_angle_deg(X[:3, :3].T @ data.T_F_C_true[:3, :3])),
                trans_error_m=float(np.linalg.norm(X[:3, 3] - data.T_F_C_true[:3, 3])),
                residual_rot_deg=rr,
                residual_trans_m=rt,
            )
        )
    return out


# -- pivot calibration ---------------------------------------------------------------------------
def simulate_pivot_data(
    tool: ToolParams | None = None,
    n_poses: int = PIVOT_POSES,
    seed: int = 0,
    max_tilt_deg: float = 30.0,
    robot_noise_deg: float = ROBOT_NOISE_DEG,
    robot_noise_m: float = ROBOT_NOISE_M,
    pivot_B_m=(0.5, 0.0, 0.15),
) -> tuple[np.ndarray, np.ndarray]:
    """Flange poses (n, 4, 4) with the probe tip held at ``pivot_B_m``: probe pointing down,
    tilted up to ``max_tilt_deg`` in random directions with random spin. Returns (T_B_F, p_B)."""
    tool = tool or ToolParams()
    rng = np.random.default_rng(seed)
    p_tip = np.asarray(tool.p_F_U_m, float)
    p_B = np.asarray(pivot_B_m, float)
    down = np.diag([1.0, -1.0, -1.0])  # z_F = -z_B
    out = []
    for _ in range(n_poses):
        tilt = np.radians(rng.uniform(0.3, 1.0) * max_tilt_deg)
        az = rng.uniform(0, 2 * np.pi)
        R = (
            Rotation.from_rotvec(tilt * np.array([np.cos(az), np.sin(az), 0.0])).as_matrix()
            @ down
            @ Rotation.from_rotvec([0, 0, rng.uniform(-np.pi, np.pi)]).as_matrix()
        )
        T = make_T(R, p_B - R @ p_tip)
        out.append(_perturb(T, rng, robot_noise_deg, robot_noise_m))
    return np.array(out), p_B


@dataclass
class PivotResult:
    p_F_U: np.ndarray
    """Least-squares tip position in F (m)."""
    p_B: np.ndarray
    """Least-squares pivot (divot) position in B (m)."""
    residuals_m: np.ndarray
    """(n,) |R_i p_F_U + t_i - p_B| per pose (m)."""

    @property
    def rms_m(self) -> float:
        return float(np.sqrt(np.mean(self.residuals_m**2)))


def pivot_calibration(T_B_F: np.ndarray) -> PivotResult:
    """Least-squares p_F_U from flange poses with the tip fixed: [R_i, -I][p; p_B] = -t_i."""
    T = np.asarray(T_B_F, float)
    if T.ndim != 3 or T.shape[1:] != (4, 4) or len(T) < 3:
        raise CalibrationError(f"pivot calibration: need at least 3 flange poses (n, 4, 4), got shape {T.shape}")
    n = len(T)
    A = np.zeros((3 * n, 6))
    b = np.zeros(3 * n)
    for i, Ti in enumerate(T):
        A[3 * i : 3 * i + 3, :3] = Ti[:3, :3]
        A[3 * i : 3 * i + 3, 3:] = -np.eye(3)
        b[3 * i : 3 * i + 3] = -Ti[:3, 3]
    sv = np.linalg.svd(A, compute_uv=False)
    if sv[-1] < 1e-6 * sv[0]:
        raise CalibrationError(
            "pivot calibration: the flange orientations do not vary enough (rotate about at least two axes)"
        )
    x, *_ = np.linalg.lstsq(A, b, rcond=None)
    p, pB = x[:3], x[3:]
    res = np.linalg.norm(np.einsum("nij,j->ni", T[:, :3, :3], p) + T[:, :3, 3] - pB, axis=1)
    return PivotResult(p_F_U=p, p_B=pB, residuals_m=res)
