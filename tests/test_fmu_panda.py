"""PandaImpedance through the built FMU (fmpy), against independent truth: Pinocchio's model of
the same Panda, the linearised impedance loop Λ ẍ + Kd ẋ + Kc x = 0 and statics."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
import scipy.linalg
from fmpy import simulate_fmu
from fmpy.fmi1 import FMICallException
from fmpy.validation import validate_fmu

from robust_core.geometry.frames import R_from_quat, quat_from_R, quat_mul
from robust_core.params import ImpedanceParams
from robust_core.robot.panda import Q_READY, load_panda

H = 0.001
NAME = "PandaImpedance"


def _vrs(s, base, n):
    return [s.vr[f"{base}[{i}]"] for i in range(1, n + 1)]


IDEAL_CHAIN = {"friction_scale": 0.0}
IDEAL_CHAIN_INT = {"torque_delay": 0, "force_estimate": 0}
"""The robot without its real chain (no friction, no delay, F_meas = the true wrench rounded): what
the closed forms below describe. ``chain=True`` keeps the FMU's defaults (tests/test_fmu_chain.py)."""


class Robot:
    """A started PandaImpedance instance with helpers to read/write its vectors."""

    def __init__(self, open_slave, fmus, params=None, int_params=None, chain=False):
        self.s = open_slave(fmus[NAME])
        f = self.s.fmu
        f.setupExperiment(startTime=0.0)
        if not chain:
            params = {**IDEAL_CHAIN, **(params or {})}
            int_params = {**IDEAL_CHAIN_INT, **(int_params or {})}
        for name, value in (params or {}).items():
            if np.ndim(value):
                f.setReal(_vrs(self.s, name, len(value)), list(map(float, value)))
            else:
                f.setReal([self.s.vr[name]], [float(value)])
        for name, value in (int_params or {}).items():
            if self.s.var[name].type == "Boolean":
                f.setBoolean([self.s.vr[name]], [bool(value)])
            else:
                f.setInteger([self.s.vr[name]], [int(value)])
        f.enterInitializationMode()
        f.exitInitializationMode()
        self.k = 0

    def get(self, base, n):
        return np.array(self.s.fmu.getReal(_vrs(self.s, base, n)))

    def set(self, base, values):
        self.s.fmu.setReal(_vrs(self.s, base, len(values)), [float(v) for v in values])

    def step(self, n=1):
        for _ in range(n):
            self.s.fmu.doStep(self.k * H, H)
            self.k += 1


@pytest.fixture(scope="module")
def panda():
    return load_panda()


def _lambda(panda, q, armature):
    """Cartesian inertia at the probe in U from Pinocchio's M(q) plus the rotor inertia."""
    M = panda.mass_matrix(q) + np.diag(armature)
    J = panda.jacobian_probe_local(q)
    return np.linalg.inv(J @ np.linalg.solve(M, J.T))


def _z_step_response(r, amp, n):
    """z_U displacement / amp over n steps after the reference steps by amp (m) along z_U."""
    p0, R0 = r.get("p", 3), R_from_quat(r.get("quat", 4))
    r.set("p_ref", p0 + amp * R0[:, 2])
    z = np.empty(n)
    for k in range(n):
        r.step()
        z[k] = R0[:, 2] @ (r.get("p", 3) - p0) / amp
    return z


def _linear_response(L, K, D, x0, n):
    """x(t_k), k = 1..n, of Λ ẍ + D ẋ + K x = 0 from x(0) = x0, ẋ(0) = 0 (exact ZOH-free matrix
    exponential of the continuous model)."""
    A = np.block([[np.zeros((6, 6)), np.eye(6)], [-np.linalg.solve(L, K), -np.linalg.solve(L, D)]])
    Ad = scipy.linalg.expm(A * H)
    x = np.concatenate([x0, np.zeros(6)])
    out = np.empty((n, 6))
    for k in range(n):
        x = Ad @ x
        out[k] = x[:6]
    return out


def test_validate_and_simulate_with_defaults(fmus):
    assert validate_fmu(str(fmus[NAME])) == []
    res = simulate_fmu(str(fmus[NAME]), stop_time=0.5)
    p = np.column_stack([res[f"p[{i}]"] for i in (1, 2, 3)])
    assert np.all(np.isfinite(p))
    assert np.max(np.abs(p - p[0])) < 1e-6  # the default reference is the start pose


