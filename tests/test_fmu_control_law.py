"""PandaImpedance's hand-written C control law against the one symbolic law of
``models.panda_symbolic.impedance_torque`` (eqs. 6-8 with the nullspace term and the Coriolis
compensation), which the analysis linearises: two independent implementations of the same
equations (C loops with a quaternion error vs CasADi matrix expressions with the error from the
relative rotation matrix), compared at many random states of the real FMU.

The generated dynamics (M, C dq, g, J) both sides share are checked against Pinocchio in
tests/test_codegen_panda.py; here the law on top of them is the subject. The FMU runs with its
ideal chain (no torque delay, no friction, no rate limit in reach), so its output tau after a step
is τ_r(q, dq) + g(q) at the state it started the step in; the references jump every few steps
so the states have velocities, pose errors up to about 0.2 rad and 2 cm, and an active
nullspace term.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from analysis.loop import kd_critical
from models.panda_symbolic import impedance_torque, kd_eq8_sx, panda_expressions, pose_error
from robust_core.geometry.frames import R_from_quat, quat_from_R, quat_mul
from robust_core.robot.panda import Q_READY

H = 0.001
N_STEPS = 60
REL_TOL = 1e-9
"""Relative to the largest torque term of a sample (Nm): the two implementations round
differently (a Cholesky solve vs CasADi's QR, Shepperd's quaternion vs the trace formula)."""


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
    tau_ns, _ = impedance_torque(x.J_U, ca.SX.zeros(6), x.q, x.dq, ca.SX.zeros(6), ca.SX.zeros(6, 6), q_ns, k_ns,
                                 ca.SX.zeros(7))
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
            Kd = kd_critical(Kc, np.linalg.inv(J @ np.linalg.solve(M + np.diag(arm), J.T)),
                             fmu.getReal([s.vr["damping_ratio"]])[0])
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
    assert worst < REL_TOL, worst  # measured: 5e-15 (mode 0), 6e-15 (mode 1, kd_critical vs the C's Jacobi modes)


def test_the_comparison_sees_a_first_order_rotation_error(law):
    """The quaternion-exact rotation error of the law differs from the first-order vee((R_e -
    R_e^T)/2) by the factor 1/w = 1 + θ²/8 + ...: at 0.2 rad 0.5 %, far above REL_TOL, so the FMU
    test above would catch a law that used it (as analysis/loop.py did before issue 26)."""
    x = panda_expressions()
    p_ref, R_ref = ca.SX.sym("p_ref", 3), ca.SX.sym("R_ref", 3, 3)
    e = ca.Function("e", [x.q, p_ref, R_ref], [pose_error(x.p_B_U, x.R_B_U, p_ref, R_ref)])
    q = Q_READY
    T = np.asarray(ca.Function("fk", [x.q], [x.p_B_U, x.R_B_U])(q)[1])
    theta = 0.2
    Rz = np.array([[np.cos(theta), -np.sin(theta), 0], [np.sin(theta), np.cos(theta), 0], [0, 0, 1]])
    err = np.asarray(e(q, np.zeros(3), T @ Rz)).ravel()[3:]
    # 2 vec(quat) of a rotation θ about z_U: 2 sin(θ/2) (Shepperd's quaternion, an independent route)
    assert 2 * quat_from_R(Rz)[3] == pytest.approx(2 * np.sin(theta / 2), rel=1e-15)
    assert err == pytest.approx([0.0, 0.0, 2 * np.sin(theta / 2)], abs=1e-15)
    assert abs(np.sin(theta) - err[2]) / err[2] > 1e6 * REL_TOL  # vee(skew) would give sin θ instead
