"""Results files of one run: ``results.npz`` + ``results.json``, and the imaging ScanRecord.

``results.npz`` holds the recorded samples: ``t`` (n,) s and one array per recorded variable,
keyed ``Component.variable`` ((n,) or (n, k) for a vector, SI units), plus ``signals``
(steps + 1, m) and ``signal_names`` when the whole signal array was logged at every step.
``results.json`` holds the status ('complete' | 'stopped' | 'failed', the error), the
parameters, the FMUs' sha256 checksums, the versions (fmpy, numpy, python, platform) and the
timings. Both are written by temporary file + rename; a failed run writes them too (what was
recorded up to the failure), so nothing is lost.
"""

from __future__ import annotations

import io
import json
import platform
import sys
from pathlib import Path
from typing import Any

import numpy as np

from robust_core.errors import UserError
from robust_core.geometry.frames import R_from_quat, inv_T
from robust_core.io.atomic import atomic_write_bytes, atomic_write_text
from robust_core.io.outdir import json_safe
from robust_core.io.run_folder import RESULTS_JSON, RESULTS_NPZ  # re-exported

from .master import RunResult

__all__ = [
    "save_results",
    "load_results",
    "versions",
    "probe_poses",
    "write_scan_record",
    "RESULTS_NPZ",
    "RESULTS_JSON",
]


def versions() -> dict[str, str]:
    import fmpy

    return {
        "fmpy": fmpy.__version__,
        "numpy": np.__version__,
        "python": sys.version.split()[0],
        "platform": platform.platform(),
    }


def save_results(out_dir: str | Path, result: RunResult, meta: dict[str, Any]) -> tuple[Path, Path]:
    """Write ``out_dir/results.npz`` and ``out_dir/results.json``; returns both paths."""
    out_dir = Path(out_dir)
    arrays = {"t": result.t}
    arrays.update(result.data)
    if result.signals is not None:
        arrays["signals"] = result.signals
        arrays["signal_names"] = np.array(result.signal_names)
    buf = io.BytesIO()
    np.savez_compressed(buf, **arrays)
    npz = atomic_write_bytes(out_dir / RESULTS_NPZ, buf.getvalue())
    info = {
        "status": result.status,
        "error": result.error,
        "step_size_s": result.step_size,
        "algorithm": result.algorithm,
        "n_steps": result.n_steps,
        "sim_time_s": result.sim_time_s,
        "wall_time_s": result.wall_time_s,
        "init_time_s": result.init_time_s,
        "real_time_factor": result.real_time_factor,
        "n_samples": int(result.t.size),
        "variables": sorted(result.data),
        "versions": versions(),
    }
    info.update(meta)
    js = atomic_write_text(out_dir / RESULTS_JSON, json.dumps(json_safe(info), indent=2, sort_keys=True, default=_json))
    return npz, js


def _json(obj: Any) -> Any:
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, (np.floating, np.integer, np.bool_)):
        return obj.item()
    if isinstance(obj, Path):
        return str(obj)
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")


def load_results(out_dir: str | Path) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """Read back ``results.npz`` and ``results.json``; UserError naming a missing/bad file."""
    out_dir = Path(out_dir)
    try:
        with np.load(out_dir / RESULTS_NPZ, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
        info = json.loads((out_dir / RESULTS_JSON).read_text())
    except FileNotFoundError as exc:
        raise UserError(f"results of {out_dir}: {exc.filename} not found") from None
    except (ValueError, OSError) as exc:
        raise UserError(f"results of {out_dir}: unreadable ({exc})") from None
    return arrays, info


def probe_poses(p: np.ndarray, quat: np.ndarray) -> np.ndarray:
    """(n, 4, 4) poses T_B_U from probe positions (n, 3) and quaternions (n, 4) (w, x, y, z)."""
    n = p.shape[0]
    T = np.zeros((n, 4, 4))
    T[:, 3, 3] = 1.0
    T[:, :3, 3] = p
    q = quat / np.linalg.norm(quat, axis=1, keepdims=True)
    T[:, :3, :3] = R_from_quat(q) if n else np.zeros((0, 3, 3))  # batched: same arithmetic per row
    return T


def force_in_U(T_B_U: np.ndarray, F_B: np.ndarray) -> np.ndarray:
    """(n, 3) force on the probe expressed in U from (n, 6) wrenches in B."""
    return np.einsum("nji,nj->ni", T_B_U[:, :3, :3], F_B[:, :3])


def write_scan_record(
    out_dir: str | Path,
    data: dict[str, np.ndarray],
    t: np.ndarray,
    T_F_U: np.ndarray,
    n_face_samples: int,
    phantom: str = "default",
    registration_error_m: float = 0.0,
) -> Path:
    """The imaging contract's ScanRecord (robust_core.io.record) from 20 Hz samples of a run:
    true flange pose, touching face-sample range, body offset, and the force the probe exerts on
    the body, in U, as the robot reports it (Panda.F_meas: +z_U while pressing in); if that was
    not recorded, the same force from the contact's wrench on the probe (its negative). The true
    force (from the contact's wrench) goes beside it as frame_true_force_U_N.

    The body offset is the skin's vertical displacement minus the registration error e of
    eq. (9): the contact FMU puts the true skin (and so the anatomy under it) at h + offset - e."""
    from robust_core.io.record import ScanRecord

    T_B_U = probe_poses(data["Panda.p"], data["Panda.quat"])
    rec = ScanRecord(
        frame_t_s=np.asarray(t, dtype=float),
        frame_T_B_F=T_B_U @ inv_T(T_F_U),
        T_F_U=np.asarray(T_F_U, dtype=float),
        frame_contact_first=np.asarray(data["Contact.contact_first"], dtype=np.int64),
        frame_contact_last=np.asarray(data["Contact.contact_last"], dtype=np.int64),
        n_face_samples=int(n_face_samples),
        frame_body_offset_z_m=np.asarray(data["Contact.surface_offset"], dtype=float) - registration_error_m,
        # the robot's reported wrench is in U already (as the paper's measurements)
        frame_force_U_N=(
            np.asarray(data["Panda.F_meas"][:, :3], dtype=float)
            if "Panda.F_meas" in data
            else -force_in_U(T_B_U, data["Contact.F"])
        ),
        phantom=phantom,
        # ground truth beside it: the contact's own wrench on the probe, negated, in U
        frame_true_force_U_N=-force_in_U(T_B_U, data["Contact.F"]),
    )
    return rec.save(out_dir)