def test_start_values_of_the_run_posture(fmus, open_slave, panda):
    """q0 starts at Q_READY and the reference inputs at the probe pose there (Pinocchio); the
    parameters of the one parameter set are checked for every FMU in test_fmu_common."""
    s = open_slave(fmus[NAME])
    start = {v.name: v.start for v in s.md.modelVariables}
    assert [float(start[f"q0[{i}]"]) for i in range(1, 8)] == list(Q_READY)
    T = panda.fk(Q_READY)
    assert np.allclose([float(start[f"p_ref[{i}]"]) for i in (1, 2, 3)], T[:3, 3], atol=1e-12)
    q_ref = np.array([float(start[f"q_ref[{i}]"]) for i in (1, 2, 3, 4)])
    assert np.allclose(R_from_quat(q_ref), T[:3, :3], atol=1e-12)


def test_outputs_match_pinocchio_kinematics(fmus, open_slave, panda):
    """After some motion, pose, twist, flange pose and gravity torque against Pinocchio."""
    r = Robot(open_slave, fmus)
    p0 = r.get("p", 3)
    r.set("p_ref", p0 + np.array([0.02, -0.01, 0.015]))
    r.step(150)
    q, dq = r.get("q", 7), r.get("dq", 7)
    assert np.linalg.norm(dq) > 1e-3  # moving
    T = panda.fk(q)
    assert np.allclose(r.get("p", 3), T[:3, 3], atol=1e-12)
    assert np.allclose(R_from_quat(r.get("quat", 4)), T[:3, :3], atol=1e-12)
    Jw = panda.jacobian_probe_world(q) @ dq
    assert np.allclose(r.get("v", 3), Jw[:3], atol=1e-12)
    assert np.allclose(r.get("w", 3), Jw[3:], atol=1e-12)
    assert np.allclose(r.get("T_B_F", 16).reshape(4, 4), panda.fk(q, "flange"), atol=1e-12)


def test_holds_its_pose_under_gravity(fmus, open_slave, panda):
    """No contact, reference = start pose: the probe drifts < 0.1 mm over 5 s, and the torque
    the robot applies at rest is Pinocchio's gravity torque (the robot compensates gravity)."""
    q0 = np.array([0.3, -0.2, -0.25, -2.1, 0.1, 1.9, 0.5])  # not the default pose
    T = panda.fk(q0)
    r = Robot(open_slave, fmus, params={"q0": q0})
    r.set("p_ref", T[:3, 3])
    r.set("q_ref", quat_from_R(T[:3, :3]))
    g = pin.computeGeneralizedGravity(panda.model, panda.data, q0)
    assert np.allclose(r.get("tau", 7), g, atol=1e-9)
    worst = 0.0
    for _ in range(50):
        r.step(100)
        worst = max(worst, float(np.linalg.norm(r.get("p", 3) - T[:3, 3])))
    assert worst < 1e-4, f"drift {worst * 1e3:.4f} mm"
    assert np.allclose(r.get("tau", 7), g, atol=1e-3)


def test_step_along_zU_matches_the_linear_model(fmus, open_slave, panda):
    """A 5 mm step of the reference along z_U (eq. 8 damping): the FMU's z response equals the
    linearised 6-DoF model Λ ẍ + Kd ẋ + Kc x = 0 (Λ from Pinocchio, M + armature) within 1 % of
    the step, and the 1-DoF model m_z = Λ_zz (overshoot 25.7 %, peak at 0.61 s) within 3.5 %
    overshoot points and 2 % peak time: the soft Kj = 10 rotation couples in a little."""
    imp = ImpedanceParams()
    amp = 0.005
    r = Robot(open_slave, fmus)
    n = 2500
    z = _z_step_response(r, amp, n)
    L = _lambda(panda, Q_READY, imp.joint_armature_kg_m2)
    K = np.diag(imp.Kc)
    D = np.diag(imp.Kd_eq8)
    lin = 1.0 + _linear_response(L, K, D, np.array([0, 0, -1.0, 0, 0, 0]), n)[:, 2]
    assert np.max(np.abs(z - lin)) < 0.01
    m, k, d = L[2, 2], imp.Kc[2], imp.Kd_eq8[2]
    zeta = d / (2 * np.sqrt(k * m))
    overshoot_1dof = np.exp(-np.pi * zeta / np.sqrt(1 - zeta**2))
    t_peak_1dof = np.pi / (np.sqrt(k / m) * np.sqrt(1 - zeta**2))
    assert abs((z.max() - 1.0) - overshoot_1dof) < 0.035
    assert abs((np.argmax(z) + 1) * H - t_peak_1dof) < 0.02 * t_peak_1dof
    assert abs(z[-1] - 1.0) < 0.01


