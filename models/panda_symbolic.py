"""The Panda written once in CasADi: kinematics, dynamics and the impedance law of eqs. (6)-(8).

One symbolic model for the two users that must agree (issue 26): ``models/codegen_panda.py``
generates the C that the PandaImpedance and MotionGenerator FMUs compile in from
:func:`panda_expressions` and :func:`impedance_law_function` (PandaImpedance's control law before
the robot's rate and torque limits), and ``analysis/loop.py`` linearises the loop on the same
expressions and the same :func:`impedance_torque`, so the analysis cannot drift from the FMU.
Pinocchio stays the independent truth for the dynamics (``tests/test_codegen_panda.py``,
``tests/test_analysis_loop.py``); the law is checked against closed forms through the FMU
(``tests/test_fmu_panda.py``) and its wiring in the FMU at random states
(``tests/test_fmu_control_law.py``).

The pip wheel of Pinocchio has no CasADi bindings, so the rigid-body algorithms are written here
on CasADi SX scalars, from Pinocchio's NUMERIC model data of
``robust_core.robot.panda.load_panda(tool)``: joint placements, joint axes (every Panda joint is
revolute about its local z, checked below) and the link inertias (with the tool lumped into
link 7). Spatial algebra follows Pinocchio: motion vectors [v; ω], force vectors [f; n],
body-fixed (LOCAL) quantities, the joint motion subspace S = [0 0 0 0 0 1]^T.

Layer: ``models`` sits below ``analysis`` inside layer 2 (ARCHITECTURE.md), so the analysis
imports this module and never the reverse.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import casadi as ca
import numpy as np

from robust_core.params import (
    GAZ_FRICTION_PHI1_NM,
    GAZ_FRICTION_PHI2_S_PER_RAD,
    GAZ_FRICTION_PHI3_RAD_PER_S,
    ToolParams,
)

__all__ = [
    "GRAVITY_M_PER_S2",
    "NULLSPACE_REGULARISATION",
    "PandaSX",
    "panda_expressions",
    "impedance_torque",
    "pose_error",
    "kd_eq8_sx",
    "R_from_quat_sx",
    "impedance_law_function",
]

GRAVITY_M_PER_S2 = 9.81
"""Standard gravity along -z_B (m/s^2): checked against the Pinocchio model's, and written into
the generated header as ``PANDA_GRAVITY_M_PER_S2`` for the C that must use the same value (the
tool-model gravity torque in ``PandaImpedance/panda_chain.h``)."""
NULLSPACE_REGULARISATION = 1e-9
"""Added to the diagonal of J_U J_U^T (m^2, rad^2 mixed: a numerical floor, not physics) before it
is inverted in the nullspace projector, so the projector stays defined at a singularity; the
generated header carries it as ``PANDA_NULLSPACE_REGULARISATION`` for PandaImpedance's C."""

_ZERO = 1e-14
"""Placement entries smaller than this (URDF's cos(pi/2) = 2.2e-16) are snapped to 0, so the
generated code does not multiply by them; the change is far below the 1e-9 check."""


def _snap(a: np.ndarray) -> np.ndarray:
    a = np.array(a, dtype=float)
    a[np.abs(a) < _ZERO] = 0.0
    return a


def _skew(p: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -p[2], p[1]], [p[2], 0.0, -p[0]], [-p[1], p[0], 0.0]])


class _SE3:
    """Rigid transform (R, p) on SX, as Pinocchio's liMi: maps child coordinates to parent."""

    def __init__(self, R, p):
        self.R = R
        self.p = p

    def __mul__(self, other: "_SE3") -> "_SE3":
        return _SE3(ca.mtimes(self.R, other.R), self.p + ca.mtimes(self.R, other.p))

    def act_inv_motion(self, m):
        Rt = self.R.T
        return ca.vertcat(ca.mtimes(Rt, m[:3] - ca.cross(self.p, m[3:])), ca.mtimes(Rt, m[3:]))

    def act_force(self, f):
        lin = ca.mtimes(self.R, f[:3])
        return ca.vertcat(lin, ca.mtimes(self.R, f[3:]) + ca.cross(self.p, lin))

    def act_inertia(self, I6):
        """X* I X^-1: a 6x6 spatial inertia (or articulated inertia) from child to parent."""
        R = self.R
        P = ca.SX(3, 3)
        P[0, 1], P[0, 2], P[1, 0] = -self.p[2], self.p[1], self.p[2]
        P[1, 2], P[2, 0], P[2, 1] = -self.p[0], -self.p[1], self.p[0]
        Z = ca.SX(3, 3)
        Xf = ca.vertcat(ca.horzcat(R, Z), ca.horzcat(ca.mtimes(P, R), R))  # force transform
        return ca.mtimes(ca.mtimes(Xf, I6), Xf.T)  # X^-1 (motion) = Xf^T for rigid transforms


