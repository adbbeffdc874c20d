"""PandaImpedance's real-robot chain (robust_core.params.RobotParams) through the built FMU, against
independent truth: Pinocchio's Jacobian and URDF limits, statics of a point load, the published
friction formula, and the FMU's own delay-free run shifted by one tick."""

from __future__ import annotations

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException
from test_fmu_panda import NAME, Robot

from robust_core.params import (
    GAZ_FRICTION_PHI1_NM,
    GAZ_FRICTION_PHI2_S_PER_RAD,
    GAZ_FRICTION_PHI3_RAD_PER_S,
    ToolParams,
)
from robust_core.robot.panda import Q_READY, load_panda

G = 9.81


@pytest.fixture(scope="module")
def panda():
    return load_panda()


def _pinv_map(panda, q):
    """R^T pinv(J_W^T) (6x7 per block): joint torques -> wrench in U, from Pinocchio's Jacobian."""
    J = panda.jacobian_probe_world(q)
    R = panda.fk(q)[:3, :3]
    P = np.linalg.pinv(J.T)
    return np.vstack([R.T @ P[:3], R.T @ P[3:]])


def _sensing(**kw):
    """Ideal plant (no friction, no delay), sensor estimate on, no rounding, plus ``kw``."""
    p = {"friction_scale": 0.0, "force_resolution": 0.0, "tau_sensor_noise": 0.0}
    p.update(kw)
    return p


def test_noise_is_reproducible_bit_for_bit_and_follows_the_seed(fmus, open_slave):
    def run(seed):
        r = Robot(
            open_slave,
            fmus,
            params=_sensing(tau_sensor_noise=0.05),
            int_params={"force_estimate": 1, "noise_seed": seed, "torque_delay": 1},
            chain=True,
        )
        out = []
        for _ in range(200):
            r.step()
            out.append(r.get("F_meas", 6))
        return np.array(out)

    a, b, c = run(7), run(7), run(8)
    assert np.array_equal(a, b)
    assert not np.allclose(a, c)


def test_noise_spread_maps_through_the_pseudo_inverse(fmus, open_slave, panda):
    """At rest, white torque noise σ per joint gives a reported wrench with std σ ||row of
    R^T pinv(J^T)|| (Box-Muller normal, one draw per 1 kHz tick); 3000 samples: within 7 %."""
    sigma = 0.1
    r = Robot(open_slave, fmus, params=_sensing(tau_sensor_noise=sigma), int_params={"force_estimate": 1}, chain=True)
    n = 3000
    F = np.empty((n, 6))
    for k in range(n):
        r.step()
        F[k] = r.get("F_meas", 6)
    expected = sigma * np.linalg.norm(_pinv_map(panda, Q_READY), axis=1)
    np.testing.assert_allclose(F.std(axis=0), expected, rtol=0.07)
    assert np.all(np.abs(F.mean(axis=0)) < 4 * expected / np.sqrt(n))
    assert np.allclose(r.get("F_true", 6), 0.0)


def test_bias_and_external_force_through_the_estimate(fmus, open_slave, panda):
    """With sensor offsets b and a wrench on the probe, the report is F_true + R^T pinv(J^T) b
    (τ̂_ext = Jᵀ F_ext - b), and F_true is the wrench the probe exerts (-F_ext) in U."""
    b = np.array([0.3, -0.2, 0.1, 0.25, -0.05, 0.04, -0.02])
    F_ext = np.array([0.5, -1.0, 4.0, 0.02, -0.03, 0.01])
    r = Robot(open_slave, fmus, params=_sensing(tau_sensor_bias=b), int_params={"force_estimate": 1}, chain=True)
    r.set("F_ext", F_ext)
    r.step()
    q = r.get("q", 7)
    R = panda.fk(q)[:3, :3]
    true = -np.concatenate([R.T @ F_ext[:3], R.T @ F_ext[3:]])
    np.testing.assert_allclose(r.get("F_true", 6), true, atol=1e-12)
    np.testing.assert_allclose(r.get("F_meas", 6), true + _pinv_map(panda, q) @ b, atol=1e-9)


