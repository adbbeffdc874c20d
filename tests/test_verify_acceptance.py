"""The verdict contract of issue 20 through ``robust verify`` on real co-simulations of the flat
press (6 s each, ~0.2 s of CPU): a corner-only violation makes a worst-case requirement violated
(exit 1), 16 clean samples cannot show 1 % (exit 3, with the samples needed), a sample whose set-up
fails is recorded and counted while the run goes on, bad specs are refused with one line each
(exit 2), a reused --out keeps no earlier counterexample, vacuity is flagged."""

import json
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from cosim.metrics import expected_flat_force
from cosim.scenarios import get_scenario
from robust_cli.main import main

_FLAT = dict(get_scenario("flat-press").overrides)
KZ, DZ = _FLAT["impedance.Kc"][2], _FLAT["motion.delta_z_m"]

CORNER = """scenario = "flat-press"
samples = 2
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
quantifier = "worst-case"
[requirements.vacuous]
stl = "always[scan] ((F_zU > 100.0) implies (F_zU <= 200.0))"
[falsification]
budget = 10
requirements = ["corner"]
"""


def _verify(tmp_path: Path, text: str, *extra: str, name: str = "spec.toml") -> tuple[int, dict | None, Path]:
    spec = tmp_path / name
    spec.write_text(text)
    out = tmp_path / (name + ".out")
    code = main(["verify", str(spec), "--out", str(out), "--quiet", "--no-report", *extra])
    v = json.loads((out / "verdict.json").read_text()) if (out / "verdict.json").is_file() else None
    return code, v, out


@pytest.mark.slow
def test_a_corner_only_violation_makes_the_worst_case_requirement_violated(tmp_path, capsys):
    # F = Kz k δz / (Kz + k) > 9.8 N only for k > 891 N/m and δz > 57 mm: about 2 % of the box, one corner;
    # two Monte Carlo samples miss it, the falsifier (seeded at the corners) finds it
    code, v, out = _verify(tmp_path, CORNER)
    r = v["requirements"]["corner"]
    assert code == 1 and v["exit_code"] == 1 and r["verdict"] == "violated" and r["holds"] is False
    assert r["quantifier"] == "worst-case" and r["falsification_min_rho"] < 0
    cex = [Path(p) for p in r["counterexamples"]]
    assert cex and all(p.is_file() for p in cex)
    vals = json.loads(Path(r["counterexample"]).read_text())["values"]
    assert expected_flat_force(KZ, vals["contact.tissue_stiffness_N_per_m"], vals["motion.delta_z_m"], 0.0) > 9.8
    # the antecedent F_zU > 100 N is never true: the implication holds vacuously, and it says so
    vac = v["requirements"]["vacuous"]
    assert vac["flags"].get("vacuous") == vac["n_samples"] == 2 and "vacuous" in vac["nominal_flags"]
    text = capsys.readouterr().out
    assert "VIOLATED corner (worst-case)" in text and "falsifier" in text
    case = ET.parse(out / "junit.xml").getroot().find("testcase[@name='corner']")
    assert case.find("failure") is not None


TOUCHING = """scenario = "flat-press"
{head}
[parameters."contact.tissue_stiffness_N_per_m"]
distribution = "uniform"
low = 400.0
high = 1200.0
[requirements.touching]
stl = "always[scan] (F_zU >= 0.5)"
probability_threshold = {p}
"""
"""The flat press keeps contact for every stiffness of the box: zero violations of `touching`."""


@pytest.mark.slow
def test_sixteen_clean_samples_against_one_percent_are_inconclusive_exit_3(tmp_path):
    code, v, out = _verify(tmp_path, TOUCHING.format(head="samples = 16", p=0.01))
    r = v["requirements"]["touching"]
    assert r["n_violations"] == 0 and r["n_samples"] == 16
    assert code == 3 and r["verdict"] == "inconclusive" and r["samples_needed"] == 299 and r["samples_more"] == 283
    assert r["p_upper"] == pytest.approx(1 - 0.05 ** (1 / 16), rel=1e-12)
    skipped = ET.parse(out / "junit.xml").getroot().find("testcase[@name='touching']/skipped")
    assert skipped is not None and "299" in skipped.get("message")


