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
        assert force_hunt_crossley(Kz, k, 1.0, dz, e) == pytest.approx(float(force_kelvin_voigt(Kz, k, dz, e)), rel=1e-9)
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
    assert float(force_kelvin_voigt(KC_STATIC[2], 1e9, 0.040)) == pytest.approx(float(force_eq9(KC_STATIC[2], 0.040)), rel=1e-6)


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
    pred = moving_prediction("neck")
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


def test_bad_force_inputs():
    with pytest.raises(UserError, match="negative"):
        force_kelvin_voigt(-200.0, 635.0, 0.04)
    with pytest.raises(UserError, match="tissue stiffness"):
        force_kelvin_voigt(200.0, 0.0, 0.04)
    with pytest.raises(UserError, match="exponent"):
        force_hunt_crossley(200.0, 635.0, 0.0, 0.04)