def _motion_cross(a, b):
    return ca.vertcat(ca.cross(a[3:], b[:3]) + ca.cross(a[:3], b[3:]), ca.cross(a[3:], b[3:]))


def _force_cross(a, f):
    return ca.vertcat(ca.cross(a[3:], f[:3]), ca.cross(a[3:], f[3:]) + ca.cross(a[:3], f[:3]))


def _inertia6(m: float, c: np.ndarray, Ic: np.ndarray) -> np.ndarray:
    """6x6 spatial inertia matrix (Pinocchio's Inertia.matrix()) from mass, COM and rotational
    inertia about the COM: f = m (v - c×ω), n = Ic ω + c × f."""
    C = _skew(c)
    out = np.zeros((6, 6))
    out[:3, :3] = m * np.eye(3)
    out[:3, 3:] = -m * C
    out[3:, :3] = m * C
    out[3:, 3:] = Ic - m * C @ C
    return out


class _Chain:
    """Numeric data of the 7-joint serial chain, read from the Pinocchio model."""

    def __init__(self, tool: ToolParams):
        from robust_core.robot.panda import load_panda

        panda = load_panda(tool)
        model = panda.model
        self.n = model.nq
        if model.nq != 7 or model.nv != 7:
            raise ValueError(f"expected the 7-joint Panda, got nq={model.nq}, nv={model.nv}")
        g = np.asarray(model.gravity.linear)
        if not np.allclose(g, [0.0, 0.0, -GRAVITY_M_PER_S2]):
            raise ValueError(f"unexpected model gravity {g}")
        self.placements, self.inertias = [], []
        for j in range(1, model.njoints):
            if model.joints[j].shortname() != "JointModelRZ":
                raise ValueError(
                    f"joint {model.names[j]} is {model.joints[j].shortname()}, "
                    "the code generator handles revolute-z joints only"
                )
            if model.parents[j] != j - 1:
                raise ValueError(f"joint {model.names[j]}: not a serial chain")
            M = model.jointPlacements[j]
            self.placements.append((_snap(M.rotation), _snap(M.translation)))
            I = model.inertias[j]
            self.inertias.append(_inertia6(I.mass, np.asarray(I.lever), np.asarray(I.inertia)))
        self.armature = np.asarray(model.armature, dtype=float)
        if np.any(self.armature != 0.0):
            # The FMUs add impedance.joint_armature_kg_m2 at run time; a model armature as well
            # would count the rotor inertia twice.
            raise ValueError(
                f"the Pinocchio model has armature {self.armature}; the FMUs take it "
                "from the joint_armature parameter instead"
            )
        self.q_min = np.asarray(model.lowerPositionLimit, dtype=float)
        self.q_max = np.asarray(model.upperPositionLimit, dtype=float)
        self.gravity = g
        last = model.joints[model.njoints - 1].id
        for fid, name in ((panda.probe_id, "probe"), (panda.flange_id, "flange")):
            fr = model.frames[fid]
            if fr.parentJoint != last:
                raise ValueError(f"frame {name} is not attached to joint 7")
        self.T_7_U = panda.model.frames[panda.probe_id].placement.homogeneous
        self.T_7_F = panda.model.frames[panda.flange_id].placement.homogeneous

    def joint(self, i: int, qi) -> _SE3:
        """liMi(q_i) = placement_i * Rz(q_i)."""
        Rp, pp = self.placements[i]
        c, s = ca.cos(qi), ca.sin(qi)
        Rz = ca.SX.eye(3)
        Rz[0, 0], Rz[0, 1], Rz[1, 0], Rz[1, 1] = c, -s, s, c
        return _SE3(ca.mtimes(ca.SX(Rp), Rz), ca.SX(pp))