@pytest.mark.slow
def test_a_sample_whose_set_up_fails_is_recorded_counted_and_the_verdict_given(tmp_path):
    # an approach height above 0.55 m puts the start pose out of the Panda's reach: the posture's IK
    # fails in set-up; with seed 2, exactly one of the 20 triangular draws (0.574 m) lies above it
    text = """scenario = "flat-press"
samples = 20
seed = 2
[parameters."motion.approach_height_m"]
distribution = "triangular"
mode = 0.0
low = 0.0
high = 0.7
nominal = 0.02
[requirements.bounded]
stl = "always (F_true <= 50.0)"
probability_threshold = 0.5
"""
    code, v, out = _verify(tmp_path, text)
    r = v["requirements"]["bounded"]
    assert r["n_failed"] == 1 and r["n_violations"] == 1 and r["n_samples"] == 20
    assert "unreachable" in r["worst_error"]
    assert code == 0 and r["verdict"] == "holds"  # 1/20 against 0.5: decided, the failure counted
    failed = [p for p in (out / "montecarlo" / "points").iterdir() if (p / "error.txt").is_file()]
    assert len(failed) == 1 and "unreachable" in (failed[0] / "error.txt").read_text()
    doc = json.loads(Path(r["worst_params_files"][0]).read_text())  # replayable though it wrote no params.json
    assert doc["values"]["motion.approach_height_m"] > 0.55
    # declared policy "exclude": the failed sample leaves n
    code, v, _ = _verify(
        tmp_path, text.replace("samples = 20", 'samples = 20\nsample_failures = "exclude"'), name="exclude.toml"
    )
    r = v["requirements"]["bounded"]
    assert r["n_samples"] == 19 and r["n_violations"] == 0 and r["n_failed"] == 1


@pytest.mark.parametrize(
    "old, new, message",
    [
        ("budget = 10", 'budget = 10\noptimizer = "Simplex"', "unknown optimizer 'Simplex'"),
        ('quantifier = "worst-case"', 'quantifier = "always"', "quantifier: must be one of"),
        (
            'distribution = "uniform"\nlow = 0.02\nhigh = 0.06',
            'nature = "epistemic"\nlow = 0.06\nhigh = 0.02',
            "need finite low < high",
        ),
        ("always[5.0:6.0] (F_true <= 9.8)", "always[5.0:30.0] (F_true <= 9.8)", "past the run's end"),
        ("always[5.0:6.0] (F_true <= 9.8)", "always[scan] (F_zU + 3.0)", "not a boolean formula"),
        ('quantifier = "worst-case"', "probability_threshold = 1.0", "strictly between 0 and 1"),
        ('quantifier = "worst-case"', "probability_threshold = 0", "strictly between 0 and 1"),
        (
            'distribution = "uniform"\nlow = 0.02\nhigh = 0.06',
            'nature = "epistemic"\ndistribution = "uniform"\nlow = 0.02\nhigh = 0.06',
            "an epistemic parameter is an interval",
        ),
    ],
)
def test_bad_specs_give_one_error_naming_the_line_and_exit_2(tmp_path, capsys, old, new, message):
    assert old in CORNER
    code, v, out = _verify(tmp_path, CORNER.replace(old, new))
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and v is None and not out.exists()
    assert len(err) == 1 and message in err[0] and "Traceback" not in err[0], err
    import re

    m = re.search(r"spec\.toml:(\d+): ", err[0])  # robust verify: error: FILE:LINE: key: problem
    assert m and 1 <= int(m.group(1)) <= len(CORNER.replace(old, new).splitlines()), err[0]


