"""The linearised loop and the damping analysis, checked against Pinocchio, hand formulas and
the task-space model (a second method)."""

import numpy as np
import pytest

from analysis.damping import axis_modes, cartesian_modes, decoupled_zeta, sampled_damper_stable, zeta_from_pair
from analysis.loop import build_loop, kd_critical, kd_eq8, symbolic_panda
from analysis.poses import analytic_first_pose, scan_pose
from robust_core.errors import UserError
from robust_core.params import KC_MOVING, KC_STATIC, SimParams
from robust_core.robot.panda import load_panda
from robust_core.scene import phantom


@pytest.fixture(scope="module")
def neck():
    return scan_pose("neck")


@pytest.fixture(scope="module")
def free_eq8(neck):
    return build_loop(neck.q_rad, Kc=KC_STATIC, contact=False)


def test_first_pose_conventions():
    T = analytic_first_pose("neck")
    R = T[:3, :3]
    assert np.allclose(R.T @ R, np.eye(3), atol=1e-12) and np.linalg.det(R) > 0
    lim = np.asarray(phantom.SCAN_REGIONS["neck"].limits_B_m)
    body = phantom.default_phantom()
    assert np.allclose(R[:, 2], -body.normal(lim[0, 0], lim[0, 1]), atol=1e-9)  # z_U into the body
    row = (lim[1] - lim[0]) / np.linalg.norm(lim[1] - lim[0])
    assert R[:, 1] @ row > 0.99  # y_U along the first row (the skin is nearly level there)
    assert T[2, 3] == pytest.approx(float(body.height(lim[0, 0], lim[0, 1])))


def test_scan_pose_is_reached_by_the_robot(neck):
    T = load_panda().fk(neck.q_rad, "probe")
    assert np.allclose(T[:3, 3], neck.T_B_U[:3, 3], atol=1e-5)
    assert np.allclose(T[:3, :3], neck.T_B_U[:3, :3], atol=1e-5)
    # planner or not, the probe axis is the inward skin normal within a few degrees
    lim = np.asarray(phantom.SCAN_REGIONS["neck"].limits_B_m)
    n = -phantom.default_phantom().normal(lim[0, 0], lim[0, 1])
    assert np.degrees(np.arccos(np.clip(n @ T[:3, 2], -1, 1))) < 8.0


def test_casadi_kinematics_match_pinocchio():
    sym = symbolic_panda()
    panda = load_panda()
    rng = np.random.default_rng(3)
    lo, hi = panda.model.lowerPositionLimit, panda.model.upperPositionLimit
    for _ in range(5):
        q = rng.uniform(lo, hi)
        assert np.allclose(np.asarray(sym.fk(q)), panda.fk(q, "probe"), atol=1e-12)
        assert np.allclose(np.asarray(sym.jac(q)), panda.jacobian_probe_local(q), atol=1e-12)


def test_joint_space_loop_equals_task_space_model_without_nullspace(neck):
    """With no nullspace term (and no joint friction) the joint-space CasADi linearisation has the
    eigenvalues of Λ s² + Kd s + Kc (Λ from Pinocchio), plus a double zero for the free nullspace."""
    params = SimParams().with_values({"impedance.nullspace_stiffness_Nm_per_rad": 0.0, "robot.friction_scale": 0.0})
    lm = build_loop(neck.q_rad, Kc=KC_STATIC, contact=False, params=params)
    Lam = load_panda(armature_kg_m2=params.impedance.joint_armature_kg_m2).cartesian_inertia_probe(neck.q_rad)
    K, D = np.diag(KC_STATIC), kd_eq8(KC_STATIC)
    A = np.block([[np.zeros((6, 6)), np.eye(6)], [-np.linalg.solve(Lam, K), -np.linalg.solve(Lam, D)]])
    task = np.sort_complex(np.linalg.eigvals(A))
    joint = np.linalg.eigvals(lm.Ap - lm.Bp @ lm.K)
    joint = np.sort_complex(joint[np.abs(joint) > 1e-4])
    assert np.allclose(joint, task, rtol=1e-6, atol=1e-6)


def test_zeta_eq8_is_one_over_sqrt_lambda_for_decoupled_axes():
    lam = np.array([2.5, 4.0, 0.64, 0.09, 0.25, 0.01])
    m = cartesian_modes(np.diag(lam), KC_STATIC, kd_eq8(KC_STATIC))
    assert np.allclose(m.zeta, 1 / np.sqrt(lam), rtol=1e-6)
    assert np.allclose(decoupled_zeta(KC_STATIC, kd_eq8(KC_STATIC), np.diag(lam)), 1 / np.sqrt(lam))


def test_one_dof_damping_ratio_formula():
    # s² m + d s + k: ζ = d / (2 √(k m)), ω_n = √(k/m)
    for m, d, k in ((3.0, 20.0, 200.0), (0.5, 40.0, 100.0)):
        s1, s2 = np.roots([m, d, k])
        z, wn = zeta_from_pair(s1, s2)
        assert z == pytest.approx(d / (2 * np.sqrt(k * m)), rel=1e-9)
        assert wn == pytest.approx(np.sqrt(k / m), rel=1e-9)
    lam = np.diag([3.0, 5.0, 2.0, 0.2, 0.4, 0.01])
    assert np.allclose(np.diag(kd_critical(KC_STATIC, lam)), 2 * np.sqrt(np.asarray(KC_STATIC) * np.diag(lam)))


