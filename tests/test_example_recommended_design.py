"""examples/verify_recommended_design.toml spells out the design `robust analyse` recommends; a
TOML cannot import it, so this test catches the copy drifting from the NLP's optimum."""

from pathlib import Path

import pytest
import tomllib

from analysis.report_data import design_summary
from robust_core.params import SimParams

# every test here is slow: 1 s in all under the full suite's --durations=0 (pytest -m "not slow" skips them)
pytestmark = pytest.mark.slow

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "verify_recommended_design.toml"


@pytest.fixture(scope="module")
def optimum():
    return design_summary(SimParams())


def test_the_example_sets_the_recommended_design(optimum):
    spec = tomllib.loads(EXAMPLE.read_text())["set"]
    best = optimum["optimum"]
    assert best["success"]
    # the example rounds to 0.1 N/m and 1 mm
    assert spec["impedance.Kz"] == pytest.approx(best["Kz_N_per_m"], abs=0.05)
    assert spec["motion.delta_z_m"] == pytest.approx(best["delta_z_m"], abs=5e-4)
    # d_z is realised by the critical-damping mode at the spec's minimum damping ratio
    assert spec["impedance.damping"] == "critical"
    assert spec["impedance.damping_ratio"] == pytest.approx(optimum["spec"]["zeta_min"])
    assert best["checks"]["zeta_min"] == pytest.approx(optimum["spec"]["zeta_min"], rel=1e-3)
