"""Linear models of the impedance loop of eq. (6) at a scan pose, from a CasADi model of the Panda.

What is symbolic and why. The Panda's kinematics, dynamics and impedance law are those of
``models.panda_symbolic``, the one CasADi model whose generated C the FMUs compile in, control
law included (PandaImpedance's controller is the generated ``panda_impedance``): the analysis
cannot drift from the FMU. The control law (eq. 6 with eqs. 7-8 and a nullspace posture term),
the tissue contact along the surface normal and the pose error are symbolic in q and q̇;
``casadi.jacobian`` linearises them. The joint-space inertia M (the shared CRBA plus the
rotor inertia) enters at the linearisation point: in M(q) q̈ its derivative multiplies q̈,
which is zero at an equilibrium, so a constant M is exact to first order; gravity and Coriolis
terms are cancelled by τ_c of eq. (6) (Coriolis is quadratic in q̇ anyway). What the symbolic
route adds over "Λ with springs" is the geometric stiffness of the preload: in contact the pose
error is not zero, and dJᵀ/dq · Kc e couples rotations into the translational axes.

The plant is M0 δq̈ = τ + τ_contact(q, q̇, s) - D_f δq̇; the controller τ = τ_ctrl(q, q̇) is sampled
at 1 kHz, held (ZOH) and applied one cycle late (``robot.torque_delay_ticks`` = 1, as the
PandaImpedance FMU) or at once (0); optionally the robot's torque passes a first-order low-pass.
D_f = diag(dτ_f/dq̇ at rest) is the joint friction of Gaz et al. 2019 (``robot.friction_scale``)
linearised at q̇ = 0 (the FMU's friction is the full nonlinear model; it saturates above
|q̇| ≈ 1/φ2 ≈ 0.1 rad/s, so the linear damping overstates it for fast motion). ``s`` is the surface's displacement along its outward normal (the moving body).
Units: SI; state x = [δq (rad), δq̇ (rad/s)] (+ 7 filtered torques with the low-pass).
"""

from __future__ import annotations

import ctypes
import functools
from dataclasses import dataclass, field

import casadi as ca
import control
import numpy as np

from models.build import SRC_DIR
from models.panda_symbolic import impedance_torque, panda_expressions, pose_error
from robust_core.errors import UserError
from robust_core.native import CFLAGS, load_library
from robust_core.params import SimParams, ToolParams, gaz_friction_slope_Nm_s_per_rad
from robust_core.robot.panda import load_panda

__all__ = [
    "LoopModel",
    "build_loop",
    "kd_eq8",
    "kd_critical",
    "continuous_closed_loop",
    "discrete_closed_loop",
    "loop_broken_at_force",
    "surface_to_force",
    "surface_force_gain",
    "symbolic_panda",
    "check_gains",
]

AXES = ("x", "y", "z", "i", "j", "k")


# -- gains ---------------------------------------------------------------------------------------


def check_gains(Kc, name: str = "Kc") -> np.ndarray:
    Kc = np.asarray(Kc, dtype=float)
    if Kc.shape != (6,):
        raise UserError(f"{name} must have 6 values (x y z i j k), got shape {Kc.shape}")
    if not np.all(np.isfinite(Kc)):
        raise UserError(f"{name} must be finite, got {Kc.tolist()}")
    if np.any(Kc < 0):
        raise UserError(f"{name} must be >= 0 (a negative stiffness), got {Kc.tolist()}")
    return Kc


def kd_eq8(Kc) -> np.ndarray:
    """Kd = 2 Kc^(1/2) of eq. (8), as a 6x6 diagonal (N s/m, Nm s/rad)."""
    return np.diag(2.0 * np.sqrt(check_gains(Kc)))


DAMPING_SOURCE = SRC_DIR / "PandaImpedance" / "critical_damping.h"
"""The one implementation of the critical Kd: PandaImpedance's model.c includes it, and
:func:`kd_critical` runs the same file compiled as a library."""


@functools.cache
def _critical_damping_c():
    """``robust_critical_damping`` of critical_damping.h, compiled once (robust_core.native)."""
    common = SRC_DIR / "common"
    flags = (*CFLAGS, "-x", "c", "-DCRITICAL_DAMPING_LIBRARY", f"-I{common}")
    lib = load_library(DAMPING_SOURCE, flags, depends=(common / "panda_math.h",))
    if lib is None:
        raise UserError(
            f"the critical damping needs a C compiler (cc or gcc on PATH) to compile {DAMPING_SOURCE} "
            "(the PandaImpedance FMU's own code; the FMUs are built with one too)"
        )
    f = lib.robust_critical_damping
    f.restype = ctypes.c_int
    dbl = ctypes.POINTER(ctypes.c_double)
    f.argtypes = [dbl, dbl, ctypes.c_double, dbl]
    return f


