"""Agreement requirements (verify.agreement): the verdict of a paper's value against a band
drawn from samples, checked against the true quantiles of a known distribution, and the
validation spec's parsing."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats

from cosim.validation import Config
from robust_core.uncertainty import band, inside_band
from verify.agreement import decide_rows
from verify.spec import SpecError, spec_from_text


def _row(values, paper: float) -> dict:
    b = band(values)
    return {
        "key": "x", "statistic": "x", "unit": "N", "paper": paper, "kind": "predicted", "note": "",
        "p05": b["p05"], "p95": b["p95"], "p05_ci90": b["p05_ci"], "p95_ci90": b["p95_ci"], "n_samples": b["n"],
        "inside": inside_band(b, paper),
    }  # fmt: skip


def _verdict(values, paper: float, corner_values=None, plausible=True) -> str:
    """The verdict of one branch (its nominal set and optionally one corner) for ``paper``."""
    cfg = Config("", {"robot.friction_link_side": True}, {}, "branch", plausible, len(values))
    sets = [{"config": cfg, "rows": [_row(values, paper)]}]
    if corner_values is not None:
        corner = Config("c", cfg.settings, {"e": 1.0}, "corner", plausible, len(corner_values))
        sets.append({"config": corner, "rows": [_row(corner_values, paper)]})
    lo = min(s["rows"][0]["p05"] for s in sets)
    hi = max(s["rows"][0]["p95"] for s in sets)
    sets[0]["rows"][0].update(inside_pbox=lo <= paper <= hi)
    rows = [dict(sets[0]["rows"][0])]
    return decide_rows(rows, [sets[0]], sets)["x"].verdict


def test_a_value_well_inside_the_true_band_holds_and_one_far_outside_is_violated():
    rng = np.random.default_rng(1)
    x = rng.normal(0.0, 1.0, 200)
    assert _verdict(x, 0.0) == "holds"  # the median of N(0, 1): deep inside its 5-95 % band (±1.645)
    assert _verdict(x, stats.norm.ppf(0.0005)) == "violated"
    assert _verdict(x, stats.norm.ppf(0.9995)) == "violated"


def test_a_value_on_the_true_band_edge_is_rarely_decided_either_way():
    """At D = the true 95 % quantile the samples cannot tell inside from outside: the verdict must be
    inconclusive except when the order statistics' 90 % interval misses the quantile (<= 5 % on
    that side, by its construction); measured over 400 repetitions, with 3 binomial sigmas."""
    rng = np.random.default_rng(2)
    q95 = stats.norm.ppf(0.95)
    got = [_verdict(rng.normal(0.0, 1.0, 200), q95) for _ in range(400)]
    wrong = sum(v != "inconclusive" for v in got) / len(got)
    assert wrong <= 0.10 + 3 * np.sqrt(0.1 * 0.9 / 400), wrong


def test_a_corner_that_moves_the_band_takes_part_in_the_p_box():
    """D outside the nominal set's band but inside a corner's (the epistemic box's p-box holds it)."""
    rng = np.random.default_rng(3)
    nominal, corner = rng.normal(0.0, 1.0, 300), rng.normal(3.0, 1.0, 300)
    assert _verdict(nominal, 3.0) == "violated"
    assert _verdict(nominal, 3.0, corner_values=corner) == "holds"


def test_too_few_samples_never_decide_on_the_band_end():
    """With 2 samples the 95 % quantile has no finite upper bound: a value above both is not
    'outside beyond the sampling interval' (P(max of 2 < q95) = 0.9025)."""
    assert _verdict(np.array([0.0, 1.0]), 1.5) == "inconclusive"
    b = band([0.0, 1.0])
    assert b["p95_ci"][1] == np.inf and b["p05_ci"][0] == -np.inf


def test_a_value_outside_on_a_side_whose_vertex_was_not_run_is_not_violated():
    """Far above the band, but the design left the vertex that raises the statistic unrun: that
    vertex might take it in, so the samples cannot say violated; below, with the "max" vertex
    unrun, the "min" side still decides."""
    rng = np.random.default_rng(6)
    x = rng.normal(0.0, 1.0, 200)
    cfg = Config("", {"robot.friction_link_side": True}, {}, "branch", True, 200)

    def verdict(paper, unrun):
        sets = [{"config": cfg, "rows": [dict(_row(x, paper), inside_pbox=False)]}]
        return decide_rows([dict(sets[0]["rows"][0])], sets, sets, unrun)["x"].verdict

    assert verdict(10.0, set()) == "violated"
    assert verdict(10.0, {"friction_link_side=true:x:max"}) == "inconclusive"
    assert verdict(-10.0, {"friction_link_side=true:x:max"}) == "violated"


def test_an_implausible_branch_does_not_decide():
    rng = np.random.default_rng(4)
    assert _verdict(rng.normal(0.0, 1.0, 200), 10.0, plausible=False) == "inconclusive"


GOOD = """
experiments = "paper"
samples = 4
[branches]
"robot.friction_link_side" = false
[requirements.moving_std]
agreement = "moving_std"
"""


def test_the_validation_spec_reads_its_keys():
    s = spec_from_text(GOOD)
    assert s.experiments == "paper" and s.samples == 4 and s.branches == {"robot.friction_link_side": False}
    assert s.requirements["moving_std"].kind == "agreement" and s.requirements["moving_std"].unit == "N"


@pytest.mark.parametrize(
    "text, problem",
    [
        (GOOD.replace('"moving_std"\n', '"moving_stdd"\n'), "unknown statistic 'moving_stdd'"),
        (GOOD.replace("samples = 4", 'scenario = "static-neck"'), "scenario: a validation spec"),
        (GOOD.replace("= false", '= "maybe"'), "not one of its branches"),
        (GOOD.replace('"robot.friction_link_side"', '"robot.no_such"'), "no uncertain input"),
        (GOOD.replace('experiments = "paper"', 'experiments = "fig12"'), "experiments: must be one of"),
        (GOOD.replace('agreement = "moving_std"', 'stl = "always (F_zU >= 0)"'), "needs exactly one of agreement"),
        ('scenario = "static-neck"\ncorners = 2\n[requirements.a]\nagreement = "moving_std"\n', "corners: is only"),
    ],
)
def test_a_bad_validation_spec_is_refused_naming_the_key(text, problem):
    with pytest.raises(SpecError) as e:
        spec_from_text(text, "v.toml")
    assert problem in str(e.value), str(e.value)


def test_the_built_in_validation_spec_has_one_requirement_per_paper_row():
    from cosim.validation import STATISTICS
    from verify.validation import PAPER_VALIDATION_SPEC, validation_spec

    s = validation_spec()
    assert [r.check.statistic for r in s.requirements.values()] == [st.key for st in STATISTICS]
    assert PAPER_VALIDATION_SPEC.is_file() and s.samples == 200 and s.corners == 10
    assert s.corner_design == "screened" and s.screen_samples == 3 and s.corner_samples == 12


def _screen_results(effect_a: float):
    """A branch and four screening sets by hand: input A (tissue stiffness) raises the static mean
    by ``effect_a`` with a little noise, input B (friction residual) changes nothing."""
    from cosim.validation import STATISTICS, Config

    rng = np.random.default_rng(5)
    base = [{s.key: 6.0 + rng.normal(0, 0.3) for s in STATISTICS} for _ in range(4)]

    def shifted(d):
        return [{**b, "static_mean": b["static_mean"] + d + rng.normal(0, 0.01)} for b in base]

    res = [{"config": Config("", {}, {}, "branch", True, 4), "per_sample": base}]
    for key, lo, hi in (("contact.tissue_stiffness_N_per_m", base, shifted(effect_a)),
                        ("robot.friction_scale", base, base)):  # fmt: skip
        for end, ps in (("low", lo), ("high", hi)):
            cfg = Config(f"default,screen-{key}={end}", {}, {}, "screen", True, 4, screen=(key, end))
            res.append({"config": cfg, "per_sample": ps})
    return res


def test_the_screened_design_puts_each_input_that_matters_at_the_end_its_effect_points_to():
    from cosim.validation import screening, vertex_configs
    from robust_core.uncertainty import UNCERTAIN

    entries = [u for u in UNCERTAIN if u.key in ("contact.tissue_stiffness_N_per_m", "robot.friction_scale")]
    k_t = entries[0]
    screen = screening(_screen_results(+0.8), entries)
    eff = screen["effects"][""]
    assert eff[k_t.key]["static_mean"]["matters"] and eff[k_t.key]["static_mean"]["effect"] > 0.7
    assert not eff["robot.friction_scale"]["static_mean"]["matters"]  # exactly zero with common random numbers
    branch = _screen_results(+0.8)[0]["config"]
    configs, vertices, dropped = vertex_configs(entries, [branch], screen, cap=8, n_corner=5)
    by_target = {t: v["epistemic"] for v in vertices for t in v["serves"]}
    assert by_target["default:static_mean:max"] == {k_t.key: k_t.high}  # B stays at nominal
    assert by_target["default:static_mean:min"] == {k_t.key: k_t.low}
    assert not dropped and len(configs) == len(vertices) == 2 and all(c.samples == 5 for c in configs)
    # one vertex allowed: the other's targets are reported as left without their vertex
    _, kept, dropped = vertex_configs(entries, [branch], screen, cap=1, n_corner=5)
    assert len(kept) == 1 and dropped and set(dropped).isdisjoint(kept[0]["serves"])


def test_the_vertex_that_can_change_a_verdict_is_run_first_and_a_free_one_always():
    """cap = 1: of the static mean's two vertices the one pushing towards the paper's value (above
    the nominal band here) is kept; a vertex of an accuracy input only (its scans are the nominal
    set's) costs no co-simulation and is kept beyond the cap."""
    from cosim.validation import Config, screening, vertex_configs
    from robust_core.uncertainty import UNCERTAIN

    keys = ("contact.tissue_stiffness_N_per_m", "robot.friction_scale", "accuracy.pose_noise_m")
    entries = [u for u in UNCERTAIN if u.key in keys]
    res = _screen_results(+0.8)
    noise = next(u for u in entries if u.key == "accuracy.pose_noise_m")
    ps = res[0]["per_sample"]
    for end, d in (("low", 0.0), ("high", 0.3)):
        shifted = [{**b, "positioning_mean": b["positioning_mean"] + d} for b in ps]
        cfg = Config(f"default,screen-{noise.key}={end}", {}, {}, "screen", True, 4, screen=(noise.key, end))
        res.append({"config": cfg, "per_sample": shifted})
    screen = screening(res, entries)
    branch = Config("", {}, {}, "branch", True, 200)
    rows = [{"key": "static_mean", "paper": 9.0, "n_samples": 200, "p05_ci90": [5.0, 5.2], "p95_ci90": [6.8, 7.0]}]
    nominal = [{"config": branch, "rows": rows}]
    _, kept, dropped = vertex_configs(entries, [branch], screen, cap=1, n_corner=12, results=nominal)
    run = [v for v in kept if v["co_simulated"]]
    assert len(run) == 1 and run[0]["serves"] == ["default:static_mean:max"]
    assert "default:static_mean:min" in dropped
    assert any(not v["co_simulated"] and set(v["epistemic"]) == {noise.key} for v in kept)