def test_offset_removed_at_the_start_leaves_only_the_maps_change(fmus, open_slave, panda):
    """force_offset_removed: the report at the start is zero; later it is F_true plus the offsets'
    map at the current posture minus the map at the start posture."""
    b = np.array([0.3, -0.2, 0.1, 0.25, -0.05, 0.04, -0.02])
    r = Robot(
        open_slave,
        fmus,
        params=_sensing(tau_sensor_bias=b),
        int_params={"force_estimate": 1, "force_offset_removed": True},
        chain=True,
    )
    np.testing.assert_allclose(r.get("F_meas", 6), 0.0, atol=1e-12)
    r.set("p_ref", r.get("p", 3) + np.array([0.05, -0.03, 0.02]))
    r.set("F_ext", [0.0, 0.0, 2.0, 0.0, 0.0, 0.0])
    r.step(400)
    q = r.get("q", 7)
    assert np.abs(q - Q_READY).max() > 0.02
    expected = r.get("F_true", 6) + (_pinv_map(panda, q) - _pinv_map(panda, Q_READY)) @ b
    np.testing.assert_allclose(r.get("F_meas", 6), expected, atol=1e-9)


def test_friction_enters_the_estimate_with_the_published_formula(fmus, open_slave, panda):
    """Implementation check of the link-side branch (what it asserts is the branch's definition,
    not evidence that the Panda's residual sits there: that is a branch of the uncertainty model,
    and test_residual_placement_changes_what_the_sensors_see_never_the_motion holds the physics).
    Moving, no sensor errors: the report differs from the truth by R^T pinv(J^T) r(q̇)
    (τ̂_ext = Jᵀ F_ext - r: the link-side sensors carry the residual the model does not have), with
    Gaz et al.'s τ_f = φ1/(1+e^(-φ2 (q̇+φ3))) - φ1/(1+e^(-φ2 φ3)) written out here."""
    r = Robot(open_slave, fmus, params=_sensing(friction_scale=1.0), int_params={"force_estimate": 1}, chain=True)
    r.set("p_ref", r.get("p", 3) + np.array([0.03, 0.02, -0.02]))
    r.step(120)
    q, dq = r.get("q", 7), r.get("dq", 7)
    assert np.abs(dq).max() > 0.05
    p1, p2, p3 = (np.array(a) for a in (GAZ_FRICTION_PHI1_NM, GAZ_FRICTION_PHI2_S_PER_RAD, GAZ_FRICTION_PHI3_RAD_PER_S))
    tau_f = p1 / (1 + np.exp(-p2 * (dq + p3))) - p1 / (1 + np.exp(-p2 * p3))
    np.testing.assert_allclose(r.get("F_meas", 6) - r.get("F_true", 6), _pinv_map(panda, q) @ tau_f, atol=1e-9)


def test_motor_side_friction_is_not_in_the_estimate(fmus, open_slave):
    """friction_link_side off: the friction acts before the sensors, the moving robot's report is
    the true wrench (no sensor errors, no rounding), while the motion still feels the friction."""
    r = Robot(
        open_slave,
        fmus,
        params=_sensing(friction_scale=1.0),
        int_params={"force_estimate": 1, "friction_link_side": False},
        chain=True,
    )
    r.set("F_ext", [0.3, 0.2, 3.0, 0.0, 0.0, 0.0])
    r.set("p_ref", r.get("p", 3) + np.array([0.03, 0.02, -0.02]))
    r.step(120)
    assert np.abs(r.get("dq", 7)).max() > 0.05
    np.testing.assert_allclose(r.get("F_meas", 6), r.get("F_true", 6), atol=1e-9)


