"""The verdict contract (issue 20) on functions whose answer is known in closed form: the
one-sided bounds against the beta quantiles, the samples-needed formula, the sequential test's
two error rates measured over many repetitions, the epistemic outer loop's upper probability, the
subset simulation of a Gaussian tail of known probability, and parameter synthesis of a known
boundary."""

import json
import math

import numpy as np
import pytest
from scipy import stats

from verify.decide import decide_probabilistic, decide_worst_case, samples_needed
from verify.distributions import Parameter, one_sided_bounds
from verify.engine import run_verify
from verify.evaluate import FunctionEvaluator
from verify.methods import SURROGATE_BIG, start_points, surrogate
from verify.sequential import looks, sequential_decision
from verify.spec import spec_from_text


def _spec(body: str):
    return spec_from_text('scenario = "flat-press"\n' + body.replace("\n    ", "\n"))


def test_one_sided_bounds_are_the_beta_quantiles():
    lo, up = one_sided_bounds(3, 40, 0.95)
    assert lo == pytest.approx(stats.beta.ppf(0.05, 3, 38), rel=1e-10)
    assert up == pytest.approx(stats.beta.ppf(0.95, 4, 37), rel=1e-10)
    assert one_sided_bounds(0, 100, 0.95) == pytest.approx((0.0, 1 - 0.05 ** (1 / 100)), rel=1e-12)
    assert one_sided_bounds(20, 20, 0.9)[1] == 1.0


def test_sixteen_clean_samples_cannot_show_one_percent_and_the_formula_says_how_many_would():
    d = decide_probabilistic(0, 16, 0.01, 0.95)
    assert d.verdict == "inconclusive"
    # n >= ln(1 - c) / ln(1 - p) = ln 0.05 / ln 0.99 = 298.07
    assert d.samples_needed == 299 == samples_needed(0, 16, 0.01, 0.95)
    assert decide_probabilistic(0, 299, 0.01, 0.95).verdict == "holds"
    assert decide_probabilistic(0, 298, 0.01, 0.95).verdict == "inconclusive"
    # 6 of 20 against p = 0.05: the one-sided 95 % lower bound beta(0.05; 6, 15) = 0.14 > 0.05
    v = decide_probabilistic(6, 20, 0.05, 0.95)
    assert v.verdict == "violated" and v.p_lower == pytest.approx(stats.beta.ppf(0.05, 6, 15), rel=1e-10)


def test_samples_needed_at_a_nonzero_rate_decides_at_that_rate():
    need = samples_needed(2, 100, 0.05, 0.95)
    assert need is not None and need > 100
    k = round(0.02 * need)
    assert one_sided_bounds(k, need, 0.95)[1] < 0.05
    assert samples_needed(5, 100, 0.05, 0.95) is None  # the observed rate is the threshold: nothing decides it


def test_worst_case_needs_a_search_and_falls_to_one_counterexample():
    assert decide_worst_case(1, False, "x", (0.0, 0.2)).verdict == "violated"
    assert decide_worst_case(0, True, "x", (0.0, 0.2)).verdict == "holds"
    assert decide_worst_case(0, False, "x", (0.0, 0.2)).verdict == "inconclusive"


def _bernoulli_error_rates(p_true, threshold, reps, seed, max_n=1000):
    rng = np.random.default_rng(seed)
    wrong_holds = wrong_violated = 0
    for _ in range(reps):
        draws = rng.random(max_n) < p_true
        cum = np.concatenate([[0], np.cumsum(draws)])
        d, _ = sequential_decision(lambda n, cum=cum: int(cum[n]), threshold, 0.95, max_n)
        wrong_holds += d.verdict == "holds" and p_true >= threshold
        wrong_violated += d.verdict == "violated" and p_true <= threshold
    return wrong_holds / reps, wrong_violated / reps