def kd_critical(Kc, Lambda: np.ndarray, zeta: float = 1.0) -> np.ndarray:
    """Damping (6x6; N s/m, Nm s/rad) that gives every mode of Λ ẍ + D ẋ + Kc x = 0 the ratio ζ:
    D = Λ^½ (2 ζ K_n^½) Λ^½ with K_n = Λ^-½ Kc Λ^-½, for the Cartesian inertia Λ (6x6; kg,
    kg m²) and the stiffness diag(Kc) (N/m, Nm/rad). Evaluated by the PandaImpedance FMU's own
    C (critical_damping.h, its damping_mode 1), so the analysis damps as the FMU does. For a
    diagonal Λ this is 2 ζ √(Kc_i Λ_ii) per axis.
    """
    Kc = check_gains(Kc)
    if not (np.isfinite(zeta) and zeta > 0):
        raise UserError(f"damping ratio must be > 0, got {zeta!r}")
    Lambda = np.asarray(Lambda, dtype=float)
    if Lambda.shape != (6, 6) or not np.all(np.isfinite(Lambda)):
        raise UserError(f"Cartesian inertia Λ must be a finite 6x6 matrix, got shape {Lambda.shape}")
    try:
        inv = np.asfortranarray(np.linalg.inv(0.5 * (Lambda + Lambda.T)))
    except np.linalg.LinAlgError:
        raise UserError("Cartesian inertia Λ is singular") from None
    D = np.zeros((6, 6), order="F")
    dbl = ctypes.POINTER(ctypes.c_double)
    ok = _critical_damping_c()(
        inv.ctypes.data_as(dbl), np.ascontiguousarray(Kc).ctypes.data_as(dbl), float(zeta), D.ctypes.data_as(dbl)
    )
    if not ok:
        raise UserError("Cartesian inertia Λ is not positive definite")
    return np.ascontiguousarray(D)


# -- symbolic Panda ------------------------------------------------------------------------------


@dataclass(frozen=True)
class SymbolicPanda:
    """CasADi functions of the probe kinematics and of the loop's torques (see module doc)."""

    fk: ca.Function
    """q -> T_B_U (4x4)."""
    jac: ca.Function
    """q -> J (6x7), twist [v; ω] in U (Pinocchio's LOCAL)."""
    tau_ctrl: ca.Function
    """(q, dq, p_ref, R_ref, Kc, Kd, q_ns, k_ns) -> τ (7): eq. (6) + nullspace term."""
    tau_contact: ca.Function
    """(q, dq, p_s, n, k, c, s, sdot) -> τ (7) of the tissue's push along -n."""
    contact_force: ca.Function
    """(q, dq, p_s, n, k, c, s, sdot) -> normal force (N, + pushing)."""
    d_ctrl: ca.Function
    """Jacobians of tau_ctrl w.r.t. q and dq (same inputs)."""
    d_force: ca.Function
    """Jacobians w.r.t. q and dq of the wrench command Kc e - Kd J q̇ (6, in U); inputs (q, dq, p_ref, R_ref, Kc, Kd)."""
    d_contact: ca.Function
    """Jacobians of tau_contact w.r.t. q, dq, s, sdot (same inputs)."""
    d_cforce: ca.Function
    mass: ca.Function
    """q -> M (7x7, kg m^2) without the rotor inertia (the FMU's generated CRBA)."""


def _contact_torque(x, J, q, dq):
    """The tissue's push along the inward normal n (the analysis's model of PhantomContact's
    Kelvin-Voigt contact, linear in the penetration): inputs, τ (7) and the normal force (N)."""
    p_s, n = ca.SX.sym("p_s", 3), ca.SX.sym("n", 3)
    k, c, s, sdot = ca.SX.sym("k"), ca.SX.sym("c"), ca.SX.sym("s"), ca.SX.sym("sdot")
    v_B = x.R_B_U @ (J[:3, :] @ dq)
    # n is the inward normal (z_U on the skin); the surface moved out by s deepens the penetration
    pen = ca.dot(n, x.p_B_U - p_s) + s
    Fn = k * pen + c * (ca.dot(n, v_B) + sdot)
    tau_c = J.T @ ca.vertcat(x.R_B_U.T @ (-Fn * n), ca.SX.zeros(3))
    return [q, dq, p_s, n, k, c, s, sdot], tau_c, Fn


