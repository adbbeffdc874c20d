"""The fixed-step co-simulation master on fmpy's FMU2Slave and FMU3Slave: each component may be
an FMI 2.0 or an FMI 3.0 Co-Simulation FMU (read from its modelDescription.xml).

One communication step of size h (default 1 ms) from t to t + h:

- Gauss-Seidel (default), in the loop order of the system (Motion -> Panda -> Contact): each
  FMU gets its inputs, steps, and publishes its outputs before the next one runs, so the Panda
  sees the reference computed for t + h and the contact sees the pose at t + h;
- Jacobi (option): all FMUs get their inputs (outputs at t), then all step, then all publish.

Speed is what makes a 22 s scan at 1 ms a short run, so the loop works on raw FMI functions:
value references are resolved once; every connected output lives in one float64 "signal"
array laid out so that each FMU's inputs are contiguous slices of it; an FMU's
``fmi2GetReal`` writes straight into that array and the consumer's ``fmi2SetReal`` reads
straight from it (no copies, no per-step dictionaries). ctypes pointers into the array are made
once. Every call the master makes on an FMU is a C function and a tuple of prebuilt arguments
(fmi2GetReal(c, vr, n, values) or fmi3GetFloat64(c, vr, n, values, n), ...), so a step is
a tuple of stages (each FMU's calls whose status codes are OR-ed and checked together; any code
> fmi2Warning is a failure): both algorithms are only different stage schedules
(:func:`_schedule`). Every list of stages runs through one executor, the C kernel of
cosim/step_kernel.c (:class:`_CallList`; each call states its C form, :class:`_Call`): the
stepping loop (:meth:`Master._step_loop`) runs many steps per kernel call and shows them to an
observer (:class:`_Recording`: the recorded samples, the signal log, the stop rule, the progress
bar); the initial exchange, the recording getters and the rest of a step an FMU ended are short
lists run once; the profiler's per-call timings are taken inside the kernel.

Before the first step (no FMU starts on zeros): FMUs leave initialisation in the system's init
order (the Panda first: its outputs depend only on q0), the inputs of the later ones are set
from the earlier ones' outputs while still in initialisation mode, and after every FMU has left
it, all outputs are read and all inputs set once more.

An FMU may end the run itself, the standard way (the MotionGenerator after the scan's stop delay):
FMI 3.0 ``terminateSimulation`` from fmi3DoStep, FMI 2.0 fmi2Discard from fmi2DoStep with
fmi2GetBooleanStatus(fmi2Terminated) true. The master then completes that step for the other
FMUs and stops after it (status 'stopped'), as fmpy's simulate_fmu does.

An FMU error mid-run stops the run: the master keeps what was recorded up to the last good
step and raises :class:`CosimError` naming the FMU, the time and the FMU's logged message
(collected by the FMI logger callback; FMUs never print).
"""

from __future__ import annotations

import ctypes
import itertools
import time
from ctypes import POINTER, byref, c_bool, c_double, c_int, c_longlong, c_uint, c_void_p
from dataclasses import dataclass, field
from typing import Any, NamedTuple

import numpy as np

from robust_core.errors import UserError

from .kernel import KIND_STEP2, KIND_STEP3, KIND_VALUES2, KIND_VALUES3, KernelCall, load_kernel, timer_overhead_ns
from .system import SystemSpec
from .system import _type as _ssp_type

__all__ = ["CosimError", "Master", "MasterOptions", "MasterState", "RunResult"]

_STATUS = ["OK", "Warning", "Discard", "Error", "Fatal", "Pending"]


class CosimError(UserError):
    """An FMU failed during the co-simulation; the message names the FMU, the time and its log.
    ``result`` holds what was recorded before the failure."""

    def __init__(self, message: str, result: "RunResult | None" = None) -> None:
        super().__init__(message)
        self.result = result


@dataclass
class MasterOptions:
    """Settings of one run (SI units)."""

    step_size: float | None = None
    """Communication step h (s); None: the .ssp's."""
    algorithm: str | None = None
    """'gauss-seidel' or 'jacobi'; None: the .ssp's."""
    record: list[tuple[str, str]] = field(default_factory=list)
    """(component, variable) to record; a vector's base name (e.g. 'p') records p[1]..p[n]."""
    record_interval_s: float | None = None
    """Record every this many seconds (decimated; e.g. 0.05 for the paper's 20 Hz); None: every step."""
    record_signals: bool = False
    """Also record the whole signal array (every connected output) at every step."""
    stop_when: tuple[str, str] | None = None
    """(component, Boolean variable): stop at the first recorded sample where it is true."""
    stop_delay_s: float = 0.0
    """Keep running this long after ``stop_when`` became true."""
    progress: bool = False
    """Show a tqdm bar on stderr with simulated time and real-time factor."""
    start_time: float | None = None
    kernel: str = "auto"
    """Step kernel: 'c' or 'auto' (the same: cosim/step_kernel.c, the one executor; without a C
    compiler the master raises a UserError naming it). 'python' is refused with an error: the
    Python executor is gone (issue 26, cosim/kernel.py)."""