def _fixed(T: np.ndarray) -> _SE3:
    return _SE3(ca.SX(_snap(T[:3, :3])), ca.SX(_snap(T[:3, 3])))


def _forward(chain: _Chain, q):
    """liMi and oMi for all joints."""
    li = [chain.joint(i, q[i]) for i in range(chain.n)]
    o = [li[0]]
    for i in range(1, chain.n):
        o.append(o[-1] * li[i])
    return li, o


def _rnea(chain: _Chain, li, dq, ddq, gravity: bool):
    """τ = M ddq + C dq (+ g): recursive Newton-Euler in body frames."""
    n = chain.n
    a0 = ca.SX(np.concatenate([-chain.gravity, np.zeros(3)])) if gravity else ca.SX.zeros(6)
    v, a, f = [], [], []
    for i in range(n):
        S_dq = ca.vertcat(0, 0, 0, 0, 0, dq[i])
        vp = v[i - 1] if i else ca.SX.zeros(6)
        ap = a[i - 1] if i else a0
        vi = li[i].act_inv_motion(vp) + S_dq
        ai = li[i].act_inv_motion(ap) + ca.vertcat(0, 0, 0, 0, 0, ddq[i]) + _motion_cross(vi, S_dq)
        I = ca.SX(chain.inertias[i])
        f.append(ca.mtimes(I, ai) + _force_cross(vi, ca.mtimes(I, vi)))
        v.append(vi)
        a.append(ai)
    tau = [None] * n
    for i in reversed(range(n)):
        tau[i] = f[i][5] + chain.armature[i] * ddq[i]
        if i:
            f[i - 1] = f[i - 1] + li[i].act_force(f[i])
    return ca.vertcat(*tau)


def _crba(chain: _Chain, li):
    n = chain.n
    Ic = [ca.SX(I) for I in chain.inertias]
    M = ca.SX.zeros(n, n)
    for i in reversed(range(n)):
        F = Ic[i][:, 5]
        M[i, i] = F[5] + chain.armature[i]
        for j in reversed(range(i)):
            F = li[j + 1].act_force(F)
            M[j, i] = F[5]
            M[i, j] = F[5]
        if i:
            Ic[i - 1] = Ic[i - 1] + li[i].act_inertia(Ic[i])
    return M


def _aba(chain: _Chain, li, dq, tau):
    """Articulated-body algorithm with gravity (Featherstone), S = e_6."""
    n = chain.n
    v, c, IA, pA = [], [], [], []
    for i in range(n):
        S_dq = ca.vertcat(0, 0, 0, 0, 0, dq[i])
        vp = v[i - 1] if i else ca.SX.zeros(6)
        vi = li[i].act_inv_motion(vp) + S_dq
        I = ca.SX(chain.inertias[i])
        v.append(vi)
        c.append(_motion_cross(vi, S_dq))
        IA.append(I)
        pA.append(_force_cross(vi, ca.mtimes(I, vi)))
    U, D, u = [None] * n, [None] * n, [None] * n
    for i in reversed(range(n)):
        U[i] = IA[i][:, 5]
        D[i] = U[i][5] + chain.armature[i]
        u[i] = tau[i] - pA[i][5]
        if i:
            Ia = IA[i] - ca.mtimes(U[i], U[i].T) / D[i]
            pa = pA[i] + ca.mtimes(Ia, c[i]) + U[i] * (u[i] / D[i])
            IA[i - 1] = IA[i - 1] + li[i].act_inertia(Ia)
            pA[i - 1] = pA[i - 1] + li[i].act_force(pa)
    a = ca.SX(np.concatenate([-chain.gravity, np.zeros(3)]))
    ddq = [None] * n
    for i in range(n):
        ai = li[i].act_inv_motion(a) + c[i]
        ddq[i] = (u[i] - ca.dot(U[i], ai)) / D[i]
        a = ai + ca.vertcat(0, 0, 0, 0, 0, ddq[i])
    return ca.vertcat(*ddq)


def _probe(chain: _Chain, o):
    T_B_U = o[-1] * _fixed(chain.T_7_U)
    T_B_F = o[-1] * _fixed(chain.T_7_F)
    return T_B_U, T_B_F