def test_residual_placement_changes_what_the_sensors_see_never_the_motion(fmus, open_slave):
    """A sensor is a measurement: where the friction residual sits relative to the link-side torque
    sensors (a branch of the uncertainty model) cannot change the motion or the true wrench, only
    the report. Same reference step and load on both branches: q, dq and F_true equal to rounding,
    F_meas differs while moving; with the residual at 0 (the vendor's full compensation) the two
    reports are equal as well."""

    def run(link_side, scale):
        r = Robot(
            open_slave,
            fmus,
            params=_sensing(friction_scale=scale),
            int_params={"force_estimate": 1, "friction_link_side": link_side},
            chain=True,
        )
        r.set("F_ext", [0.3, 0.2, 3.0, 0.0, 0.0, 0.0])
        r.set("p_ref", r.get("p", 3) + np.array([0.03, 0.02, -0.02]))
        r.step(120)
        return {k: r.get(k, n) for k, n in (("q", 7), ("dq", 7), ("F_true", 6), ("F_meas", 6))}

    a, b = run(True, 1.0), run(False, 1.0)
    for k in ("q", "dq", "F_true"):
        np.testing.assert_allclose(a[k], b[k], rtol=0, atol=1e-12)
    assert np.abs(a["F_meas"] - b["F_meas"]).max() > 1e-3
    c, d = run(True, 0.0), run(False, 0.0)
    np.testing.assert_allclose(c["F_meas"], d["F_meas"], rtol=0, atol=1e-12)


def test_published_friction_is_passive():
    """Gaz et al.'s τ_f(q̇) = φ1/(1+e^(-φ2 (q̇+φ3))) - φ1/(1+e^(-φ2 φ3)) never adds energy: τ_f q̇ ≥ 0
    for every joint and speed (it is increasing and zero at rest), so any residual scale ≥ 0 is a
    dissipative plant."""
    p1, p2, p3 = (
        np.array(a)[:, None] for a in (GAZ_FRICTION_PHI1_NM, GAZ_FRICTION_PHI2_S_PER_RAD, GAZ_FRICTION_PHI3_RAD_PER_S)
    )
    dq = np.linspace(-2.5, 2.5, 2001)[None, :]
    tau = p1 / (1 + np.exp(-p2 * (dq + p3))) - p1 / (1 + np.exp(-p2 * p3))
    assert (tau * dq >= -1e-15).all()


def test_friction_damps_the_free_motion(fmus, open_slave):
    """The same reference step with and without friction: friction takes energy out (smaller peak
    speed), and at rest it vanishes (τ_f(0) = 0: both settle on the same pose)."""
    peaks, ends = [], []
    for scale in (0.0, 1.0):
        r = Robot(open_slave, fmus, params={"friction_scale": scale}, chain=True)
        r.set("p_ref", r.get("p", 3) + np.array([0.0, 0.0, -0.01]))
        peak = 0.0
        for _ in range(3000):
            r.step()
            peak = max(peak, float(np.abs(r.get("dq", 7)).max()))
        peaks.append(peak)
        ends.append(r.get("p", 3))
    assert peaks[1] < 0.95 * peaks[0]
    np.testing.assert_allclose(ends[0], ends[1], atol=2e-4)