@dataclass
class RunResult:
    """Recorded samples of one run."""

    t: np.ndarray
    data: dict[str, np.ndarray]
    """'Component.variable' -> (n,) or (n, k) for a vector."""
    signal_names: list[str]
    signals: np.ndarray | None
    """(steps + 1, n_signals) at every step if requested; signal_names gives the columns."""
    step_size: float
    algorithm: str
    status: str
    """'complete', 'stopped' (stop_when) or 'failed'."""
    error: str | None
    sim_time_s: float
    wall_time_s: float
    init_time_s: float
    n_steps: int

    @property
    def real_time_factor(self) -> float:
        return self.sim_time_s / self.wall_time_s if self.wall_time_s > 0 else float("inf")


class _Log:
    """Collects the FMUs' log messages (fmi2CallbackLogger) per instance."""

    def __init__(self) -> None:
        self.messages: list[tuple[str, int, str, str]] = []

    def __call__(self, env, instance, status, category, message) -> None:
        self.messages.append(
            (
                (instance or b"?").decode("utf-8", "replace"),
                int(status),
                (category or b"").decode("utf-8", "replace"),
                (message or b"").decode("utf-8", "replace"),
            )
        )
        if len(self.messages) > 1000:
            del self.messages[:500]

    def last_error(self, instance: str) -> str:
        worst = [m for m in self.messages if m[0] == instance and m[1] >= 2]
        if not worst:
            worst = [m for m in self.messages if m[0] == instance]
        return worst[-1][3] if worst else "(the FMU logged no message)"


class _Component:
    def __init__(self, spec, callbacks, start_time: float, log: "_Log") -> None:
        from fmpy import extract, read_model_description

        self.name = spec.name
        self.spec = spec
        md = read_model_description(str(spec.fmu_path), validate=False)
        if md.coSimulation is None:
            raise UserError(f"FMU {spec.fmu_path}: no co-simulation interface")
        self.fmi3 = md.fmiVersion.startswith("3")
        self.model = md.coSimulation.modelIdentifier
        self.vars = {v.name: v for v in md.modelVariables}
        for v in self.vars.values():  # one spelling of the types for both versions (the SSP one)
            v.type = _ssp_type(v)
        self.unzipdir = extract(str(spec.fmu_path), unzipdir=spec.fmu_path.with_suffix(""))
        self.start_time = start_time
        if self.fmi3:
            from fmpy.fmi3 import FMU3Slave

            name = spec.name.encode()
            self.fmu = FMU3Slave(
                guid=md.guid, unzipDirectory=str(self.unzipdir), modelIdentifier=self.model, instanceName=spec.name
            )
            self.fmu.instantiate(loggingOn=False, logMessage=lambda env, st, cat, msg: log(env, name, st, cat, msg))
            names = ("fmi3GetFloat64", "fmi3SetFloat64", "fmi3GetInt32", "fmi3GetBoolean", "fmi3DoStep")
        else:
            from fmpy.fmi2 import FMU2Slave

            self.fmu = FMU2Slave(
                guid=md.guid, unzipDirectory=str(self.unzipdir), modelIdentifier=self.model, instanceName=spec.name
            )
            self.fmu.instantiate(callbacks=callbacks, loggingOn=False)
            names = ("fmi2GetReal", "fmi2SetReal", "fmi2GetInteger", "fmi2GetBoolean", "fmi2DoStep")
            self.fmu.setupExperiment(startTime=start_time)
        self.c = c_void_p(self.fmu.component)
        # The C kernel calls the FMI functions by address; fmpy's own objects stay as they are.
        dll = self.fmu.dll
        self.getReal, self.setReal, self.getInteger, self.getBoolean, self.doStep = (dll[n] for n in names)

    def values_call(self, f, vrs, n: int, buf) -> "_Call":
        """A get/set call of ``n`` values (the kernel passes FMI 3.0's number of values again)."""
        return _Call(KIND_VALUES3 if self.fmi3 else KIND_VALUES2, f, self.c, vrs, n, buf)

    def step_call(self) -> "_Call":
        """doStep at the kernel's t and h, noSetFMUStatePriorToCurrentPoint true: the master never
        rolls a step back."""
        return _Call(KIND_STEP3 if self.fmi3 else KIND_STEP2, self.doStep, self.c, no_set_prior=1)

    def wants_to_terminate(self) -> bool:
        """After a doStep stage failed: did this FMU ask to end the simulation by FMI 2.0's
        fmi2Discard with fmi2Terminated? (FMI 3.0's terminateSimulation comes with the status:
        _Fail.terminate.) Ask only after its message was taken: in FMI 2.0's error state the
        query itself is refused, and logged."""
        if self.fmi3:
            return False
        from fmpy.fmi2 import fmi2Terminated

        try:
            return bool(self.fmu.getBooleanStatus(fmi2Terminated))
        except Exception:  # the doStep failed (error state): not a request to terminate
            return False

    def boolean_buffer(self, n: int):
        return (c_bool if self.fmi3 else c_int) * n

    def enter_initialization(self) -> None:
        if self.fmi3:
            self.fmu.enterInitializationMode(startTime=self.start_time)
        else:
            self.fmu.enterInitializationMode()

    def var(self, name: str):
        v = self.vars.get(name)
        if v is None:
            raise UserError(f"FMU {self.model} ({self.name}) has no variable {name!r}")
        return v

    def expand(self, name: str) -> list[str]:
        """A scalar name, or a vector's base name -> its element names."""
        if name in self.vars:
            return [name]
        out = []
        for i in itertools.count(1):
            if f"{name}[{i}]" not in self.vars:
                break
            out.append(f"{name}[{i}]")
        if not out:
            raise UserError(f"FMU {self.model} ({self.name}) has no variable {name!r}")
        return out

    def set_parameters(self, values: dict[str, tuple[str, Any]] | None = None) -> None:
        """Set {name: (type, value)}; default the component's parameters from the .ssp."""
        f, v3 = self.fmu, self.fmi3
        for pname, (kind, value) in (self.spec.parameters if values is None else values).items():
            vr = [self.var(pname).valueReference]
            if kind == "Real":
                (f.setFloat64 if v3 else f.setReal)(vr, [value])
            elif kind in ("Integer", "Enumeration"):
                (f.setInt32 if v3 else f.setInteger)(vr, [value])
            elif kind == "Boolean":
                f.setBoolean(vr, [value])
            else:
                f.setString(vr, [value])


