"""Frames and transforms: SE(3), unit quaternions, eqs. (1)-(2) of the paper.

Naming: ``T_A_B`` is the pose of frame B expressed in frame A (the paper's T^B_A), a 4x4
homogeneous matrix that maps coordinates in B to coordinates in A: ``p_A = T_A_B @ p_B``.
Subscripts chain: ``T_A_C = T_A_B @ T_B_C``. Frames (Fig. 2): B robot base, F flange,
C camera, U probe, I image.

Quaternions are unit quaternions in the order (w, x, y, z), w >= 0 after normalisation.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import UserError

__all__ = [
    "FrameError",
    "make_T",
    "inv_T",
    "check_rigid",
    "quat_from_R",
    "R_from_quat",
    "quat_normalize",
    "quat_mul",
    "quat_error_vec",
    "transform_points",
    "camera_to_base",
    "pixel_to_base",
]


class FrameError(UserError):
    """A matrix is not a rigid transform, or a quaternion is not a rotation."""


def make_T(R: np.ndarray | None = None, p: np.ndarray | None = None) -> np.ndarray:
    """4x4 homogeneous transform from a rotation matrix R (3x3) and a position p (3,)."""
    T = np.eye(4)
    if R is not None:
        T[:3, :3] = np.asarray(R, dtype=float)
    if p is not None:
        T[:3, 3] = np.asarray(p, dtype=float).reshape(3)
    return T


def inv_T(T: np.ndarray) -> np.ndarray:
    """Inverse of a rigid transform (or a stack (..., 4, 4) of them), without a general inverse."""
    T = np.asarray(T, dtype=float)
    R = T[..., :3, :3]
    p = T[..., :3, 3]
    Ti = np.zeros_like(T)
    Rt = np.swapaxes(R, -1, -2)
    Ti[..., :3, :3] = Rt
    Ti[..., :3, 3] = -np.einsum("...ij,...j->...i", Rt, p)
    Ti[..., 3, 3] = 1.0
    return Ti


def check_rigid(T: np.ndarray, name: str = "transform", tol: float = 1e-6) -> np.ndarray:
    """Return T as float array if it is a rigid transform (or a stack of them); else FrameError.

    Checks shape (..., 4, 4), finiteness, bottom row (0, 0, 0, 1), R^T R = I and det R = +1.
    """
    T = np.asarray(T, dtype=float)
    if T.shape[-2:] != (4, 4):
        raise FrameError(f"{name}: expected shape (..., 4, 4), got {T.shape}")
    if not np.all(np.isfinite(T)):
        raise FrameError(f"{name}: contains NaN or infinity")
    bottom = T[..., 3, :]
    if not np.allclose(bottom, [0.0, 0.0, 0.0, 1.0], atol=tol):
        raise FrameError(f"{name}: bottom row is not (0, 0, 0, 1)")
    R = T[..., :3, :3]
    ortho = np.abs(np.swapaxes(R, -1, -2) @ R - np.eye(3)).max(initial=0.0)
    if ortho > tol:
        raise FrameError(f"{name}: rotation part is not orthonormal (max |R^T R - I| = {ortho:.2e})")
    if np.any(np.linalg.det(R) < 0):
        raise FrameError(f"{name}: rotation part is a reflection (det R = -1)")
    return T


# Single-quaternion fast paths. The IK loops (robot.panda.ik, robot.posture.ik_near) call these
# functions on one pose thousands of times per run, where numpy's per-call overhead is most of
# the cost. The scalar code makes the same floating-point operations in the same order as the
# array code (numpy's short reductions add left to right, ((a0 + a1) + a2) + a3), so both give
# the same bits (tests/test_frames.py checks it against the batch path).


def _normalize4(w: float, x: float, y: float, z: float) -> np.ndarray:
    n = math.sqrt(((w * w + x * x) + y * y) + z * z)
    if not (math.isfinite(w) and math.isfinite(x) and math.isfinite(y) and math.isfinite(z)) or n < 1e-12:
        raise FrameError("quaternion is zero or not finite")
    w, x, y, z = w / n, x / n, y / n, z / n
    return np.array([-w, -x, -y, -z] if w < 0 else [w, x, y, z])


def _quat_from_R1(R: np.ndarray) -> np.ndarray:
    (m00, m01, m02), (m10, m11, m12), (m20, m21, m22) = R.tolist()
    tr = (m00 + m11) + m22
    c = max(range(4), key=(tr, m00, m11, m22).__getitem__)  # the first maximum, as np.argmax
    if c == 0:
        s = 2.0 * math.sqrt(1.0 + tr)
        q = (0.25 * s, (m21 - m12) / s, (m02 - m20) / s, (m10 - m01) / s)
    elif c == 1:
        s = 2.0 * math.sqrt(1.0 + m00 - m11 - m22)
        q = ((m21 - m12) / s, 0.25 * s, (m01 + m10) / s, (m02 + m20) / s)
    elif c == 2:
        s = 2.0 * math.sqrt(1.0 + m11 - m00 - m22)
        q = ((m02 - m20) / s, (m01 + m10) / s, 0.25 * s, (m12 + m21) / s)
    else:
        s = 2.0 * math.sqrt(1.0 + m22 - m00 - m11)
        q = ((m10 - m01) / s, (m02 + m20) / s, (m12 + m21) / s, 0.25 * s)
    return _normalize4(*q)


def _quat_mul1(a, b) -> np.ndarray:
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return np.array(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ]
    )


def quat_normalize(q: np.ndarray) -> np.ndarray:
    """Unit quaternion(s) (w, x, y, z) with w >= 0; FrameError for a zero or non-finite one."""
    q = np.asarray(q, dtype=float)
    if q.shape == (4,):
        return _normalize4(*q.tolist())
    n = np.linalg.norm(q, axis=-1, keepdims=True)
    if not np.all(np.isfinite(q)) or np.any(n < 1e-12):
        raise FrameError("quaternion is zero or not finite")
    q = q / n
    return np.where(q[..., :1] < 0, -q, q)


def quat_from_R(R: np.ndarray) -> np.ndarray:
    """Unit quaternion (w, x, y, z), w >= 0, of rotation matrices R (..., 3, 3) (Shepperd's method)."""
    R = np.asarray(R, dtype=float)
    if R.shape == (3, 3):
        return _quat_from_R1(R)
    batch = R.shape[:-2]
    R = R.reshape(-1, 3, 3)
    q = np.empty((R.shape[0], 4))
    tr = np.trace(R, axis1=1, axis2=2)
    diag = np.stack([R[:, 0, 0], R[:, 1, 1], R[:, 2, 2]], axis=1)
    choice = np.argmax(np.column_stack([tr, diag]), axis=1)
    for k in range(R.shape[0]):
        m = R[k]
        c = choice[k]
        if c == 0:
            s = 2.0 * np.sqrt(1.0 + tr[k])
            q[k] = [0.25 * s, (m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s]
        elif c == 1:
            s = 2.0 * np.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2])
            q[k] = [(m[2, 1] - m[1, 2]) / s, 0.25 * s, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s]
        elif c == 2:
            s = 2.0 * np.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2])
            q[k] = [(m[0, 2] - m[2, 0]) / s, (m[0, 1] + m[1, 0]) / s, 0.25 * s, (m[1, 2] + m[2, 1]) / s]
        else:
            s = 2.0 * np.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1])
            q[k] = [(m[1, 0] - m[0, 1]) / s, (m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, 0.25 * s]
    return quat_normalize(q).reshape(batch + (4,))


def R_from_quat(q: np.ndarray) -> np.ndarray:
    """Rotation matrices (..., 3, 3) of quaternions (..., 4) in (w, x, y, z) order."""
    w, x, y, z = np.moveaxis(quat_normalize(q), -1, 0)
    R = np.empty(w.shape + (3, 3))
    R[..., 0, 0] = 1 - 2 * (y * y + z * z)
    R[..., 0, 1] = 2 * (x * y - w * z)
    R[..., 0, 2] = 2 * (x * z + w * y)
    R[..., 1, 0] = 2 * (x * y + w * z)
    R[..., 1, 1] = 1 - 2 * (x * x + z * z)
    R[..., 1, 2] = 2 * (y * z - w * x)
    R[..., 2, 0] = 2 * (x * z - w * y)
    R[..., 2, 1] = 2 * (y * z + w * x)
    R[..., 2, 2] = 1 - 2 * (x * x + y * y)
    return R


def quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product a ⊗ b of quaternions in (w, x, y, z) order (R(a ⊗ b) = R(a) R(b))."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    if a.shape == b.shape == (4,):
        return _quat_mul1(a.tolist(), b.tolist())
    aw, ax, ay, az = np.moveaxis(a, -1, 0)
    bw, bx, by, bz = np.moveaxis(b, -1, 0)
    return np.stack(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ],
        axis=-1,
    )


