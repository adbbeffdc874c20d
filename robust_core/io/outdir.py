"""Checks at the edge, before any work: can an output folder be written, and JSON that is
valid JSON (no ``NaN`` literals).

``check_out_dir`` is what every command calls on its ``--out`` before it computes anything, so
that a folder that is a file, read-only or on a full disk is named at once, not after a minute
of simulation. ``os_error_message`` turns the OSError of a write at the edge into one sentence
naming the path (the CLI's handler prints it instead of a traceback).
"""

from __future__ import annotations

import errno
import json
import math
import os
import shutil
import tempfile
from pathlib import Path
from typing import Any

from ..errors import UserError

__all__ = [
    "check_out_dir",
    "check_out_file",
    "os_error_message",
    "json_safe",
    "dumps_json",
    "read_json",
    "MIN_FREE_BYTES",
]

MIN_FREE_BYTES = 300 * 1024 * 1024
"""Free space an output folder needs before a run starts (B): a default ``robust run`` writes
about 210 MB (measured here, README "Disk"), rounded up."""


def check_out_dir(path: str | os.PathLike, flag: str = "--out", *, min_free_bytes: int = 0) -> Path:
    """The absolute folder ``path``, created if missing, after proving it can be written (a
    probe file is created and removed); UserError naming ``flag`` and the path if it is a file,
    lies under a file, is read-only or has less than ``min_free_bytes`` free."""
    p = Path(path).expanduser().absolute()
    for parent in (p, *p.parents):
        if parent.exists() and not parent.is_dir():
            what = "is a file" if parent == p else f"lies under {parent}, which is a file"
            raise UserError(f"{flag} {p}: {what}, not a folder")
        if parent.exists():
            break
    try:
        p.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(dir=p, prefix=".write-probe-")
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise UserError(f"{flag} {p}: cannot write there ({os_error_message(exc, p)})") from None
    if min_free_bytes:
        free = shutil.disk_usage(p).free
        if free < min_free_bytes:
            raise UserError(
                f"{flag} {p}: only {free / 2**20:.0f} MB free, a run needs about {min_free_bytes / 2**20:.0f} MB"
            )
    return p


def check_out_file(path: str | os.PathLike, flag: str = "--out") -> Path:
    """An output file's absolute path after checking its folder (check_out_dir) and that the
    path itself is not a folder."""
    p = Path(path).expanduser().absolute()
    if p.is_dir():
        raise UserError(f"{flag} {p}: is a folder, expected a file name")
    if p.exists() and not p.is_file():  # a device or a pipe: the atomic rename would replace it
        raise UserError(f"{flag} {p}: exists and is not a regular file")
    check_out_dir(p.parent, flag)
    return p


_REASONS = {
    errno.ENOSPC: "no space left on the disk",
    errno.EDQUOT: "disk quota exceeded",
    errno.EROFS: "read-only file system",
    errno.EACCES: "permission denied",
    errno.EPERM: "operation not permitted",
    errno.EEXIST: "exists already",
    errno.ENOTDIR: "a part of the path is a file, not a folder",
    errno.EISDIR: "is a folder",
    errno.ENOENT: "no such file or folder",
}


def os_error_message(exc: OSError, path: str | os.PathLike | None = None) -> str:
    """One sentence for an OSError: the path (the error's own, else ``path``) and the reason."""
    where = exc.filename if exc.filename is not None else path
    reason = _REASONS.get(exc.errno or -1, exc.strerror or str(exc))
    return f"{where}: {reason}" if where is not None else reason


def json_safe(obj: Any) -> Any:
    """``obj`` with every non-finite float (NaN, ±inf) replaced by None, so that the JSON is
    valid (JSON has no NaN); numpy scalars become Python numbers."""
    if isinstance(obj, dict):
        return {k: json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_safe(v) for v in obj]
    if hasattr(obj, "item") and not isinstance(obj, (str, bytes)):
        try:
            obj = obj.item()
        except (ValueError, TypeError):
            return obj
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def dumps_json(obj: Any, **kwargs: Any) -> str:
    """json.dumps of json_safe(obj), refusing NaN literals (allow_nan=False)."""
    return json.dumps(json_safe(obj), allow_nan=False, **kwargs)


def read_json(path: str | os.PathLike, missing: str, name: str | None = None) -> Any:
    """The JSON document at ``path``; one UserError naming it (``name``, default the path) when it
    is missing (``missing`` says what makes it, e.g. "run robust study") or not valid JSON."""
    path = Path(path)
    label = name or str(path)
    try:
        return json.loads(path.read_text())
    except FileNotFoundError:
        raise UserError(f"{label}: not found ({missing})") from None
    except ValueError as exc:
        raise UserError(f"{label}: not valid JSON ({exc})") from None
