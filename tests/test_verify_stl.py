"""STL robustness on hand-made traces whose robustness is known by construction, and the
analysis requirements' ρ on given values."""

import math

import numpy as np
import pytest

from robust_core.errors import UserError
from verify.analysis_req import analysis_rho, parse_analysis
from verify.signals import SIGNALS, Trace
from verify.stl import FormulaError, parse_stl, robustness

DT = 0.05


def _trace(F, scan_first=0, **others):
    n = len(F)
    values = {name: np.zeros(n) for name in SIGNALS}
    values["F_zU"] = np.asarray(F, dtype=float)
    for k, v in others.items():
        values[k] = np.asarray(v, dtype=float)
    return Trace(np.arange(n) * DT, values, scan_first)


def test_band_violated_by_its_excess_inside_the_scan_window_only():
    F = np.full(100, 6.0)
    F[5] = 0.5  # before the scanning window: must not count
    F[40] = 12.5  # 2.5 N above the band's top
    F[70] = 1.8  # 1.2 N below its bottom
    req = parse_stl("always[scan] (F_zU >= 3.0 and F_zU <= 10.0)")
    assert req.unit == "N"
    assert robustness(req, _trace(F, scan_first=20)) == pytest.approx(-2.5, abs=1e-12)
    F[40] = 6.0
    assert robustness(req, _trace(F, scan_first=20)) == pytest.approx(-1.2, abs=1e-12)


def test_band_that_holds_has_the_distance_to_the_nearer_edge():
    rng = np.random.default_rng(1)
    F = rng.uniform(4.0, 8.5, 200)
    rho = robustness(parse_stl("always[scan] (F_zU >= 3.0 and F_zU <= 10.0)"), _trace(F, scan_first=10))
    expected = min(F[10:].min() - 3.0, 10.0 - F[10:].max())
    assert rho > 0
    assert rho == pytest.approx(expected, abs=1e-12)


def test_seconds_window_covers_exactly_its_samples():
    F = np.full(100, 5.0)
    F[19] = 30.0  # t = 0.95 s, just before [1.0:2.0]
    F[41] = 30.0  # t = 2.05 s, just after
    F[30] = 14.0  # t = 1.5 s, inside: 6 N over the 8 N bound
    req = parse_stl("always[1.0:2.0] (F_zU < 8.0)")
    assert robustness(req, _trace(F)) == pytest.approx(-6.0, abs=1e-12)
    assert robustness(parse_stl("eventually[1.0:2.0] (F_zU >= 14.0)"), _trace(F)) == pytest.approx(0.0, abs=1e-12)


def test_reflex_limit_over_the_whole_run():
    F = np.linspace(0.0, 25.0, 51)
    assert robustness(parse_stl("always (F_zU < 20.0)"), _trace(F)) == pytest.approx(-5.0)


def test_contact_loss_and_penetration():
    n = 60
    contact = np.ones(n)
    contact[30:33] = -1.0
    pen = np.full(n, 0.004)
    pen[30:33] = -0.0015  # 1.5 mm gap
    tr = _trace(np.full(n, 5.0), scan_first=5, contact=contact, penetration=pen)
    assert robustness(parse_stl("always[scan] contact"), tr) == -1.0
    assert robustness(parse_stl("always[scan] (penetration > 0)"), tr) == pytest.approx(-0.0015)
    tr2 = _trace(np.full(n, 5.0), scan_first=5, contact=np.ones(n), penetration=np.full(n, 0.004))
    assert robustness(parse_stl("always[scan] contact"), tr2) == 1.0


@pytest.mark.parametrize(
    "formula, word",
    [
        ("always[scan] (F_z >= 3)", "unknown signal"),
        ("always[scan] (F_zU >= 3", "malformed formula"),
        ("always[fast] (F_zU >= 3)", "unknown window"),
        ("always[2:1] (F_zU >= 3)", "need 0 <= a <= b"),
        ("", "empty"),
    ],
)
def test_bad_formulas_name_the_problem(formula, word):
    with pytest.raises(FormulaError, match=word):
        parse_stl(formula)


def test_analysis_requirements_rho_is_value_minus_bound():
    vals = {"phase_margin_deg": 52.0, "steady_force_N": 6.2, "delay_margin_ms": math.inf}
    assert analysis_rho(parse_analysis("phase_margin_deg >= 45"), vals) == pytest.approx(7.0)
    assert analysis_rho(parse_analysis("phase_margin_deg >= 60"), vals) == pytest.approx(-8.0)
    assert analysis_rho(parse_analysis("3 <= steady_force_N <= 10"), vals) == pytest.approx(3.2)
    assert analysis_rho(parse_analysis("steady_force_N <= 6"), vals) == pytest.approx(-0.2)
    assert analysis_rho(parse_analysis("delay_margin_ms >= 5"), vals) == math.inf
    with pytest.raises(UserError, match="unknown analysis quantity"):
        parse_analysis("phase_margin >= 45")
    with pytest.raises(UserError, match="malformed"):
        parse_analysis("phase_margin_deg >= ")
