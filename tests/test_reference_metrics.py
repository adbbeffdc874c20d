"""Behaviour unchanged (issue 26): a fresh run of every built-in scenario against the references
stored in tests/data/reference_metrics/ (made by tests/data/make_reference_metrics.py on the base
of the refactor, before it). Bit for bit: every number of metrics.json and of the signal summary
equal as a float64; every string and flag equal."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import pytest

_TOOL = Path(__file__).resolve().parent / "data" / "make_reference_metrics.py"
_spec = importlib.util.spec_from_file_location("make_reference_metrics", _TOOL)
ref_tool = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(ref_tool)


def _differences(ref, new, where="") -> list[str]:
    """Every place where ``new`` differs from ``ref`` (exact equality; nested dicts and lists)."""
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
    return [] if ref == new and type(ref) is type(new) else [f"{where}: {new!r} != reference {ref!r}"]


def test_differences_finds_a_changed_last_bit():
    """The comparison itself: one ulp in a nested list is a difference, equal trees are none."""
    import math

    ref = {"a": [1.0, {"b": 0.1}], "s": "x"}
    assert _differences(ref, json.loads(json.dumps(ref))) == []
    assert _differences(ref, {"a": [1.0, {"b": math.nextafter(0.1, 1.0)}], "s": "x"}) == [
        f".a[1].b: {math.nextafter(0.1, 1.0)!r} != reference 0.1"]
    assert _differences(ref, {"a": [1.0], "s": "x"}) == [".a: length 1 != 2"]


@pytest.mark.parametrize("run", ref_tool.RUNS, ids=[ref_tool.run_key(*r) for r in ref_tool.RUNS])
def test_scenario_matches_its_reference_bit_for_bit(run, fmu_sets):
    name, version, algorithm = run
    ref = json.loads((ref_tool.REF_DIR / f"{ref_tool.run_key(*run)}.json").read_text())
    new = ref_tool.reference_run(name, version, algorithm, fmus=dict(fmu_sets[version]))
    diffs = _differences(ref, json.loads(json.dumps(new)))
    assert not diffs, f"{len(diffs)} difference(s) from the reference, first: " + "; ".join(diffs[:8])
