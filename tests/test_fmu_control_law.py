"""PandaImpedance's control law is the generated C of ``models.panda_symbolic``'s
``impedance_law_function`` (issue 26: one symbolic law for the FMU and the analysis). Checked here:

- the FMU's controller at many random states of the real FMU against the shared law evaluated by
  CasADi from the shared expressions (what the analysis linearises): the C is handed the right
  state, references, gains, posture target and damping, for both damping modes (Kd of eq. 8 and
  Kd critical for Λ, which the C computes itself (critical_damping.h, the code
  ``analysis.loop.kd_critical`` runs too): compared with the closed form
  D = Λ^½ (2ζ (Λ^-½ Kc Λ^-½)^½) Λ^½ by scipy's sqrtm, written here);
- the law's rotation error against an independent implementation (robust_core.geometry.frames'
  quaternion error, numpy) at random rotations, and against the closed form 2 sin(θ/2) about an axis.

The law's physics is checked against closed forms in tests/test_fmu_panda.py (the step response
of Λ ẍ + Kd ẋ + Kc x = 0, critical damping, the static force F = Kz δ); the dynamics under it
against Pinocchio in tests/test_codegen_panda.py. The FMU runs with its ideal chain (no torque
delay, no friction, no rate limit in reach), so its output tau after a step is τ_r(q, dq) + g(q)
at the state it started the step in; the references jump every few steps so the states have
velocities, pose errors up to about 0.2 rad and 2 cm, and an active nullspace term.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
import scipy.linalg

from models.panda_symbolic import impedance_torque, kd_eq8_sx, panda_expressions, pose_error
from robust_core.geometry.frames import R_from_quat, quat_error_vec, quat_from_R, quat_mul
from robust_core.robot.panda import Q_READY

H = 0.001
N_STEPS = 60
REL_TOL = 1e-9
"""Relative to the largest torque of a sample (Nm): generated C against CasADi's virtual machine
(measured 4e-16 with Kd of eq. 8; with the critical Kd, which the C computes by warm-started
Jacobi sweeps and the test by scipy's sqrtm, see :func:`_kd_closed_form`)."""


def _kd_closed_form(Kc, Lam, zeta: float) -> np.ndarray:
    """D = Λ^½ (2ζ K_n^½) Λ^½, K_n = Λ^-½ Kc Λ^-½, with scipy's matrix square roots."""
    S = np.real(scipy.linalg.sqrtm(Lam))
    Si = np.linalg.inv(S)
    return S @ (2.0 * zeta * np.real(scipy.linalg.sqrtm(Si @ np.diag(Kc) @ Si))) @ S


@pytest.fixture(scope="module")
def law():
    """CasADi functions: the law (q, dq, p_ref, R_ref, Kc, Kd, q_ns, k_ns) -> (τ_r + g, its
    nullspace term, the pose error), Kd of eq. (8), and q -> (M, J_U) for Λ."""
    x = panda_expressions()
    p_ref, R_ref = ca.SX.sym("p_ref", 3), ca.SX.sym("R_ref", 3, 3)
    Kc, Kd = ca.SX.sym("Kc", 6), ca.SX.sym("Kd", 6, 6)
    q_ns, k_ns = ca.SX.sym("q_ns", 7), ca.SX.sym("k_ns")
    e = pose_error(x.p_B_U, x.R_B_U, p_ref, R_ref)
    tau_r, _ = impedance_torque(x.J_U, e, x.q, x.dq, Kc, Kd, q_ns, k_ns, x.Cdq)
    tau_ns, _ = impedance_torque(
        x.J_U, ca.SX.zeros(6), x.q, x.dq, ca.SX.zeros(6), ca.SX.zeros(6, 6), q_ns, k_ns, ca.SX.zeros(7)
    )
    kd8 = ca.Function("kd8", [Kc], [kd_eq8_sx(Kc)])
    f = ca.Function("law", [x.q, x.dq, p_ref, R_ref, Kc, Kd, q_ns, k_ns], [tau_r + x.g, tau_ns, e])
    mj = ca.Function("MJ", [x.q], [x.M, x.J_U])
    return f, kd8, mj


def _start(open_slave, fmus, Kc, k_ns, q0, damping_mode):
    s = open_slave(fmus["PandaImpedance"])
    f = s.fmu
    vr = lambda base, n: [s.vr[f"{base}[{i}]"] for i in range(1, n + 1)]
    f.setupExperiment(startTime=0.0)
    f.setReal(vr("Kc", 6), list(map(float, Kc)))
    f.setReal(vr("q0", 7), list(map(float, q0)))
    f.setReal([s.vr["nullspace_stiffness"], s.vr["friction_scale"], s.vr["tau_rate_max"]], [float(k_ns), 0.0, 1e6])
    f.setInteger([s.vr["torque_delay"], s.vr["damping_mode"]], [0, damping_mode])
    f.enterInitializationMode()
    f.exitInitializationMode()
    return s, vr


def _compare_run(open_slave, fmus, law, rng, damping_mode):
    f_law, kd8, mj = law
    Kc = np.concatenate([rng.uniform(200, 3000, 3), rng.uniform(5, 100, 3)])
    k_ns = rng.uniform(1.0, 20.0)
    q0 = Q_READY + rng.uniform(-0.4, 0.4, 7)
    s, vr = _start(open_slave, fmus, Kc, k_ns, q0, damping_mode)
    fmu = s.fmu
    arm = np.array(fmu.getReal(vr("joint_armature", 7)))
    tau_max = np.array(fmu.getReal(vr("tau_max", 7)))
    worst, n_used, ns_max, rot_max = 0.0, 0, 0.0, 0.0
    for k in range(N_STEPS):
        q, dq = np.array(fmu.getReal(vr("q", 7))), np.array(fmu.getReal(vr("dq", 7)))
        if k % 5 == 0:  # a new random reference near the probe's pose
            p, quat = np.array(fmu.getReal(vr("p", 3))), np.array(fmu.getReal(vr("quat", 4)))
            axis = rng.normal(size=3)
            angle = rng.uniform(0.0, 0.2)
            dquat = np.concatenate([[np.cos(angle / 2)], np.sin(angle / 2) * axis / np.linalg.norm(axis)])
            p_ref, q_ref = p + rng.uniform(-0.02, 0.02, 3), quat_mul(quat, dquat)
            fmu.setReal(vr("p_ref", 3) + vr("q_ref", 4), [*map(float, p_ref), *map(float, q_ref)])
        fmu.doStep(k * H, H)
        tau = np.array(fmu.getReal(vr("tau", 7)))
        if damping_mode == 0:
            Kd = np.asarray(kd8(Kc))
        else:
            M, J = (np.asarray(a) for a in mj(q))
            Lam = np.linalg.inv(J @ np.linalg.solve(M + np.diag(arm), J.T))
            Kd = _kd_closed_form(Kc, 0.5 * (Lam + Lam.T), fmu.getReal([s.vr["damping_ratio"]])[0])
        want, tau_ns, e = (np.asarray(a).ravel() for a in f_law(q, dq, p_ref, R_from_quat(q_ref), Kc, Kd, q0, k_ns))
        if np.any(np.abs(want) > 0.99 * tau_max):
            continue  # the FMU clamps to its torque limits there (tests/test_fmu_panda.py checks them)
        n_used += 1
        worst = max(worst, float(np.max(np.abs(tau - want)) / max(1.0, np.max(np.abs(want)))))
        ns_max, rot_max = max(ns_max, float(np.max(np.abs(tau_ns)))), max(rot_max, float(np.linalg.norm(e[3:])))
    return worst, n_used, ns_max, rot_max


@pytest.mark.parametrize("damping_mode", [0, 1])
def test_c_control_law_equals_the_symbolic_law(open_slave, fmus, law, damping_mode):
    rng = np.random.default_rng(26 + damping_mode)
    results = [_compare_run(open_slave, fmus, law, rng, damping_mode) for _ in range(4)]
    worst = max(r[0] for r in results)
    assert sum(r[1] for r in results) >= 0.6 * 4 * N_STEPS  # the comparison ran on most samples
    assert min(r[2] for r in results) > 0.05  # the nullspace term acted (Nm) ...
    assert max(r[3] for r in results) > 0.15  # ... and rotation errors where a first-order error would differ
    assert worst < REL_TOL, worst


def test_rotation_error_is_the_quaternion_error_of_the_frames_module():
    """pose_error's rotation part (from the relative rotation matrix) equals 2 vec(q^-1 ⊗ q_ref)
    of robust_core.geometry.frames (quaternion products in numpy, the sign to the short way
    round) at random rotations up to 3 rad apart; about one axis it is 2 sin(θ/2), not the
    first-order vee((R_e - R_e^T)/2) = sin θ the analysis had before issue 26 (0.5 % apart at
    0.2 rad, far above REL_TOL)."""
    p, R = ca.SX.sym("p", 3), ca.SX.sym("R", 3, 3)
    p_ref, R_ref = ca.SX.sym("p_ref", 3), ca.SX.sym("R_ref", 3, 3)
    e = ca.Function("e", [p, R, p_ref, R_ref], [pose_error(p, R, p_ref, R_ref)])
    rng = np.random.default_rng(5)
    for _ in range(200):
        qa = rng.normal(size=4)
        axis = rng.normal(size=3)
        angle = rng.uniform(0.0, 3.0)
        qb = quat_mul(
            qa / np.linalg.norm(qa),
            np.concatenate([[np.cos(angle / 2)], np.sin(angle / 2) * axis / np.linalg.norm(axis)]),
        )
        Ra, Rb = R_from_quat(qa), R_from_quat(qb)
        got = np.asarray(e(np.zeros(3), Ra, np.zeros(3), Rb)).ravel()[3:]
        want = 2.0 * quat_error_vec(quat_from_R(Rb), quat_from_R(Ra))
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)
    theta = 0.2
    Rz = np.array([[np.cos(theta), -np.sin(theta), 0], [np.sin(theta), np.cos(theta), 0], [0, 0, 1]])
    err = np.asarray(e(np.zeros(3), np.eye(3), np.zeros(3), Rz)).ravel()[3:]
    assert err == pytest.approx([0.0, 0.0, 2 * np.sin(theta / 2)], abs=1e-15)
    assert abs(np.sin(theta) - err[2]) / err[2] > 1e6 * REL_TOL