def _jacobians(chain: _Chain, o, T_B_U: _SE3):
    cols = []
    for i in range(chain.n):
        z = o[i].R[:, 2]
        cols.append(ca.vertcat(ca.cross(z, T_B_U.p - o[i].p), z))
    J_W = ca.horzcat(*cols)
    Rt = T_B_U.R.T
    J_U = ca.vertcat(ca.mtimes(Rt, J_W[:3, :]), ca.mtimes(Rt, J_W[3:, :]))
    return J_U, J_W


def _T44(X: _SE3):
    return ca.vertcat(ca.horzcat(X.R, X.p), ca.SX(np.array([[0.0, 0.0, 0.0, 1.0]])))


def _friction(dq):
    """Gaz et al. 2019 joint friction (see robust_core.params.gaz_friction_Nm), on SX."""
    p1, p2, p3 = (
        np.asarray(a, dtype=float)
        for a in (GAZ_FRICTION_PHI1_NM, GAZ_FRICTION_PHI2_S_PER_RAD, GAZ_FRICTION_PHI3_RAD_PER_S)
    )
    off = p1 / (1.0 + np.exp(-p2 * p3))
    return ca.vertcat(*[p1[i] / (1.0 + ca.exp(-p2[i] * (dq[i] + p3[i]))) - off[i] for i in range(len(p1))])


@dataclass(frozen=True)
class PandaSX:
    """The symbols and expressions of the Panda with one tool (SX; SI units, column-major)."""

    q: ca.SX
    dq: ca.SX
    tau: ca.SX
    p_B_U: ca.SX
    """Probe origin in B (3, m)."""
    R_B_U: ca.SX
    """Probe orientation in B (3x3)."""
    T_B_F: ca.SX
    """Flange pose in B (4x4)."""
    J_U: ca.SX
    """Probe Jacobian (6x7), twist [v; ω] in U (Pinocchio LOCAL)."""
    J_W: ca.SX
    """Probe Jacobian (6x7) at the probe origin, in B axes (LOCAL_WORLD_ALIGNED)."""
    M: ca.SX
    """Joint-space inertia (7x7, CRBA, kg m^2), without the rotor inertia (a run-time parameter)."""
    Cdq: ca.SX
    """C(q, dq) dq (7, Nm): RNEA with zero gravity and zero acceleration."""
    g: ca.SX
    """Gravity torque (7, Nm)."""
    ddq: ca.SX
    """Forward dynamics with gravity (7, rad/s^2, ABA) at (q, dq, tau)."""
    tau_f: ca.SX
    """Joint friction of Gaz et al. 2019 at dq (7, Nm)."""
    q_min: np.ndarray
    q_max: np.ndarray


@functools.lru_cache(maxsize=4)
def panda_expressions(tool: ToolParams = ToolParams()) -> PandaSX:
    """Every Panda expression the FMUs and the analysis use, built once per tool."""
    chain = _Chain(tool)
    n = chain.n
    q, dq, tau = ca.SX.sym("q", n), ca.SX.sym("dq", n), ca.SX.sym("tau", n)
    li, o = _forward(chain, q)
    T_B_U, T_B_F = _probe(chain, o)
    J_U, J_W = _jacobians(chain, o, T_B_U)
    zero = ca.SX.zeros(n)
    return PandaSX(
        q=q,
        dq=dq,
        tau=tau,
        p_B_U=T_B_U.p,
        R_B_U=T_B_U.R,
        T_B_F=_T44(T_B_F),
        J_U=J_U,
        J_W=J_W,
        M=_crba(chain, li),
        Cdq=_rnea(chain, li, dq, zero, gravity=False),
        g=_rnea(chain, li, zero, zero, gravity=True),
        ddq=_aba(chain, li, dq, tau),
        tau_f=_friction(dq),
        q_min=chain.q_min,
        q_max=chain.q_max,
    )


def _vee_skew(S):
    """vee((S - S^T) / 2)."""
    return ca.vertcat(S[2, 1] - S[1, 2], S[0, 2] - S[2, 0], S[1, 0] - S[0, 1]) / 2.0


