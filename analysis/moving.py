"""The moving body (Fig. 9): surface displacement -> contact force, predicted force swing.

The body moves vertically, z_b(t) = A sin(2π t / T). For the skin plane at the scan pose only the
component along its normal matters: s = A (e_z · n_out) sin(2π t / T). The linear loop in contact
(``analysis.loop``) gives G(jω) = F_n / s (``loop.surface_force_gain``, with the tissue damper's
direct term c_t jω, ~0.8 N of the swing at the paper's settings); around the steady force F0 of the series springs the
force is F0 + |G| A_n sin(ωt + φ), so the predicted swing is ±|G| A_n, the minimum F0 - |G| A_n
(contact kept while > 0) and the standard deviation |G| A_n / √2 (a sinusoid's). The paper's
6.63 ± 2.18 N is a mean ± std over 6 runs on two surfaces, min 1.58 N.

Joint friction (the residual ``robot.friction_scale`` x Gaz et al.'s τ_f) is a saturating,
Coulomb-like law: linearised at rest (analysis.loop's D_f) it overstates the damping of a joint
that moves at more than ~1/φ2 ≈ 0.1 rad/s, and on the moving chest that damping alone raised the
predicted force swing from 0.9 to 4.9 N, 21 % above the co-simulation's (issue 21, item 7). Here
the friction enters by its describing function instead (the equivalent viscous gain of a
nonlinearity under a sinusoid, Gelb & Vander Velde, Multiple-Input Describing Functions, 1968,
ch. 2): N_j(V) = (1/(π V)) ∫_0^{2π} τ_f,j(V sin θ) sin θ dθ for joint speed amplitude V_j, the
V_j being those of the loop with damping N(V) itself (a fixed point, :func:`friction_damping_df`).

The continuous controller is used here: at 1/3 Hz the 1 kHz sampling changes |G| by far less
than a percent (0.2 % at the neck pose), and the continuous loop stays meaningful even where the sampled eq. (8) loop is
not (without rotor inertia the sampled k axis is unstable, see ``analysis.damping``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from robust_core.errors import UserError
from robust_core.paper_values import PAPER
from robust_core.params import (
    DELTA_Z_MOVING_M,
    GAZ_FRICTION_PHI1_NM,
    GAZ_FRICTION_PHI2_S_PER_RAD,
    GAZ_FRICTION_PHI3_RAD_PER_S,
    KC_MOVING,
    SimParams,
)

from .loop import LoopModel, build_loop, surface_force_gain
from .poses import scan_pose
from .steady_force import force_kelvin_voigt

__all__ = ["MovingPrediction", "friction_damping_df", "gaz_describing_function", "moving_prediction"]


def gaz_describing_function(V: np.ndarray, scale: float = 1.0, n: int = 512) -> np.ndarray:
    """Equivalent viscous damping (Nm s/rad, per joint) of scale x Gaz et al.'s τ_f(q̇) under
    q̇ = V sin θ: N(V) = (1/(π V)) ∫ τ_f(V sin θ) sin θ dθ (midpoint rule, n points; the slope at
    rest as V -> 0)."""
    p1, p2, p3 = (
        np.asarray(a)[:, None] for a in (GAZ_FRICTION_PHI1_NM, GAZ_FRICTION_PHI2_S_PER_RAD, GAZ_FRICTION_PHI3_RAD_PER_S)
    )
    V = np.maximum(np.asarray(V, dtype=float).reshape(7, 1), 1e-9)
    th = (np.arange(n) + 0.5) * 2 * np.pi / n
    v = V * np.sin(th)[None, :]
    tau = p1 / (1 + np.exp(-p2 * (v + p3))) - p1 / (1 + np.exp(-p2 * p3))
    return scale * (tau * np.sin(th)).sum(axis=1) * (2 * np.pi / n) / (np.pi * V[:, 0])


def _joint_speed_amplitudes(lm: LoopModel, Ap: np.ndarray, w: float, s_amp: float) -> np.ndarray:
    """|δq̇_j| (rad/s) under s = s_amp sin(ωt) of the continuous loop with plant matrix Ap:
    X = (jω - A)^-1 (B_s + jω B_sd) S."""
    A = Ap - lm.Bp @ lm.K
    X = np.linalg.solve(1j * w * np.eye(A.shape[0]) - A, (lm.Bs + 1j * w * lm.Bsd)[:, 0])
    return np.abs(X[7:14]) * s_amp


def friction_damping_df(
    lm: LoopModel, w: float, s_amp: float, scale: float, iterations: int = 50
) -> tuple[LoopModel, np.ndarray]:
    """The loop with its friction damping replaced by the describing function at the joint speed
    amplitudes it produces (fixed point by damped iteration); returns (loop, V_j)."""
    import dataclasses

    Minv = np.linalg.inv(lm.M)
    base = lm.Ap.copy()
    base[7:14, 7:14] += Minv @ np.diag(lm.D_friction)  # friction removed
    D = np.asarray(lm.D_friction, dtype=float)
    V = np.zeros(7)
    for _ in range(iterations):
        Ap = base.copy()
        Ap[7:14, 7:14] -= Minv @ np.diag(D)
        V = _joint_speed_amplitudes(lm, Ap, w, s_amp)
        D_new = gaz_describing_function(V, scale)
        if np.allclose(D_new, D, rtol=1e-6, atol=1e-9):
            break
        D = 0.5 * (D + D_new)
    Ap = base.copy()
    Ap[7:14, 7:14] -= Minv @ np.diag(D)
    return dataclasses.replace(lm, Ap=Ap, D_friction=D), V


@dataclass(frozen=True)
class MovingPrediction:
    region: str
    mean_force_N: float
    amplitude_N: float
    min_force_N: float
    max_force_N: float
    std_N: float
    gain_N_per_m: float
    phase_deg: float
    normal_amplitude_m: float
    static_gain_N_per_m: float
    """|G(0)| = Kz k_t / (Kz + k_t) (hand formula, for comparison)."""

    def as_dict(self) -> dict:
        return {k: float(v) if not isinstance(v, str) else v for k, v in self.__dict__.items()}


def moving_prediction(
    region: str = "chest",
    params: SimParams | None = None,
    *,
    Kc=KC_MOVING,
    delta_z_m: float = DELTA_Z_MOVING_M,
    amplitude_m: float | None = None,
    period_s: float | None = None,
    Kd=None,
    k_t: float | None = None,
    c_t: float | None = None,
    friction: str = "describing-function",
) -> MovingPrediction:
    """Predicted contact force on the moving body at the paper's moving settings (defaults).
    ``friction``: "describing-function" (module docstring) or "at-rest" (the slope at q̇ = 0)."""
    if friction not in ("describing-function", "at-rest"):
        raise UserError(f"friction linearisation {friction!r}: expected 'describing-function' or 'at-rest'")
    params = params or SimParams()
    A = PAPER["moving_amplitude_m"].value if amplitude_m is None else float(amplitude_m)
    T = params.contact.motion_period_s if period_s is None else float(period_s)
    k_t = params.contact.tissue_stiffness_N_per_m if k_t is None else float(k_t)
    sp = scan_pose(region, params)
    lm = build_loop(
        sp.q_rad, Kc=Kc, Kd=Kd, contact=True, k_t=k_t, c_t=c_t, delta_z_m=delta_z_m, e_reg_m=0.0, params=params
    )
    w = 2 * np.pi / T
    n_out = -sp.T_B_U[:3, 2]
    A_n = A * abs(float(n_out[2]))
    if friction == "describing-function" and params.robot.friction_scale > 0:
        lm, _ = friction_damping_df(lm, w, A_n, params.robot.friction_scale)
    g = surface_force_gain(lm, w, discrete=False)
    F0 = float(force_kelvin_voigt(Kc[2], k_t, delta_z_m))
    amp = abs(g) * A_n
    return MovingPrediction(
        region=region,
        mean_force_N=F0,
        amplitude_N=amp,
        min_force_N=F0 - amp,
        max_force_N=F0 + amp,
        std_N=amp / np.sqrt(2),
        gain_N_per_m=abs(g),
        phase_deg=float(np.degrees(np.angle(g))),
        normal_amplitude_m=A_n,
        static_gain_N_per_m=Kc[2] * k_t / (Kc[2] + k_t),
    )


def path_amplitudes(
    region: str = "chest",
    params: SimParams | None = None,
    *,
    Kc=KC_MOVING,
    delta_z_m: float = DELTA_Z_MOVING_M,
    friction: str = "describing-function",
    path_T: np.ndarray | None = None,
) -> np.ndarray:
    """Predicted force amplitude |G_i| A_n,i (N) at every pose i of ``region``'s planned path,
    linearised as the co-simulated robot is: joint angles by the shared posture rule from the
    scan's start posture q0, and q0 as the nullspace target (the FMU's). For the comparison with
    the co-simulation along the real path (issue 21, item 7). ``path_T``: (s, 4, 4) poses (None =
    the planner's path of ``region``, as the co-simulation plans it)."""
    from robust_core.robot.posture import posture_at, start_posture

    from .poses import scan_path

    params = params or SimParams()
    path = scan_path(region, params)[0] if path_T is None else np.asarray(path_T, dtype=float).reshape(-1, 4, 4)
    q0 = start_posture(params, path).q0_rad
    w = 2 * np.pi / params.contact.motion_period_s
    out = []
    for i in range(len(path)):
        q = posture_at(params, path, i, q0)
        lm = build_loop(q, Kc=Kc, contact=True, delta_z_m=delta_z_m, e_reg_m=0.0, params=params, q_posture=q0)
        A_n = PAPER["moving_amplitude_m"].value * abs(float(path[i][2, 2]))
        if friction == "describing-function" and params.robot.friction_scale > 0:
            lm, _ = friction_damping_df(lm, w, A_n, params.robot.friction_scale)
        out.append(abs(surface_force_gain(lm, w, discrete=False)) * A_n)
    return np.asarray(out)