def test_tool_model_error_is_a_point_load(fmus, open_slave, panda):
    """The robot's tool model heavier by dm, its COM off by dc (in F): in free space the robot
    over-compensates gravity by the load (0, 0, dm g) at p_F + R_F (c + dc), minus (0, 0, m g)
    at p_F + R_F c, and reports exactly that wrench (its estimate sees τ̂_ext = Δg, moving or
    not, without friction); the true wrench is zero."""
    tool = ToolParams()
    dm, dc = 0.08, np.array([0.01, -0.02, 0.015])
    r = Robot(
        open_slave,
        fmus,
        params=_sensing(tool_mass_error=dm, tool_com_error=dc),
        int_params={"force_estimate": 1},
        chain=True,
    )
    r.step(2000)
    q = r.get("q", 7)
    T_F = panda.fk(q, "flange")
    T_U = panda.fk(q)
    R, p = T_U[:3, :3], T_U[:3, 3]
    c = np.asarray(tool.com_F_m)
    f_hat, f = np.array([0, 0, (tool.mass_kg + dm) * G]), np.array([0, 0, tool.mass_kg * G])
    x_hat = T_F[:3, 3] + T_F[:3, :3] @ (c + dc)
    x = T_F[:3, 3] + T_F[:3, :3] @ c
    wrench = np.concatenate([f_hat - f, np.cross(x_hat - p, f_hat) - np.cross(x - p, f)])
    np.testing.assert_allclose(r.get("F_meas", 6), -np.concatenate([R.T @ wrench[:3], R.T @ wrench[3:]]), atol=1e-6)
    np.testing.assert_allclose(r.get("F_true", 6), 0.0, atol=1e-12)
    # the over-compensation lifts the probe: up by about dm g / K along z_B
    assert r.get("p", 3)[2] > panda.fk(Q_READY)[2, 3] + 1e-4


def test_torque_delay_applies_the_last_ticks_command(fmus, open_slave):
    """With the one-cycle delay the torque at tick k+1 is the delay-free robot's torque of tick k
    (both start at rest; the delayed one holds itself up with gravity alone for one tick)."""
    runs = {}
    for delay in (0, 1):
        r = Robot(open_slave, fmus, int_params={"torque_delay": delay})
        tau0 = r.get("tau", 7)
        r.set("p_ref", r.get("p", 3) + np.array([0.01, 0.0, 0.0]))
        taus = []
        for _ in range(2):
            r.step()
            taus.append(r.get("tau", 7))
        runs[delay] = (tau0, taus)
    tau0, (a0, _) = runs[0]
    _, (b0, b1) = runs[1]
    np.testing.assert_array_equal(b0, tau0)  # gravity only
    np.testing.assert_allclose(b1, a0, atol=1e-12)
    assert np.abs(a0 - tau0).max() > 0.1


def test_joint_stop_at_the_urdf_limit(fmus, open_slave, panda):
    """Joint 4 started past its upper limit (-0.0698 rad) is put on it by the stop, not without."""
    q_max = np.asarray(panda.model.upperPositionLimit)
    q0 = np.array(Q_READY)
    q0[3] = q_max[3] + 0.04
    for on in (True, False):
        r = Robot(open_slave, fmus, params={"q0": q0}, int_params={"joint_limits": on})
        r.step()
        q4 = [r.get("q", 7)[3]]
        for _ in range(50):
            r.step()
            q4.append(r.get("q", 7)[3])
        if on:
            assert q4[0] == pytest.approx(q_max[3], abs=1e-12)
            assert max(q4) <= q_max[3] + 1e-12
        else:
            assert q4[0] > q_max[3] + 0.03  # the controller then pulls it back towards the reference


@pytest.mark.parametrize(
    "kind, name, value",
    [
        ("Integer", "torque_delay", 2),
        ("Integer", "force_estimate", -1),
        ("Integer", "torque_delay", -1),
        ("Integer", "noise_seed", -4),
        ("Real", "tau_sensor_noise", -0.1),
        ("Real", "friction_scale", float("nan")),
        ("Real", "tau_sensor_bias[3]", float("inf")),
        ("Real", "tool_com_error[2]", float("nan")),
    ],
)
def test_bad_chain_parameters_are_refused_by_name(fmus, open_slave, kind, name, value):
    s = open_slave(fmus[NAME])
    with pytest.raises(FMICallException):
        if kind == "Integer":
            s.fmu.setInteger([s.vr[name]], [value])
        else:
            s.fmu.setReal([s.vr[name]], [value])
    assert name.split("[")[0] in s.errors()