@pytest.mark.slow
def test_a_reused_out_keeps_no_counterexample_of_an_earlier_run(tmp_path):
    code, v, out = _verify(tmp_path, CORNER)
    assert code == 1 and any((out / "counterexamples").iterdir())
    fixed = CORNER.replace("F_true <= 9.8", "F_true <= 12.0")
    (tmp_path / "spec.toml").write_text(fixed)
    code = main(["verify", str(tmp_path / "spec.toml"), "--out", str(out), "--quiet", "--no-report"])
    v = json.loads((out / "verdict.json").read_text())
    # the corner now holds (worst-case, searched); two samples cannot decide the probabilistic one: exit 3
    assert code == 3 and v["requirements"]["corner"]["verdict"] == "holds"
    assert v["requirements"]["vacuous"]["verdict"] == "inconclusive"
    assert not (out / "counterexamples").exists()


@pytest.mark.slow
def test_sequential_sampling_stops_at_the_first_look_that_decides(tmp_path):
    # the flat press keeps contact for every stiffness in the box: 0 violations; p = 0.2 is decided at the
    # first look of 32 samples (upper bound 1 - (0.05 / 6)^(1/32) = 0.139 < 0.2), long before max_samples
    code, v, out = _verify(
        tmp_path, TOUCHING.format(head='duration_s = 3.0\nsamples = "auto"\nmax_samples = 1000', p=0.2)
    )
    r = v["requirements"]["touching"]
    assert code == 0 and r["verdict"] == "holds" and r["n_samples"] == 32
    assert v["looks"] == [32, 64, 128, 256, 512, 1000]
    assert r["p_upper"] == pytest.approx(1 - (0.05 / 6) ** (1 / 32), rel=1e-12)


def test_the_cache_key_follows_the_code_and_the_fmus(monkeypatch):
    from verify import api
    from verify.spec import spec_from_text

    spec = spec_from_text(CORNER)
    key = api.cache_key(spec)
    monkeypatch.setattr(api, "code_version", lambda: "another checkout")
    assert api.cache_key(spec) != key
    monkeypatch.undo()
    monkeypatch.setattr(api, "fmu_checksums", lambda fmus=None: {"PandaImpedance": "0" * 64})
    assert api.cache_key(spec) != key


@pytest.mark.slow
def test_a_failure_of_the_tool_itself_is_exit_4_with_its_traceback_in_the_folder(tmp_path, capsys, monkeypatch):
    # the engine breaking mid-run (here: the verdict writer) is not a verdict: exit 4, one line, the traceback kept
    import verify.engine

    def broken(*a, **k):
        raise RuntimeError("the verdict writer broke")

    monkeypatch.setattr(verify.engine._Verification, "_write", broken)
    code, v, out = _verify(tmp_path, CORNER.replace("budget = 10", "budget = 0"))
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 4 and v is None
    assert err[-1].startswith("robust verify: error: the tool failed: RuntimeError: the verdict writer broke")
    assert "Traceback" in (out / "error.txt").read_text() and not any("Traceback" in e for e in err)


USER_PLANE = """name = "user-plane"
description = "a user's plane, lower than the built-in flat press's"
stop = "duration"
duration_s = 6.0
[surface]
plane_z_m = 0.09
extent_B_m = [[0.35, 0.65], [-0.20, 0.10]]
[region]
press_B_m = [0.50, -0.05]
[overrides]
"impedance.Kc" = [3000.0, 3000.0, 200.0, 150.0, 10.0, 150.0]
"motion.delta_z_m" = 0.040
"""


