"""Margins of the z_U loop: python-control's numbers cross-checked by evaluating the loop's
frequency response with numpy, and the recommended setting above the design thresholds."""

import numpy as np
import pytest
from scipy.optimize import brentq

from analysis.loop import build_loop, kd_critical, loop_broken_at_force
from analysis.margins import margins_of
from analysis.poses import scan_pose
from robust_core.params import KC_MOVING, KC_STATIC


@pytest.fixture(scope="module")
def neck():
    return scan_pose("neck")


@pytest.fixture(scope="module")
def recommended(neck):
    """Static Kc, damping critical for the actual Λ, in contact with the calibrated tissue."""
    Lam = build_loop(neck.q_rad, Kc=KC_STATIC, contact=False).Lambda
    return build_loop(neck.q_rad, Kc=KC_STATIC, Kd=kd_critical(KC_STATIC, Lam), contact=True, delta_z_m=0.04)


def _response(L, w):
    A, B, C = (np.asarray(m) for m in (L.A, L.B, L.C))
    n = A.shape[0]
    z = np.exp(1j * np.atleast_1d(w) * L.dt)
    return np.array([(C @ np.linalg.solve(zi * np.eye(n) - A, B)).item() for zi in z])


def _own_margins(L):
    """Gain crossovers by bisection on |L| = 1, phase crossover on Im L = 0 with Re L < 0."""
    w = np.logspace(-2, np.log10(np.pi / L.dt) - 1e-4, 1500)
    H = _response(L, w)
    mag = np.abs(H) - 1
    pms, dms = [], []
    for i in np.nonzero(np.sign(mag[:-1]) != np.sign(mag[1:]))[0]:
        wc = brentq(lambda x: abs(_response(L, x)[0]) - 1, w[i], w[i + 1], xtol=1e-10)
        pm = (np.degrees(np.angle(_response(L, wc)[0])) + 180.0) % 360.0
        pms.append(pm)
        dms.append(np.radians(pm) / wc)
    gms = []
    im = H.imag
    for i in np.nonzero((np.sign(im[:-1]) != np.sign(im[1:])) & (H.real[:-1] < 0))[0]:
        wp = brentq(lambda x: _response(L, x)[0].imag, w[i], w[i + 1], xtol=1e-10)
        gms.append(-20 * np.log10(abs(_response(L, wp)[0])))
    return min(pms), min(gms), min(dms)


def test_margins_match_own_frequency_response(recommended):
    m = margins_of(recommended)
    pm, gm, dm = _own_margins(loop_broken_at_force(recommended))
    assert m.phase_margin_deg == pytest.approx(pm, abs=0.5)
    assert m.gain_margin_db == pytest.approx(gm, abs=0.3)
    assert m.delay_margin_s == pytest.approx(dm, rel=0.02)


def test_recommended_setting_margins_above_design_thresholds(recommended):
    m = margins_of(recommended)
    assert m.closed_loop_stable and m.open_loop_unstable_poles == 0
    assert m.phase_margin_deg >= 45.0
    assert m.gain_margin_db >= 6.0
    assert m.delay_margin_s > 0.010  # ten control cycles


@pytest.mark.parametrize("k_t", [100.0, 5000.0])
def test_critical_damping_keeps_margins_across_tissue(neck, k_t):
    for Kc, dz in ((KC_STATIC, 0.04), (KC_MOVING, 0.08)):
        Lam = build_loop(neck.q_rad, Kc=Kc, contact=False).Lambda
        lm = build_loop(neck.q_rad, Kc=Kc, Kd=kd_critical(Kc, Lam), contact=True, k_t=k_t, delta_z_m=dz)
        m = margins_of(lm)
        assert m.closed_loop_stable
        assert m.phase_margin_deg >= 45.0 and m.gain_margin_db >= 6.0


def test_closed_loop_verdict_matches_closing_the_broken_loop(recommended):
    """Closing L with unit negative feedback (numpy) must give the discrete loop's eigenvalues' verdict."""
    L = loop_broken_at_force(recommended)
    A, B, C = (np.asarray(m) for m in (L.A, L.B, L.C))
    assert np.max(np.abs(np.linalg.eigvals(A - B @ C))) < 1.0
    assert margins_of(recommended).closed_loop_stable


