"""Scan records made from poses over a phantom, without the co-simulation (moved here from
robust_core.io.record, which knows the file format and no phantom: issue 26, item 3).

:func:`phantom_by_name` turns a record's ``phantom`` string into the phantom;
:func:`record_from_poses` builds a record from flange poses alone, contact computed geometrically
from the phantom's skin (the face sampling of robust_core.io.record's module doc);
:func:`sweep_flange_poses` / :func:`sweep_record` / :func:`demo_neck_record` are straight sweeps
over the skin that stand in for a scan when imaging is exercised alone.
"""

from __future__ import annotations

import numpy as np

from ..geometry.frames import FrameError, check_rigid
from ..io.record import CONTACT_TOLERANCE_M, PHANTOM_NAMES, RecordError, ScanRecord, face_sample_x_U

__all__ = ["phantom_by_name", "record_from_poses", "sweep_flange_poses", "sweep_record", "demo_neck_record"]


def phantom_by_name(name: str):
    """The phantom object a record's ``phantom`` string names."""
    from .phantom import default_phantom, gelatin_phantom

    if name == "default":
        return default_phantom()
    if name == "gelatin":
        return gelatin_phantom()
    raise RecordError(f"phantom {name!r}: expected one of {', '.join(PHANTOM_NAMES)}")


def record_from_poses(
    T_B_F: np.ndarray,
    T_F_U: np.ndarray,
    phantom=None,
    *,
    phantom_name: str | None = None,
    frame_rate_Hz: float | None = None,
    t0_s: float = 0.0,
    n_face_samples: int | None = None,
    face_width_m: float | None = None,
    face_thickness_m: float | None = None,
    body_offset_z_m: float | np.ndarray = 0.0,
    force_U_N: np.ndarray | None = None,
    tolerance_m: float = CONTACT_TOLERANCE_M,
) -> ScanRecord:
    """A scan record from flange poses alone, contact computed geometrically.

    Face sample (i, row) of frame k is at p = T_B_F[k] T_F_U (x_i, +-t/2, 0) in B (the contact
    FMU's sampling, module doc); it touches when the skin at its (x, y), raised by the body
    offset, is at or above it (h(x, y) + offset >= z - ``tolerance_m``; the FMU needs a
    penetration > 0, the tolerance lets poses placed exactly on the skin count as touching). ``phantom`` is a phantom object (default: the
    anthropomorphic one); ``phantom_name`` its record name ('default' | 'gelatin', inferred from
    the type when None). ``force_U_N`` (N, 3) defaults to zeros (no force model here). The
    frame rate and the face's sampling, width and thickness default to ImageParams' and
    ContactParams' (the FMU's) values.
    """
    from ..params import ContactParams, ImageParams
    from .phantom import GelatinPhantom, default_phantom

    cp = ContactParams()
    frame_rate_Hz = ImageParams().frame_rate_Hz if frame_rate_Hz is None else frame_rate_Hz
    n_face_samples = cp.n_face_samples if n_face_samples is None else n_face_samples
    face_width_m = cp.face_width_m if face_width_m is None else face_width_m
    face_thickness_m = cp.face_thickness_m if face_thickness_m is None else face_thickness_m
    T_B_F = _checked_poses(T_B_F, T_F_U)
    if phantom is None:
        phantom = default_phantom()
    if phantom_name is None:
        phantom_name = "gelatin" if isinstance(phantom, GelatinPhantom) else "default"
    n = T_B_F.shape[0]
    offset = np.broadcast_to(np.asarray(body_offset_z_m, dtype=float), (n,)).copy()
    T_B_U = T_B_F @ np.asarray(T_F_U, dtype=float)
    touch = _touching_columns(phantom, T_B_U, offset, n_face_samples, face_width_m, face_thickness_m, tolerance_m)
    any_touch = touch.any(axis=1)
    first = np.where(any_touch, np.argmax(touch, axis=1), -1)
    last = np.where(any_touch, n_face_samples - 1 - np.argmax(touch[:, ::-1], axis=1), -1)
    if force_U_N is None:
        force_U_N = np.zeros((n, 3))
    return ScanRecord(
        frame_t_s=t0_s + np.arange(n) / frame_rate_Hz,
        frame_T_B_F=T_B_F,
        T_F_U=np.asarray(T_F_U, dtype=float),
        frame_contact_first=first,
        frame_contact_last=last,
        n_face_samples=n_face_samples,
        frame_body_offset_z_m=offset,
        frame_force_U_N=np.asarray(force_U_N, dtype=float),
        phantom=phantom_name,
    )


