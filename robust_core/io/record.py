"""The scan record: what a scan leaves behind for imaging (the cosim -> imaging contract).

A :class:`ScanRecord` holds, per 20 Hz ultrasound frame, the true flange pose T_B_F, the range
of probe-face samples that touch the skin, the body's vertical displacement and the measured
wrench, plus the fixed probe mounting T_F_U. It is saved as ``DIR/record.npz``.

Face samples, as the PhantomContact FMU samples the face: N = ``n_face_samples`` columns
x_U,k = -v/2 + k v/(N-1) across the face width v (:func:`face_sample_x_U`), each in two rows
at y_U = -t/2 and +t/2 (the face's long edges); column k touches when either of its samples
does. Image column c (eq. 2: x_U = c w - v/2) is in contact when its nearest face column,
round(c (N-1) / n_columns), lies in [first, last] (:func:`column_contact_mask`).
``frame_contact_first/last`` = -1 means no sample touches.

:func:`record_from_poses` builds a record from poses alone, with contact computed geometrically
from the phantom's skin, so imaging runs without the co-simulation.
"""

from __future__ import annotations

import io
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import UserError
from ..geometry.frames import FrameError, check_rigid
from .atomic import atomic_write_bytes
from .run_folder import RECORD_NPZ

__all__ = [
    "RecordError",
    "ScanRecord",
    "record_from_poses",
    "face_sample_x_U",
    "column_contact_mask",
    "RECORD_FILE",
    "PHANTOM_NAMES",
    "phantom_by_name",
    "sweep_flange_poses",
    "sweep_record",
    "demo_neck_record",
]

RECORD_FILE = RECORD_NPZ
PHANTOM_NAMES = ("default", "gelatin")
CONTACT_TOLERANCE_M = 1e-4
"""A face sample counts as touching when it is at most this far above the skin (m): the
coupling gel bridges a gap this small, and it absorbs round-off of poses placed on the skin."""


class RecordError(UserError):
    """A scan record is missing or malformed; the message names the file and the field."""


def phantom_by_name(name: str):
    """The phantom object a record's ``phantom`` string names."""
    from ..scene.phantom import default_phantom, gelatin_phantom

    if name == "default":
        return default_phantom()
    if name == "gelatin":
        return gelatin_phantom()
    raise RecordError(f"phantom {name!r}: expected one of {', '.join(PHANTOM_NAMES)}")


def face_sample_x_U(n_face_samples: int, face_width_m: float) -> np.ndarray:
    """x_U (m) of the face-sample columns: -v/2 + k v/(N-1), k = 0..N-1 (the contact FMU's)."""
    if n_face_samples < 2:
        raise RecordError(f"n_face_samples must be >= 2, got {n_face_samples}")
    return np.linspace(-face_width_m / 2, face_width_m / 2, n_face_samples)


def column_contact_mask(first: np.ndarray, last: np.ndarray, n_face_samples: int, n_columns: int) -> np.ndarray:
    """(N, n_columns) bool: image columns whose nearest face-sample column touches, per frame."""
    first = np.atleast_1d(np.asarray(first, dtype=np.int64))
    last = np.atleast_1d(np.asarray(last, dtype=np.int64))
    sample_of_col = np.floor(np.arange(n_columns) * (n_face_samples - 1) / n_columns + 0.5).astype(np.int64)
    return (
        (first[:, None] >= 0) & (sample_of_col[None, :] >= first[:, None]) & (sample_of_col[None, :] <= last[:, None])
    )