def test_torque_lowpass_costs_phase(neck):
    """A first-order torque low-pass adds lag: negligible at 10 kHz, a clear loss at 20 Hz
    (its lag at the ~17 rad/s crossover is atan(17/126) ≈ 7.6°, more with the shifted crossover)."""
    Lam = build_loop(neck.q_rad, Kc=KC_STATIC, contact=False).Lambda
    Kd = kd_critical(KC_STATIC, Lam)
    base = margins_of(build_loop(neck.q_rad, Kc=KC_STATIC, Kd=Kd, contact=True, delta_z_m=0.04))
    fast = margins_of(build_loop(neck.q_rad, Kc=KC_STATIC, Kd=Kd, contact=True, delta_z_m=0.04, tau_lowpass_hz=1e4))
    slow = margins_of(build_loop(neck.q_rad, Kc=KC_STATIC, Kd=Kd, contact=True, delta_z_m=0.04, tau_lowpass_hz=20.0))
    assert fast.phase_margin_deg == pytest.approx(base.phase_margin_deg, abs=0.5)
    lag = np.degrees(np.arctan(base.gain_crossover_rad_s / (2 * np.pi * 20.0)))
    assert base.phase_margin_deg - slow.phase_margin_deg > 0.5 * lag


@pytest.mark.parametrize("contact", [False, True])
def test_one_crossing_search_picks_what_control_margin_picks(neck, contact):
    """loop_margins searches the crossings once (stability_margins, returnall) and picks the
    smallest margins itself: the same four numbers as python-control's own control.margin."""
    import control

    from analysis.margins import frequency_grid, smallest_margins

    Lam = build_loop(neck.q_rad, Kc=KC_MOVING, contact=False).Lambda
    lm = build_loop(neck.q_rad, Kc=KC_MOVING, Kd=kd_critical(KC_MOVING, Lam), contact=contact, delta_z_m=0.04)
    L = loop_broken_at_force(lm)
    frd = control.frd(L, frequency_grid(L.dt))
    want = control.margin(frd)
    got = smallest_margins(control.stability_margins(frd, returnall=True))
    np.testing.assert_array_equal(np.array(got, dtype=float), np.array(want, dtype=float))


@pytest.mark.parametrize("contact", [False, True])
def test_batched_frequency_response_is_control_frd_to_the_bit(neck, contact):
    """loop_frd solves all frequencies at once: the same response as control.frd's loop."""
    import control

    from analysis.margins import frequency_grid, loop_frd

    lm = build_loop(neck.q_rad, Kc=KC_STATIC, contact=contact, delta_z_m=0.04)
    L = loop_broken_at_force(lm)
    w = frequency_grid(L.dt)
    want, got = control.frd(L, w), loop_frd(L, w)
    np.testing.assert_array_equal(got.frdata, want.frdata)
    np.testing.assert_array_equal(got.omega, want.omega)
    assert got.dt == want.dt


@pytest.mark.parametrize("kc, contact", [(KC_STATIC, False), (KC_STATIC, True), (KC_MOVING, True)])
def test_crossing_search_is_control_stability_margins_to_the_bit(neck, kc, contact):
    """crossings evaluates the spline over the grid at once: the same crossings and margins as
    control.stability_margins' point-by-point search."""
    import control

    from analysis.margins import crossings, frequency_grid, loop_frd

    Lam = build_loop(neck.q_rad, Kc=kc, contact=False).Lambda
    lm = build_loop(neck.q_rad, Kc=kc, Kd=kd_critical(kc, Lam), contact=contact, delta_z_m=0.04)
    L = loop_broken_at_force(lm)
    frd = loop_frd(L, frequency_grid(L.dt))
    want = control.stability_margins(frd, returnall=True)
    got = crossings(frd)
    assert got[0].size + got[3].size > 0
    for g, w in zip(got, (want[0], want[1], want[3], want[4])):
        np.testing.assert_array_equal(g, np.atleast_1d(w))