def test_critical_damping_for_lambda(fmus, open_slave, panda):
    """damping_mode 1, armature 0 (Λ exactly robust_core.robot.panda.cartesian_inertia_probe): the step
    follows Λ ẍ + D ẋ + K x = 0 with D = Λ^½ 2 (Λ^-½ K Λ^-½)^½ Λ^½ computed here by scipy's
    sqrtm (an independent implementation), within 1 % of the step; no overshoot."""
    imp = ImpedanceParams()
    amp = 0.005
    r = Robot(open_slave, fmus, params={"joint_armature": np.zeros(7)}, int_params={"damping_mode": 1})
    n = 2000
    z = _z_step_response(r, amp, n)
    L = panda.cartesian_inertia_probe(Q_READY)
    S = np.real(scipy.linalg.sqrtm(L))
    Si = np.linalg.inv(S)
    K = np.diag(imp.Kc)
    D = S @ (2.0 * np.real(scipy.linalg.sqrtm(Si @ K @ Si))) @ S
    lin = 1.0 + _linear_response(L, K, D, np.array([0, 0, -1.0, 0, 0, 0]), n)[:, 2]
    assert np.max(np.abs(z - lin)) < 0.01
    assert z.max() < 1.0 + 1e-3


def test_eq8_without_rotor_inertia_is_unstable_at_1kHz(fmus, open_slave, panda):
    """Why joint_armature exists: with the URDF's bare link-7 inertia about z_U (Λ_kk ≈ 5e-3
    kg m²), Kd = 2 sqrt(150) of eq. (8) gives Kd h / Λ_kk ≈ 4.5 > 2: the sampled damping
    amplifies. A 1-degree rotation step about z_U runs away to bang-bang torque at the 12 Nm
    limit (the torque-rate limit, here lifted, would only turn this into a 1 kHz chatter);
    with the default 0.1 kg m² rotor inertia the same step settles."""
    assert panda.cartesian_inertia_probe(Q_READY)[5, 5] < 0.01
    half = np.radians(1.0) / 2
    results = {}
    for armature in (0.0, 0.1):
        r = Robot(open_slave, fmus, params={"joint_armature": np.full(7, armature), "tau_rate_max": 1e6})
        quat0 = r.get("quat", 4)
        r.set("q_ref", quat_mul(quat0, [np.cos(half), 0.0, 0.0, np.sin(half)]))  # about z_U
        tau7 = []
        for _ in range(1500):
            r.step()
            tau7.append(r.get("tau", 7)[6])
        results[armature] = (np.abs(np.array(tau7[-100:])).max(), abs(r.get("dq", 7)[6]))
    assert results[0.0][0] >= 12.0 - 1e-9  # still banging on the limit after 1.5 s
    assert results[0.1][0] < 0.5 and results[0.1][1] < 1e-3  # settled


def test_external_force_along_zU_gives_F_over_Kz(fmus, open_slave):
    """Statics: a pure force F along -z_U on the probe displaces it by F/Kz along -z_U (the
    nullspace term cannot hold task forces), and the robot reports +F along z_U (the force the
    probe exerts), quantised to force_resolution."""
    F = 5.0
    Kz = ImpedanceParams().Kc[2]
    r = Robot(open_slave, fmus)
    p0, R0 = r.get("p", 3), R_from_quat(r.get("quat", 4))
    r.set("F_ext", np.concatenate([-F * R0[:, 2], np.zeros(3)]))
    r.step(8000)
    d = r.get("p", 3) - p0
    assert abs(R0[:, 2] @ d + F / Kz) < 1e-3 * F / Kz
    assert np.linalg.norm(d - (R0[:, 2] @ d) * R0[:, 2]) < 1e-5
    F_meas = r.get("F_meas", 6)
    assert np.allclose(F_meas, [0, 0, F, 0, 0, 0], atol=1e-9)
    r.set("F_ext", np.concatenate([-0.123 * R0[:, 2], np.zeros(3)]))
    r.step()
    assert abs(r.get("F_meas", 6)[2] - 0.10) < 1e-12  # 0.123 N -> nearest 0.05 N quantum


