"""Steady-state and moving-body force: closed forms against the 7-DoF equilibrium, Hunt-Crossley
against Kelvin-Voigt, the frequency-domain prediction against a time-domain simulation, and the paper."""

import control
import numpy as np
import pytest

from analysis.loop import build_loop, continuous_closed_loop, surface_to_force
from analysis.moving import moving_prediction
from analysis.poses import scan_pose
from analysis.steady_force import dforce_de, force_eq9, force_hunt_crossley, force_kelvin_voigt
from robust_core.errors import UserError
from robust_core.params import KC_MOVING, KC_STATIC, SimParams


@pytest.fixture(scope="module")
def neck():
    return scan_pose("neck")


def test_eq9_as_written():
    assert force_eq9(200.0, 0.040) == pytest.approx(8.0)
    assert force_eq9(100.0, 0.080, 0.005) == pytest.approx(7.5)
    assert force_eq9(200.0, 0.040, 0.05) == 0.0  # δz < e: contact lost, never pulling


def test_hunt_crossley_with_unit_exponent_is_kelvin_voigt():
    for Kz, k, dz, e in ((200.0, 635.0, 0.04, 0.0), (100.0, 1500.0, 0.08, -0.005), (3000.0, 300.0, 0.01, 0.002)):
        assert force_hunt_crossley(Kz, k, 1.0, dz, e) == pytest.approx(
            float(force_kelvin_voigt(Kz, k, dz, e)), rel=1e-9
        )
    # the HC root satisfies the spring balance it solves
    F = force_hunt_crossley(200.0, 2e4, 1.5, 0.04)
    d = (F / 2e4) ** (1 / 1.5)
    assert 200.0 * (0.04 - d) == pytest.approx(F, rel=1e-9)


def test_tissue_compliance_is_a_spring_in_series_with_kz():
    """The steady force against the two-spring balance solved numerically, Kz (δz - d) = k d,
    F = k d (tissue stiffness fitted or not: this is physics, not the paper's data)."""
    from scipy.optimize import brentq

    for k in (300.0, SimParams().contact.tissue_stiffness_N_per_m, 3000.0):
        d = brentq(lambda d: KC_STATIC[2] * (0.040 - d) - k * d, 0.0, 0.040)  # noqa: B023 (solved here)
        F = float(force_kelvin_voigt(KC_STATIC[2], k, 0.040))
        assert F == pytest.approx(k * d, rel=1e-9)
        # eq. (9) as written is the rigid-tissue limit, always above it
        assert F < float(force_eq9(KC_STATIC[2], 0.040))
    assert float(force_kelvin_voigt(KC_STATIC[2], 1e9, 0.040)) == pytest.approx(
        float(force_eq9(KC_STATIC[2], 0.040)), rel=1e-6
    )


def test_sensitivity_matches_finite_differences_of_the_robot_equilibrium(neck):
    k = SimParams().contact.tissue_stiffness_N_per_m
    h = 0.002
    Fp = build_loop(neck.q_rad, Kc=KC_STATIC, contact=True, delta_z_m=0.04, e_reg_m=h).F_eq_N
    Fm = build_loop(neck.q_rad, Kc=KC_STATIC, contact=True, delta_z_m=0.04, e_reg_m=-h).F_eq_N
    # e moves the skin vertically: along the probe axis that is e |z_U · z_B|
    cos = abs(neck.T_B_U[2, 2])
    assert (Fp - Fm) / (2 * h) == pytest.approx(float(dforce_de(KC_STATIC[2], k)) * cos, rel=2e-3)
    assert float(dforce_de(KC_STATIC[2])) == -KC_STATIC[2]


def test_surface_to_force_static_gain_is_series_springs(neck):
    k = SimParams().contact.tissue_stiffness_N_per_m
    lm = build_loop(neck.q_rad, Kc=KC_MOVING, contact=True, delta_z_m=0.08)
    G = surface_to_force(lm, discrete=False)
    assert float(np.real(G(1e-6j))) == pytest.approx(KC_MOVING[2] * k / (KC_MOVING[2] + k), rel=5e-3)


def test_moving_amplitude_matches_time_domain_simulation(neck):
    """Simulate the same linear loop under z_b = A sin(2πt/T) and read the force swing; the
    tissue damper's direct term c_t ṡ (not in the proper state space) is added in the time domain."""
    pred = moving_prediction("neck", friction="at-rest")  # the same linear loop as simulated here
    lm = build_loop(neck.q_rad, Kc=KC_MOVING, contact=True, delta_z_m=0.08, e_reg_m=0.0)
    sys = continuous_closed_loop(lm)[6, 7]
    t = np.arange(0.0, 30.0, 0.002)
    s = pred.normal_amplitude_m * np.sin(2 * np.pi * t / 3.0)
    res = control.forced_response(sys, T=t, U=s)
    s_dot = pred.normal_amplitude_m * (2 * np.pi / 3.0) * np.cos(2 * np.pi * t / 3.0)
    F = pred.mean_force_N + np.asarray(res.outputs).ravel() + lm.D_sd * s_dot
    last = t > 18.0  # four periods after 6 s of transients (slowest mode ~1.6 1/s)
    swing = (F[last].max() - F[last].min()) / 2
    assert swing == pytest.approx(pred.amplitude_N, rel=0.02)
    assert F[last].min() == pytest.approx(pred.min_force_N, abs=0.05)
    assert np.std(F[last]) == pytest.approx(pred.amplitude_N / np.sqrt(2), rel=0.03)


