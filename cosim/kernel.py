"""The master's step kernel compiled from ``cosim/step_kernel.c``: many communication steps per
call from Python, so a step costs the FMUs' time and not the Python interpreter's.

The shared library is compiled on first use by ``robust_core.native`` (system C compiler,
``models/build/kernel/``, named by the hash of its source). Without a C compiler
:func:`load_kernel` returns None and the master keeps its Python kernel, which makes the same
calls in the same order.
"""

from __future__ import annotations

from ctypes import (
    POINTER,
    Structure,
    c_double,
    c_int,
    c_longlong,
    c_size_t,
    c_uint,
    c_void_p,
)
from functools import lru_cache
from pathlib import Path

from robust_core.native import load_library

__all__ = ["SOURCE", "KernelCall", "load_kernel"]

SOURCE = Path(__file__).resolve().with_name("step_kernel.c")


class KernelCall(Structure):
    """One FMI call of the step (mirrors KernelCall in step_kernel.c)."""

    _fields_ = [("f", c_void_p), ("c", c_void_p), ("vr", POINTER(c_uint)), ("n", c_size_t),
                ("buf", c_void_p), ("kind", c_int), ("no_set_prior", c_int)]


KIND_VALUES2, KIND_VALUES3, KIND_STEP2, KIND_STEP3 = range(4)
"""KernelCall.kind: get/set of FMI 2.0 (c, vr, n, buf), of FMI 3.0 (c, vr, n, buf, n), fmi2DoStep, fmi3DoStep."""


@lru_cache(maxsize=1)
def load_kernel():
    """``robust_run_steps`` of the compiled kernel (ctypes function), or None without a compiler."""
    lib = load_library(SOURCE)
    if lib is None:
        return None
    f = lib.robust_run_steps
    f.restype = c_int
    f.argtypes = [POINTER(KernelCall), POINTER(c_int), c_int, c_double, c_double, c_longlong, c_longlong,
                  POINTER(c_longlong)]
    return f