def test_q_ref_is_normalised_for_the_controller_but_reads_back_as_set(fmus, open_slave):
    """A master's quaternion off the unit sphere (here twice its length) rotates the reference
    exactly as the unit one does, and the FMU does not rewrite its input."""
    half = np.radians(5.0) / 2
    runs = []
    for scale in (1.0, 2.0):
        r = Robot(open_slave, fmus)
        q_ref = scale * np.asarray(quat_mul(r.get("quat", 4), [np.cos(half), np.sin(half), 0.0, 0.0]))
        r.set("q_ref", q_ref)
        r.step(200)
        assert np.array_equal(r.get("q_ref", 4), q_ref)
        runs.append(r.get("q", 7))
    assert np.linalg.norm(runs[0] - r.s.fmu.getReal(_vrs(r.s, "q0", 7))) > 1e-3  # it did turn
    assert np.allclose(runs[1], runs[0], atol=1e-12)


def test_torque_and_torque_rate_limits(fmus, open_slave, panda):
    """A far reference (0.3 m, 30 deg away): every applied torque within its limit, the
    commanded τ_r = tau - g(q) changes by at most 1000 Nm/s * 1 ms per step, and both
    limits are actually reached (the test cannot pass vacuously)."""
    imp = ImpedanceParams()
    r = Robot(open_slave, fmus, params={"Kc": [3000, 3000, 3000, 300, 300, 300]})
    p0 = r.get("p", 3)
    r.set("p_ref", p0 + np.array([0.2, 0.2, -0.1]))
    r.set("q_ref", quat_from_R(R_from_quat(r.get("quat", 4)) @ pin.rpy.rpyToMatrix(0.5, 0.0, 0.3)))
    tau_max = np.array(imp.torque_limit_Nm)
    q_prev = r.get("q", 7)
    tau_r_prev = np.zeros(7)
    max_rate = 0.0
    saturated = np.zeros(7, bool)
    for _ in range(600):
        r.step()
        tau = r.get("tau", 7)
        assert np.all(np.abs(tau) <= tau_max + 1e-12)
        saturated |= np.abs(tau) >= tau_max - 1e-9
        tau_r = tau - pin.computeGeneralizedGravity(panda.model, panda.data, q_prev)
        max_rate = max(max_rate, float(np.max(np.abs(tau_r - tau_r_prev))))
        tau_r_prev = tau_r
        q_prev = r.get("q", 7)
    assert max_rate <= imp.torque_rate_limit_Nm_per_s * H + 1e-9
    assert max_rate > 0.999 * imp.torque_rate_limit_Nm_per_s * H
    assert saturated.any()


@pytest.mark.parametrize(
    "name, value",
    [
        ("Kc[3]", -1.0),
        ("Kc[5]", float("nan")),
        ("damping_ratio", 0.0),
        ("tau_max[2]", -5.0),
        ("joint_armature[7]", -0.1),
        ("tau_rate_max", float("inf")),
        ("plant_step", 0.0),
        ("plant_step", -1e-4),
    ],
)
def test_bad_parameters_are_refused_by_name(fmus, open_slave, name, value):
    s = open_slave(fmus[NAME])
    with pytest.raises(FMICallException):
        s.fmu.setReal([s.vr[name]], [value])
    assert name in s.errors()


def test_bad_damping_mode_and_inputs(fmus, open_slave):
    s = open_slave(fmus[NAME])
    with pytest.raises(FMICallException):
        s.fmu.setInteger([s.vr["damping_mode"]], [2])
    assert "damping_mode" in s.errors()
    s.fmu.setupExperiment(startTime=0.0)
    s.fmu.enterInitializationMode()
    s.fmu.exitInitializationMode()
    with pytest.raises(FMICallException):
        s.fmu.setReal([s.vr["F_ext[2]"]], [float("nan")])
    assert "F_ext[2]" in s.errors()
    s.fmu.setReal(_vrs(s, "q_ref", 4), [0.0, 0.0, 0.0, 0.0])
    with pytest.raises(FMICallException):
        s.fmu.doStep(0.0, H)
    assert "q_ref" in s.errors()