@functools.lru_cache(maxsize=4)
def symbolic_panda(tool: ToolParams = ToolParams()) -> SymbolicPanda:
    """The loop's torques on the one symbolic Panda of ``models.panda_symbolic`` (the
    expressions the FMUs' generated C comes from) and its impedance law (PandaImpedance's
    controller); the Coriolis compensation is left out (it cancels the plant's C q̇ exactly)."""
    x = panda_expressions(tool)
    q, dq, J = x.q, x.dq, x.J_U
    T = ca.vertcat(ca.horzcat(x.R_B_U, x.p_B_U), ca.DM([[0, 0, 0, 1]]))
    p_ref = ca.SX.sym("p_ref", 3)
    R_ref = ca.reshape(ca.SX.sym("R_ref", 9), 3, 3)
    Kc, Kd = ca.SX.sym("Kc", 6), ca.reshape(ca.SX.sym("Kd", 36), 6, 6)
    q_ns, k_ns = ca.SX.sym("q_ns", 7), ca.SX.sym("k_ns")
    e = pose_error(x.p_B_U, x.R_B_U, p_ref, R_ref)
    tau, f = impedance_torque(J, e, q, dq, Kc, Kd, q_ns, k_ns, ca.SX.zeros(7))
    cont_in, tau_c, Fn = _contact_torque(x, J, q, dq)
    s, sdot = cont_in[6], cont_in[7]
    ctrl_in = [q, dq, p_ref, ca.reshape(R_ref, 9, 1), Kc, ca.reshape(Kd, 36, 1), q_ns, k_ns]
    force_in = ctrl_in[:6]
    return SymbolicPanda(
        fk=ca.Function("fk", [q], [T]),
        mass=ca.Function("M", [q], [x.M]),
        jac=ca.Function("jacobian_probe", [q], [J]),
        tau_ctrl=ca.Function("tau_ctrl", ctrl_in, [tau]),
        tau_contact=ca.Function("tau_contact", cont_in, [tau_c]),
        contact_force=ca.Function("contact_force", cont_in, [Fn]),
        d_ctrl=ca.Function("d_ctrl", ctrl_in, [ca.jacobian(tau, q), ca.jacobian(tau, dq)]),
        d_force=ca.Function("d_force", force_in, [ca.jacobian(f, q), ca.jacobian(f, dq)]),
        d_contact=ca.Function("d_contact", cont_in, [ca.jacobian(tau_c, v) for v in (q, dq, s, sdot)]),
        d_cforce=ca.Function("d_cforce", cont_in, [ca.jacobian(Fn, v) for v in (q, dq, s, sdot)]),
    )


# -- the linear loop -----------------------------------------------------------------------------


@dataclass
class LoopModel:
    """The loop linearised at an equilibrium (see module doc). Arrays are numpy, SI units."""

    q_eq: np.ndarray
    """Joint angles at the equilibrium (rad); in contact the probe sits in the tissue."""
    q_surface: np.ndarray
    """Joint angles of the probe ON the skin (the path pose)."""
    M: np.ndarray
    J: np.ndarray
    Lambda: np.ndarray
    Kc: np.ndarray
    Kd: np.ndarray
    k_t: float
    c_t: float
    contact: bool
    dt: float
    tau_lowpass_hz: float | None
    delay_ticks: int
    """0 or 1: controller ticks between the sampled state and the torque acting on it."""
    D_friction: np.ndarray
    """(7,) joint friction damping at rest (Nm s/rad), in Ap."""
    Ap: np.ndarray
    """Plant: ẋ = Ap x + Bp τ_cmd + Bs s + Bsd ṡ (τ_cmd is what the controller sends)."""
    Bp: np.ndarray
    Bs: np.ndarray
    Bsd: np.ndarray
    K: np.ndarray
    """Controller: τ_cmd = -K x (7 x n)."""
    G_force: np.ndarray
    """Wrench command f = Kc e - Kd ẋ linearised: δf = -G_force x (6 x n)."""
    C_pose: np.ndarray
    """δ(pose in U) = C_pose x (6 x n): [m, m, m, rad, rad, rad]."""
    C_force: np.ndarray
    """δF_n = C_force x + D_s s + D_sd ṡ (N)."""
    D_s: float
    D_sd: float
    F_eq_N: float
    """Normal force at the equilibrium (N)."""
    penetration_eq_m: float
    info: dict = field(default_factory=dict)

    @property
    def n_states(self) -> int:
        return self.Ap.shape[0]


