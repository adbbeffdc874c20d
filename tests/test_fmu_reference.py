"""The sped-up FMUs give the same run as the unchanged algorithms: the three FMUs as built from
the reference commit ``benchmarks.bench_fmu_speed.BASE`` (before issue 14's speed work; its own
tree, generator and build, in a temporary folder) and as built from this tree run the same
moving-chest system for 3 s, and every recorded sample (poses, joint angles, forces, reference)
must agree to 1e-12.

Needs the reference commit in the git history (a shallow clone skips, naming it). When a later
change alters the FMUs' physics or variables on purpose, move BASE to the commit before the next
speed change, so this stays a check of speed work only.
"""

from __future__ import annotations

import subprocess
from pathlib import Path

import numpy as np
import pytest

from benchmarks.bench_fmu_speed import BASE, build_reference
from cosim.master import Master, MasterOptions
from cosim.run import RECORD_VARS, prepare_scenario
from cosim.system import read_system

# every test here is slow: 5 s in all under the full suite's --durations=0 (pytest -m "not slow" skips them)
pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[1]
RECORDED_THEN = [v for v in RECORD_VARS if v != ("Panda", "F_zU_obs")]
"""What both builds declare: the reference build predates the observation branches' output."""


def _has_commit(ref: str) -> bool:
    proc = subprocess.run(
        ["git", "-C", str(ROOT), "cat-file", "-e", f"{ref}^{{commit}}"], capture_output=True, check=False
    )
    return proc.returncode == 0


def _run(fmus, out: Path) -> dict[str, np.ndarray]:
    prep = prepare_scenario("moving-chest", out, h=1e-3, duration=3.0, fmus=fmus)
    spec = read_system(prep.ssp, extract_to=out / "ssp")
    try:
        with Master(spec, MasterOptions(record=RECORDED_THEN)) as m:
            return m.run().data
    finally:
        spec.cleanup()


@pytest.mark.skipif(not _has_commit(BASE), reason=f"reference commit {BASE} not in this clone's history")
def test_moving_chest_matches_the_reference_build_to_1e12(fmus, tmp_path):
    old = _run(build_reference(BASE, tmp_path), tmp_path / "old")
    new = _run({n: fmus[n] for n in ("PandaImpedance", "MotionGenerator", "PhantomContact")}, tmp_path / "new")
    assert old.keys() == new.keys()
    assert np.max(np.abs(new["Contact.F"])) > 1.0  # in contact: forces are compared, not zeros
    for key in old:
        a, b = np.asarray(old[key], float), np.asarray(new[key], float)
        assert a.shape == b.shape == (3001,) + a.shape[1:], key
        assert np.max(np.abs(a - b)) <= 1e-12, key
