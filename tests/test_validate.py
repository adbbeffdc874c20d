"""robust validate: the band, pooling and variance-share statistics against independent truth
(scipy.stats, concatenated samples, a known linear model), the uncertainty and fitted tables,
the validation.json contract on a few short samples, resume and failed samples, and that no test
compares a fitted value with its own calibration data."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest
from scipy import stats

from robust_core.errors import UserError
from robust_core.fitted import FITTED, calibration_keys, is_calibrated
from robust_core.paper_values import PAPER
from robust_core.params import SimParams
from robust_core.uncertainty import (
    NATURES,
    UNCERTAIN,
    Branch,
    Uncertain,
    band,
    check_table,
    draw_run,
    draw_sample,
    inside_band,
    interval_score,
    parse_branch,
    pool_runs,
    variance_shares,
)

TESTS = Path(__file__).parent


def test_band_matches_scipy_quantiles_of_a_known_distribution():
    dist = stats.norm(2.0, 0.5)
    x = dist.rvs(size=20_000, random_state=np.random.default_rng(1))
    b = band(x)
    n = x.size
    for q, got in ((0.05, b["p05"]), (0.5, b["median"]), (0.95, b["p95"])):
        se = np.sqrt(q * (1 - q) / n) / dist.pdf(dist.ppf(q))  # asymptotic SE of a sample quantile
        assert abs(got - dist.ppf(q)) < 4 * se, q
    # the estimator is scipy's type-7 (alphap = betap = 1) sample quantile
    small = x[:37]
    ref = stats.mstats.mquantiles(small, [0.05, 0.5, 0.95], alphap=1, betap=1)
    sb = band(small)
    assert [sb["p05"], sb["median"], sb["p95"]] == pytest.approx(list(ref), rel=1e-12)
    # the order-statistic 90 % intervals hold the true quantiles
    assert b["p05_ci"][0] <= dist.ppf(0.05) <= b["p05_ci"][1]
    assert b["p95_ci"][0] <= dist.ppf(0.95) <= b["p95_ci"][1]
    assert inside_band(b, 2.0) and not inside_band(b, dist.ppf(0.99)) and not inside_band(b, dist.ppf(0.01))
    assert inside_band(b, b["p05"]) and inside_band(b, b["p95"])
    empty = band([float("nan"), None])
    assert empty["n"] == 0 and not inside_band(empty, 0.0)


def test_pooled_statistics_equal_those_of_the_concatenated_samples():
    rng = np.random.default_rng(3)
    parts = [rng.normal(m, s, n) for m, s, n in ((5.0, 0.3, 400), (6.5, 1.1, 250), (6.0, 0.1, 90))]
    runs = [
        {
            "n_force_samples": p.size,
            "mean_force_N": p.mean(),
            "std_force_N": p.std(),
            "min_force_N": p.min(),
            "max_force_N": p.max(),
        }
        for p in parts
    ]
    allx = np.concatenate(parts)
    got = pool_runs(runs)
    assert got["mean_force_N"] == pytest.approx(allx.mean(), rel=1e-12)
    assert got["std_force_N"] == pytest.approx(allx.std(), rel=1e-10)
    assert (got["min_force_N"], got["max_force_N"], got["n"]) == (allx.min(), allx.max(), allx.size)


def test_variance_shares_of_a_known_linear_model():
    rng = np.random.default_rng(4)
    n = 4000
    x1, x2 = rng.normal(size=n), rng.uniform(-1, 1, size=(n, 3))  # a 3-column group (a run-scoped input)
    y = 3.0 * x1 + x2 @ np.array([1.0, -1.0, 0.5]) + rng.normal(size=n)
    var2 = (1 + 1 + 0.25) / 3.0  # Var(U(-1, 1)) = 1/3
    total = 9.0 + var2 + 1.0
    res = variance_shares(y, {"a": x1[:, None], "b": x2})
    assert res["shares"]["a"] == pytest.approx(9.0 / total, abs=0.02)
    assert res["shares"]["b"] == pytest.approx(var2 / total, abs=0.02)
    assert res["r2"] == pytest.approx((9.0 + var2) / total, abs=0.02)
    few = variance_shares(y[:4], {"a": x1[:4, None], "b": x2[:4]})
    assert few["r2"] is None


def test_every_uncertain_input_has_a_nature_a_source_and_a_valid_range():
    from cosim.validation import known_keys

    keys = known_keys()
    groups = {k.split(".")[0] for k in keys}
    check_table(UNCERTAIN)
    for u in UNCERTAIN:
        assert u.nature in NATURES and len(u.source) > 40, u.key
        # a group this build has must have the key (a typo is an error, not an inactive entry)
        assert u.key in keys or u.key.split(".")[0] not in groups, u.key
        assert u.applies_to in ("all", "static", "moving", "accuracy")
        sim = u.key in keys and not u.key.startswith("accuracy.")
        if u.nature == "aleatory":
            assert u.scope in ("sample", "run")
            for q in (0.0, 0.05, 0.5, 0.95, 1.0):
                assert u.low <= u.ppf(q) <= u.high, (u.key, q)
            values = [u.value([0.5] * u.size if u.size > 1 else 0.5)]
        elif u.nature == "epistemic":
            values = [u.expand(x) for x in (u.low, u.high, u.nominal) if x is not None]
        else:
            assert any(b.plausible for b in u.branches) and all(b.source for b in u.branches)
            values = [b.value for b in u.branches]
        for value in values if sim else []:
            SimParams().with_values({u.key: value})
    assert sum(u.key in keys for u in UNCERTAIN) >= 8
    by = {u.key: u for u in UNCERTAIN}
    for key, paper in (
        ("contact.motion_amplitude_m", "moving_amplitude_m"),
        ("contact.motion_period_s", "moving_period_s"),
    ):
        assert by[key].low < PAPER[paper].value < by[key].high
    # the switches of issue 21 are branches, never random events
    assert by["robot.friction_link_side"].nature == "branch" and by["robot.force_offset_removed"].nature == "branch"
    assert by["robot.friction_scale"].nature == "epistemic" and by["robot.friction_scale"].low == 0.0


def test_truncated_distributions_match_scipy_truncnorm():
    """ppf of a truncated normal and of a truncated lognormal (mu, sigma of ln x) against
    scipy.stats.truncnorm written out independently."""
    n = Uncertain("x.a", "t", "aleatory", "m", "test source", dist="normal", a=1.0, b=2.0, low=0.0, high=4.0)
    ln = Uncertain("x.b", "t", "aleatory", "m", "test source", dist="lognormal", a=0.5, b=0.4, low=1.0, high=3.0)
    for u in (0.01, 0.3, 0.5, 0.9, 0.999):
        ref = stats.truncnorm((0.0 - 1.0) / 2.0, (4.0 - 1.0) / 2.0, loc=1.0, scale=2.0).ppf(u)
        assert n.ppf(u) == pytest.approx(ref, rel=1e-9)
        zl, zh = (np.log(1.0) - 0.5) / 0.4, (np.log(3.0) - 0.5) / 0.4
        assert ln.ppf(u) == pytest.approx(np.exp(stats.truncnorm(zl, zh, loc=0.5, scale=0.4).ppf(u)), rel=1e-9)


@pytest.mark.parametrize(
    "kw, match",
    [
        (dict(nature="aleatory", dist="normal", a=0.0, b=1.0, low=2.0, high=1.0), "low = 2.0 > high = 1.0"),
        (dict(nature="epistemic", low=3.0, high=1.0), "low = 3.0 > high"),
        (dict(nature="aleatory", dist="loguniform", a=1.0, b=2.0, low=5.0, high=6.0), "outside its support"),
        (dict(nature="aleatory", dist="lognormal", a=0.0, b=1.0, low=-2.0, high=-1.0), "outside its support"),
        (dict(nature="aleatory", dist="gamma", a=1.0, b=2.0, low=0.0, high=1.0), "unknown distribution"),
        (dict(nature="random"), "nature"),
        (dict(nature="epistemic", low=0.0, high=1.0, source=" "), "empty source"),
        (dict(nature="epistemic", low=0.0, high=1.0, nominal=2.0), "outside its interval"),
        (
            dict(nature="branch", branches=(Branch(True, False, "s"), Branch(False, False, "s")), default_branch=True),
            "one plausible",
        ),
    ],
)
def test_bad_uncertain_inputs_give_one_clear_error(kw, match):
    args = {"key": "robot.friction_scale", "effect": "e", "unit": "1", "source": "assumption: test"} | kw
    with pytest.raises(UserError, match=match):
        check_table([Uncertain(**args)])


def test_branch_arguments_are_parsed_or_refused():
    assert parse_branch("robot.friction_link_side=false") == ("robot.friction_link_side", False)
    assert parse_branch("robot.force_offset_removed=TRUE") == ("robot.force_offset_removed", True)
    for text, match in (
        ("robot.nope=true", "no uncertain input"),
        ("robot.friction_scale=1", "not a branch"),
        ("robot.friction_link_side=maybe", "not one of its branches"),
        ("x", "KEY=VALUE"),
    ):
        with pytest.raises(UserError, match=match):
            parse_branch(text)


def test_interval_score_is_gneiting_raftery_eq_43():
    """IS_α(l, u; x) = (u - l) + 2/α (l - x) 1{x < l} + 2/α (x - u) 1{x > u}, written out here."""

    def ref(x, lo, hi, a):
        return (hi - lo) + 2 / a * max(lo - x, 0.0) + 2 / a * max(x - hi, 0.0)

    for x in (0.5, 1.0, 2.0, 3.5, 9.0):
        assert interval_score(x, 1.0, 3.0) == pytest.approx(ref(x, 1.0, 3.0, 0.1), rel=1e-12)
    assert np.isnan(interval_score(1.0, float("nan"), 2.0))


def test_draws_do_not_depend_on_the_number_of_samples():
    a = [draw_run(UNCERTAIN, 7, i, 0) for i in range(5)]
    b = [draw_run(UNCERTAIN, 7, i, 0) for i in range(3)]
    assert a[:3] == b and a[0]
    assert draw_run(UNCERTAIN, 7, 2, 0) != draw_run(UNCERTAIN, 7, 2, 1)
    assert draw_run(UNCERTAIN, 7, 0, 0) != draw_run(UNCERTAIN, 8, 0, 0)
    s = Uncertain("x.s", "s", "aleatory", "1", "test", dist="uniform", a=0.0, b=1.0, low=0.0, high=1.0)
    assert draw_sample([s], 7, 0) != draw_sample([s], 8, 0) and draw_sample([s], 7, 1) == draw_sample([s], 7, 1)
    vec = Uncertain(
        "robot.torque_sensor_bias_Nm",
        "bias",
        "aleatory",
        "N m",
        "test",
        dist="normal",
        a=0.0,
        b=0.3,
        low=-1.0,
        high=1.0,
        scope="run",
        size=7,
    )
    v = vec.value(draw_run([vec], 7, 0, 0)[vec.key])
    assert len(v) == 7 and len(set(v)) == 7  # independent per element
    # epistemic and branch inputs are never drawn
    drawn = set(draw_sample(UNCERTAIN, 7, 0)) | set(draw_run(UNCERTAIN, 7, 0, 0))
    assert drawn == {u.key for u in UNCERTAIN if u.nature == "aleatory"}


def test_vv20_comparison_error_by_hand():
    """E = S - D and u_val = √(u_num² + u_input² + u_D²) for a made-up row, each term written out:
    u_D of the moving mean = 2.18/√6 (six runs), u_input = p-box half-width / 1.645, u_num =
    1.2533 σ/√n (the median's asymptotic SE under a normal spread)."""
    from cosim.vv import comparison_error, data_uncertainty

    row = {
        "key": "moving_mean",
        "paper": 6.63,
        "median": 7.0,
        "p05": 6.5,
        "p95": 7.5,
        "pbox_p05": 6.0,
        "pbox_p95": 8.0,
        "n_samples": 100,
        "kind": "predicted",
    }
    got = comparison_error(row)
    u_D = 2.18 / np.sqrt(6)
    u_in = 2.0 / (2 * 1.645)
    u_num = 1.2533 * (1.0 / (2 * 1.645)) / 10
    assert got["E"] == pytest.approx(0.37) and got["u_D"] == pytest.approx(u_D)
    assert got["u_val"] == pytest.approx(np.sqrt(u_D**2 + u_in**2 + u_num**2))
    assert got["verdict"].startswith("model error not resolved")
    assert comparison_error(dict(row, median=12.0))["verdict"].startswith("model error resolved")
    assert data_uncertainty("static_surface_low")[0] == pytest.approx((6.93 - 5.31) / 2.059)
    # the communication step's error: S_h - S_h/2 = 0.12 N, first order -> u_step = 0.12 N, added in quadrature
    step = comparison_error(row, 0.12)
    assert step["u_num_step"] == pytest.approx(0.12) and step["gci_step"] == pytest.approx(0.36)
    assert step["u_num"] == pytest.approx(np.sqrt(u_num**2 + 0.12**2))
    assert step["u_val"] == pytest.approx(np.sqrt(u_D**2 + u_in**2 + u_num**2 + 0.12**2))
    assert comparison_error(dict(row, key="positioning_mean"), None)["u_num_step"] == 0.0


@pytest.mark.slow
def test_the_step_error_is_the_nominal_at_two_steps(short_validation, fmus):
    """u_num's step part of the static mean: the four nominal static scans rerun here at h and h/2
    by run_scenario directly and pooled by hand (count-weighted means) give the row's
    |S_h - S_h/2|; a row without nominal data at both steps says so."""
    from cosim.experiments import STATIC_SCENARIOS
    from cosim.run import DEFAULT_STEP_S, run_scenario

    out, res, _ = short_validation
    rows = {r["key"]: r for r in res["rows"]}
    means = {}
    for h in (DEFAULT_STEP_S, DEFAULT_STEP_S / 2):
        got = [run_scenario(s, out / "check" / f"{s}-{h}", {}, h=h, duration=6.0, fmus=fmus) for s in STATIC_SCENARIOS]
        means[h] = sum(g["n_force_samples"] * g["mean_force_N"] for g in got) / sum(g["n_force_samples"] for g in got)
    delta = means[DEFAULT_STEP_S] - means[DEFAULT_STEP_S / 2]
    assert delta != 0.0 and rows["static_mean"]["vv20"]["u_num_step"] == pytest.approx(abs(delta), rel=1e-9)
    assert rows["static_mean"]["vv20"]["gci_step"] == pytest.approx(3 * abs(delta), rel=1e-9)
    for r in rows.values():
        if r["vv20"].get("u_num_step") is None:  # e.g. the moving runs cut at 6 s lose contact
            assert r["vv20"]["u_num_step_source"] == "no nominal value at both steps"


def test_contact_loss_is_an_outcome_not_a_zero_minimum():
    """Hand-made metrics: a moving run out of contact for part of its window takes the moving
    statistics out of the sample (NaN, reason given) and is counted as a contact loss."""
    from cosim.validation import EXPERIMENTS, _per_sample, no_data_reasons, statistics_of_sample

    def run(m, kept=True):
        return {
            "status": "ok",
            "n_force_samples": 100,
            "mean_force_N": m,
            "std_force_N": 0.5,
            "min_force_N": m - 1,
            "max_force_N": m + 1,
            "contact_fraction": 1.0 if kept else 0.93,
        }

    runs = {e.name: run(6.0 + 0.1 * i) for i, e in enumerate(EXPERIMENTS)}
    s = statistics_of_sample(runs)
    assert s["moving_min"] == pytest.approx(min(6.0 + 0.1 * i for i in range(4, 10)) - 1)
    lost = dict(runs, **{"moving-chest-2": run(6.0, kept=False)})
    s2 = statistics_of_sample(lost)
    assert np.isnan(s2["moving_min"]) and np.isnan(s2["moving_mean"]) and s2["static_mean"] == s["static_mean"]
    assert "contact lost" in no_data_reasons(lost)["moving"] and not no_data_reasons(lost)["static"]
    rows = {e.name: [runs[e.name], lost[e.name], runs[e.name]] for e in EXPERIMENTS}
    _, _, _, loss = _per_sample(rows, [None] * 3, 3)
    assert loss["moving"]["samples_with_loss"] == 1 and loss["moving"]["samples"] == 3
    assert loss["static"]["samples_with_loss"] == 0
    # Clopper-Pearson 95 % for 1 of 3 (scipy's binomtest, an independent implementation)
    ci = stats.binomtest(1, 3).proportion_ci(0.95, method="exact")
    assert loss["moving"]["p_sample_ci95"] == pytest.approx([ci.low, ci.high], rel=1e-9)
    # no scan window at all: no data, never a TypeError
    empty = {
        e.name: {
            "status": "ok",
            "n_force_samples": 0,
            "mean_force_N": None,
            "std_force_N": None,
            "min_force_N": None,
            "max_force_N": None,
            "contact_fraction": 0.0,
        }
        for e in EXPERIMENTS
    }
    s3 = statistics_of_sample(empty)
    assert all(np.isnan(s3[k]) for k in ("static_mean", "moving_min"))
    assert "no in-contact sample" in no_data_reasons(empty)["static"]


def test_fitted_registry_is_what_the_parameter_set_uses():
    flat = SimParams().flat()
    for f in FITTED:
        assert f.key in flat, f.key
        assert 0 < f.rel_uncertainty < 1 and f.method and f.date
        assert f.calibration_set and all(k in PAPER for k in f.calibration_set)
        assert not any(k.startswith("moving") for k in f.calibration_set), "never fit on moving data"
    assert is_calibrated("static_mean_force_N") and not is_calibrated("moving_mean_force_N")


def test_calibration_cannot_see_the_predicted_rows():
    """Issue 21, item 5: the paper values of every predicted row changed (the per-surface range, the
    static std, all moving statistics, the positioning error): the k_t posterior is unchanged. The
    calibration value changed: it moves (so the test can fail)."""
    import dataclasses

    from cosim.validation import STATISTICS
    from robust_core.fitted import posterior

    base = posterior()
    changed = dict(PAPER)
    for stat in STATISTICS:
        if stat.kind == "predicted":
            pv = changed[stat.paper_key]
            changed[stat.paper_key] = dataclasses.replace(pv, **{stat.paper_field: 3.0 * getattr(pv, stat.paper_field)})
    assert changed["static_surface_mean_force_range_N"].low != PAPER["static_surface_mean_force_range_N"].low
    assert changed["static_mean_force_N"].spread != PAPER["static_mean_force_N"].spread
    assert posterior(paper=changed) == base
    key = next(iter(FITTED[0].calibration_set))
    moved = dict(PAPER, **{key: dataclasses.replace(PAPER[key], value=0.8 * PAPER[key].value)})
    assert posterior(paper=moved).median < 0.9 * base.median


def test_calibration_posterior_against_rejection_sampling():
    """The grid-quadrature quantiles of the k_t posterior against a different algorithm: plain
    rejection sampling from the log-uniform prior with the Gaussian likelihood (numpy only)."""
    from robust_core.fitted import K_T_PRIOR_N_PER_M, SIMULATED_STATIC_MEAN_N, posterior
    from robust_core.params import KC_STATIC

    post = posterior()
    rng = np.random.default_rng(11)
    k = np.exp(rng.uniform(*np.log(K_T_PRIOR_N_PER_M), size=400_000))
    k0, Kz = FITTED[0].value, KC_STATIC[2]
    F_obs = PAPER[next(iter(FITTED[0].calibration_set))].value
    F = SIMULATED_STATIC_MEAN_N * (Kz * k / (Kz + k)) / (Kz * k0 / (Kz + k0))
    keep = k[rng.uniform(size=k.size) < np.exp(-0.5 * ((F - F_obs) / post.sigma_obs) ** 2)]
    assert keep.size > 20_000
    for q, got in ((0.05, post.p05), (0.5, post.median), (0.95, post.p95)):
        assert np.quantile(keep, q) == pytest.approx(got, rel=0.03), q


def test_no_test_compares_a_fitted_value_with_its_calibration_data():
    """No test file but this one names a calibration set's paper key or spells its value."""
    patterns = []
    for key in calibration_keys():
        patterns.append(re.compile(re.escape(key)))
        patterns.append(re.compile(r"(?<![\d.])" + re.escape(f"{PAPER[key].value:g}") + r"(?![\d])"))
    offenders = []
    for path in sorted(TESTS.glob("*.py")):
        if path.name == Path(__file__).name:
            continue
        text = path.read_text()
        offenders += [f"{path.name}: {p.pattern}" for p in patterns if p.search(text)]
    assert not offenders, offenders


DEFAULT_BRANCH = {"robot.friction_link_side": True, "robot.force_offset_removed": False}


@pytest.fixture(scope="module")
def short_validation(tmp_path_factory, fmus):
    from verify.validation import validate

    out = tmp_path_factory.mktemp("validate")
    calls = []
    res = validate(
        out,
        fmus=fmus,
        samples=3,
        duration_s=6.0,
        progress=lambda d, t: calls.append((d, t)),
        branches=DEFAULT_BRANCH,
        corners=1,
        corner_design="sobol",
        corner_samples=2,
    )
    return out, res, calls


@pytest.mark.slow
def test_validation_json_contract(short_validation):
    from cosim.validation import STATISTICS

    out, _, calls = short_validation
    v = json.loads((out / "validation.json").read_text())
    assert len(v["rows"]) == len(STATISTICS)
    for row in v["rows"]:
        assert {
            "statistic",
            "paper",
            "median",
            "p05",
            "p95",
            "inside",
            "kind",
            "note",
            "definition",
            "width_rel",
            "interval_score",
            "baseline_interval_score",
            "inside_branches",
        } <= set(row)
        assert isinstance(row["inside"], bool) and row["kind"] in ("calibrated", "predicted")
        assert isinstance(row["note"], str) and row["note"] and row["definition"]
        assert row["p05"] <= row["median"] <= row["p95"], row["statistic"]
        assert row["width_rel"] == pytest.approx((row["p95"] - row["p05"]) / row["paper"])
    kinds = {r["key"]: r["kind"] for r in v["rows"]}
    assert kinds["static_mean"] == "calibrated"
    assert sum(k == "calibrated" for k in kinds.values()) == 1
    assert [f["key"] for f in v["fitted"]] == [f.key for f in FITTED]
    assert v["fitted"][0]["calibration_set"][0]["paper_key"] == "static_mean_force_N"
    assert v["complete_samples"] == 3 and not v["failures"]
    assert calls[-1][0] == calls[-1][1]  # the progress reached its total
    assert (out / "bands.npz").is_file()
    assert isinstance(v["closing_note"], str) and v["closing_note"]
    assert all(u["nature"] in NATURES and u["source"] for u in v["uncertain"])
    # one branch evaluated (the one fixed), its rows are the top-level rows; the envelope holds its band
    assert len(v["branches"]) == 1 and v["branches"][0]["settings"] == DEFAULT_BRANCH
    assert [r["median"] for r in v["branches"][0]["rows"]] == [r["median"] for r in v["rows"]]
    assert v["branches"][0]["plausible"]
    assert len(v["corners"]) == 1 and v["corners"][0]["samples"] == 2
    for row, env in zip(v["rows"], v["envelope"]):
        assert env["p05"] <= row["p05"] and row["p95"] <= env["p95"]
        assert row["baseline_interval_score"] == pytest.approx(interval_score(env["paper"], env["p05"], env["p95"]))
    assert v["contact_loss"]["moving"]["samples"] == 3


@pytest.mark.slow
def test_validation_statistics_are_the_runs_own(short_validation):
    """The pooled static mean and std of a sample recomputed from its four runs' raw 20 Hz
    results, with the window written out here: from the first sample at which the motion
    generator's pose index reaches 1, samples with Contact.contact_fraction > 0, |F_zU| of the
    robot's report (Panda.F_meas[3], index 2 of the force)."""
    from cosim.recorder import load_results
    from cosim.sweep import read_table
    from cosim.validation import EXPERIMENTS, statistics_of_sample

    out, _, _ = short_validation
    forces, rows = [], {}
    for e in EXPERIMENTS:
        r = read_table(out / "runs" / e.name / "sweep.csv")[0]
        rows[e.name] = r
        if e.kind == "static":
            d = out / "runs" / e.name / "points" / r["point"]
            arrays, _ = load_results(d)
            idx = np.asarray(arrays["Motion.index"])
            start = int(np.argmax(idx >= 1))
            touch = np.asarray(arrays["Contact.contact_fraction"])[start:] > 0
            f = np.abs(np.asarray(arrays["Panda.F_meas"])[start:, 2])
            forces.append(f[touch])
    s = statistics_of_sample(rows)
    allf = np.concatenate(forces)
    assert s["static_mean"] == pytest.approx(allf.mean(), rel=1e-9)
    assert s["static_std"] == pytest.approx(allf.std(), rel=1e-6)


@pytest.mark.slow
def test_each_branch_reports_its_own_bands(tmp_path, fmus):
    """Both placements of the friction residual evaluated in one call: each branch's rows are
    exactly those of a call that evaluates that branch alone (no mixing), though the call reads
    the motor-side branch off the link-side runs, and the top-level rows are the default branch's."""
    from verify.validation import validate

    kw = dict(samples=2, duration_s=6.0, corners=0, accuracy=False)
    alone = {}
    for side in (True, False):
        r = validate(
            tmp_path / f"alone-{side}",
            fmus=fmus,
            branches={"robot.friction_link_side": side, "robot.force_offset_removed": False},
            **kw,
        )
        alone[side] = r["rows"]
    both = validate(tmp_path / "both", fmus=fmus, branches={"robot.force_offset_removed": False}, **kw)
    got = {b["settings"]["robot.friction_link_side"]: b["rows"] for b in both["branches"]}
    assert set(got) == {True, False}
    for side in (True, False):
        assert [r["median"] for r in got[side]] == [r["median"] for r in alone[side]]
        assert [r["p95"] for r in got[side]] == [r["p95"] for r in alone[side]]
    # the motor-side branch was read off the link-side runs (an observation branch), not co-simulated:
    # the equality above is the shared run's report against a run with the parameter set
    shared = {t["config"]: t for t in both["timing"]}
    assert shared["friction_link_side=false,force_offset_removed=false"]["runs_of"] == "default"
    assert shared["friction_link_side=false,force_offset_removed=false"]["runs_this_call"] == 0
    assert not (tmp_path / "both" / "configs").exists()
    assert [r["median"] for r in got[True]] != [r["median"] for r in got[False]]
    assert [r["median"] for r in both["rows"]] == [r["median"] for r in got[True]]
    # the top level's "inside" is the verdict over both plausible branches' p-boxes
    for i, row in enumerate(both["rows"]):
        assert row["inside"] == (got[True][i]["inside_pbox"] and got[False][i]["inside_pbox"])


@pytest.mark.slow
def test_quick_check_gives_no_data_rows_not_a_traceback(tmp_path, fmus):
    """robust validate's documented quick check (3 s runs: no scanning window) gives every force
    row "no data" with the reason, and the CLI exits normally."""
    from robust_cli.main import main

    out = tmp_path / "q"
    assert (
        main(
            [
                "validate",
                "--out",
                str(out),
                "--samples",
                "1",
                "--duration",
                "3",
                "--no-report",
                "--corners",
                "0",
                "--branch",
                "robot.friction_link_side=true",
                "--branch",
                "robot.force_offset_removed=false",
            ]
        )
        == 0
    )
    v = json.loads((out / "validation.json").read_text())
    force = [r for r in v["rows"] if r["unit"] == "N"]
    assert force and all(r["n_samples"] == 0 and r["note"].startswith("no data: ") for r in force)
    assert all("scanning window" in r["note"] for r in force)


@pytest.mark.slow
def test_validation_report_renders(short_validation):
    from reports.validation_report import write_validation_report

    out, _, _ = short_validation
    html, pdf = write_validation_report(out)
    text = html.read_text()
    assert "calibrated" in text and "Figs. 8 and 9 reproduced" in text
    assert text.count("data:image/png;base64,") == 2 and pdf.stat().st_size > 10_000


@pytest.mark.slow
def test_run_report_embeds_the_validation_and_marks_each_row(short_validation, tmp_path):
    """A run folder with validation/ gets the validation's sections; the paper table's rows say
    input, calibrated or predicted, and the calibrated row shows no difference as agreement."""
    import shutil

    from reports.run_report import paper_comparison_rows, run_document

    run = tmp_path / "run"
    shutil.copytree(short_validation[0], run / "validation", ignore=shutil.ignore_patterns("runs", "nominal"))
    pe = {
        "static_overall_mean_force_N": 6.2,
        "static_overall_std_force_N": 0.3,
        "static_surfaces": {"static-neck": {"mean_force_N": 6.0}, "static-chest": {"mean_force_N": 6.4}},
        "moving": {"mean_force_N": 6.9, "std_force_N": 1.1, "min_force_N": 3.9, "max_force_N": 10.5},
    }
    (run / "paper").mkdir()
    (run / "paper" / "paper_experiments.json").write_text(json.dumps(pe))
    rows = paper_comparison_rows(run, SimParams())
    assert all(r[4] in ("input", "calibrated", "predicted") for r in rows)
    by = {r[0]: r for r in rows}
    cal = by["static overall mean force (4 surfaces)"]
    assert cal[4] == "calibrated" and "not agreement" in cal[3]
    assert by["static std of the force (4 surfaces)"][4] == "predicted"
    assert by["moving mean ± std force"][4] == "predicted"
    titles = [s.title for s in run_document(run).sections]
    assert "Validation against the paper (Monte Carlo)" in titles and "Figs. 8 and 9 reproduced" in titles


def test_paper_experiment_rows_mark_calibrated_and_predicted():
    from cosim.validation import paper_experiment_rows

    pe = {
        "static_overall_mean_force_N": 6.2,
        "static_overall_std_force_N": 0.3,
        "static_surfaces": {"a": {"mean_force_N": 6.0}, "b": {"mean_force_N": 6.4}},
        "moving": {"mean_force_N": 6.9, "std_force_N": 1.1, "min_force_N": 3.9, "max_force_N": 10.5},
    }
    rows = {r["key"]: r for r in paper_experiment_rows(pe)}
    assert rows["static_mean"]["kind"] == "calibrated" and rows["static_mean"]["value"] == 6.2
    assert rows["static_surface_low"]["value"] == 6.0 and rows["static_surface_high"]["value"] == 6.4
    assert all(r["kind"] == "predicted" for k, r in rows.items() if k != "static_mean")
    assert rows["moving_min"]["paper"] == PAPER["moving_min_force_N"].value
    assert "positioning_mean" not in rows  # not in a paper_experiments.json


def _seed_with_one_bad_sample(table):
    for seed in range(200):
        k = [table[0].value(draw_sample(table, seed, i)[table[0].key]) for i in range(2)]
        if k[0] > 300 and k[1] < 0:
            return seed
    raise AssertionError("no seed found")


@pytest.mark.slow
def test_failed_samples_are_reported_and_retried_finished_runs_reused(tmp_path, fmus):
    from cosim.validation import EXPERIMENTS
    from verify.validation import validate

    table = (
        Uncertain(
            "contact.tissue_stiffness_N_per_m",
            "tissue",
            "aleatory",
            "N/m",
            "test: a negative stiffness is refused by the parameter check inside the run",
            dist="uniform",
            a=-1000.0,
            b=1600.0,
            low=-1000.0,
            high=1600.0,
        ),
    )
    seed = _seed_with_one_bad_sample(table)
    calls = []
    res = validate(
        tmp_path,
        fmus=fmus,
        samples=2,
        seed=seed,
        duration_s=4.0,
        table=table,
        accuracy=False,
        progress=lambda d, t: calls.append(d),
        corners=0,
    )
    assert res["complete_samples"] == 1 and [f["sample"] for f in res["failures"]] == [1]
    assert set(res["failures"][0]["runs"]) == {e.name for e in EXPERIMENTS}
    assert "tissue_stiffness" in next(iter(res["failures"][0]["runs"].values()))
    assert all(r["n_samples"] in (0, 1) for r in res["rows"])
    # rerun: the 10 finished runs of sample 0 and the nominal ones are reused, the failed ones tried again
    calls.clear()
    res2 = validate(
        tmp_path,
        fmus=fmus,
        samples=2,
        seed=seed,
        duration_s=4.0,
        table=table,
        accuracy=False,
        progress=lambda d, t: calls.append(d),
        corners=0,
    )
    assert len(calls) == len(EXPERIMENTS) and res2["complete_samples"] == 1
    before = (tmp_path / "verdict.json").read_bytes()
    with pytest.raises(UserError, match="seed"):
        validate(tmp_path, fmus=fmus, samples=2, seed=seed + 1, duration_s=4.0, table=table, accuracy=False)
    assert (tmp_path / "verdict.json").read_bytes() == before  # refused before any file went
    # runs made with other FMUs are never mixed in
    settings = tmp_path / "validation_settings.json"
    data = json.loads(settings.read_text())
    data["fmu_sha256"]["PandaImpedance"] = "0" * 16
    settings.write_text(json.dumps(data))
    with pytest.raises(UserError, match="other FMUs"):
        validate(tmp_path, fmus=fmus, samples=2, seed=seed, duration_s=4.0, table=table, accuracy=False)


def test_list_uncertain_prints_every_input_with_nature_and_source(capsys):
    from robust_cli.main import main

    assert main(["validate", "--list-uncertain"]) == 0
    text = capsys.readouterr().out
    for u in UNCERTAIN:
        line = next(ln for ln in text.splitlines() if ln.startswith(u.key + " "))
        assert u.nature in line and u.source[:30] in line
    assert "= false plausible" in text


def test_cli_refuses_bad_input_before_any_run(tmp_path, capsys):
    from robust_cli.main import main

    assert main(["validate", "--out", str(tmp_path / "v"), "--samples", "0"]) == 1
    assert "--samples" in capsys.readouterr().err
    assert main(["validate", "--out", str(tmp_path / "v"), "--scheduler", "localhost:8786"]) == 1
    assert "tcp://HOST:PORT" in capsys.readouterr().err
    assert main(["validate", "--out", str(tmp_path / "v"), "--duration", "-1"]) == 1
    assert "duration" in capsys.readouterr().err
    assert main(["validate", "--out", str(tmp_path / "v"), "--branch", "robot.nope=true"]) == 1
    assert "no uncertain input" in capsys.readouterr().err
    assert main(["validate", "--out", str(tmp_path / "v"), "--branch", "robot.friction_link_side=maybe"]) == 1
    assert "not one of its branches" in capsys.readouterr().err
    assert main(["validate", "--out", str(tmp_path / "v"), "--corners", "-1"]) == 1
    assert "--corners" in capsys.readouterr().err
    assert main(["validate"]) == 1
    assert "--out" in capsys.readouterr().err
    (tmp_path / "f").write_text("x")
    assert main(["validate", "--out", str(tmp_path / "f"), "--samples", "1"]) == 1
    assert "not a folder" in capsys.readouterr().err
    assert not (tmp_path / "v").exists() and (tmp_path / "f").read_text() == "x"


@pytest.mark.slow
def test_the_validation_writes_the_engines_verdict_beside_its_rows(short_validation):
    """validation.json's rows and verdict.json's requirements carry the same verdicts (the one
    engine decided both), junit.xml has a case per row, and the exit code follows the verdicts."""
    out, res, _ = short_validation
    verdict = json.loads((out / "verdict.json").read_text())
    rows = {r["key"]: r for r in res["rows"]}
    assert set(verdict["requirements"]) == set(rows)
    for n, r in verdict["requirements"].items():
        assert r["kind"] == "agreement" and r["verdict"] == rows[n]["verdict"] and r["reason"]
        assert r["verdict"] in ("holds", "violated", "inconclusive")
    assert rows["static_mean"]["evidence"] is False and rows["moving_std"]["evidence"] is True
    assert (out / "junit.xml").read_text().count("<testcase") == len(rows)
    v = [r["verdict"] for r in verdict["requirements"].values()]
    assert verdict["exit_code"] == (1 if "violated" in v else 3 if "inconclusive" in v else 0)


@pytest.mark.slow
def test_the_screened_design_runs_the_vertices_its_screening_points_to(tmp_path, fmus):
    """Two epistemic inputs, screened at both ends, then the vertices: the tissue stiffness raises the
    static mean as the series spring says (F = Kz k δz / (Kz + k) grows with k), so the vertex of
    the static mean's maximum holds it at its upper end; every branch reads the same runs."""
    from robust_core.params import SimParams
    from robust_core.uncertainty import UNCERTAIN
    from verify.validation import validate

    keep = ("contact.tissue_stiffness_N_per_m", "robot.friction_scale", "contact.motion_phase_rad")
    table = tuple(u for u in UNCERTAIN if u.key in keep or u.nature == "branch")
    k_t = next(u for u in table if u.key == keep[0])
    p = SimParams()
    Kz, dz = p.impedance.Kc[2], p.motion.delta_z_m
    assert Kz * k_t.high * dz / (Kz + k_t.high) > Kz * k_t.low * dz / (Kz + k_t.low)
    v = validate(
        tmp_path, fmus=fmus, samples=3, duration_s=6.0, table=table, accuracy=False, corners=4,
        corner_design="screened", screen_samples=2, corner_samples=2,
    )  # fmt: skip
    assert v["corner_design"] == "screened"
    slug = ",".join(f"{k.split('.')[-1]}={str(x).lower()}" for k, x in v["branches"][0]["settings"].items())
    eff = v["screening"]["effects"][slug]
    assert eff[k_t.key]["static_mean"]["effect"] > 0 and eff[k_t.key]["static_mean"]["matters"]
    serves = {t: x["epistemic"] for x in v["screening"]["vertices"] for t in x["serves"]}
    assert serves[f"{slug}:static_mean:max"][k_t.key] == k_t.high
    assert serves[f"{slug}:static_mean:min"][k_t.key] == k_t.low
    n_vertices = len(v["screening"]["vertices"])
    n_run = sum(x["co_simulated"] for x in v["screening"]["vertices"])
    assert n_vertices >= 2 and n_run <= 4  # the cap counts co-simulated vertices only
    assert len(v["corners"]) == 4 * n_vertices  # each vertex in each of the 4 branches
    # a vertex equal to a screening set (one input at one end, as many samples) reads its runs
    assert all(not x["co_simulated"] for x in v["screening"]["vertices"] if len(x["epistemic"]) == 1)
    # the vertices' 2 samples are too few for control variates (robust_core.cv_band.MIN_PAIRS): own order statistics
    assert all(r["band_method"].startswith("order statistics") for c in v["corners"] for r in c["rows"])
    # the other three branches co-simulate nothing: their sets read the default branch's runs
    others = [t for t in v["timing"] if t["config"] != "default" and not t["config"].startswith(slug)]
    assert others and all(t["runs_this_call"] == 0 and t["runs_of"] for t in others)
