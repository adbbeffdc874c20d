"""What the verdict report plots of one requirement on one run: its signals, their bounds and
ρ(t), read from a trace folder ``robust verify`` kept (``nominal/``, ``worst/<req>/``, the
falsification's counterexample).

ρ(t) is RTAMT's robustness (the monitor of ``verify.stl``) of the formula's body at each sample:
for ``always[w] φ`` it is ρ(φ, t), whose minimum over the window w is the requirement's ρ and
whose negative stretches inside w are the violation windows; any other formula is shown as
ρ(formula, t), the robustness of the whole formula judged from t on (no window is shaded).
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

__all__ = ["RequirementTrace", "requirement_trace", "bounds", "local_path", "violation_spans"]

_ALWAYS = re.compile(r"^\s*(?:always|G)\s*(\[[^\]]*\])?\s*(.+)$", re.S)
_NUM = r"[-+]?\d+(?:\.\d*)?(?:[eE][-+]?\d+)?"
_CMP = re.compile(rf"\b([A-Za-z_]\w*)\s*(<=|>=|<|>)\s*({_NUM})|({_NUM})\s*(<=|>=|<|>)\s*([A-Za-z_]\w*)\b")
_FOLDERS = ("nominal", "montecarlo", "worst", "falsification", "counterexamples", "sobol")


@dataclass
class RequirementTrace:
    t_s: np.ndarray
    signals: dict[str, np.ndarray]
    """Signal name -> (n,) values in the signal's SI unit."""
    rho_t: np.ndarray
    """(n,) ρ(t) in the requirement's unit (see the module docstring)."""
    window: tuple[int, int]
    """First and last sample (inclusive) of the outer ``always`` window (the whole run if none)."""
    outer_always: bool
    rho: float
    """min of rho_t over the window (outer always), else rho_t[0]: the requirement's ρ on this run."""


def local_path(out: Path, recorded: str | None) -> Path | None:
    """A path verdict.json recorded, inside ``out``: the same tail under ``out`` from its first
    verify sub-folder on (the folder may have been moved or copied since), else the recorded
    path if it lies outside any verify layout. None if it is not there."""
    if not recorded:
        return None
    p = Path(recorded)
    for i, part in enumerate(p.parts):
        if part in _FOLDERS:
            q = out.joinpath(*p.parts[i:])
            return q if q.exists() else None
    return p if p.exists() else None


def bounds(formula: str) -> dict[str, list[tuple[str, float]]]:
    """Signal -> [(comparison as written with the signal on the left, constant)]: the lines to
    draw beside a signal (``F_zU >= 3.0`` -> ("≥", 3.0))."""
    flip = {"<": ">", ">": "<", "<=": ">=", ">=": "<="}
    sym = {"<": "<", ">": ">", "<=": "≤", ">=": "≥"}
    out: dict[str, list[tuple[str, float]]] = {}
    for m in _CMP.finditer(formula):
        if m.group(1):
            name, op, value = m.group(1), m.group(2), float(m.group(3))
        else:
            name, op, value = m.group(6), flip[m.group(5)], float(m.group(4))
        out.setdefault(name, []).append((sym[op], value))
    return out


def _series(formula_samples: str, names, data: dict[str, list[float]], n: int) -> np.ndarray:
    from verify.stl import robustness_series

    rho = np.full(n, np.nan)
    for t, value in robustness_series(formula_samples, names, data):
        if 0 <= int(t) < n:
            rho[int(t)] = float(value)
    return rho


def requirement_trace(formula: str, run_dir: Path) -> RequirementTrace:
    """Signals, ρ(t), window and ρ of the STL ``formula`` on the run in ``run_dir``."""
    from verify.signals import load_trace
    from verify.stl import parse_stl
    from verify.stl import windows_to_samples as _windows_to_samples

    req = parse_stl(formula)
    trace = load_trace(run_dir, req.signals)
    n = len(trace.t)
    first = min(trace.scan_first, n - 1)
    data = {"time": list(range(n))}
    for s in req.signals:
        data[s] = [float(v) for v in trace.values[s]]
    m = _ALWAYS.match(formula)
    if m:
        body = m.group(2)
        window = (0, n - 1)
        if m.group(1):
            i, j = (int(x) for x in _windows_to_samples(m.group(1), trace.dt, (first, n - 1)).strip("[]").split(":"))
            window = (max(i, 0), min(j, n - 1))
        rho_t = _series(_windows_to_samples(body, trace.dt, (first, n - 1)), req.signals, data, n)
        inside = rho_t[window[0] : window[1] + 1]
        rho = float(np.nanmin(inside)) if np.isfinite(inside).any() else float("nan")
    else:
        window = (0, n - 1)
        rho_t = _series(_windows_to_samples(formula, trace.dt, (first, n - 1)), req.signals, data, n)
        rho = float(rho_t[0])
    return RequirementTrace(
        np.asarray(trace.t), {s: np.asarray(trace.values[s]) for s in req.signals}, rho_t, window, bool(m), rho
    )


def violation_spans(rt: RequirementTrace) -> list[tuple[float, float]]:
    """Time spans (s) inside the outer window where ρ(t) < 0 (none for other formulas), each
    from its first violating sample to the sample after its last (half a period at the end)."""
    if not rt.outer_always:
        return []
    i0, i1 = rt.window
    bad = np.zeros(len(rt.t_s), dtype=bool)
    bad[i0 : i1 + 1] = rt.rho_t[i0 : i1 + 1] < 0
    spans = []
    dt = float(np.median(np.diff(rt.t_s))) if len(rt.t_s) > 1 else 0.05
    edges = np.flatnonzero(np.diff(np.r_[0, bad.astype(int), 0]))
    for a, b in zip(edges[::2], edges[1::2]):
        spans.append((float(rt.t_s[a]), float(rt.t_s[b - 1]) + dt))
    return spans
