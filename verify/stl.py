"""Signal Temporal Logic requirements on a co-simulation's signals, monitored with RTAMT.

A formula is RTAMT's STL (``always``, ``eventually``, ``until``, ``and``, ``or``, ``not``,
``implies``, comparisons, ``abs``; Nickovic et al., RTAMT, ATVA 2020) over the names of
:data:`verify.signals.SIGNALS`, with time windows ``[a:b]`` in seconds from the start of the run
or ``[scan]``, the scanning window. Robustness ρ is RTAMT's quantitative semantics at the start of
the run, evaluated by its discrete-time offline monitor: for a comparison ``x >= c`` it is
``x - c`` in x's unit, ``and`` takes the minimum, ``always`` the minimum over its window; ρ >= 0
iff the formula holds on the samples.

The monitor runs on the sample index (the 20 Hz record, period 1 unit): every window is converted
from seconds to whole samples here, so a window's ends never depend on float rounding in the
monitor. ``[a:b]`` in seconds covers the samples whose time lies in [a, b] (to 1e-9 s).

Checked when the spec is read: the formula is boolean (a comparison, a boolean signal such as
``contact``, or temporal and boolean operators over them; ``always (F_zU + 3.0)`` is refused), and
no bounded window reaches past the run's length (the scenario's duration, the cap of a run that
stops when its path is done). Flagged on each run (:func:`monitor`), never silently satisfied:
``empty-window`` (the scanning window holds no sample: the formula is judged on the last sample),
``window-past-end`` (a run that stopped early, before a window's end: RTAMT's semantics, the
window's samples within the run, an always over none being +inf), ``vacuous`` (an implication's
antecedent is never true where it is evaluated).
"""

from __future__ import annotations

import logging
import math
import re
from dataclasses import dataclass

import numpy as np

from robust_core.errors import UserError

from .signals import SIGNALS, Trace

__all__ = [
    "StlRequirement",
    "parse_stl",
    "robustness",
    "monitor",
    "robustness_series",
    "windows_to_samples",
    "FormulaError",
    "FLAGS",
]

FLAGS = ("empty-window", "window-past-end", "vacuous")
"""The flags :func:`monitor` may raise on a run (see the module doc)."""

_WINDOW = re.compile(r"\[\s*([^\]:]*?)\s*(?::\s*([^\]]*?)\s*)?\]")
_IDENT = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")
_KEYWORDS = {
    "always",
    "eventually",
    "historically",
    "once",
    "until",
    "since",
    "and",
    "or",
    "not",
    "implies",
    "iff",
    "xor",
    "abs",
    "sqrt",
    "exp",
    "pow",
    "rise",
    "fall",
    "next",
    "prev",
    "true",
    "false",
    "G",
    "F",
    "H",
    "O",
    "U",
    "S",
    "X",
    "inf",
}


class FormulaError(UserError):
    """A formula that does not parse or names an unknown signal or window."""


@dataclass(frozen=True)
class StlRequirement:
    formula: str
    signals: tuple[str, ...]
    """The signals the formula names."""
    window_end_s: float = 0.0
    """The latest end of its bounded windows (s after the start); 0 without any."""

    @property
    def unit(self) -> str:
        units = sorted({SIGNALS[s].unit for s in self.signals})
        return units[0] if len(units) == 1 else "mixed (" + ", ".join(units) + ")"


def _window_ends(formula: str) -> list[float]:
    """The end b (s) of every bounded window [a:b] of ``formula``."""
    ends = []
    for m in _WINDOW.finditer(formula):
        if m.group(2) is not None:
            try:
                ends.append(float(m.group(2)))
            except ValueError:
                pass
    return ends


def windows_to_samples(formula: str, dt: float, scan: tuple[int, int] | None) -> str:
    """``formula`` with every [a:b] (s) and [scan] replaced by whole-sample bounds [i:j] (the
    form the monitor runs on, sample period 1)."""
    return _windows_to_samples(formula, dt, scan)


