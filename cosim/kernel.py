"""The master's step kernel compiled from ``cosim/step_kernel.c``: the one executor of the
master's FMI calls (issue 26), many communication steps per call from Python, so a step costs
the FMUs' time and not the Python interpreter's.

The shared library is compiled on first use by ``robust_core.native`` (system C compiler,
``models/build/kernel/``, named by the hash of its source). Every call list of cosim.master runs
through it: the stepping loop, and the one-off lists (initial exchange, recording getters, the
rest of a step an FMU ended, publishing after a tunable parameter) as one step of a short list;
the profiler times each FMU call inside it. A Python executor of the same calls existed before
(``cosim.master._run_stages``, 6.8 us a step against this kernel's 4.0 on flat-press, 8.7 against
5.8 on static-neck, measured by the former benchmarks/bench_step_kernel.py, the same samples bit
for bit): it went, and with it the fallback for a machine without a C compiler, which could not
build the FMUs either; :func:`load_kernel` then raises a UserError naming the compiler.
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

from robust_core.errors import UserError
from robust_core.native import load_library

__all__ = ["SOURCE", "KernelCall", "load_kernel", "timer_overhead_ns"]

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
def _library():
    lib = load_library(SOURCE)
    if lib is None:
        raise UserError(
            f"the co-simulation master needs a C compiler (cc or gcc on PATH) to compile {SOURCE} "
            "(its step kernel; the FMUs are built with one too)"
        )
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
        POINTER(c_longlong),
    ]
    lib.robust_timer_overhead_ns.restype = c_longlong
    lib.robust_timer_overhead_ns.argtypes = [c_longlong]
    return lib


def load_kernel():
    """``robust_run_steps(calls, stage_end, n_stages, t0, h, k0, n, &k_fail, ns)`` of the compiled
    kernel (a ctypes function; ``ns`` None or one c_longlong per call for the profiler). Raises
    UserError without a C compiler."""
    return _library().robust_run_steps


def timer_overhead_ns(reps: int = 100_000) -> float:
    """Mean nanoseconds one timed interval of the kernel's profiler adds to a call's counter."""
    return _library().robust_timer_overhead_ns(reps) / reps