@pytest.mark.parametrize(
    "h, needle",
    [
        (0.0, "communicationStepSize"),
        (-1e-3, "communicationStepSize"),
        (0.0015, "control_period"),
        (0.0003, "h = 0.0003"),
        (0.0003, "control_period = 0.001"),
    ],
)
def test_bad_communication_steps(fmus, open_slave, h, needle):
    s = open_slave(fmus[NAME])
    s.fmu.setupExperiment(startTime=0.0)
    s.fmu.enterInitializationMode()
    s.fmu.exitInitializationMode()
    with pytest.raises(FMICallException):
        s.fmu.doStep(0.0, h)
    assert needle in s.errors()


@pytest.mark.parametrize("params", [{"plant_step": 0.002}, {"control_period": 0.0005}])
def test_plant_step_longer_than_the_control_period_is_refused(fmus, open_slave, params):
    """The plant substeps must fit between controller updates: plant_step <= control_period,
    checked when both are known (exitInitializationMode)."""
    s = open_slave(fmus[NAME])
    for name, value in params.items():
        s.fmu.setReal([s.vr[name]], [value])
    s.fmu.setupExperiment(startTime=0.0)
    s.fmu.enterInitializationMode()
    with pytest.raises(FMICallException):
        s.fmu.exitInitializationMode()
    assert "plant_step" in s.errors() and "control_period" in s.errors()


def _run_free(open_slave, fmus, h, t_end, params, name):
    """No contact, a prescribed constant F_ext and a 1 cm reference offset, stepped at h to
    t_end: (q, dq) and tau after every step."""
    s = open_slave(fmus[NAME], instance_name=name)
    for k, v in params.items():
        s.fmu.setReal([s.vr[k]], [v])
    s.fmu.setupExperiment(startTime=0.0)
    s.fmu.enterInitializationMode()
    s.fmu.exitInitializationMode()
    p = np.array(s.fmu.getReal(_vrs(s, "p", 3)))
    s.fmu.setReal(_vrs(s, "p_ref", 3), list(p + np.array([0.01, -0.005, 0.008])))
    s.fmu.setReal(_vrs(s, "F_ext", 6), [1.5, -2.0, 3.0, 0.1, -0.05, 0.2])
    n = int(round(t_end / h))
    state = np.empty((n, 14))
    tau = np.empty((n, 7))
    xv, tv = _vrs(s, "q", 7) + _vrs(s, "dq", 7), _vrs(s, "tau", 7)
    for k in range(n):
        s.fmu.doStep(k * h, h)
        state[k] = s.fmu.getReal(xv)
        tau[k] = s.fmu.getReal(tv)
    return state, tau


def test_controller_rate_does_not_depend_on_the_communication_step(fmus, open_slave):
    """With the same plant_step (0.25 ms), h = 0.25 ms and h = 1 ms give the same trajectory to
    round-off: the controller updates at 1 kHz and holds its torque either way, and the plant
    takes the same substeps. At h = 0.25 ms the applied torque changes only at every fourth
    step (zero-order hold). Not vacuous: a 4 kHz controller (control_period = 0.25 ms) or
    1 ms plant steps give visibly different trajectories."""
    T = 0.3
    fine, tau_fine = _run_free(open_slave, fmus, 0.00025, T, {"plant_step": 0.00025}, "h025")
    coarse, _ = _run_free(open_slave, fmus, 0.001, T, {"plant_step": 0.00025}, "h1")
    assert np.max(np.abs(fine[3::4] - coarse)) < 1e-12
    dtau = np.abs(np.diff(tau_fine, axis=0)).max(axis=1)  # dtau[j]: the change made by step j + 1
    updates = np.arange(1, len(tau_fine)) % 4 == 0  # steps that start at a multiple of 1 ms
    assert np.all(dtau[~updates] == 0.0)
    assert np.all(dtau[updates] > 0.0)
    fast, _ = _run_free(open_slave, fmus, 0.00025, T, {"plant_step": 0.00025, "control_period": 0.00025}, "c025")
    plain, _ = _run_free(open_slave, fmus, 0.001, T, {}, "p1")
    assert np.max(np.abs(fast[3::4] - coarse)) > 1e-7
    assert np.max(np.abs(plain - coarse)) > 1e-7