def robustness_series(formula_samples: str, names, data: dict[str, list[float]]) -> list[tuple[float, float]]:
    """RTAMT's ρ of ``formula_samples`` (windows in samples) at every sample index of ``data``
    ("time" plus one list per signal in ``names``): (index, ρ) pairs, as a report plots ρ(t)."""
    spec = _spec(formula_samples, names)
    _quiet_parse(spec)
    return [(float(t), float(v)) for t, v in spec.evaluate(data)]


def _windows_to_samples(formula: str, dt: float, scan: tuple[int, int] | None) -> str:
    """Replace every [a:b] (s) and [scan] with whole-sample bounds [i:j]."""

    def repl(m: re.Match) -> str:
        a, b = m.group(1), m.group(2)
        if b is None:
            if a != "scan":
                raise FormulaError(f"unknown window [{a}] (windows: [scan] or [a:b] in seconds)")
            i, j = scan if scan is not None else (0, 1)
            return f"[{i}:{j}]"
        try:
            lo, hi = float(a), float(b)
        except ValueError:
            raise FormulaError(f"window [{a}:{b}]: bounds must be numbers of seconds") from None
        if not (math.isfinite(lo) and math.isfinite(hi)) or lo < 0 or hi < lo:
            raise FormulaError(f"window [{a}:{b}]: need 0 <= a <= b (seconds)")
        return f"[{math.ceil(lo / dt - 1e-9)}:{math.floor(hi / dt + 1e-9)}]"

    return _WINDOW.sub(repl, formula)


def _spec(formula_samples: str, names):
    import rtamt

    spec = rtamt.StlDiscreteTimeOfflineSpecification()
    for n in names:
        spec.declare_var(n, "float")
    spec.spec = formula_samples
    return spec


def parse_stl(formula: str, run_length_s: float | None = None) -> StlRequirement:
    """Check ``formula`` now (syntax, signals, windows, a boolean formula; with ``run_length_s``,
    no window past the run's end); FormulaError naming the problem."""
    if not isinstance(formula, str) or not formula.strip():
        raise FormulaError("the formula is empty")
    stripped = _WINDOW.sub(" ", formula)
    stripped = re.sub(r"(?<![A-Za-z0-9_])\d+(\.\d*)?([eE][-+]?\d+)?", " ", stripped)
    names = [n for n in _IDENT.findall(stripped) if n not in _KEYWORDS]
    unknown = sorted({n for n in names if n not in SIGNALS})
    if unknown:
        raise FormulaError(
            f"unknown signal(s) {', '.join(map(repr, unknown))} in {formula!r}; "
            f"signals: {', '.join(SIGNALS)} (robust verify --list-signals)"
        )
    text = _windows_to_samples(formula, 1.0, None)
    spec = _spec(text, SIGNALS)
    try:
        _quiet_parse(spec)
    except Exception as exc:  # RTAMT raises its own exception type with the parser's message
        raise FormulaError(f"malformed formula {formula!r}: {_short(exc)}") from None
    _check_boolean(spec.ast.specs[0], formula)
    ends = _window_ends(formula)
    end = max(ends, default=0.0)
    if run_length_s is not None and end > run_length_s + 1e-9:
        raise FormulaError(
            f"{formula!r}: a window ends at {end:g} s, past the run's end at {run_length_s:g} s "
            "(the scenario's duration or duration_s); it would be judged on no sample"
        )
    return StlRequirement(formula, tuple(dict.fromkeys(names)), end)


def _kind(node) -> str:
    """'arith' for arithmetic nodes and constants, 'var' for a signal, 'bool' for the rest."""
    mod, name = type(node).__module__, type(node).__name__
    if ".arithmetic." in mod or name == "Constant":
        return "arith"
    return "var" if name == "Variable" else "bool"


