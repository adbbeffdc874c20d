"""Behaviour unchanged (issue 26): a fresh run of every built-in scenario against the references
stored in tests/data/reference_metrics/ (made by tests/data/make_reference_metrics.py on the base
of the refactor, before it). Every string, flag and integer equal; every float within REL_TOL
relative or ABS_TOL absolute.

Why not bit for bit: the refactor kept the FMUs bit for bit until PandaImpedance's control law
became the generated C of models/panda_symbolic.py's expression, which orders the floating-point
operations differently (a symbolic solve for the nullspace projector instead of a Cholesky one,
the rotation error from the relative rotation matrix instead of a quaternion product). Measured
against the references: metrics within 1.1e-9 relative (the largest, flat-press's
steady_force_std_N under Jacobi: a std of 9e-5 N, so 1e-13 N of difference), most within 1e-13;
the signal summaries within 1.6e-8 relative where the value itself is near zero (a mean angular
velocity of 9e-9 rad/s, 1.5e-16 rad/s apart), never more than 1e-13 absolute. Set REL_TOL and
ABS_TOL to 0 for a bit-for-bit comparison after regenerating the references."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import pytest

_TOOL = Path(__file__).resolve().parent / "data" / "make_reference_metrics.py"
_spec = importlib.util.spec_from_file_location("make_reference_metrics", _TOOL)
ref_tool = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(ref_tool)


REL_TOL = 1e-9
ABS_TOL = 1e-12
"""SI units (N, m, rad, s): far below any physical resolution here (the force readout's is 1e-2 N)."""


def _close(a, b) -> bool:
    if isinstance(a, float) and isinstance(b, float):
        return a == b or abs(a - b) <= REL_TOL * max(abs(a), abs(b)) + ABS_TOL
    return a == b and type(a) is type(b)


def _differences(ref, new, where="") -> list[str]:
    """Every place where ``new`` differs from ``ref`` (floats: beyond the tolerance; nested
    dicts and lists)."""
    if isinstance(ref, dict) and isinstance(new, dict):
        out = [f"{where}.{k}: missing" for k in ref if k not in new]
        out += [f"{where}.{k}: not in the reference" for k in new if k not in ref]
        for k in ref:
            if k in new:
                out += _differences(ref[k], new[k], f"{where}.{k}")
        return out
    if isinstance(ref, list) and isinstance(new, list):
        if len(ref) != len(new):
            return [f"{where}: length {len(new)} != {len(ref)}"]
        return [d for i, (a, b) in enumerate(zip(ref, new)) for d in _differences(a, b, f"{where}[{i}]")]
    return [] if _close(ref, new) else [f"{where}: {new!r} != reference {ref!r}"]


def test_differences_sees_what_the_tolerance_does_not_allow():
    """The comparison itself: a relative change of 2 REL_TOL in a nested list is a difference,
    half of it is not, an integer or a string must be equal, equal trees have none."""
    ref = {"a": [1.0, {"b": 0.1}], "s": "x", "n": 3}
    assert _differences(ref, json.loads(json.dumps(ref))) == []
    assert _differences(ref, {"a": [1.0, {"b": 0.1 * (1 + 0.5 * REL_TOL)}], "s": "x", "n": 3}) == []
    far = 0.1 * (1 + 2 * REL_TOL)
    assert _differences(ref, {"a": [1.0, {"b": far}], "s": "x", "n": 3}) == [f".a[1].b: {far!r} != reference 0.1"]
    assert _differences(ref, {"a": [1.0], "s": "y", "n": 4}) == [
        ".a: length 1 != 2",
        ".s: 'y' != reference 'x'",
        ".n: 4 != reference 3",
    ]


@pytest.mark.parametrize("run", ref_tool.RUNS, ids=[ref_tool.run_key(*r) for r in ref_tool.RUNS])
def test_scenario_matches_its_reference(run, fmu_sets):
    name, version, algorithm = run
    ref = json.loads((ref_tool.REF_DIR / f"{ref_tool.run_key(*run)}.json").read_text())
    new = ref_tool.reference_run(name, version, algorithm, fmus=dict(fmu_sets[version]))
    diffs = _differences(ref, json.loads(json.dumps(new)))
    assert not diffs, f"{len(diffs)} difference(s) from the reference, first: " + "; ".join(diffs[:8])


def test_new_keys_only_adds_and_never_refreshes():
    """``--new-keys-only``: a key the reference lacks is added at any depth, a value it holds is
    kept even where the fresh run differs (a refresh would hide a change of behaviour)."""
    ref = {"metrics": {"a": 1.0, "d": {"x": 2}}, "signals": {"s": [1.0]}}
    new = {"metrics": {"a": 1.5, "b": {"y": 3}, "d": {"x": 9, "z": 4}}, "signals": {"s": [7.0], "t": [0.0]}}
    assert ref_tool.with_new_keys(ref, new) == {
        "metrics": {"a": 1.0, "b": {"y": 3}, "d": {"x": 2, "z": 4}},
        "signals": {"s": [1.0], "t": [0.0]},
    }