def pose_error(p_B_U, R_B_U, p_ref, R_ref):
    """e_U = [R^T (p_ref - p); 2 vec(quat^-1 ⊗ q_ref)] (6; m, rad), towards the reference, in U.

    The rotation part is PandaImpedance's ``pm_quat_error`` written on the relative rotation
    R_e = R^T R_ref: with its quaternion (w, v) taken with w >= 0 (the C's hemisphere sign),
    vee((R_e - R_e^T)/2) = 2 w v and w = sqrt(1 + tr R_e) / 2, so 2 v = vee((R_e - R_e^T)/2) / w
    (defined for rotation errors below π)."""
    R_e = R_B_U.T @ R_ref
    w = ca.sqrt(1.0 + R_e[0, 0] + R_e[1, 1] + R_e[2, 2]) / 2.0
    return ca.vertcat(R_B_U.T @ (p_ref - p_B_U), _vee_skew(R_e) / w)


def kd_eq8_sx(Kc):
    """Kd = diag(2 Kc^(1/2)) of eq. (8) (6x6)."""
    return ca.diag(2.0 * ca.sqrt(Kc))


def impedance_torque(J_U, e_U, q, dq, Kc, Kd, q_ns, k_ns, Cdq):
    """τ_r of PandaImpedance's controller before its rate and torque limits (7, Nm):

        F_U = Kc e_U - Kd J_U dq                                  (eq. 6, Kc of eq. 7, Kd eq. 8 or any 6x6)
        τ_r = J_U^T F_U + N (k_ns (q_ns - q) - 2 sqrt(k_ns) dq) + C(q, dq) dq
        N   = I - J_U^T (J_U J_U^T + ε I)^-1 J_U                  (franka_ros' nullspace term)

    with ε = :data:`NULLSPACE_REGULARISATION`. ``Cdq`` is the Coriolis compensation τ_c (the
    analysis passes zero: it is quadratic in dq and cancels the plant's own C dq). Returns
    (τ_r, F_U). The robot adds its gravity compensation ĝ(q) outside this law."""
    F = ca.diag(Kc) @ e_U - Kd @ (J_U @ dq)
    JJt = J_U @ J_U.T + NULLSPACE_REGULARISATION * ca.SX.eye(6)
    N = ca.SX.eye(7) - J_U.T @ ca.solve(JJt, J_U)
    tau_ns = N @ (k_ns * (q_ns - q) - 2.0 * ca.sqrt(k_ns) * dq)
    return J_U.T @ F + tau_ns + Cdq, F


def R_from_quat_sx(quat):
    """Rotation matrix of a unit quaternion (w, x, y, z) (SX, 3x3)."""
    w, x, y, z = quat[0], quat[1], quat[2], quat[3]
    return ca.vertcat(
        ca.horzcat(1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)),
        ca.horzcat(2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)),
        ca.horzcat(2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)),
    )


def impedance_law_function() -> ca.Function:
    """``panda_impedance(J_U, p_B_U, R_B_U, q, dq, Cdq, p_ref, q_ref, Kc, Kd, q_ns, k_ns) -> tau_r``:
    :func:`impedance_torque` with the pose error of :func:`pose_error` towards the unit
    quaternion q_ref (w, x, y, z), on the kinematics the caller has evaluated already (the
    generated ``panda_ctrl``'s outputs); Kd is a 6x6 (column-major), eq. (8) or critical for Λ.
    PandaImpedance's controller calls its generated C, so the FMU's law is this expression."""
    J, p, R = ca.SX.sym("J_U", 6, 7), ca.SX.sym("p_B_U", 3), ca.SX.sym("R_B_U", 3, 3)
    q, dq, Cdq = ca.SX.sym("q", 7), ca.SX.sym("dq", 7), ca.SX.sym("Cdq", 7)
    p_ref, q_ref = ca.SX.sym("p_ref", 3), ca.SX.sym("q_ref", 4)
    Kc, Kd, q_ns, k_ns = ca.SX.sym("Kc", 6), ca.SX.sym("Kd", 6, 6), ca.SX.sym("q_ns", 7), ca.SX.sym("k_ns")
    e = pose_error(p, R, p_ref, R_from_quat_sx(q_ref))
    tau_r, _ = impedance_torque(J, e, q, dq, Kc, Kd, q_ns, k_ns, Cdq)
    names = ["J_U", "p_B_U", "R_B_U", "q", "dq", "Cdq", "p_ref", "q_ref", "Kc", "Kd", "q_ns", "k_ns"]
    return ca.Function(
        "panda_impedance", [J, p, R, q, dq, Cdq, p_ref, q_ref, Kc, Kd, q_ns, k_ns], [tau_r], names, ["tau_r"]
    )