@pytest.mark.parametrize("zeta", [1.0, 0.7, 1.6])
def test_kd_critical_is_the_closed_form_and_damps_every_mode_at_zeta(zeta):
    """kd_critical (the PandaImpedance FMU's C) against D = Λ^½ (2ζ (Λ^-½ Kc Λ^-½)^½) Λ^½ by
    scipy's sqrtm at random coupled Λ (kg, kg m² over four decades), and the modes it gives: in
    the modal coordinates of Kc Φ = Λ Φ Ω² (Φᵀ Λ Φ = I) the damping is diagonal, each mode a
    1-DOF ẍ + 2ζω ẋ + ω² x = 0, whose eigenvalues have ratio ζ."""
    import scipy.linalg

    rng = np.random.default_rng(7)
    Kc = np.asarray(KC_STATIC, float)
    for _ in range(5):
        Q, _ = np.linalg.qr(rng.normal(size=(6, 6)))
        Lam = Q @ np.diag(10.0 ** rng.uniform(-2.5, 1.5, 6)) @ Q.T
        D = kd_critical(Kc, Lam, zeta)
        S = np.real(scipy.linalg.sqrtm(Lam))
        Si = np.linalg.inv(S)
        closed = S @ (2.0 * zeta * np.real(scipy.linalg.sqrtm(Si @ np.diag(Kc) @ Si))) @ S
        assert np.max(np.abs(D - closed)) < 1e-9 * np.max(np.abs(closed))
        w2, Phi = scipy.linalg.eigh(np.diag(Kc), Lam)
        modal = Phi.T @ D @ Phi
        assert np.max(np.abs(modal - np.diag(np.diag(modal)))) < 1e-9 * np.max(np.abs(modal))
        for w2_i, d_i in zip(w2, np.diag(modal)):
            z, wn = zeta_from_pair(*np.roots([1.0, d_i, w2_i]))
            assert z == pytest.approx(zeta, rel=1e-9) and wn == pytest.approx(np.sqrt(w2_i), rel=1e-9)


def test_kd_critical_rejects_a_bad_inertia():
    with pytest.raises(UserError, match="6x6"):
        kd_critical(KC_STATIC, np.eye(3))
    with pytest.raises(UserError, match="not positive definite"):
        kd_critical(KC_STATIC, -np.eye(6))
    with pytest.raises(UserError, match="damping ratio"):
        kd_critical(KC_STATIC, np.eye(6), 0.0)


def test_critical_damping_is_critical_with_the_real_inertia(free_eq8):
    Lam = free_eq8.Lambda
    assert np.max(np.abs(Lam - np.diag(np.diag(Lam)))) > 0.5  # the real Λ is coupled
    m = cartesian_modes(Lam, KC_STATIC, kd_critical(KC_STATIC, Lam))
    assert np.allclose(m.zeta, 1.0, atol=1e-5)
    # eq. (8) at the same pose is far from it: at least one axis below 0.6 and one above 2
    m8 = cartesian_modes(Lam, KC_STATIC, kd_eq8(KC_STATIC))
    assert m8.zeta.min() < 0.6 and m8.zeta.max() > 2.0


@pytest.mark.parametrize("armature", [0.0, None])
def test_sampled_eq8_stability_matches_hand_criterion(neck, armature):
    """The k axis is damper-dominated under eq. (8) (Kd_k = 24.5 Nm s/rad): sampled with a one-cycle
    delay, v+ = v - a v-, a = Kd T/λ; roots of z² - z + a, stable iff a < 1, |z| = √a for a > 1/4.
    Bare URDF links (no rotor inertia): a ≈ 4.6, unstable; with the default rotor inertia, stable."""
    free = build_loop(neck.q_rad, Kc=KC_STATIC, contact=False, rotor_inertia_kg_m2=armature)
    lam_k = free.Lambda[5, 5]
    Kd_k = 2 * np.sqrt(KC_STATIC[5])
    a = Kd_k * free.dt / lam_k
    d = axis_modes(free, discrete=True)
    assert d.stable == sampled_damper_stable(Kd_k, lam_k, free.dt)
    if armature == 0.0:
        assert not d.stable and "k" in d.unstable_axes
        zmax = np.max(np.abs(np.exp(d.all_eigenvalues * free.dt)))
        assert zmax == pytest.approx(np.sqrt(a), rel=0.1)
        crit = build_loop(
            neck.q_rad,
            Kc=KC_STATIC,
            Kd=kd_critical(KC_STATIC, free.Lambda),
            contact=False,
            rotor_inertia_kg_m2=armature,
        )
        assert sampled_damper_stable(crit.Kd[5, 5], lam_k, crit.dt)
        assert axis_modes(crit, discrete=True).stable


def test_contact_equilibrium_force_is_series_springs(neck):
    """Newton's equilibrium of the 7-DoF loop on the tissue gives F = Kz k (δz - e)/(Kz + k)."""
    p = SimParams()
    k = p.contact.tissue_stiffness_N_per_m
    for Kc, dz, e in ((KC_STATIC, 0.04, 0.0), (KC_MOVING, 0.08, 0.004)):
        lm = build_loop(neck.q_rad, Kc=Kc, contact=True, delta_z_m=dz, e_reg_m=e)
        assert lm.F_eq_N == pytest.approx(Kc[2] * k * (dz - e) / (Kc[2] + k), rel=2e-3)


def test_bad_inputs(neck):
    with pytest.raises(UserError, match="negative"):
        build_loop(neck.q_rad, Kc=(3000, 3000, -200, 150, 10, 150), contact=False)
    with pytest.raises(UserError, match="tissue stiffness"):
        build_loop(neck.q_rad, Kc=KC_STATIC, contact=True, k_t=0.0)
    with pytest.raises(UserError, match="singular"):
        build_loop(np.zeros(7), Kc=KC_STATIC, contact=False)
    with pytest.raises(UserError, match="region"):
        scan_pose("elbow")