def quat_error_vec(q_ref: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Orientation error of eq. (6) expressed in the current frame: the vector part of
    q^-1 ⊗ q_ref, sign-fixed to the short way round (the franka_ros convention, negated so
    that the error points from the current towards the reference orientation)."""
    q = quat_normalize(q)
    q_ref = quat_normalize(q_ref)
    if q.shape == q_ref.shape == (4,):
        w, x, y, z = q.tolist()
        r = q_ref.tolist()
        if w * r[0] + x * r[1] + y * r[2] + z * r[3] < 0:
            r = [-v for v in r]
        return _quat_mul1((w, -x, -y, -z), r)[1:]
    if np.ndim(q) == 1 and float(np.dot(q, q_ref)) < 0:
        q_ref = -q_ref
    elif np.ndim(q) > 1:
        flip = np.sum(q * q_ref, axis=-1) < 0
        q_ref = np.where(flip[..., None], -q_ref, q_ref)
    q_inv = q * np.array([1.0, -1.0, -1.0, -1.0])
    e = quat_mul(q_inv, q_ref)
    return e[..., 1:]


def transform_points(T_A_B: np.ndarray, p_B: np.ndarray) -> np.ndarray:
    """Points p_B (N, 3) in frame B -> the same points in frame A."""
    p_B = np.asarray(p_B, dtype=float)
    return p_B @ T_A_B[:3, :3].T + T_A_B[:3, 3]


def camera_to_base(T_B_F: np.ndarray, T_F_C: np.ndarray, p_C: np.ndarray) -> np.ndarray:
    """Eq. (1): points seen in the camera frame C -> robot base B, T_B_A = T_B_F T_F_C T_C_A.

    ``T_B_F`` is the flange pose retrieved at the same time as the camera frame.
    """
    return transform_points(T_B_F @ T_F_C, p_C)


def pixel_to_base(
    T_B_F: np.ndarray,
    T_F_U: np.ndarray,
    c: np.ndarray,
    r: np.ndarray,
    pixel_width_m: float,
    pixel_height_m: float,
    probe_width_m: float,
) -> np.ndarray:
    """Eq. (2): image pixel (column c, row r) -> position in the robot base B.

    p = T_B_F T_F_U [c w - v/2, 0, r h, 1]^T, with w, h the pixel width and height and v the
    probe (image) width. c and r broadcast; returns (..., 3).
    """
    c = np.asarray(c, dtype=float)
    r = np.asarray(r, dtype=float)
    x_U = c * pixel_width_m - probe_width_m / 2.0
    z_U = r * pixel_height_m
    x_U, z_U = np.broadcast_arrays(x_U, z_U)
    p_U = np.stack([x_U, np.zeros_like(x_U), z_U], axis=-1)
    T_B_U = T_B_F @ T_F_U
    return p_U @ T_B_U[:3, :3].T + T_B_U[:3, 3]
