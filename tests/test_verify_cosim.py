"""robust verify on real co-simulations of the flat press (short: 6 s of simulated time, ~0.2 s
each): ρ against the metrics' own statistics, Monte Carlo against the closed-form steady force,
falsification of a corner-only violation, and the bit-for-bit replay of a saved sample."""

import json
from pathlib import Path

import numpy as np
import pytest

from cosim.metrics import expected_flat_force
from cosim.scenarios import get_scenario
from robust_cli.main import main
from verify.engine import run_verify
from verify.spec import spec_from_text

# every test here is slow: 6 s in all under the full suite's --durations=0 (pytest -m "not slow" skips them)
pytestmark = pytest.mark.slow

_FLAT = dict(get_scenario("flat-press").overrides)
KZ, DZ = _FLAT["impedance.Kc"][2], _FLAT["motion.delta_z_m"]  # the flat press's own Kz and δz (its inputs)


def _spec(body: str):
    return spec_from_text('scenario = "flat-press"\n' + body.replace("\n    ", "\n"))


@pytest.fixture(scope="module")
def known_answer(tmp_path_factory, fmus):
    """k_t ~ U(400, 1200); the late force exceeds F(k* = 1000 N/m) exactly when k_t > k*: P = 0.25."""
    limit = expected_flat_force(KZ, 1000.0, DZ, 0.0)
    spec = _spec(f"""samples = 30
    seed = 4
    [parameters."contact.tissue_stiffness_N_per_m"]
    distribution = "uniform"
    low = 400.0
    high = 1200.0
    [requirements.late_force]
    stl = "always[5.0:6.0] (F_true <= {limit!r})"
    [requirements.below_six]
    stl = "always[scan] (F_zU <= 6.0)"
    [requirements.touching]
    stl = "always[scan] (F_zU >= 0.5)"
    [requirements.tracking]
    stl = "always[scan] (tracking_error <= 0.001)"
    """)
    out = tmp_path_factory.mktemp("verify_known")
    return spec, out, run_verify(spec, out, progress=False, fmus=fmus)


def test_nominal_rho_is_the_signal_excess_from_the_metrics(known_answer):
    spec, out, v = known_answer
    m = json.loads(next((out / "nominal" / "points").glob("*/metrics.json")).read_text())
    r = v["requirements"]
    assert r["below_six"]["rho_nominal"] == pytest.approx(6.0 - m["max_force_N"], abs=1e-12)
    assert r["below_six"]["rho_nominal"] < 0 and not r["below_six"]["holds_nominal"]
    assert r["touching"]["rho_nominal"] == pytest.approx(m["min_force_N"] - 0.5, abs=1e-12)
    assert r["touching"]["rho_nominal"] > 0
    assert r["tracking"]["rho_nominal"] == pytest.approx(0.001 - m["max_tracking_error_mm"] * 1e-3, abs=1e-12)


def test_analysis_requirements_read_robust_analyses_setting_summary(tmp_path, fmus):
    from analysis.report_data import setting_summary
    from robust_core.params import SimParams

    spec = _spec("""samples = 1
    [set]
    "contact.tissue_stiffness_N_per_m" = 900.0
    [requirements.phase_margin]
    analysis = "phase_margin_deg >= 30"
    [requirements.force]
    analysis = "6 <= steady_force_N <= 7"
    """)
    v = run_verify(spec, tmp_path, progress=False, fmus=fmus)
    s = setting_summary(
        SimParams.from_dict(json.loads(next((tmp_path / "nominal" / "points").glob("*/params.json")).read_text())),
        "neck",
    )
    assert s["k_t_N_per_m"] == 900.0
    r = v["requirements"]
    assert r["phase_margin"]["rho_nominal"] == pytest.approx(s["margins_contact"]["phase_margin_deg"] - 30.0, abs=1e-9)
    # the full robot's steady force against the series-spring closed form, 6.545 N: 0.455 N inside the band's top
    assert r["force"]["rho_nominal"] == pytest.approx(7.0 - expected_flat_force(KZ, 900.0, DZ, 0.0), abs=1e-3)