@pytest.mark.slow
def test_the_sequential_test_keeps_both_error_rates_under_five_percent():
    # at the threshold itself both wrong verdicts are as likely as they get: each must stay <= alpha = 0.05
    # (2000 repetitions: the estimate's 3-sigma is 0.015); the uncorrected repeated test would not
    plan = looks(1000)
    assert plan == [32, 64, 128, 256, 512, 1000]
    for p, seed in ((0.05, 1), (0.2, 2)):
        holds, violated = _bernoulli_error_rates(p, p, 2000, seed)
        assert holds <= 0.05 + 0.015 and violated <= 0.05 + 0.015, (p, holds, violated)
    # the naive test (no correction: full alpha at every look) does exceed alpha at p = 0.2
    rng = np.random.default_rng(3)
    naive = 0
    for _ in range(2000):
        cum = np.concatenate([[0], np.cumsum(rng.random(1000) < 0.2)])
        naive += any(one_sided_bounds(int(cum[n]), n, 0.95)[0] > 0.2 for n in plan)
    assert naive / 2000 > 0.06


def test_the_sequential_test_decides_clear_cases_early():
    d, n = sequential_decision(lambda n: 0, 0.01, 0.95, 1000)
    assert d.verdict == "holds" and n == 512  # ln(0.05 / 6) / ln(0.99) = 476.4: the look of 512
    d, n = sequential_decision(lambda n: n // 2, 0.05, 0.95, 1000)
    assert d.verdict == "violated" and n == 32


def test_surrogate_keeps_infinities_finite_and_ordered():
    xs = [-math.inf, -3.0, 0.0, 2.0, math.inf]
    ys = [surrogate(x) for x in xs]
    assert all(math.isfinite(y) for y in ys) and ys == sorted(ys)
    assert surrogate(math.inf) == SURROGATE_BIG and surrogate(math.nan) == -SURROGATE_BIG


def test_start_points_take_the_corners_of_the_worst_samples_when_all_corners_do_not_fit():
    ps = [Parameter(f"x{i}", "uniform", 0.0, 10.0) for i in range(6)]  # 64 corners, budget 20
    worst = [{f"x{i}": 9.0 if i % 2 else 1.0 for i in range(6)}]
    seeds = start_points(ps, 20, {f"x{i}": 5.0 for i in range(6)}, worst)
    assert len(seeds) == 3
    assert np.allclose(seeds[1], [0.1, 0.9] * 3) and np.array_equal(seeds[2], [0.0, 1.0] * 3)


def _run(spec, fn, tmp_path):
    return run_verify(spec, tmp_path, progress=False, evaluator=FunctionEvaluator(fn))


EPISTEMIC = """samples = 400
    seed = 2
    [parameters."contact.registration_error_m"]
    distribution = "uniform"
    low = 0.0
    high = 1.0
    nominal = 0.5
    [parameters."contact.friction_coefficient"]
    nature = "epistemic"
    low = 0.0
    high = 0.3
    [requirements.r]
    stl = "always (F_zU >= 0.0)"
    probability_threshold = {p}
    """


def test_epistemic_outer_loop_reports_each_corner_and_decides_on_the_worst(tmp_path):
    # rho = u - theta with u ~ U(0, 1): P(violation | theta) = theta exactly; theta in [0.0, 0.3]
    fn = lambda p: {"r": p["contact.registration_error_m"] - p["contact.friction_coefficient"]}
    v = _run(_spec(EPISTEMIC.format(p=0.1)), fn, tmp_path)
    corners = v["epistemic"]["points"]
    assert [c["values"]["contact.friction_coefficient"] for c in corners] == [0.0, 0.3]
    lo, hi = (c["requirements"]["r"] for c in corners)
    assert lo["n_violations"] == 0 and lo["verdict"] == "holds"
    assert hi["p_violation"] == pytest.approx(0.3, abs=0.07) and hi["verdict"] == "violated"
    r = v["requirements"]["r"]
    assert r["verdict"] == "violated" and v["exit_code"] == 1  # the worst corner decides, never the mixture
    # a threshold above the upper probability 0.3: holds at every corner
    v2 = _run(_spec(EPISTEMIC.format(p=0.45)), fn, tmp_path / "b")
    assert v2["requirements"]["r"]["verdict"] == "holds" and v2["exit_code"] == 0


def test_subset_simulation_estimates_a_known_gaussian_tail_in_a_fraction_of_the_runs(tmp_path):
    # rho = beta - (x1 + x2)/sqrt(2), x ~ N(0, I): P(rho < 0) = Phi(-beta) = 1e-4 exactly
    beta = float(stats.norm.isf(1e-4))
    spec = _spec("""samples = 50
    seed = 5
    [parameters."contact.registration_error_m"]
    distribution = "normal"
    mean = 0.0
    std = 1.0
    low = -9.0
    high = 9.0
    [parameters."motion.delta_z_m"]
    distribution = "normal"
    mean = 0.0
    std = 1.0
    low = -9.0
    high = 9.0
    [requirements.tail]
    stl = "always (F_zU >= 0.0)"
    probability_threshold = 0.001
    [rare_event]
    samples_per_level = 1000
    """)
    fn = lambda p: {"tail": beta - (p["contact.registration_error_m"] + p["motion.delta_z_m"]) / math.sqrt(2)}
    v = _run(spec, fn, tmp_path)
    r = v["requirements"]["tail"]
    rare = r["rare_event"]
    assert 2e-5 < rare["p_violation"] < 5e-4 and rare["p_upper"] < 1e-3
    assert rare["n_evaluations"] <= 6000 < rare["plain_mc_runs_for_same_upper_bound"]
    # 50 clean Monte Carlo samples cannot show P < 0.001; the rare-event bound does
    assert r["n_violations"] == 0 and r["verdict"] == "holds" and "subset simulation" in r["reason"]


@pytest.mark.slow
def test_subset_simulation_bounds_cover_the_tail_probability_as_stated():
    # the docstring's measurement, on fewer seeds: each one-sided 95 % bound covers 1e-4 in >= 80 % of runs
    from verify.rare import subset_simulation

    beta = float(stats.norm.isf(1e-4))
    ps = [Parameter(k, "normal", -9.0, 9.0, {"mean": 0.0, "std": 1.0}) for k in ("a", "b")]
    ev = FunctionEvaluator(lambda p: {"r": beta - (p["a"] + p["b"]) / math.sqrt(2)})
    runs = [subset_simulation(ps, ev, "r", None, seed=s) for s in range(40)]
    assert sum(r.p_upper >= 1e-4 for r in runs) >= 32 and sum(r.p_lower <= 1e-4 for r in runs) >= 32
    assert np.mean([r.p_violation for r in runs]) == pytest.approx(1e-4, rel=0.2)
    assert max(r.n_evaluations for r in runs) <= 6000  # plain Monte Carlo: 29 956 clean runs for the same bound


def test_synthesis_brackets_a_known_boundary(tmp_path):
    # rho = theta + z, z ~ N(0, 1): P(violation | theta) = Phi(-theta) <= 0.05 iff theta >= 1.645
    spec = _spec("""samples = 10
    seed = 1
    [parameters."contact.registration_error_m"]
    distribution = "normal"
    mean = 0.0
    std = 1.0
    low = -8.0
    high = 8.0
    [requirements.r]
    stl = "always (F_zU >= 0.0)"
    probability_threshold = 0.05
    [synthesis]
    parameter = "motion.delta_z_m"
    low = 0.0
    high = 4.0
    points = 5
    refine = 4
    samples = 3000
    """)
    v = _run(spec, lambda p: {"r": p["motion.delta_z_m"] + p["contact.registration_error_m"]}, tmp_path)
    s = v["synthesis"]
    assert len(s["intervals"]) == 1
    iv = s["intervals"][0]
    assert iv["inner"][1] == 4.0 and iv["outer"][1] is None
    # every value shown violated lies below the true boundary 1.645, every value shown to hold above it;
    # next to it 3000 samples cannot decide (inconclusive), so the region that holds starts a little above
    pts = s["points"]
    assert max(p["value"] for p in pts if p["verdict"] == "violated") < 1.645 <= iv["inner"][0] < 1.645 + 0.2
    assert iv["inner"][0] - iv["outer"][0] <= 4.0 / 4 / 2**4 + 1e-9  # bisected to the grid's 1/16


def test_infinite_rho_is_written_as_a_string_and_failures_are_counted(tmp_path):
    spec = _spec("""samples = 20
    [parameters."contact.registration_error_m"]
    distribution = "uniform"
    low = 0.0
    high = 1.0
    [requirements.r]
    stl = "always (F_zU >= 0.0)"
    """)

    def fn(p):
        x = p["contact.registration_error_m"]
        if x > 0.5:
            raise RuntimeError("set-up failed")
        return {"r": math.inf}

    v = _run(spec, fn, tmp_path)
    raw = json.loads((tmp_path / "verdict.json").read_text())
    r = raw["requirements"]["r"]
    assert r["rho_nominal"] == "inf" and r["n_failed"] >= 1 and r["n_violations"] == r["n_failed"]
    assert r["worst_rho"] is None  # the worst sample is a failed one: rho not computed
    assert v["requirements"]["r"]["verdict"] in ("violated", "inconclusive")


def test_falsification_restarts_wall_time_and_the_random_baseline():
    from verify.methods import falsify

    ps = [Parameter("x", "uniform", 0.0, 1.0), Parameter("y", "uniform", 0.0, 1.0)]
    ev = FunctionEvaluator(lambda p: {"r": 1.0 + p["x"] + p["y"]})  # never violated: every budget is spent
    r = falsify(ps, ev, "r", 8, None, restarts=3, stop_at_violation=True)
    assert r.n_evaluations == 24 and r.restarts == 3 and r.stopped_by == "budget"
    assert r.min_rho == pytest.approx(1.0)  # the (0, 0) corner is among the seeds: the minimum, exactly
    r = falsify(ps, ev, "r", 50, None, restarts=4, max_wall_s=1e-9)
    assert r.stopped_by == "wall time" and r.n_evaluations == 2  # one batch of 2, then the clock
    # the random baseline runs on the same code path and finds a half-box violation
    r = falsify(
        ps,
        FunctionEvaluator(lambda p: {"r": p["x"] - 0.5}),
        "r",
        20,
        None,
        optimizer="RandomSearch",
        start={"x": 0.9, "y": 0.5},
    )
    assert r.falsified and r.best.values["x"] < 0.5


def test_sobol_is_reproducible_at_seed_zero_and_flags_what_a_small_design_cannot_resolve():
    from verify.methods import sobol, sobol_points

    a, b = 7.0, 0.1
    ps = [Parameter(f"x{i}", "uniform", -math.pi, math.pi) for i in (1, 2, 3)]
    f = lambda p: {"y": math.sin(p["x1"]) + a * math.sin(p["x2"]) ** 2 + b * p["x3"] ** 4 * math.sin(p["x1"])}
    problem, pts = sobol_points(ps, 16, seed=0)
    ys = FunctionEvaluator(f)(pts)
    one, two = (sobol(problem, ys, ["y"], 16, seed=0)["y"] for _ in range(2))
    assert one.first_conf == two.first_conf and one.total_conf == two.total_conf  # seed 0 seeds the bootstrap
    assert one.unresolved and one.n_base_needed is not None and one.n_base_needed > 16
    problem, pts = sobol_points(ps, 4096, seed=0)
    big = sobol(problem, FunctionEvaluator(f)(pts), ["y"], 4096, seed=0)["y"]
    assert not big.unresolved  # at N = 4096 every interval is under 0.1 and consistent


def test_verify_and_validate_draw_from_one_model_of_uncertain_inputs():
    # a spec's parameter is a robust_core.uncertainty.Uncertain: the same truncated distributions, value for
    # value, and "lognormal" means (mu, sigma of ln x) in both; the truncated normal against scipy's truncnorm
    spec = _spec("""samples = 4
    [parameters."contact.tissue_stiffness_N_per_m"]
    distribution = "lognormal"
    mu = 6.5
    sigma = 0.4
    low = 300.0
    high = 1500.0
    source = "analysis/design.py DesignSpec"
    [parameters."contact.registration_error_m"]
    distribution = "normal"
    mean = 0.0
    std = 0.002
    low = -0.005
    high = 0.005
    [parameters."contact.friction_coefficient"]
    nature = "epistemic"
    low = 0.02
    high = 0.30
    [requirements.r]
    stl = "always (F_zU >= 0.0)"
    """)
    u = np.linspace(0.01, 0.99, 7)
    for p in spec.parameters:
        unc = p.to_uncertain()
        unc.check()
        assert unc.nature == p.nature and unc.source
        if not p.epistemic:
            assert np.array_equal(p.ppf(u), [unc.ppf(x) for x in u]), p.key
    reg = spec.parameters[1]
    a, b = -0.005 / 0.002, 0.005 / 0.002
    assert np.allclose(reg.ppf(u), stats.truncnorm(a, b, loc=0.0, scale=0.002).ppf(u), rtol=1e-12, atol=1e-15)
    assert spec.parameters[0].to_uncertain().source == "analysis/design.py DesignSpec"
    assert spec.parameters[1].to_uncertain().source.startswith("assumption")
