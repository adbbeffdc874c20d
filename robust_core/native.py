"""Small C kernels compiled on first use and loaded with ctypes (the camera's ray caster, the
co-simulation master's step kernel).

A kernel's shared library is compiled with the system C compiler into ``models/build/kernel/``
(a build output, never committed), named by the hash of its source, compiler flags and the
headers it includes (``depends``), so an edited source is recompiled and concurrent processes never load half a file (written to a
temporary name, then renamed). Without a C compiler, or if the source does not compile,
:func:`load_library` returns None and the caller keeps its fallback.
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import shutil
import subprocess
import tempfile
from functools import cache
from pathlib import Path

__all__ = ["BUILD_DIR", "CFLAGS", "load_library", "library_path"]

BUILD_DIR = Path(__file__).resolve().parents[1] / "models" / "build" / "kernel"
CFLAGS = ("-O2", "-ffp-contract=off", "-Wall", "-Wextra", "-Werror", "-shared", "-fPIC")
"""Optimised, but without fused multiply-adds (``-ffp-contract=off``) or fast-math, so a kernel
computes the same IEEE operations in the order its source writes them (which made the camera's
C port give the same bits as the numba kernels it replaced)."""


def library_path(source: Path, flags: tuple[str, ...] = CFLAGS, depends: tuple[Path, ...] = ()) -> Path:
    """Where the library of ``source`` compiled with ``flags`` lives (named by their hash and
    that of the files in ``depends``, the headers it includes)."""
    h = hashlib.sha256(Path(source).read_bytes())
    h.update("\0".join(flags).encode())
    for dep in depends:
        h.update(Path(dep).read_bytes())
    return BUILD_DIR / f"{Path(source).stem}_{h.hexdigest()[:16]}.so"


def _compile(source: Path, so: Path, flags: tuple[str, ...]) -> bool:
    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        return False
    so.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=so.parent, suffix=".so.tmp")
    os.close(fd)
    try:
        proc = subprocess.run([cc, *flags, "-o", tmp, str(source), "-lm"], capture_output=True, text=True, check=False)
        if proc.returncode != 0:
            return False
        os.replace(tmp, so)
        return True
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


@cache
def load_library(source: Path, flags: tuple[str, ...] = CFLAGS, depends: tuple[Path, ...] = ()) -> ctypes.CDLL | None:
    """The shared library of the C file ``source`` (compiled now if it is not built yet; rebuilt
    when it, ``flags`` or a file of ``depends`` changed), or None without a C compiler or when it
    does not compile."""
    so = library_path(source, flags, depends)
    if not so.is_file() and not _compile(Path(source), so, flags):
        return None
    return ctypes.CDLL(str(so))