def check_contact(k_t: float, c_t: float, delta_z_m: float, e_reg_m: float) -> None:
    """The contact values a linearisation in contact needs (UserError naming the bad one): the
    tissue stiffness k_t > 0 N/m, its damping c_t >= 0 N s/m and δz above the registration error
    (else there is no contact, eq. 9)."""
    if not np.isfinite(k_t) or k_t <= 0:
        raise UserError(f"tissue stiffness k_t must be > 0 N/m, got {k_t:g}")
    if not np.isfinite(c_t) or c_t < 0:
        raise UserError(f"tissue damping c_t must be >= 0 N s/m, got {c_t:g}")
    if delta_z_m - e_reg_m <= 0:
        raise UserError(
            f"offset delta_z ({delta_z_m * 1e3:.1f} mm) must exceed the registration error "
            f"({e_reg_m * 1e3:.1f} mm) for contact (eq. 9)"
        )


# long: about 40 lines of logic; ruff format puts each of its 13 keyword arguments and each field
# of the LoopModel it returns on a line of its own
def build_loop(
    q_surface: np.ndarray,
    *,
    Kc,
    Kd=None,
    contact: bool = True,
    k_t: float | None = None,
    c_t: float | None = None,
    delta_z_m: float | None = None,
    e_reg_m: float | None = None,
    params: SimParams | None = None,
    tau_lowpass_hz: float | None = None,
    rotor_inertia_kg_m2=None,
    q_posture=None,
) -> LoopModel:
    """Linearise the loop with the probe path pose at joint angles ``q_surface``.

    Kd: (6,) or (6, 6); None = eq. (8). In contact the reference is the path pose moved δz along
    z_U, the skin (plane through the path point, normal z_U) lies e_reg deeper, and the linearisation
    point is the static equilibrium found by Newton's method on the CasADi torques. Free space
    (contact=False): the reference is the pose itself. ``rotor_inertia_kg_m2`` (scalar or (7,))
    replaces ``impedance.joint_armature_kg_m2``, the reflected rotor inertia on M's diagonal (what-ifs).
    The registration error moves the skin vertically (along -z_B), as the contact FMU does.
    ``q_posture``: target of the nullspace posture term (None = ``q_surface``; the FMU's is its
    start posture q0, pass that to linearise the co-simulated robot).
    """
    params = params or SimParams()
    Kc = check_gains(Kc)
    k_t = params.contact.tissue_stiffness_N_per_m if k_t is None else float(k_t)
    c_t = params.contact.tissue_damping_N_s_per_m if c_t is None else float(c_t)
    dz = params.motion.delta_z_m if delta_z_m is None else float(delta_z_m)
    e_reg = params.contact.registration_error_m if e_reg_m is None else float(e_reg_m)
    if contact:
        check_contact(k_t, c_t, dz, e_reg)
    if tau_lowpass_hz is not None and not (np.isfinite(tau_lowpass_hz) and tau_lowpass_hz > 0):
        raise UserError(f"torque low-pass cut-off must be > 0 Hz, got {tau_lowpass_hz!r}")
    arm = _rotor_inertia(params, rotor_inertia_kg_m2)
    Kd = _check_kd(kd_eq8(Kc) if Kd is None else Kd)
    panda = load_panda(params.tool, arm)
    sym = symbolic_panda(params.tool)
    q_surface = np.asarray(q_surface, dtype=float)
    _check_not_singular(panda.jacobian_probe_local(q_surface), q_surface)
    T0 = panda.fk(q_surface, "probe")
    R0, p0 = T0[:3, :3], T0[:3, 3]
    n = R0[:, 2]
    k_ns = params.impedance.nullspace_stiffness_Nm_per_rad
    p_ref = p0 + dz * n if contact else p0
    q_ns = q_surface if q_posture is None else np.asarray(q_posture, dtype=float).reshape(7)
    ctrl = [None, np.zeros(7), p_ref, R0.reshape(-1, order="F"), Kc, Kd.reshape(-1, order="F"), q_ns, k_ns]
    kk, cc = (k_t, c_t) if contact else (0.0, 0.0)
    p_s = p0 - e_reg * np.array([0.0, 0.0, 1.0])
    cont = [None, np.zeros(7), p_s, n, kk, cc, 0.0, 0.0]
    q = _equilibrium(sym, q_surface.copy(), ctrl, cont) if contact else q_surface.copy()
    ctrl[0] = cont[0] = q
    D_f = gaz_friction_slope_Nm_s_per_rad(params.robot.friction_scale)
    mats = _linearise(sym, ctrl, cont, arm, D_f)
    if tau_lowpass_hz is not None:
        mats = _with_lowpass(mats, tau_lowpass_hz)
    F_eq = float(np.asarray(sym.contact_force(*cont)).item()) if contact else 0.0
    return LoopModel(
        q_eq=q,
        q_surface=q_surface,
        Kc=Kc,
        Kd=Kd,
        k_t=kk,
        c_t=cc,
        contact=contact,
        dt=params.impedance.control_period_s,
        tau_lowpass_hz=tau_lowpass_hz,
        delay_ticks=int(params.robot.torque_delay_ticks),
        D_friction=D_f,
        **mats,
        F_eq_N=F_eq,
        penetration_eq_m=F_eq / kk if contact else 0.0,
        info={"Lambda_surface": panda.cartesian_inertia_probe(q_surface), "delta_z_m": dz, "e_reg_m": e_reg},
    )  # Lambda_surface: info only; Kd designs use lm.Lambda