@pytest.mark.slow
def test_a_spec_on_a_user_scenario_file_runs_locally_and_on_a_dask_scheduler(tmp_path):
    # the scenario is a file beside the spec (a relative path is the spec's folder's), run by the
    # workers from its absolute path; the same rho locally and on a Dask cluster
    import distributed

    (tmp_path / "plane.toml").write_text(USER_PLANE)
    text = """scenario = "plane.toml"
samples = 2
[parameters."contact.tissue_stiffness_N_per_m"]
distribution = "uniform"
low = 400.0
high = 1200.0
[requirements.late]
stl = "always[5.0:6.0] (F_true <= 9.0)"
quantifier = "worst-case"
[falsification]
budget = 2
"""
    code, local, _ = _verify(tmp_path, text)
    assert local["scenario"] == str((tmp_path / "plane.toml").resolve())
    with distributed.LocalCluster(
        n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None, host="127.0.0.1"
    ) as cluster:
        code2, remote, _ = _verify(tmp_path, text, "--scheduler", cluster.scheduler_address, name="dask.toml")
    a, b = local["requirements"]["late"], remote["requirements"]["late"]
    assert code == code2 == 0 and a["verdict"] == b["verdict"] == "holds"
    for key in ("rho_nominal", "worst_rho", "falsification_min_rho"):
        assert a[key] == b[key], key
    # the late force is the series springs' steady force F = Kz k dz / (Kz + k) at the nominal stiffness
    k = local["nominal"]["contact.tissue_stiffness_N_per_m"]
    assert a["rho_nominal"] == pytest.approx(9.0 - expected_flat_force(200.0, k, 0.04, 0.0), abs=0.05)


BREATHING = """name = "breathing-plane"
description = "a press on a plane moving 10 mm at a 2 s period"
stop = "duration"
duration_s = 6.0
[surface]
plane_z_m = 0.10
[region]
press_B_m = [0.50, -0.05]
[body_motion]
model = "sine"
amplitude_m = 0.010
period_s = 2.0
[overrides]
"motion.delta_z_m" = 0.040
"""


@pytest.mark.slow
def test_a_motion_search_finds_a_profile_that_violates_a_band_the_sine_of_the_same_bounds_keeps(tmp_path):
    # the sine (10 mm, 2 s) keeps the late true force in [3.5, 9] N (measured 4.29..7.75 N); a profile
    # within the same bounds, |dz| <= 10 mm and |d dz/dt| <= 2 pi A / T = 31.4 mm/s, reverses at full
    # rate, and the impedance loop's lag makes the force dip below 3.5 N (a full-rate triangle: 1.1 N)
    import math

    (tmp_path / "breathing.toml").write_text(BREATHING)
    rate = 2 * math.pi * 0.010 / 2.0
    text = f"""scenario = "breathing.toml"
samples = 1
[requirements.band]
stl = "always[2.0:6.0] (F_true >= 3.5 and F_true <= 9.0)"
quantifier = "worst-case"
[motion_search]
control_points = 13
max_abs_m = 0.010
max_rate_m_per_s = {rate!r}
budget = 8
"""
    code, v, out = _verify(tmp_path, text)
    r = v["requirements"]["band"]
    assert r["rho_nominal"] > 0 and r["n_violations"] == 0  # the sine itself holds
    m = r["motion_search"]
    assert m["falsified"] and m["min_rho"] < 0 and code == 1 and r["verdict"] == "violated"
    dz, t = m["knots_dz_m"], m["knots_t_s"]
    assert max(map(abs, dz)) <= 0.010 * (1 + 1e-9)
    assert max(abs(b - a) / (tb - ta) for a, b, ta, tb in zip(dz, dz[1:], t, t[1:])) <= rate * (1 + 1e-9)
    # the counterexample replays with robust scan: the same violation
    assert main(["scan", "--scenario", m["scenario_file"], "--out", str(tmp_path / "replay"), "--no-progress"]) == 0
    from verify.signals import load_trace
    from verify.stl import parse_stl, robustness

    rho = robustness(parse_stl("always[2.0:6.0] (F_true >= 3.5 and F_true <= 9.0)"), load_trace(tmp_path / "replay"))
    assert rho == pytest.approx(m["min_rho"], abs=1e-9)
