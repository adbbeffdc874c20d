"""verify runs a built system and never the build (issue 26, item 3): one ``build_fmus`` call per
verification, at the top (``verify.api.verify`` or ``robust verify``), however many batches the
falsification runs and however many points the workers co-simulate.

The build is counted, not replaced: ``models.build.build_fmus`` is wrapped so that each call, in
this process or in a forked worker (which inherits the wrapper), appends a line to a file, then
builds as always. Before this change the count was 1 + one per batch + one per point."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

SPEC = """scenario = "flat-press"
samples = 2
duration_s = 3.0
workers = 2
[parameters."contact.tissue_stiffness_N_per_m"]
distribution = "uniform"
low = 400.0
high = 1200.0
[requirements.late]
stl = "always[2.0:3.0] (F_true <= 50.0)"  # holds everywhere: the search spends its whole budget
[falsification]
budget = 4
"""


@pytest.fixture
def counted_build(tmp_path, monkeypatch, fmus):
    """A file that gets one line per build_fmus call, from any process forked after this."""
    import models.build

    calls = tmp_path / "build_calls.txt"
    real = models.build.build_fmus

    def counting(*args, **kwargs):
        with open(calls, "a") as f:
            f.write("build\n")
        return real(*args, **kwargs)

    monkeypatch.setattr(models.build, "build_fmus", counting)
    return calls


def _n_calls(calls: Path) -> int:
    return len(calls.read_text().splitlines()) if calls.is_file() else 0


def _n_points(out: Path) -> int:
    """Co-simulated points of the verification (every stage's folder)."""
    return sum(1 for _ in out.glob("**/points/*/params.json"))


def test_the_verify_api_builds_once_for_every_batch_and_point(tmp_path, counted_build):
    from verify import api

    api._MEMO.clear()
    spec = tmp_path / "spec.toml"
    spec.write_text(SPEC)
    out = tmp_path / "verdict"
    res = api.verify(spec, out)
    assert res["late"].rho_nominal is not None
    verdict = json.loads((out / "verdict.json").read_text())
    assert verdict["requirements"]["late"]["falsification"]["n_evaluations"] == 4
    assert _n_points(out) >= 1 + 2 + 4  # nominal, Monte Carlo and the falsification's points all ran
    assert _n_calls(counted_build) == 1


def test_robust_verify_builds_once(tmp_path, counted_build):
    from robust_cli.main import main

    spec = tmp_path / "spec.toml"
    spec.write_text(SPEC)
    out = tmp_path / "verdict"
    # 3: inconclusive (two samples decide no probability), a verdict all the same (0/1/3, not 2 or 4)
    assert main(["verify", str(spec), "--out", str(out), "--no-report", "--quiet"]) == 3
    assert json.loads((out / "verdict.json").read_text())["requirements"]["late"]["falsification"]["n_evaluations"] == 4
    assert _n_points(out) >= 1 + 2 + 4
    assert _n_calls(counted_build) == 1