def _rotor_inertia(params: SimParams, rotor_inertia_kg_m2) -> np.ndarray:
    """(7,) reflected rotor inertia (kg m^2): the what-if value (scalar or 7) or the parameter's."""
    arm = params.impedance.joint_armature_kg_m2 if rotor_inertia_kg_m2 is None else rotor_inertia_kg_m2
    arm = np.broadcast_to(np.asarray(arm, dtype=float), (7,)).copy()
    if not np.all(np.isfinite(arm)) or np.any(arm < 0):
        raise UserError(f"rotor inertia must be >= 0 kg m^2, got {arm.tolist()}")
    return arm


def _check_kd(Kd) -> np.ndarray:
    """Kd as a 6x6 matrix from 6 values (a diagonal) or a 6x6 (N s/m, Nm s/rad)."""
    Kd = np.asarray(Kd, dtype=float)
    if Kd.shape == (6,):
        Kd = np.diag(Kd)
    if Kd.shape != (6, 6) or not np.all(np.isfinite(Kd)):
        raise UserError(f"Kd must be 6 values or a 6x6 matrix, got shape {Kd.shape}")
    return Kd


def _check_not_singular(J0: np.ndarray, q: np.ndarray) -> None:
    sv = np.linalg.svd(J0, compute_uv=False)
    if sv[-1] / sv[0] < 1e-3:
        raise UserError(
            f"pose q={np.round(q, 3).tolist()} is singular (Jacobian condition "
            f"number {sv[0] / sv[-1]:.3g}); the Cartesian loop is undefined there"
        )


def _linearise(sym: SymbolicPanda, ctrl: list, cont: list, arm: np.ndarray, D_f: np.ndarray) -> dict:
    """The LoopModel's matrices at the state ``ctrl[0]`` (see LoopModel): plant, controller,
    wrench and pose outputs, the contact force's output and feedthroughs, M, J and Λ."""
    q = ctrl[0]
    M = np.asarray(sym.mass(q)) + np.diag(arm)  # rotor inertia included, as the FMU's plant has it
    J = np.asarray(sym.jac(q))
    Minv = np.linalg.inv(M)
    dtq, dtdq = (np.asarray(a) for a in sym.d_ctrl(*ctrl))
    dfq, dfdq = (np.asarray(a) for a in sym.d_force(*ctrl[:6]))
    dcq, dcdq, dcs, dcsd = (np.asarray(a) for a in sym.d_contact(*cont))
    dFq, dFdq, dFs, dFsd = (np.asarray(a) for a in sym.d_cforce(*cont))
    Z, I = np.zeros((7, 7)), np.eye(7)
    return {
        "M": M,
        "J": J,
        "Lambda": np.linalg.inv(J @ np.linalg.solve(M, J.T)),
        "Ap": np.block([[Z, I], [Minv @ dcq, Minv @ (dcdq - np.diag(D_f))]]),
        "Bp": np.vstack([Z, Minv]),
        "Bs": np.vstack([np.zeros((7, 1)), Minv @ dcs.reshape(7, 1)]),
        "Bsd": np.vstack([np.zeros((7, 1)), Minv @ dcsd.reshape(7, 1)]),
        "K": -np.hstack([dtq, dtdq]),
        "G_force": -np.hstack([dfq, dfdq]),
        "C_pose": np.hstack([J, np.zeros((6, 7))]),
        "C_force": np.hstack([dFq.reshape(1, 7), dFdq.reshape(1, 7)]),
        "D_s": float(dFs.item()),
        "D_sd": float(dFsd.item()),
    }