def test_plant_substeps_converge_at_first_order(fmus, open_slave):
    """Semi-implicit Euler is first-order: with the controller sampled at 1 kHz and held, the
    state error at plant_step s is C s + O(s^2). Measured against a run at s_ref = 1/64 ms, the
    error is C (s - s_ref), so successive halvings (1, 1/2, 1/4, 1/8 ms) give error ratios
    (s - s_ref)/(s/2 - s_ref) = 63/31, 31/15, 15/7 (within 3 %)."""
    T, s_ref = 0.3, 0.001 / 64
    ref, _ = _run_free(open_slave, fmus, 0.001, T, {"plant_step": s_ref}, "ref")
    steps = np.array([0.001, 0.0005, 0.00025, 0.000125])
    errs = []
    for k, ps in enumerate(steps):
        x, _ = _run_free(open_slave, fmus, 0.001, T, {"plant_step": ps}, f"ps{k}")
        errs.append(np.max(np.abs(x[:, :7] - ref[:, :7])))
    ratios = np.array(errs[:-1]) / np.array(errs[1:])
    expect = (steps[:-1] - s_ref) / (steps[1:] - s_ref)
    assert np.allclose(ratios, expect, rtol=0.03), (errs, ratios, expect)


def test_multiple_of_the_control_period_equals_single_ticks(fmus, open_slave):
    """h = 5 ms runs five 1 ms controller ticks with the inputs held: same state as five 1 ms steps."""
    a = open_slave(fmus[NAME], instance_name="a")
    b = open_slave(fmus[NAME], instance_name="b")
    for s in (a, b):
        s.fmu.setupExperiment(startTime=0.0)
        s.fmu.enterInitializationMode()
        s.fmu.exitInitializationMode()
        p = np.array(s.fmu.getReal(_vrs(s, "p", 3)))
        s.fmu.setReal(_vrs(s, "p_ref", 3), list(p + 0.01))
    for k in range(10):
        a.fmu.doStep(k * 0.005, 0.005)
    for k in range(50):
        b.fmu.doStep(k * H, H)
    assert np.allclose(a.fmu.getReal(_vrs(a, "q", 7)), b.fmu.getReal(_vrs(b, "q", 7)), atol=1e-14)


def test_pressing_on_a_flat_phantom_gives_the_series_spring_force(fmus, open_slave, tmp_path):
    """PandaImpedance + PhantomContact (Kelvin-Voigt, k = 635 N/m) on a flat skin, the
    reference δz = 40 mm below it: the steady normal force is the series law
    F = Kz k (δz) / (Kz + k) (eq. 9 with the tissue's compliance), the robot reports it as
    +F_z in U (quantised), and the wrench directions agree between the two FMUs."""
    from robust_core.scene.phantom import HeightField, write_surface_file

    skin = 0.41
    surf = write_surface_file(tmp_path / "flat.hf", HeightField(0.0, -0.3, 0.01, 0.01, np.full((61, 81), skin)))
    r = Robot(open_slave, fmus)
    c = open_slave(fmus["PhantomContact"], instance_name="contact")
    c.fmu.setString([c.vr["surface_file"]], [str(surf)])
    c.fmu.setupExperiment(startTime=0.0)
    c.fmu.enterInitializationMode()
    c.fmu.exitInitializationMode()
    k_t = c.fmu.getReal([c.vr["k"]])[0]
    Kz = ImpedanceParams().Kc[2]
    delta_z = 0.04
    p0 = r.get("p", 3)
    assert np.allclose(R_from_quat(r.get("quat", 4))[:, 2], [0, 0, -1], atol=1e-9)  # z_U down
    r.set("p_ref", [p0[0], p0[1], skin - delta_z])
    pose_vr = _vrs(r.s, "p", 3) + _vrs(r.s, "quat", 4) + _vrs(r.s, "v", 3) + _vrs(r.s, "w", 3)
    c_in = _vrs(c, "p", 3) + _vrs(c, "quat", 4) + _vrs(c, "v", 3) + _vrs(c, "w", 3)
    for k in range(8000):
        c.fmu.setReal(c_in, r.s.fmu.getReal(pose_vr))
        c.fmu.doStep(k * H, H)
        r.set("F_ext", c.fmu.getReal(_vrs(c, "F", 6)))
        r.step()
    expect = Kz * k_t * delta_z / (Kz + k_t)
    F_B = np.array(c.fmu.getReal(_vrs(c, "F", 6)))
    assert abs(F_B[2] - expect) < 2e-3 * expect  # the skin pushes the probe up (+z_B)
    assert abs(r.get("F_meas", 6)[2] - expect) <= 0.025 + 1e-12  # within half a 0.05 N quantum
    assert abs((skin - r.get("p", 3)[2]) - expect / k_t) < 1e-5  # penetration = F / k
