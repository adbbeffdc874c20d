"""Stiffness design: the NLP's optimum verified with the full 7-DoF sampled loop (a second model),
the paper's settings against hand formulas, the feasible map against pointwise checks, bad input."""

import json

import numpy as np
import pytest

from analysis.design import DesignSpec, design_stiffness, evaluate_design, feasible_map, paper_settings
from analysis.loop import build_loop, kd_critical, surface_force_gain
from analysis.margins import margins_of
from analysis.poses import scan_pose
from robust_cli.main import main
from robust_core.errors import UserError
from robust_core.params import KC_STATIC


@pytest.fixture(scope="module")
def neck():
    return scan_pose("neck")


@pytest.fixture(scope="module")
def lam_z(neck):
    return float(build_loop(neck.q_rad, Kc=KC_STATIC, contact=False).Lambda[2, 2])


@pytest.fixture(scope="module")
def solved(lam_z):
    spec = DesignSpec(inertia_kg=(lam_z,))
    return spec, design_stiffness(spec)


@pytest.mark.slow
def test_optimum_meets_its_constraints_in_the_full_robot_model(neck, solved):
    spec, res = solved
    assert res.success and res.checks["feasible"] and res.band_distance_N > 0
    Kc = np.array(KC_STATIC)
    Kc[2] = res.Kz_N_per_m
    Lam = build_loop(neck.q_rad, Kc=Kc, contact=False).Lambda
    Kd = kd_critical(Kc, Lam)
    Kd[2, :] = Kd[:, 2] = 0.0
    Kd[2, 2] = res.d_z_N_s_per_m
    lo, hi = spec.force_band_N
    w = 2 * np.pi / spec.motion_period_s
    for k in spec.tissue_stiffness_range_N_per_m:
        for e in (-spec.registration_error_m, spec.registration_error_m):
            lm = build_loop(neck.q_rad, Kc=Kc, Kd=Kd, contact=True, k_t=k, delta_z_m=res.delta_z_m, e_reg_m=e)
            amp = abs(surface_force_gain(lm, w, discrete=False)) * spec.motion_amplitude_m
            assert lo - 0.1 <= lm.F_eq_N - amp and lm.F_eq_N + amp <= hi + 0.1
        m = margins_of(lm)
        assert m.closed_loop_stable and m.phase_margin_deg >= spec.phase_margin_min_deg


def test_paper_settings_fail_the_damping_floor_by_the_hand_formula(solved, lam_z):
    spec, _ = solved
    for _name, (Kz, dz, d) in paper_settings().items():
        ev = evaluate_design(spec, Kz, dz, d)
        # eq. (8) on z: ζ = 2√Kz / (2√(Kz λ)) = 1/√λ
        assert ev["zeta_min"] == pytest.approx(1 / np.sqrt(lam_z), rel=1e-9)
        assert not ev["zeta_ok"]


def test_feasible_map_agrees_with_pointwise_evaluation(solved):
    spec, res = solved
    d = np.array([res.d_z_N_s_per_m])
    Kz = np.array([res.Kz_N_per_m, 200.0])
    dz = np.array([res.delta_z_m, 0.04])
    ok = feasible_map(spec, Kz, dz, d_grid=d * (1 + 1e-6))
    for i in range(2):
        for j in range(2):
            assert ok[i, j] == evaluate_design(spec, Kz[j], dz[i], d[0] * (1 + 1e-6))["feasible"]


def test_bad_design_inputs():
    with pytest.raises(UserError, match="empty band"):
        DesignSpec(force_band_N=(6.0, 6.0)).validate()
    with pytest.raises(UserError, match="negative"):
        DesignSpec(tissue_stiffness_range_N_per_m=(-100.0, 1500.0)).validate()
    with pytest.raises(UserError, match="zero"):
        DesignSpec(tissue_stiffness_range_N_per_m=(0.0, 1500.0)).validate()


@pytest.mark.slow
def test_cli_analyse_writes_json_and_plots(tmp_path):
    out = tmp_path / "ana"
    assert main(["analyse", "--out", str(out), "--tissue-points", "1"]) == 0
    data = json.loads((out / "analysis.json").read_text())
    for key in ("damping_ratio_eq8", "damping_ratio_critical", "lambda_diag_kg"):
        assert len(data[key]) == 6 and all(np.isfinite(data[key]))
    assert len(data["q_rad"]) == 7
    for key in (
        "phase_margin_deg",
        "gain_margin_db",
        "delay_margin_ms",
        "steady_force_eq9_N",
        "steady_force_compliant_N",
        "predicted_moving_min_force_N",
        "predicted_moving_force_amplitude_N",
    ):
        assert np.isfinite(data[key]), key
    assert data["design_optimum"]["Kz_N_per_m"] > 0
    # ζ(eq. 8) of an axis alone is 1/√Λ_ii (hand formula on the reported Λ)
    assert np.allclose(data["damping_ratio_eq8_decoupled"], 1 / np.sqrt(data["lambda_diag_kg"]))
    pngs = sorted(out.glob("*.png"))
    assert len(pngs) >= 5 and all(p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" for p in pngs)


def test_cli_bad_band_is_one_clear_error(tmp_path, capsys):
    assert main(["analyse", "--out", str(tmp_path / "x"), "--band", "10,3"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "band" in err[0]
    assert not (tmp_path / "x" / "analysis.json").exists()
