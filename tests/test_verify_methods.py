"""The three methods through verify's own code path on functions whose answer is known in
closed form: Sobol indices of Ishigami, coverage of the Clopper-Pearson interval, falsification
of a corner-only violation."""

import math

import numpy as np
import pytest

from robust_core.params import SimParams
from verify.distributions import Parameter, clopper_pearson
from verify.engine import run_verify
from verify.evaluate import FunctionEvaluator
from verify.methods import falsify, mc_points, monte_carlo, sobol, sobol_points
from verify.spec import spec_from_text


def test_sobol_indices_of_ishigami_match_the_analytic_values():
    # Ishigami: y = sin x1 + a sin² x2 + b x3⁴ sin x1, x_i ~ U(-π, π), a = 7, b = 0.1
    a, b = 7.0, 0.1
    params = [Parameter(f"x{i}", "uniform", -math.pi, math.pi) for i in (1, 2, 3)]
    V = a**2 / 8 + b * math.pi**4 / 5 + b**2 * math.pi**8 / 18 + 0.5
    V1 = 0.5 * (1 + b * math.pi**4 / 5) ** 2
    V2 = a**2 / 8
    V13 = b**2 * math.pi**8 * (1 / 18 - 1 / 50)
    S1 = [V1 / V, V2 / V, 0.0]
    ST = [(V1 + V13) / V, V2 / V, V13 / V]

    def ishigami(p):
        x1, x2, x3 = p["x1"], p["x2"], p["x3"]
        return {"y": math.sin(x1) + a * math.sin(x2) ** 2 + b * x3**4 * math.sin(x1)}

    problem, points = sobol_points(params, 2048, seed=3)
    assert len(points) == 2048 * (3 + 2)
    res = sobol(problem, FunctionEvaluator(ishigami)(points), ["y"], 2048, seed=3)["y"]
    for i, k in enumerate(("x1", "x2", "x3")):
        assert res.first[k] == pytest.approx(S1[i], abs=0.03), k
        assert res.total[k] == pytest.approx(ST[i], abs=0.03), k


def test_monte_carlo_interval_covers_the_true_probability():
    # violated exactly when x > 0.8 for x ~ U(0, 1): P = 0.2; 200 repetitions of N = 60
    params = [Parameter("x", "uniform", 0.0, 1.0)]
    ev = FunctionEvaluator(lambda p: {"r": 0.8 - p["x"]})
    covered = 0
    for seed in range(200):
        samples = ev(mc_points(params, 60, seed))
        r = monte_carlo(samples, ["r"])["r"]
        assert r.n_violations == sum(s.values["x"] > 0.8 for s in samples)
        covered += r.ci_low <= 0.2 <= r.ci_high
    assert covered / 200 >= 0.93  # Clopper-Pearson is conservative: coverage >= 95 % up to sampling


def test_clopper_pearson_against_beta_quantiles():
    from scipy.stats import beta

    lo, hi = clopper_pearson(7, 50)
    assert lo == pytest.approx(beta.ppf(0.025, 7, 44), rel=1e-9)
    assert hi == pytest.approx(beta.ppf(0.975, 8, 43), rel=1e-9)
    assert clopper_pearson(0, 200) == pytest.approx((0.0, 1 - 0.025 ** (1 / 200)), rel=1e-9)


def test_truncated_distributions_stay_in_bounds_and_match_their_cdf():
    from scipy import stats

    p = Parameter("k", "normal", 400.0, 1200.0, {"mean": 700.0, "std": 300.0})
    p.check()
    x = p.ppf(np.random.default_rng(0).random(20000))
    assert x.min() >= 400.0 and x.max() <= 1200.0
    ref = stats.truncnorm((400 - 700) / 300, (1200 - 700) / 300, loc=700, scale=300)
    assert np.mean(x) == pytest.approx(ref.mean(), rel=5e-3)