def test_monte_carlo_matches_the_closed_form_and_covers_the_truth(known_answer):
    spec, out, v = known_answer
    r = v["requirements"]["late_force"]
    assert r["ci_low"] <= 0.25 <= r["ci_high"]
    rows = [line.split(",") for line in (out / "montecarlo" / "rho.csv").read_text().splitlines()[1:]]
    k = np.array([float(row[1]) for row in rows])
    rho = np.array([float(row[2]) for row in rows])
    clear = np.abs(k - 1000.0) > 5.0  # the 6 s run settles the force to well under the 5 N/m band's 0.004 N
    assert clear.sum() >= 25
    assert np.array_equal(rho[clear] < 0, k[clear] > 1000.0)
    assert r["n_violations"] == int((rho < 0).sum()) and r["n_failed"] == 0
    # ρ of the late window is the steady force's distance to the limit (closed form within 0.01 N)
    F = expected_flat_force(KZ, k, DZ, 0.0)
    assert np.allclose(rho, expected_flat_force(KZ, 1000.0, DZ, 0.0) - F, atol=0.01)


def test_the_worst_sample_replays_bit_for_bit_with_scan_params(known_answer, tmp_path, capsys):
    spec, out, v = known_answer
    r = v["requirements"]["late_force"]
    assert r["worst_replay_identical"] is True and r["worst_replay_rho"] == r["worst_rho"]
    params_file = r["worst_params_files"][0]
    assert main(["scan", "--params", params_file, "--out", str(tmp_path / "replay"), "--no-progress"]) == 0
    a = np.load(tmp_path / "replay" / "results.npz")
    b = np.load(next((out / "worst" / "late_force" / "points").glob("*/results.npz")))
    assert sorted(a.files) == sorted(b.files)
    for key in a.files:
        assert np.array_equal(a[key], b[key]), key
    from verify.signals import load_trace
    from verify.stl import parse_stl, robustness

    assert (
        robustness(parse_stl(spec.requirements["late_force"].text), load_trace(tmp_path / "replay")) == r["worst_rho"]
    )


def test_falsification_finds_the_corner_and_nothing_where_nothing_is(tmp_path, fmus):
    # F = Kz k (δz)/(Kz + k) > 9.8 N only for k > 891 N/m and δz > 57 mm (about 2 % of the box, one corner);
    # the largest force in the box, at (1200 N/m, 60 mm), is 10.29 N, under 10.5 N
    spec = _spec("""samples = 2
    [parameters."contact.tissue_stiffness_N_per_m"]
    distribution = "uniform"
    low = 400.0
    high = 1200.0
    [parameters."motion.delta_z_m"]
    distribution = "uniform"
    low = 0.02
    high = 0.06
    [requirements.corner]
    stl = "always[5.0:6.0] (F_true <= 9.8)"
    [requirements.nowhere]
    stl = "always[5.0:6.0] (F_true <= 10.5)"
    [falsification]
    budget = 10
    """)
    v = run_verify(spec, tmp_path, progress=False, fmus=fmus)
    corner, nowhere = v["requirements"]["corner"], v["requirements"]["nowhere"]
    assert corner["falsification"]["falsified"] and corner["falsification"]["min_rho"] < 0
    cex = json.loads(Path(corner["counterexample"]).read_text())
    k, dz = cex["values"]["contact.tissue_stiffness_N_per_m"], cex["values"]["motion.delta_z_m"]
    assert expected_flat_force(KZ, k, dz, 0.0) > 9.8
    assert not nowhere["falsification"]["falsified"] and nowhere["counterexample"] is None
    assert nowhere["falsification"]["n_evaluations"] == 10
    # the search reached the corner: in [5, 6] s the force there is within 0.03 N of its steady value
    assert nowhere["falsification"]["min_rho"] == pytest.approx(10.5 - expected_flat_force(KZ, 1200, 0.06, 0), abs=0.03)


def test_the_same_spec_on_a_dask_scheduler_gives_the_same_rho(tmp_path, fmus):
    import distributed

    spec = _spec("""samples = 2
    duration_s = 3.0
    [parameters."contact.tissue_stiffness_N_per_m"]
    distribution = "uniform"
    low = 400.0
    high = 1200.0
    [requirements.late]
    stl = "always[2.0:3.0] (F_true <= 6.0)"
    """)
    local = run_verify(spec, tmp_path / "local", progress=False, fmus=fmus)
    with distributed.LocalCluster(
        n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None, host="127.0.0.1"
    ) as cluster:
        remote = run_verify(spec, tmp_path / "dask", scheduler=cluster.scheduler_address, progress=False, fmus=fmus)
    a, b = local["requirements"]["late"], remote["requirements"]["late"]
    for key in ("rho_nominal", "p_violation", "worst_rho", "ci_low", "ci_high"):
        assert a[key] == b[key], key
    assert len(list((tmp_path / "dask" / "montecarlo" / "points").glob("*/rho_*.json"))) == 2