def _ptr(arr: np.ndarray, offset: int = 0):
    return ctypes.cast(arr.ctypes.data + arr.itemsize * offset, POINTER(c_double))


def _vr_array(vrs: list[int]):
    return (c_uint * len(vrs))(*vrs)


class _Call(NamedTuple):
    """One FMI call as cosim/step_kernel.c makes it (its KernelCall): which FMI signature
    (``kind``, a ``kernel.KIND_*``: fmi2GetReal/SetReal/GetInteger/GetBoolean or their FMI 3.0
    counterparts, fmi2DoStep or fmi3DoStep), the C function, the instance and, for get/set, the
    value references, their count and the buffer (or a pointer into the signal array), stated
    where the call is built; t and h of a doStep are the kernel's."""

    kind: int
    fn: Any
    c: Any
    vr: Any = None
    n: int = 0
    buf: Any = None
    no_set_prior: int = 0


class _Stage(NamedTuple):
    """Calls on one FMU whose status codes are OR-ed and checked together. A status worse than
    fmi2Warning is reported as "FMU <name> failed to <what>" at t, or at t + h if ``after_step``."""

    name: str
    what: str
    after_step: bool
    calls: tuple[_Call, ...]


class _Row(NamedTuple):
    """One connected input: its signal's index in the signal array, its value reference, and the
    FMU that produces the signal."""

    index: int
    vr: int
    source: str


class _SetRun(NamedTuple):
    """One fmi2SetReal over contiguous signals, and the inputs it sets."""

    call: _Call
    rows: tuple[_Row, ...]


class _FmuCalls(NamedTuple):
    """The prebuilt calls of one FMU: set its inputs, step it, publish its outputs."""

    name: str
    sets: tuple[_SetRun, ...]
    step: _Call
    gets: tuple[_Call, ...]


class _Recorded(NamedTuple):
    """A requested record entry: 'Component.variable', and its scalar names and FMI type."""

    key: str
    component: str
    names: list[str]
    kind: str


@dataclass(frozen=True)
class _RecordSlot:
    """One getter call per (component, type) of the recorded variables; it fills ``buf``, which
    ``names`` index."""

    component: str
    kind: str
    names: list[str]
    buf: Any
    call: _Call


class _Column(NamedTuple):
    """Where a recorded scalar lives: the slot and its position in the slot's buffer."""

    slot: int
    j: int