def _with_lowpass(m: dict, tau_lowpass_hz: float) -> dict:
    """The matrices with the robot's torque through a first-order low-pass: τ_applied becomes
    7 more states, ẋ_τ = wc (τ_cmd - x_τ)."""
    wc, Z, I = 2 * np.pi * tau_lowpass_hz, np.zeros((7, 7)), np.eye(7)
    return {
        **m,
        "Ap": np.block([[m["Ap"], m["Bp"]], [np.zeros((7, 14)), -wc * I]]),
        "Bp": np.vstack([np.zeros((14, 7)), wc * I]),
        "Bs": np.vstack([m["Bs"], np.zeros((7, 1))]),
        "Bsd": np.vstack([m["Bsd"], np.zeros((7, 1))]),
        "K": np.hstack([m["K"], Z]),
        "G_force": np.hstack([m["G_force"], np.zeros((6, 7))]),
        "C_pose": np.hstack([m["C_pose"], np.zeros((6, 7))]),
        "C_force": np.hstack([m["C_force"], np.zeros((1, 7))]),
    }


def _equilibrium(sym: SymbolicPanda, q0: np.ndarray, ctrl: list, cont: list) -> np.ndarray:
    """Static equilibrium τ_ctrl(q, 0) + τ_contact(q, 0) = 0 by Newton's method."""
    q = q0.copy()
    for _ in range(30):
        ctrl[0] = q
        cont[0] = q
        r = np.asarray(sym.tau_ctrl(*ctrl)).ravel() + np.asarray(sym.tau_contact(*cont)).ravel()
        if np.linalg.norm(r) < 1e-10:
            return q
        Jr = np.asarray(sym.d_ctrl(*ctrl)[0]) + np.asarray(sym.d_contact(*cont)[0])
        q = q - np.linalg.solve(Jr, r)
    raise UserError(f"no static contact equilibrium near the scan pose (torque residual {np.linalg.norm(r):.3g} Nm)")


# -- state-space views ---------------------------------------------------------------------------


def _s_input(Ae, Bs, Bsd, C, Ds):
    """Make ṡ-inputs proper: with z = x - Bsd s, ż = A z + (A Bsd + Bs) s, y = C z + (C Bsd + Ds) s.
    The output's own ṡ term (LoopModel.D_sd) has no proper state space: surface_force_gain adds it."""
    return Ae @ Bsd + Bs, C @ Bsd + Ds


def continuous_closed_loop(lm: LoopModel) -> control.StateSpace:
    """Continuous closed loop (controller not sampled). Inputs: [τ_dist (7, Nm), s (m)];
    outputs: [pose error δ in U (6), F_n (N)]."""
    A = lm.Ap - lm.Bp @ lm.K
    Bs, Ds = _s_input(A, lm.Bs, lm.Bsd, lm.C_force, lm.D_s)
    _, Dp = _s_input(A, lm.Bs, lm.Bsd, lm.C_pose, 0.0)
    B = np.hstack([lm.Bp, Bs])
    C = np.vstack([lm.C_pose, lm.C_force])
    D = np.zeros((7, 8))
    D[:6, 7:] = Dp
    D[6, 7] = float(np.asarray(Ds).item())
    return control.ss(A, B, C, D)


def _discrete_plant(lm: LoopModel):
    """ZOH of the plant: inputs [τ (7), s (1)] (s taken through the proper transform, held)."""
    Bs, Ds = _s_input(lm.Ap, lm.Bs, lm.Bsd, lm.C_force, lm.D_s)
    n = lm.n_states
    sysc = control.ss(lm.Ap, np.hstack([lm.Bp, Bs]), np.eye(n), np.zeros((n, 8)))
    sysd = control.c2d(sysc, lm.dt, method="zoh")
    return np.asarray(sysd.A), np.asarray(sysd.B), Ds