def _check_boolean(node, formula: str, want_bool: bool = True) -> None:
    """FormulaError unless ``node`` is boolean where a truth value is needed (a boolean signal
    counts) and arithmetic where a number is (a comparison's operands)."""
    kind = _kind(node)
    if kind == "var":
        if want_bool and SIGNALS[node.name].unit != "bool":
            raise FormulaError(
                f"{formula!r}: {node.name!r} is a number ({SIGNALS[node.name].unit}) where a truth "
                f"value is needed; compare it, e.g. {node.name} >= 0"
            )
        return
    if want_bool and kind == "arith":
        raise FormulaError(
            f"{formula!r} is not a boolean formula: {node.name!r} is a number; a requirement "
            "needs comparisons (e.g. F_zU <= 10.0) joined by and/or/implies under always/eventually"
        )
    if not want_bool and kind == "bool":
        raise FormulaError(f"{formula!r}: {node.name!r} is a truth value used as a number")
    child_bool = want_bool and type(node).__name__ != "Predicate"
    for c in dict.fromkeys(getattr(node, "children", [])):
        _check_boolean(c, formula, child_bool)


def _short(exc: Exception) -> str:
    return str(exc).replace("RTAMT Exception: ", "").strip()


def _quiet_parse(spec) -> None:
    root = logging.getLogger()
    level = root.level
    root.setLevel(logging.ERROR)  # RTAMT warns on the root logger about implicit declarations
    try:
        spec.parse()
    finally:
        root.setLevel(level)


def robustness(req: StlRequirement, trace: Trace) -> float:
    """ρ of ``req`` on ``trace`` at the start of the run (in the signal's unit)."""
    return monitor(req, trace)[0]


def monitor(req: StlRequirement, trace: Trace) -> tuple[float, list[str]]:
    """ρ of ``req`` on ``trace`` at the start of the run (in the signal's unit) and the run's flags
    (FLAGS). An empty scanning window (the probe never reached the scan) is taken as the last
    sample only, so the formula is still judged, on where the run ended, and flagged."""
    n = len(trace.t)
    if n == 0:
        raise UserError("the run has no samples")
    flags = []
    if "[scan]" in req.formula.replace(" ", "") and trace.scan_first >= n:
        flags.append("empty-window")
    if req.window_end_s and req.window_end_s > float(trace.t[-1] - trace.t[0]) + 1e-9:
        flags.append("window-past-end")
    first = min(trace.scan_first, n - 1)
    text = _windows_to_samples(req.formula, trace.dt, (first, n - 1))
    spec = _spec(text, req.signals)
    _quiet_parse(spec)
    data = {"time": list(range(n))}
    for s in req.signals:
        data[s] = [float(v) for v in np.asarray(trace.values[s], dtype=float)]
    rho = float(spec.evaluate(data)[0][1])
    if _vacuous(spec.ast.specs[0], req.signals, data):
        flags.append("vacuous")
    return rho, flags


_TEMPORAL = {"Always": "always", "TimedAlways": "always", "Eventually": "eventually", "TimedEventually": "eventually"}


def _vacuous(root, names, data) -> bool:
    """True if some implication's antecedent is never true where the formula evaluates it: the
    antecedent under ``eventually`` with the interval of every temporal operator above it has
    ρ < 0 at the start."""

    def walk(node, wraps):
        if type(node).__name__ == "Implies":
            ante = node.children[0].name
            for begin, end in reversed(wraps):
                ante = f"eventually{'' if begin is None else f'[{begin}:{end}]'} ({ante})"
            spec = _spec(ante, names)
            _quiet_parse(spec)
            if float(spec.evaluate(data)[0][1]) < 0:
                return True
        if type(node).__name__ in _TEMPORAL:
            wraps = [*wraps, (getattr(node, "begin", None), getattr(node, "end", None))]
        elif type(node).__name__ not in ("Conjunction", "Disjunction", "Implies", "Negation", "Iff", "Xor"):
            return False  # below until/since/next the evaluation times are not one window: not judged
        return any(walk(c, wraps) for c in dict.fromkeys(node.children))

    return walk(root, [])