class _CallList:
    """Stages as the C kernel's KernelCall array, built once and run any number of times
    (:meth:`run`): every call of every stage in order, for each step; the first stage whose
    OR-ed status is worse than fmi2Warning (or whose FMI 3.0 step asked to terminate) raises
    :class:`_Fail` naming it, at t, or t + h for ``after_step`` stages. The array holds raw
    pointers: this object keeps the stages (and so their buffers) alive."""

    def __init__(self, stages) -> None:
        self.stages = tuple(stages)
        calls = [c for s in self.stages for c in s.calls]
        self.kinds = [c.kind for c in calls]
        self._calls = (KernelCall * max(1, len(calls)))()
        for x, f in zip(self._calls, calls):
            x.f, x.c, x.kind, x.no_set_prior = ctypes.cast(f.fn, c_void_p).value, f.c.value, f.kind, f.no_set_prior
            if f.vr is not None:
                x.vr, x.n, x.buf = ctypes.cast(f.vr, POINTER(c_uint)), f.n, ctypes.cast(f.buf, c_void_p).value
        self._ends = (c_int * max(1, len(self.stages)))(*itertools.accumulate(len(s.calls) for s in self.stages))
        self._k_fail = c_longlong(0)
        self._run_steps = load_kernel()

    def run(self, t0: float, h: float, k0: int = 0, n: int = 1, ns=None) -> None:
        """Steps k0 .. k0 + n - 1 at t = t0 + k h (a one-off list: ``run(t, 0.0)``); ``ns``: None or
        one c_longlong per call, to which the kernel adds the nanoseconds spent in it."""
        n_stages = len(self.stages)
        s = self._run_steps(self._calls, self._ends, n_stages, t0, h, k0, n, byref(self._k_fail), ns)
        if s >= 0:
            stage = self.stages[s % n_stages]
            t = t0 + self._k_fail.value * h
            raise _Fail(
                stage.name, t + h if stage.after_step else t, stage.what, k=self._k_fail.value, terminate=s >= n_stages
            )

    def remaining(self, fail: "_Fail") -> "_CallList":
        """The stages of a step after the one that stopped it (names and actions identify a stage)."""
        i = next(i for i, s in enumerate(self.stages) if s.name == fail.name and s.what == fail.what)
        return _CallList(self.stages[i + 1 :])


def _schedule(plan: tuple[_FmuCalls, ...], algorithm: str, split: bool = False) -> tuple[_Stage, ...]:
    """The stages of one step. Gauss-Seidel: per FMU in loop order, set inputs, step, publish
    outputs, with one status check per FMU (per phase if ``split``, for timing them). Jacobi:
    all FMUs set inputs, then all step, then all publish."""
    phases = [
        (
            _Stage(p.name, "set inputs", False, tuple(s.call for s in p.sets)),
            _Stage(p.name, "do a step", False, (p.step,)),
            _Stage(p.name, "get outputs", True, p.gets),
        )
        for p in plan
    ]
    if algorithm == "jacobi":
        return tuple(fmu[i] for i in range(3) for fmu in phases)
    if split:
        return tuple(s for fmu in phases for s in fmu)
    return tuple(_Stage(p.name, "do a step", False, sum((s.calls for s in fmu), ())) for p, fmu in zip(plan, phases))


def _set_runs(comp: _Component, sig: np.ndarray, rows) -> tuple[_SetRun, ...]:
    """The fmi2SetReal calls of ``comp`` for ``rows``: one per run of contiguous signals."""
    runs: list[list[_Row]] = []
    for row in sorted(rows):
        if runs and row.index == runs[-1][-1].index + 1:
            runs[-1].append(row)
        else:
            runs.append([row])
    return tuple(
        _SetRun(
            comp.values_call(comp.setReal, _vr_array([r.vr for r in run]), len(run), _ptr(sig, run[0].index)),
            tuple(run),
        )
        for run in runs
    )


def _layout(sources: dict[str, list[str]], inputs: dict[str, list[tuple[str, str, str]]]):
    """Order the source blocks in the signal array so that the consumers' inputs split into the
    fewest contiguous runs (each run is one fmi2SetReal call)."""
    best = None
    for order in itertools.permutations(sources):
        index, off = {}, 0
        for comp in order:
            for name in sources[comp]:
                index[(comp, name)] = off
                off += 1
        runs = 0
        for _dst, items in inputs.items():
            idx = sorted(index[(s, sn)] for s, sn, _ in items)
            runs += 1 + sum(1 for a, b in zip(idx, idx[1:]) if b != a + 1)
        if best is None or runs < best[0]:
            best = (runs, order, index)
    return best[1], best[2]


