"""The master's step kernel compiled from ``cosim/step_kernel.c``: many communication steps per
call from Python, so a step costs the FMUs' time and not the Python interpreter's.

The shared library is compiled on first use by ``robust_core.native`` (system C compiler,
``models/build/kernel/``, named by the hash of its source).

One kernel runs the steps (issue 26): this one, whenever it compiles, which cosim.master's
``MasterOptions(kernel="auto")`` (the default) then always uses, the whole-signal log
included. Measured by ``python benchmarks/bench_step_kernel.py`` (the same samples bit for bit):
4.0 us a step against 6.8 us for the Python kernel on flat-press, 5.8 against 8.7 us on
static-neck. The Python kernel (``cosim.master._run_stages``, the same FMI calls in the same
order) stays for two reasons: it is the fallback on a machine without a C compiler, where the
master still runs FMUs built elsewhere (an .ssp with its .fmu archives needs no compiler); and
it makes the one-off calls outside the stepping loop (the initial exchange, the recording
getters, publishing after a tunable parameter, the profiler's timed phases), where one C call
per stage would gain nothing. ``kernel="python"`` selects it explicitly (tests and the
benchmark compare the two).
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

    _fields_ = [
        ("f", c_void_p),
        ("c", c_void_p),
        ("vr", POINTER(c_uint)),
        ("n", c_size_t),
        ("buf", c_void_p),
        ("kind", c_int),
        ("no_set_prior", c_int),
    ]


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
    f.argtypes = [
        POINTER(KernelCall),
        POINTER(c_int),
        c_int,
        c_double,
        c_double,
        c_longlong,
        c_longlong,
        POINTER(c_longlong),
    ]
    return f