def _checked_poses(T_B_F, T_F_U) -> np.ndarray:
    """T_B_F as (N, 4, 4), N >= 1, both transforms rigid; RecordError naming the one that is not."""
    T_B_F = np.asarray(T_B_F, dtype=float)
    if T_B_F.ndim == 2:
        T_B_F = T_B_F[None]
    if T_B_F.ndim != 3 or T_B_F.shape[1:] != (4, 4) or T_B_F.shape[0] < 1:
        raise RecordError(f"T_B_F must have shape (N, 4, 4) with N >= 1, got {T_B_F.shape}")
    try:
        check_rigid(T_B_F, "T_B_F", tol=1e-5)
        check_rigid(T_F_U, "T_F_U", tol=1e-5)
    except FrameError as exc:
        raise RecordError(str(exc)) from None
    return T_B_F


def _touching_columns(phantom, T_B_U, offset, n_face_samples, face_width_m, face_thickness_m, tolerance_m):
    """(N, S) bool: face column i of frame k touches the skin on either of its two rows (the
    contact FMU's sampling: x_i across the face, y = +-t/2)."""
    n = T_B_U.shape[0]
    xs = face_sample_x_U(n_face_samples, face_width_m)
    ys = np.array([-face_thickness_m / 2, face_thickness_m / 2])
    p_U = np.stack([np.tile(xs, 2), np.repeat(ys, xs.size), np.zeros(2 * xs.size)], axis=-1)  # (2S, 3)
    p_B = np.einsum("nij,sj->nsi", T_B_U[:, :3, :3], p_U) + T_B_U[:, None, :3, 3]  # (N, 2S, 3)
    skin = phantom.height(p_B[..., 0], p_B[..., 1]) + offset[:, None]
    return (skin >= p_B[..., 2] - tolerance_m).reshape(n, 2, n_face_samples).any(axis=1)


def sweep_flange_poses(
    phantom, x_m: float, y_start_m: float, y_end_m: float, n_frames: int, T_F_U: np.ndarray, press_m: float = 0.0
) -> np.ndarray:
    """(n_frames, 4, 4) flange poses of a straight sweep along y_B at x_B = ``x_m``: the probe
    face centre on the skin (pressed ``press_m`` into it along the normal), z_U = -skin normal,
    x_U across the body (x_B projected onto the face plane), y_U = z_U x x_U.

    Stands in for the co-simulation's poses when imaging is exercised alone.
    """
    ys = np.linspace(y_start_m, y_end_m, n_frames)
    xs = np.full_like(ys, x_m)
    nrm = phantom.normal(xs, ys)
    z_U = -nrm
    x_U = np.array([1.0, 0.0, 0.0]) - (z_U @ np.array([1.0, 0.0, 0.0]))[:, None] * z_U
    x_U /= np.linalg.norm(x_U, axis=1, keepdims=True)
    y_U = np.cross(z_U, x_U)
    T_B_U = np.tile(np.eye(4), (n_frames, 1, 1))
    T_B_U[:, :3, 0], T_B_U[:, :3, 1], T_B_U[:, :3, 2] = x_U, y_U, z_U
    T_B_U[:, :3, 3] = np.column_stack([xs, ys, phantom.height(xs, ys)]) - press_m * nrm
    from ..geometry.frames import inv_T

    return T_B_U @ inv_T(np.asarray(T_F_U, dtype=float))


def sweep_record(
    phantom, x_m: float, y_start_m: float, y_end_m: float, n_frames: int, T_F_U: np.ndarray, press_m: float = 0.0
) -> ScanRecord:
    """The record of :func:`sweep_flange_poses` (same arguments), contact computed geometrically."""
    return record_from_poses(
        sweep_flange_poses(phantom, x_m, y_start_m, y_end_m, n_frames, T_F_U, press_m), T_F_U, phantom
    )


def demo_neck_record(n_frames: int = 440) -> ScanRecord:
    """A record without the co-simulation: a straight sweep along y_B over SCAN_REGIONS['neck']
    at its mid x (120 mm; 440 frames = 22 s at 20 Hz), z_U = -skin normal, x_U across the neck,
    the face pressed 2 mm into the skin, contact computed geometrically."""
    from ..params import ToolParams
    from .phantom import SCAN_REGIONS, default_phantom

    ph = default_phantom()
    lim = np.array(SCAN_REGIONS["neck"].limits_B_m)
    T_F_U = ToolParams().T_F_U
    return sweep_record(
        ph, float(lim[:, 0].mean()), float(lim[:, 1].min()), float(lim[:, 1].max()), n_frames, T_F_U, press_m=0.002
    )