BOX = [Parameter("k", "uniform", 400.0, 1200.0), Parameter("d", "uniform", 0.02, 0.06)]
CENTRE = {"k": 800.0, "d": 0.04}
"""The optimiser's suggested start: the box's centre, far from the violating corner."""


def _steady_force(p):
    """Series springs Kz = 200 N/m and k_t: F = Kz k (δz)/(Kz + k), largest at the (k, δz) = (high, high) corner."""
    return 200.0 * p["k"] * p["d"] / (200.0 + p["k"])


def test_falsification_finds_a_corner_only_violation_and_none_where_none_exists():
    # F > 9.8 N only where k > 891 N/m and δz > 57 mm: about 2 % of the box, in one corner
    hit = falsify(BOX, FunctionEvaluator(lambda p: {"r": 9.8 - _steady_force(p)}), "r", 30, None, start=CENTRE)
    assert hit.falsified and hit.min_rho < 0
    assert _steady_force(hit.best.values) > 9.8
    # the largest force in the box is 10.286 N: a 10.5 N limit holds everywhere
    miss = falsify(BOX, FunctionEvaluator(lambda p: {"r": 10.5 - _steady_force(p)}), "r", 30, None, start=CENTRE)
    assert not miss.falsified and miss.n_evaluations == 30
    assert miss.min_rho == pytest.approx(10.5 - 200 * 1200 * 0.06 / 1400, abs=1e-9)  # found the corner


def test_engine_on_a_function_writes_verdict_and_junit(tmp_path):
    import json
    import xml.etree.ElementTree as ET

    spec = spec_from_text(
        """
        scenario = "flat-press"
        samples = 400
        probability_threshold = 0.1
        [parameters."contact.tissue_stiffness_N_per_m"]
        distribution = "uniform"
        low = 400.0
        high = 1200.0
        [requirements.soft]
        stl = "always (F_true <= 8.0)"
        [requirements.never]
        stl = "always (F_true <= 100.0)"
        [sensitivity]
        sobol_n = 64
    """.replace("\n        ", "\n")
    )
    # closed-form stand-in for the co-simulation: violated iff k_t > 1000 N/m, P = 0.25
    ev = FunctionEvaluator(lambda p: {"soft": 1000.0 - p["contact.tissue_stiffness_N_per_m"], "never": 1.0})
    v = run_verify(spec, tmp_path, evaluator=ev, progress=False)
    soft = v["requirements"]["soft"]
    assert soft["ci_low"] <= 0.25 <= soft["ci_high"]
    # the nominal point is the default k_t (the calibrated value, whatever it is today)
    k_nominal = SimParams().contact.tissue_stiffness_N_per_m
    assert soft["rho_nominal"] == pytest.approx(1000.0 - k_nominal) and soft["holds"] is False
    assert v["requirements"]["never"]["holds"] is True and v["requirements"]["never"]["p_violation"] == 0.0
    assert v["exit_code"] == 1
    assert (
        json.loads((tmp_path / "verdict.json").read_text())["requirements"]["soft"]["p_violation"]
        == soft["p_violation"]
    )
    suite = ET.parse(tmp_path / "junit.xml").getroot()
    assert suite.get("tests") == "2" and suite.get("failures") == "1"
    assert [c.get("name") for c in suite.iter("testcase") if c.find("failure") is not None] == ["soft"]


def test_a_failed_sample_is_recorded_counted_as_violation_and_the_rest_goes_on():
    params = [Parameter("x", "uniform", 0.0, 1.0)]

    def fn(p):
        if p["x"] > 0.9:
            raise RuntimeError("solver diverged")
        return {"r": 1.0}

    samples = FunctionEvaluator(fn)(mc_points(params, 100, 0))
    r = monte_carlo(samples, ["r"])["r"]
    n_bad = sum(s.values["x"] > 0.9 for s in samples)
    assert n_bad > 0 and r.n_failed == n_bad == r.n_violations and r.n == 100
    assert all("solver diverged" in s.error for s in samples if s.rho is None)
    assert r.worst[0].rho is None  # failed samples rank worst
