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

:func:`robust_core.scene.sweeps.record_from_poses` builds a record from poses alone, with contact
computed geometrically from the phantom's skin, so imaging runs without the co-simulation (it and
the phantom lookup live in the scene: this file format knows no phantom).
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
    "face_sample_x_U",
    "column_contact_mask",
    "RECORD_FILE",
    "PHANTOM_NAMES",
]

RECORD_FILE = RECORD_NPZ
PHANTOM_NAMES = ("default", "gelatin")
CONTACT_TOLERANCE_M = 1e-4
"""A face sample counts as touching when it is at most this far above the skin (m): the
coupling gel bridges a gap this small, and it absorbs round-off of poses placed on the skin."""


class RecordError(UserError):
    """A scan record is missing or malformed; the message names the file and the field."""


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