def discrete_closed_loop(lm: LoopModel) -> control.StateSpace:
    """Sampled loop: ZOH plant, τ_cmd computed from the sampled state and applied one cycle later
    (``lm.delay_ticks`` = 1; state [x_k (n); τ_{k-1} (7)]) or in the same cycle (0; state x_k).
    Inputs [τ_dist (7), s]; outputs [pose (6), F_n]."""
    Ad, Bd, Ds = _discrete_plant(lm)
    Bt, Bs = Bd[:, :7], Bd[:, 7:]
    if lm.delay_ticks == 0:
        C = np.vstack([lm.C_pose, lm.C_force])
        D = np.zeros((7, 8))
        D[6, 7] = float(np.asarray(Ds).item())
        # x_{k+1} = Ad x_k + Bt (τ_dist - K (x_k + Bsd s_k)) + Bs s_k
        return control.ss(Ad - Bt @ lm.K, np.hstack([Bt, Bs - Bt @ lm.K @ lm.Bsd]), C, D, lm.dt)
    A = np.block([[Ad, Bt], [-lm.K, np.zeros((7, 7))]])
    # the controller measures x = z + Bsd s (the velocity jump of the tissue's damper);
    # the pose outputs have no such feedthrough (C_pose Bsd = 0)
    B = np.block([[Bt, Bs], [np.zeros((7, 7)), -lm.K @ lm.Bsd]])
    C = np.block([[lm.C_pose, np.zeros((6, 7))], [lm.C_force, np.zeros((1, 7))]])
    D = np.zeros((7, 8))
    D[6, 7] = float(np.asarray(Ds).item())
    return control.ss(A, B, C, D, lm.dt)


def loop_broken_at_force(lm: LoopModel, axis: int = 2) -> control.StateSpace:
    """Loop transfer L(z) broken at the Cartesian wrench command along ``axis`` of U (2 = z_U).

    The wrench command f_axis leaves the controller, enters the robot as Jᵀ e_axis f (delayed one
    cycle with the rest of τ), and comes back as the controller's f_axis; all other channels are
    closed. Negative-feedback convention: the loop is stable iff 1 + L has no unstable zeros.
    """
    Ad, Bd, _ = _discrete_plant(lm)
    n = lm.n_states
    Bt = Bd[:, :7]
    g = lm.G_force[axis : axis + 1, :]
    J = lm.J
    b_in = J.T[:, axis : axis + 1]
    K_rest = lm.K - b_in @ g
    if lm.delay_ticks == 0:
        return control.ss(Ad - Bt @ K_rest, Bt @ b_in, g, np.zeros((1, 1)), lm.dt)
    A = np.block([[Ad, Bt], [-K_rest, np.zeros((7, 7))]])
    B = np.vstack([np.zeros((n, 1)), b_in])
    C = np.hstack([g, np.zeros((1, 7))])
    return control.ss(A, B, C, np.zeros((1, 1)), lm.dt)


def surface_to_force(lm: LoopModel, discrete: bool = True) -> control.StateSpace:
    """SISO: surface displacement s along its outward normal (m) -> contact normal force (N),
    WITHOUT the tissue damper's direct term c_t ṡ (a derivative: not a proper state space).
    For a frequency response use :func:`surface_force_gain`, which adds it."""
    sys = discrete_closed_loop(lm) if discrete else continuous_closed_loop(lm)
    return sys[6, 7]


def surface_force_gain(lm: LoopModel, w_rad_s: float, discrete: bool = True) -> complex:
    """F_n / s at the angular frequency ω of a sinusoidal surface motion (N/m, complex):
    :func:`surface_to_force` at z = e^(jωT) (or s = jω) plus the damper's feedthrough
    D_sd jω (= c_t jω: the tissue's damping of the skin's own velocity, which the state space
    cannot carry). The sampled loop sees the continuous sinusoid's true ṡ at each tick."""
    G = surface_to_force(lm, discrete)
    x = np.exp(1j * w_rad_s * lm.dt) if discrete else 1j * w_rad_s
    return complex(np.asarray(G(x)).squeeze()) + lm.D_sd * 1j * w_rad_s