@dataclass
class ScanRecord:
    """One scan, per ultrasound frame (N frames at 20 Hz). SI units throughout."""

    frame_t_s: np.ndarray
    """(N,) frame times (s)."""
    frame_T_B_F: np.ndarray
    """(N, 4, 4) true flange pose in B at each frame."""
    T_F_U: np.ndarray
    """(4, 4) pose of the probe frame U in the flange frame F."""
    frame_contact_first: np.ndarray
    """(N,) int: first touching face-sample index, -1 none."""
    frame_contact_last: np.ndarray
    """(N,) int: last touching face-sample index, -1 none."""
    n_face_samples: int
    frame_body_offset_z_m: np.ndarray
    """(N,) vertical displacement of the body and its anatomy (m): the moving body's offset minus
    the registration error e of eq. (9)."""
    frame_force_U_N: np.ndarray
    """(N, 3) the force the probe exerts on the body, in U, as the robot reports it (N): +z_U
    while pressing in."""
    phantom: str = "default"
    """'default' (anthropomorphic) or 'gelatin'."""
    frame_true_force_U_N: np.ndarray | None = None
    """(N, 3) the true contact force the probe exerts on the body, in U (N), beside the reported
    frame_force_U_N (the robot's torque-sensor estimate); None when the source has no ground truth."""

    def __post_init__(self) -> None:
        self.validate()

    @property
    def n_frames(self) -> int:
        return int(self.frame_t_s.shape[0])

    @property
    def frame_T_B_U(self) -> np.ndarray:
        """(N, 4, 4) probe pose in B."""
        return self.frame_T_B_F @ self.T_F_U

    def validate(self, source: str = "scan record") -> "ScanRecord":
        """Coerce dtypes and check shapes, rigidity and index ranges; RecordError naming the field."""
        t, T, Tfu = self._coerced_arrays(source)
        for name in ("frame_t_s", "frame_body_offset_z_m", "frame_force_U_N"):
            if not np.all(np.isfinite(getattr(self, name))):
                raise RecordError(f"{source}: {name} contains NaN or infinity")
        if t.shape[0] > 1 and np.any(np.diff(t) <= 0):
            raise RecordError(f"{source}: frame_t_s must increase strictly")
        try:
            check_rigid(T, "frame_T_B_F", tol=1e-5)
        except FrameError as exc:
            bad = _first_non_rigid(T)
            raise RecordError(f"{source}: frame {bad}: {exc}") from None
        try:
            check_rigid(Tfu, "T_F_U", tol=1e-5)
        except FrameError as exc:
            raise RecordError(f"{source}: {exc}") from None
        self._check_contact(source)
        self.phantom = str(self.phantom)
        if self.phantom not in PHANTOM_NAMES:
            raise RecordError(f"{source}: phantom {self.phantom!r} is not one of {', '.join(PHANTOM_NAMES)}")
        return self

    def _arr(self, name: str, dtype, source: str) -> np.ndarray:
        """Field ``name`` coerced to an array of ``dtype`` (set back on the record)."""
        value = getattr(self, name)
        if value is None:
            raise RecordError(f"{source}: field {name} is missing")
        try:
            a = np.asarray(value, dtype=dtype)
        except (TypeError, ValueError):
            raise RecordError(f"{source}: field {name} is not numeric") from None
        setattr(self, name, a)
        return a

    def _coerced_arrays(self, source: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Every array field coerced and its shape checked against the N frames of frame_t_s
        (the optional true force also for finiteness): (frame_t_s, frame_T_B_F, T_F_U)."""
        t = self._arr("frame_t_s", float, source)
        if t.ndim != 1 or t.shape[0] < 1:
            raise RecordError(f"{source}: frame_t_s must have shape (N,) with N >= 1 (no poses?), got {t.shape}")
        n = t.shape[0]
        expected = {
            "frame_T_B_F": (n, 4, 4),
            "frame_contact_first": (n,),
            "frame_contact_last": (n,),
            "frame_body_offset_z_m": (n,),
            "frame_force_U_N": (n, 3),
        }
        T = self._arr("frame_T_B_F", float, source)
        if T.ndim == 3 and T.shape[0] == 0:
            raise RecordError(f"{source}: frame_T_B_F holds no poses")
        for name, shape in expected.items():
            a = self._arr(name, np.int64 if "contact" in name else float, source)
            if a.shape != shape:
                raise RecordError(f"{source}: {name} must have shape {shape} for {n} frames, got {a.shape}")
        Tfu = self._arr("T_F_U", float, source)
        if Tfu.shape != (4, 4):
            raise RecordError(f"{source}: T_F_U must have shape (4, 4), got {Tfu.shape}")
        if getattr(self, "frame_true_force_U_N", None) is not None:
            a = self._arr("frame_true_force_U_N", float, source)
            if a.shape != (n, 3):
                raise RecordError(
                    f"{source}: frame_true_force_U_N must have shape {(n, 3)} for {n} frames, got {a.shape}"
                )
            if not np.all(np.isfinite(a)):
                raise RecordError(f"{source}: frame_true_force_U_N contains NaN or infinity")
        return t, T, Tfu

    def _check_contact(self, source: str) -> None:
        """n_face_samples an integer >= 2 and the contact indices within -1..n_face_samples - 1,
        both -1 (no contact) or first <= last."""
        try:
            self.n_face_samples = int(self.n_face_samples)
        except (TypeError, ValueError):
            raise RecordError(f"{source}: n_face_samples must be an integer") from None
        if self.n_face_samples < 2:
            raise RecordError(f"{source}: n_face_samples must be >= 2, got {self.n_face_samples}")
        f, l = self.frame_contact_first, self.frame_contact_last
        if np.any(f < -1) or np.any(l < -1) or np.any(f >= self.n_face_samples) or np.any(l >= self.n_face_samples):
            raise RecordError(f"{source}: contact indices must lie in -1..{self.n_face_samples - 1}")
        if np.any((f < 0) != (l < 0)) or np.any(l < f):
            raise RecordError(f"{source}: frame_contact_first/last must both be -1 or first <= last")

    def column_contact(self, n_columns: int) -> np.ndarray:
        """(N, n_columns) bool: image columns over touching face samples."""
        return column_contact_mask(self.frame_contact_first, self.frame_contact_last, self.n_face_samples, n_columns)

    def save(self, directory: str | os.PathLike) -> Path:
        """Write ``directory/record.npz`` (temporary file + rename); returns its path."""
        self.validate()
        path = Path(directory) / RECORD_FILE
        buf = io.BytesIO()
        extra = {} if self.frame_true_force_U_N is None else {"frame_true_force_U_N": self.frame_true_force_U_N}
        np.savez(
            buf,
            frame_t_s=self.frame_t_s,
            frame_T_B_F=self.frame_T_B_F,
            T_F_U=self.T_F_U,
            frame_contact_first=self.frame_contact_first,
            frame_contact_last=self.frame_contact_last,
            n_face_samples=np.int64(self.n_face_samples),
            frame_body_offset_z_m=self.frame_body_offset_z_m,
            frame_force_U_N=self.frame_force_U_N,
            phantom=np.array(self.phantom),
            **extra,
        )
        return atomic_write_bytes(path, buf.getvalue())

    @classmethod
    def load(cls, directory: str | os.PathLike) -> "ScanRecord":
        """Read ``directory/record.npz`` (or the .npz file itself); RecordError if missing/malformed."""
        path = Path(directory)
        if path.is_dir() or path.suffix != ".npz":
            path = path / RECORD_FILE
        if not path.is_file():
            raise RecordError(f"scan record {path}: file not found")
        try:
            with np.load(path, allow_pickle=False) as z:
                data = {k: z[k] for k in z.files}
        except Exception as exc:  # a truncated or foreign file: zipfile, OSError, ValueError ...
            raise RecordError(f"scan record {path}: not a readable .npz file ({exc.__class__.__name__})") from None
        names = (
            "frame_t_s",
            "frame_T_B_F",
            "T_F_U",
            "frame_contact_first",
            "frame_contact_last",
            "n_face_samples",
            "frame_body_offset_z_m",
            "frame_force_U_N",
            "phantom",
        )
        missing = [k for k in names if k not in data]
        if missing:
            raise RecordError(f"scan record {path}: missing field(s) {', '.join(missing)}")
        rec = cls.__new__(cls)
        for k in names:
            setattr(rec, k, data[k])
        rec.frame_true_force_U_N = data.get("frame_true_force_U_N")
        if np.ndim(rec.n_face_samples) != 0:
            raise RecordError(f"scan record {path}: n_face_samples must be a scalar")
        rec.n_face_samples = rec.n_face_samples.item()
        rec.phantom = str(rec.phantom)
        return rec.validate(source=f"scan record {path}")


def _first_non_rigid(T: np.ndarray) -> int:
    for k in range(T.shape[0]):
        try:
            check_rigid(T[k], tol=1e-5)
        except FrameError:
            return k
    return -1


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
    from ..scene.phantom import GelatinPhantom, default_phantom

    cp = ContactParams()
    frame_rate_Hz = ImageParams().frame_rate_Hz if frame_rate_Hz is None else frame_rate_Hz
    n_face_samples = cp.n_face_samples if n_face_samples is None else n_face_samples
    face_width_m = cp.face_width_m if face_width_m is None else face_width_m
    face_thickness_m = cp.face_thickness_m if face_thickness_m is None else face_thickness_m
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
    if phantom is None:
        phantom = default_phantom()
    if phantom_name is None:
        phantom_name = "gelatin" if isinstance(phantom, GelatinPhantom) else "default"
    n = T_B_F.shape[0]
    offset = np.broadcast_to(np.asarray(body_offset_z_m, dtype=float), (n,)).copy()
    T_B_U = T_B_F @ np.asarray(T_F_U, dtype=float)
    xs = face_sample_x_U(n_face_samples, face_width_m)
    ys = np.array([-face_thickness_m / 2, face_thickness_m / 2])
    p_U = np.stack([np.tile(xs, 2), np.repeat(ys, xs.size), np.zeros(2 * xs.size)], axis=-1)  # (2S, 3)
    p_B = np.einsum("nij,sj->nsi", T_B_U[:, :3, :3], p_U) + T_B_U[:, None, :3, 3]  # (N, 2S, 3)
    skin = phantom.height(p_B[..., 0], p_B[..., 1]) + offset[:, None]
    touch_rows = (skin >= p_B[..., 2] - tolerance_m).reshape(n, 2, n_face_samples)
    touch = touch_rows.any(axis=1)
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
    from ..scene.phantom import SCAN_REGIONS, default_phantom

    ph = default_phantom()
    lim = np.array(SCAN_REGIONS["neck"].limits_B_m)
    T_F_U = ToolParams().T_F_U
    return sweep_record(
        ph, float(lim[:, 0].mean()), float(lim[:, 1].min()), float(lim[:, 1].max()), n_frames, T_F_U, press_m=0.002
    )