class Master:
    """Fixed-step master over a :class:`cosim.system.SystemSpec`.

    Use: ``m = Master(spec, options); result = m.run(stop_time); m.close()`` (or a with-block).
    """

    def __init__(self, spec: SystemSpec, options: MasterOptions | None = None) -> None:
        from fmpy import calloc, free
        from fmpy.fmi2 import (
            fmi2CallbackAllocateMemoryTYPE,
            fmi2CallbackFreeMemoryTYPE,
            fmi2CallbackFunctions,
            fmi2CallbackLoggerTYPE,
        )

        self.spec = spec
        self.opt = options or MasterOptions()
        self.h = float(spec.step_size if self.opt.step_size is None else self.opt.step_size)
        if not (self.h > 0 and np.isfinite(self.h)):
            raise UserError(f"communication step h must be > 0 s, got {self.h!r}")
        self.algorithm = self.opt.algorithm or spec.algorithm
        if self.algorithm not in ("gauss-seidel", "jacobi"):
            raise UserError(f"master algorithm must be 'gauss-seidel' or 'jacobi', got {self.algorithm!r}")
        if self.opt.kernel == "python":
            raise UserError(
                "master kernel 'python' no longer exists: cosim/step_kernel.c is the one executor "
                "(kernel 'c' or 'auto', the same)"
            )
        if self.opt.kernel not in ("auto", "c"):
            raise UserError(f"master kernel must be 'auto' or 'c', got {self.opt.kernel!r}")
        load_kernel()  # before any FMU is loaded: without a C compiler, the one clear error now
        self.t0 = float(spec.start_time if self.opt.start_time is None else self.opt.start_time)
        self.log = _Log()
        cb = fmi2CallbackFunctions()
        cb.logger = fmi2CallbackLoggerTYPE(self.log)
        cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        # No fmpy.logging.addLoggerProxy: it keeps ONE process-wide logger pointer, so a Master
        # that was freed left it dangling and the next FMU message anywhere in the process
        # (another Master, fmpy's default callbacks) jumped into freed memory. Our glue passes
        # the finished message as the format, with no variadic arguments, so a plain ctypes
        # callback reads it as it is.
        self._callbacks = cb
        self.comps: dict[str, _Component] = {}
        self._closed = False
        t_init = time.perf_counter()
        try:
            for name in spec.loop_order:
                self.comps[name] = _Component(spec.components[name], cb, self.t0, self.log)
            self._fmi("set parameters", lambda c: c.set_parameters())
            self._build_exchange()
            self._build_recording()
            self._initialize()
        except BaseException:
            self.close()
            raise
        self.init_time_s = time.perf_counter() - t_init
        self.k = 0
        """Steps done so far (the FMUs' time is t0 + k h)."""

    # -- helpers -----------------------------------------------------------------------------
    def _fmi(self, what: str, fn, comps=None) -> None:
        """Run fmpy calls per component, turning fmpy's exceptions into one clear error."""
        for c in comps or self.comps.values():
            try:
                fn(c)
            except UserError:
                raise
            except Exception as exc:
                raise CosimError(
                    f"FMU {c.model} ({c.name}) failed to {what}: {self.log.last_error(c.name)} [{exc}]"
                ) from None

    def _message(self, fail: _Fail) -> str:
        c = self.comps[fail.name]
        return (
            f"FMU {c.model} ({fail.name}) failed to {fail.what} at t = {fail.t:.6g} s: {self.log.last_error(fail.name)}"
        )

    def _build_exchange(self) -> None:
        sources: dict[str, list[str]] = {}
        inputs: dict[str, list[tuple[str, str, str]]] = {}
        for a, sa, b, sb in self.spec.connections:
            ca, cb = self.comps[a], self.comps[b]
            va, vb = ca.var(sa), cb.var(sb)
            if va.type != "Real" or vb.type != "Real":
                raise UserError(f"connection {a}.{sa} -> {b}.{sb}: only Real connections are supported")
            if vb.causality != "input":
                raise UserError(f"connection {a}.{sa} -> {b}.{sb}: {sb!r} is not an input of {cb.model}")
            if sa not in sources.setdefault(a, []):
                sources[a].append(sa)
            inputs.setdefault(b, []).append((a, sa, sb))
        order, index = _layout(sources, inputs)
        self.signal_names = [f"{c}.{n}" for c in order for n in sources[c]]
        self.sig = np.zeros(len(self.signal_names))
        plan = []
        for name in self.spec.loop_order:
            c = self.comps[name]
            gets = ()
            if name in sources:
                vrs = [c.var(n).valueReference for n in sources[name]]
                gets = (
                    c.values_call(c.getReal, _vr_array(vrs), len(vrs), _ptr(self.sig, index[(name, sources[name][0])])),
                )
            rows = [_Row(index[(s, sn)], c.var(dn).valueReference, s) for s, sn, dn in inputs.get(name, [])]
            plan.append(_FmuCalls(name, _set_runs(c, self.sig, rows), c.step_call(), gets))
        self._plan = tuple(plan)
        """Per FMU in loop order, its prebuilt calls."""

    def _build_recording(self) -> None:
        self._recorded: list[_Recorded] = []
        by_comp: dict[str, dict[str, list[str]]] = {}
        for comp, name in self.opt.record:
            if comp not in self.comps:
                raise UserError(f"record: unknown component {comp!r} (have {', '.join(self.comps)})")
            c = self.comps[comp]
            names = c.expand(name)
            kind = c.var(names[0]).type
            self._recorded.append(_Recorded(f"{comp}.{name}", comp, names, kind))
            by_comp.setdefault(comp, {}).setdefault(kind, []).extend(names)
        self._slots: list[_RecordSlot] = []
        self._columns: dict[str, _Column] = {}
        for comp, kinds in by_comp.items():
            c = self.comps[comp]
            for kind, names in kinds.items():
                names = list(dict.fromkeys(names))
                vrs = _vr_array([c.var(n).valueReference for n in names])
                if kind == "Real":
                    buf, getter = (c_double * len(names))(), c.getReal
                elif kind in ("Integer", "Enumeration"):
                    buf, getter = (c_int * len(names))(), c.getInteger
                elif kind == "Boolean":
                    buf, getter = c.boolean_buffer(len(names))(), c.getBoolean
                else:
                    raise UserError(f"record: {comp}.{names[0]} is a {kind}; only Real, Integer, Boolean")
                for j, n in enumerate(names):
                    self._columns[f"{comp}.{n}"] = _Column(len(self._slots), j)
                self._slots.append(_RecordSlot(comp, kind, names, buf, c.values_call(getter, vrs, len(names), buf)))
        self._record_calls = _CallList(
            _Stage(comp, "record outputs", False, tuple(s.call for s in self._slots if s.component == comp))
            for comp in by_comp
        )
        self._stop_column = None
        if self.opt.stop_when is not None:
            comp, name = self.opt.stop_when
            key = f"{comp}.{name}"
            if key not in self._columns:
                raise UserError(f"stop_when {key}: record it too")
            self._stop_column = self._columns[key]

    def _initialize(self) -> None:
        self._fmi("enter initialization mode", lambda c: c.enter_initialization())
        done: set[str] = set()
        plan = {p.name: p for p in self._plan}
        t0 = self.t0
        try:
            for name in self.spec.init_order:
                p, c = plan[name], self.comps[name]
                # only the inputs whose source has left initialisation; the others keep their start values
                rows = [r for s in p.sets for r in s.rows if r.source in done]
                sets = tuple(s.call for s in _set_runs(c, self.sig, rows))
                _CallList((_Stage(name, "set inputs in initialization mode", False, sets),)).run(t0, 0.0)
                self._fmi("exit initialization mode", lambda x: x.fmu.exitInitializationMode(), [c])
                _CallList((_Stage(name, "get initial outputs", False, p.gets),)).run(t0, 0.0)
                done.add(name)
            _CallList(
                tuple(_Stage(p.name, "exchange initial outputs", False, p.gets) for p in self._plan)
                + tuple(
                    _Stage(p.name, "exchange initial outputs", False, tuple(s.call for s in p.sets)) for p in self._plan
                )
            ).run(t0, 0.0)
        except _Fail as fail:
            raise CosimError(self._message(fail)) from None

    # -- the run -----------------------------------------------------------------------------
    def run(self, stop_time: float | None = None) -> RunResult:
        """Step from where the FMUs are (the start time, or the time of a restored state) to
        ``stop_time`` (s; None: the .ssp's), or until stop_when; the result records from there.
        The stepping loop (:meth:`_step_loop`) runs the step's call list through the C kernel
        between the visits of an observer (:class:`_Recording`)."""
        h, base = self.h, self.k
        t_start = self.t0 + base * h  # the FMUs' time: t0 + k h, never an accumulated sum
        stop = float(self.spec.stop_time if stop_time is None else stop_time)
        n_steps = int(round((stop - self.t0) / h)) - base
        if n_steps < 1:
            raise UserError(f"stop time {stop} s must be at least one step ({h} s) after the current time {t_start} s")
        step = _CallList(_schedule(self._plan, self.algorithm))
        rec = _Recording(self, n_steps, t_start)
        if self.opt.progress:
            rec.start_progress(stop)
        try:
            rec.sample(0, t_start)
        except _Fail as fail:
            rec.close()
            raise CosimError(self._message(fail)) from None
        wall0 = time.perf_counter()
        try:
            status, k_done, error = self._step_loop(step, rec, n_steps)
        finally:
            rec.close()
        wall = time.perf_counter() - wall0
        self.k = base + k_done
        data, t_rec, signals = rec.results(k_done)
        result = RunResult(
            t=t_rec,
            data=data,
            signal_names=list(self.signal_names),
            signals=signals,
            step_size=h,
            algorithm=self.algorithm,
            status=status,
            error=error,
            sim_time_s=k_done * h,
            wall_time_s=wall,
            init_time_s=self.init_time_s,
            n_steps=k_done,
        )
        if error is not None:
            raise CosimError(error, result)
        return result

    def _step_loop(self, step: _CallList, rec: "_Recording", n_steps: int) -> tuple[str, int, str | None]:
        """Steps 0 .. n_steps - 1 of this run (k counted from its start): the kernel runs the
        steps up to each step the observer wants to see, then the observer looks. Returns
        (status, steps done, error message or None)."""
        h, base, k_next = self.h, self.k, 0
        try:
            for k in _step_indices(n_steps, rec.decim, batched=not rec.every_step):
                step.run(self.t0, h, base + k_next, k + 1 - k_next)
                k_next = k + 1
                if rec.after_step(k, self.t0 + (base + k) * h + h):
                    return "stopped", k + 1, None
        except _Fail as fail:
            return self._after_failure(fail, step, rec)
        return "complete", n_steps, None

    def _after_failure(self, fail: "_Fail", step: _CallList, rec: "_Recording") -> tuple[str, int, str | None]:
        """A stage of step ``fail.k`` failed. If an FMU only asked to end the run (FMI 3.0
        terminateSimulation, FMI 2.0 fmi2Discard + fmi2Terminated), the other FMUs complete that
        step and the run is 'stopped' after it; else it 'failed' before it."""
        k_fail = fail.k - self.k
        error = self._message(fail)
        if fail.what != "do a step" or not (fail.terminate or self.comps[fail.name].wants_to_terminate()):
            return "failed", k_fail, error
        try:
            step.remaining(fail).run(self.t0, self.h, fail.k)
        except _Fail as fail2:
            return "failed", k_fail, self._message(fail2)
        rec.signals_now(k_fail + 1)
        return "stopped", k_fail + 1, None

    def profile_steps(self, n_steps: int) -> dict[str, float]:
        """Run ``n_steps`` Gauss-Seidel steps through the C kernel, continuing from where the FMUs
        are, timing every FMU call inside the kernel (CLOCK_MONOTONIC, nanoseconds per call).
        Returns seconds inside doStep, inside get/set (value exchange), the overhead of the timer
        (what a timed interval adds, measured in the kernel, times the calls timed), and the
        total wall time of the kernel's call (perf_counter)."""
        step = _CallList(_schedule(self._plan, "gauss-seidel", split=True))
        ns = (ctypes.c_longlong * max(1, len(step.kinds)))()
        per_call = timer_overhead_ns()
        k0 = self.k
        w0 = time.perf_counter_ns()
        try:
            step.run(self.t0, self.h, k0, n_steps, ns)
        except _Fail as fail:
            raise CosimError(self._message(fail)) from None
        wall = time.perf_counter_ns() - w0
        self.k = k0 + n_steps
        is_step = [kind in (KIND_STEP2, KIND_STEP3) for kind in step.kinds]
        return {
            "steps": n_steps,
            "do_step_s": sum(t for t, st in zip(ns, is_step) if st) * 1e-9,
            "exchange_s": sum(t for t, st in zip(ns, is_step) if not st) * 1e-9,
            "timer_overhead_s": n_steps * len(step.kinds) * per_call * 1e-9,
            "wall_s": wall * 1e-9,
        }

    # -- FMU states: branch runs from a shared prefix ------------------------------------------
    def save_state(self) -> "MasterState":
        """Every FMU's state (fmi2GetFMUstate / fmi3GetFMUState), the signal array and the step
        count: :meth:`restore_state` puts the whole system back here, any number of times."""
        states = {}
        for c in self.comps.values():
            try:
                states[c.name] = c.fmu.getFMUState() if c.fmi3 else c.fmu.getFMUstate()
            except Exception as exc:
                raise CosimError(
                    f"FMU {c.model} ({c.name}) failed to save its state: {self.log.last_error(c.name)} [{exc}]"
                ) from None
        return MasterState(states, self.sig.copy(), self.k)

    def restore_state(self, state: "MasterState") -> None:
        for c in self.comps.values():
            try:
                (c.fmu.setFMUState if c.fmi3 else c.fmu.setFMUstate)(state.fmu_states[c.name])
            except Exception as exc:
                raise CosimError(
                    f"FMU {c.model} ({c.name}) failed to restore its state: {self.log.last_error(c.name)} [{exc}]"
                ) from None
        self.sig[:] = state.signals
        self.k = state.k

    def free_state(self, state: "MasterState") -> None:
        for c in self.comps.values():
            s = state.fmu_states.pop(c.name, None)
            if s is not None:
                (c.fmu.freeFMUState if c.fmi3 else c.fmu.freeFMUstate)(s)

    def set_tunable(self, component: str, values: dict[str, Any]) -> None:
        """Set tunable parameters of ``component`` between steps ({FMU variable: value}) and
        publish its outputs again, so the next step's inputs see them at once."""
        c = self.comps.get(component)
        if c is None:
            raise UserError(f"unknown component {component!r} (have {', '.join(self.comps)})")
        typed = {}
        for name, value in values.items():
            v = c.var(name)
            if v.causality != "parameter" or v.variability != "tunable":
                raise UserError(
                    f"{component}.{name} is not a tunable parameter of {c.model} "
                    f"(causality {v.causality}, variability {v.variability})"
                )
            typed[name] = (v.type, value)
        self._fmi("set tunable parameters", lambda x: x.set_parameters(typed), [c])
        plan = next(p for p in self._plan if p.name == component)
        try:
            _CallList((_Stage(component, "get outputs after a parameter change", False, plan.gets),)).run(
                self.t0 + self.k * self.h, 0.0
            )
        except _Fail as fail:
            raise CosimError(self._message(fail)) from None

    # -- teardown ----------------------------------------------------------------------------
    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        for c in self.comps.values():
            try:
                c.fmu.terminate()
            except Exception:
                pass  # a failed FMU may refuse terminate; freeing it is what matters
            try:
                c.fmu.freeInstance()
            except Exception:
                pass

    def __enter__(self) -> "Master":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