def test_moving_mean_is_the_series_spring_closed_form_and_contact_is_kept():
    """The moving prediction's mean force against Kz k δz/(Kz + k) written out here (two springs in
    series, δz the moving press-in), and a positive minimum (contact kept: the paper's finding,
    Sec. III). Not compared with the paper's force: that is robust validate's job, with bands."""
    from analysis.moving import DELTA_Z_MOVING_M

    k = SimParams().contact.tissue_stiffness_N_per_m
    Kz = KC_MOVING[2]
    for region in ("chest", "neck"):
        pred = moving_prediction(region)
        assert pred.mean_force_N == pytest.approx(Kz * k * DELTA_Z_MOVING_M / (Kz + k), rel=1e-9)
        assert pred.static_gain_N_per_m == pytest.approx(Kz * k / (Kz + k), rel=1e-9)
        assert pred.min_force_N > 0.0


@pytest.fixture(scope="module")
def real_runs(fmus, tmp_path_factory):
    """The co-simulated moving chest and neck (phase 0) and the static neck at their defaults."""
    from cosim.sweep import run_points

    out = tmp_path_factory.mktemp("along")
    runs = {}
    for scenario in ("moving-chest", "moving-neck", "static-neck"):
        res = run_points(scenario, [{}], out / scenario, workers=1, progress=False)
        assert res.rows[0]["status"] == "ok", res.rows[0]
        runs[scenario] = out / scenario / "points" / res.rows[0]["point"]
    return runs


def _along(run_dir):
    """(params, path poses, pose index and true |F_zU| of the in-contact scanning window) of a run."""
    import json

    from cosim.metrics import normal_forces
    from cosim.recorder import load_results
    from robust_core.scene.planning import read_path_csv

    params = SimParams.from_dict(json.loads((run_dir / "params.json").read_text()))
    path = np.asarray(read_path_csv(run_dir / "path.csv").T)
    arrays, _ = load_results(run_dir)
    data = {k: v for k, v in arrays.items() if "." in k}
    idx = np.asarray(data["Motion.index"])
    window = np.arange(len(idx)) >= int(np.argmax(idx >= 1))
    m = window & (np.asarray(data["Contact.contact_fraction"]) > 0)
    return params, path, idx[m], normal_forces(data)[1][m]


@pytest.mark.slow
@pytest.mark.parametrize("scenario", ["moving-chest", "moving-neck"])
def test_moving_force_along_the_real_path_matches_the_cosimulation(real_runs, scenario):
    """Issue 21, item 7: the analysis along the co-simulation's own planned path (its poses, its
    posture rule and nullspace target q0, its parameters), weighted by the time the co-simulated
    robot spends at each pose, against the co-simulated TRUE contact force: the mean within 4 %
    (series springs vs the pooled mean) and the std within 8 % (measured here: +3-4 % on the chest,
    +3 % on the neck with the friction's describing function; +11 % / +5 % with the slope at rest,
    and +21 % on the chest for the old first-pose analysis). The tolerance covers what a linear
    loop leaves out: the tangential scan, the face's partial contact, harmonics of the nonlinear
    friction."""
    from analysis.moving import path_amplitudes

    params, path, idx, F = _along(real_runs[scenario])
    amp = path_amplitudes(scenario.split("-")[1], params, path_T=path)
    F0 = float(force_kelvin_voigt(KC_MOVING[2], params.contact.tissue_stiffness_N_per_m, params.motion.delta_z_m))
    std = float(np.sqrt(np.mean(amp[np.clip(idx, 0, len(amp) - 1)] ** 2 / 2)))
    assert F.mean() == pytest.approx(F0, rel=0.04)
    assert F.std() == pytest.approx(std, rel=0.08)


def test_static_neck_force_along_the_real_path_matches_the_cosimulation(real_runs):
    """The analysis's steady force at every pose of the static neck path (its own equilibrium,
    nullspace target q0) against the co-simulated true force over the time spent at that pose;
    the loop at every pose stable (continuous poles in the left half-plane). Tolerance, stated:
    the pooled mean over the path within 3 %, each pose within 12 %. Measured 2026-12-24: pooled
    +0.7 %, poses -10.5 % to +9.5 %, alternating with the scan rows: the joint friction residual
    opposes the tangential sliding, whose direction reverses row by row, and the analysis's
    equilibrium is at rest. Without joint friction the poses lie at 0 to -6.5 %: the path is
    planned on the camera's noisy capture (a planned pose 1 mm off the true skin moves F by
    Kz k/(Kz + k) x 1 mm ≈ 0.16 N, 2.5 %) and the neck is curved under the 38 mm face."""
    from analysis.loop import continuous_closed_loop
    from robust_core.robot.posture import posture_at, start_posture

    params, path, idx, F = _along(real_runs["static-neck"])
    q0 = start_posture(params, path).q0_rad
    pred = {}
    for i in np.unique(idx):
        q = posture_at(params, path, int(i), q0)
        lm = build_loop(
            q, Kc=KC_STATIC, contact=True, delta_z_m=params.motion.delta_z_m, e_reg_m=0.0, params=params, q_posture=q0
        )
        pred[int(i)] = lm.F_eq_N
        assert np.real(np.linalg.eigvals(continuous_closed_loop(lm).A)).max() < 0
    dev = {i: F[idx == i].mean() / p - 1 for i, p in pred.items()}
    assert max(abs(d) for d in dev.values()) < 0.12, dev
    assert F.mean() == pytest.approx(np.mean([pred[int(i)] for i in idx]), rel=0.03)


def test_bad_force_inputs():
    with pytest.raises(UserError, match="negative"):
        force_kelvin_voigt(-200.0, 635.0, 0.04)
    with pytest.raises(UserError, match="tissue stiffness"):
        force_kelvin_voigt(200.0, 0.0, 0.04)
    with pytest.raises(UserError, match="exponent"):
        force_hunt_crossley(200.0, 635.0, 0.0, 0.04)