@dataclass
class MasterState:
    """A saved system (:meth:`Master.save_state`): the FMU states by component, the signal
    array and the step count k (time t0 + k h)."""

    fmu_states: dict[str, Any]
    signals: np.ndarray
    k: int


class _Fail(Exception):
    """A stage's status was worse than fmi2Warning, or an FMI 3.0 step asked to terminate: which
    FMU, when, doing what (and in which step)."""

    def __init__(self, name: str, t: float, what: str, k: int | None = None, terminate: bool = False) -> None:
        self.name, self.t, self.what, self.k = name, t, what, k
        self.terminate = terminate
        """Only an FMI 3.0 terminateSimulation stopped the stage (no status worse than Warning)."""


def _step_indices(n_steps: int, decim: int, batched: bool):
    """Step indices the run loop visits: every step (the observer logs every step's signals), or
    only each recording step and the last one (the steps in between run inside one stepper call)."""
    if not batched:
        return range(n_steps)
    last = list(range(decim - 1, n_steps, decim))
    return last + [n_steps - 1] if not last or last[-1] != n_steps - 1 else last


class _Recording:
    """The observer of one run: the recorded variables every ``decim`` steps (one getter stage
    per component), the whole signal array after every step if the options ask for it
    (``every_step``), the stop_when rule with its delay, and the progress bar. The stepping loop
    shows it each step it visits, after the step ran (:meth:`after_step`)."""

    def __init__(self, master: Master, n_steps: int, t_start: float) -> None:
        opt, h = master.opt, master.h
        self.decim = 1 if opt.record_interval_s is None else max(1, int(round(opt.record_interval_s / h)))
        self.every_step = opt.record_signals
        n_rec = n_steps // self.decim + 1
        self._slots, self._calls = master._slots, master._record_calls
        self._recorded, self._columns = master._recorded, master._columns
        self._arrays = [
            np.zeros((n_rec, len(s.names)), dtype=float if s.kind == "Real" else np.int32) for s in self._slots
        ]
        self._views = [np.ctypeslib.as_array(s.buf) for s in self._slots]
        self._t = np.zeros(n_rec)
        self._sig = master.sig
        self._sig_log = np.zeros((n_steps + 1, master.sig.size)) if opt.record_signals else None
        self._stop_column, self._stop_k = master._stop_column, None
        self._delay_steps = int(round(opt.stop_delay_s / h))
        self._h, self._t_start, self.row = h, t_start, 0
        self._bar = None
        self._wall0 = time.perf_counter()

    def sample(self, row: int, t: float) -> None:
        """Read the recorded variables into ``row`` at time t (s); row 0 also logs the signals."""
        self._calls.run(t, 0.0)
        for arr, view in zip(self._arrays, self._views):
            arr[row] = view
        self._t[row] = t
        if row == 0:
            if self._sig_log is not None:
                self._sig_log[0] = self._sig
            self.row = 1

    def after_step(self, k: int, t_end: float) -> bool:
        """Step k (of this run) ended at ``t_end``; True when the stop rule ends the run here."""
        if self._sig_log is not None:
            self._sig_log[k + 1] = self._sig
        if (k + 1) % self.decim:
            return False
        self.sample(self.row, t_end)
        self.row += 1
        self._progress(t_end)
        col = self._stop_column
        if col is not None and self._stop_k is None and self._views[col.slot][col.j]:
            self._stop_k = k
        return self._stop_k is not None and k - self._stop_k >= self._delay_steps

    def signals_now(self, k_done: int) -> None:
        """The signal array after the step that completed a run an FMU ended."""
        if self._sig_log is not None:
            self._sig_log[k_done] = self._sig

    def start_progress(self, stop: float) -> None:
        from tqdm import tqdm

        self._bar = tqdm(
            total=round(stop - self._t_start, 6),
            unit="s sim",
            file=None,
            leave=False,
            bar_format="{l_bar}{bar}| {n:.2f}/{total:.2f} s sim [{elapsed}<{remaining}{postfix}]",
        )

    def _progress(self, t_end: float) -> None:
        if self._bar is None:
            return
        self._bar.update(self._h * self.decim)
        if self.row % 20 == 0:
            el = time.perf_counter() - self._wall0
            self._bar.set_postfix_str(f"{(t_end - self._t_start) / el:.1f}x real time", refresh=False)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()

    def results(self, k_done: int) -> tuple[dict[str, np.ndarray], np.ndarray, np.ndarray | None]:
        """(recorded data by 'Component.variable', their times, the signal log or None)."""
        row = self.row
        data: dict[str, np.ndarray] = {}
        for rec in self._recorded:
            cols = [self._columns[f"{rec.component}.{n}"] for n in rec.names]
            arr = np.column_stack([self._arrays[col.slot][:row, col.j] for col in cols])
            if rec.kind == "Boolean":
                arr = arr.astype(bool)
            scalar = len(rec.names) == 1 and rec.names[0] == rec.key.split(".", 1)[1]
            data[rec.key] = arr[:, 0] if scalar else arr
        signals = None if self._sig_log is None else self._sig_log[: k_done + 1].copy()
        return data, self._t[:row].copy(), signals
