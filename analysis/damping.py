"""Damping of the impedance loop per Cartesian axis: eq. (8) against damping critical for Λ(q).

Eq. (8), Kd = 2 Kc^(1/2), is critical only for unit inertia: for a decoupled axis with inertia
λ it gives ζ = 2√K / (2√(K λ)) = 1/√λ. Here the modes come from the eigenvalues of the
linearised closed loop (``analysis.loop``), each assigned to the Cartesian axis that carries
most of its kinetic energy (|δx_i|² Λ_ii of its eigenvector); an axis gets two eigenvalues
s1, s2 (a conjugate pair or two real roots) and ζ = -(s1 + s2) / (2 √(s1 s2)), ω_n = √(s1 s2),
which reads the same for under- and overdamped pairs.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import linear_sum_assignment

from .loop import AXES, LoopModel, continuous_closed_loop, discrete_closed_loop

__all__ = ["AxisModes", "axis_modes", "cartesian_modes", "decoupled_zeta", "zeta_from_pair", "sampled_damper_stable"]


@dataclass(frozen=True)
class AxisModes:
    """Per-axis (x y z i j k) damping ratio, natural frequency (rad/s) and the assigned eigenvalues."""

    zeta: np.ndarray
    wn_rad_s: np.ndarray
    eigenvalues: np.ndarray
    """(6, 2) complex, continuous-time (rad/s)."""
    all_eigenvalues: np.ndarray
    stable: bool
    unstable_axes: tuple[str, ...]
    discrete: bool

    @property
    def least_damped_zeta(self) -> float:
        """Smallest ζ over all oscillatory (complex) modes, 1 if none: unambiguous, unlike the
        axis labels of overdamped (real) roots of a coupled system."""
        s = self.all_eigenvalues
        osc = s[np.abs(s.imag) > 1e-9 * np.maximum(1.0, np.abs(s))]
        return float(min(1.0, np.min(-osc.real / np.abs(osc)))) if osc.size else 1.0

    def as_dict(self) -> dict:
        return {
            "axes": list(AXES),
            "zeta": [float(z) for z in self.zeta],
            "wn_rad_s": [float(w) for w in self.wn_rad_s],
            "least_damped_zeta": self.least_damped_zeta,
            "stable": bool(self.stable),
            "unstable_axes": list(self.unstable_axes),
            "discrete": self.discrete,
        }


def zeta_from_pair(s1: complex, s2: complex) -> tuple[float, float]:
    """(ζ, ω_n) of the second-order factor (s - s1)(s - s2) = s² + 2ζω_n s + ω_n²."""
    prod = (s1 * s2).real
    wn = float(np.sqrt(abs(prod)))
    if wn == 0.0:
        return float("nan"), 0.0
    return float(-(s1 + s2).real / (2.0 * wn)), wn


def decoupled_zeta(Kc, Kd, Lambda) -> np.ndarray:
    """ζ_i = Kd_ii / (2 √(Kc_i Λ_ii)): each axis alone with its diagonal inertia (hand formula)."""
    Kc = np.asarray(Kc, float)
    Kd = np.asarray(Kd, float)
    Kd = np.diag(Kd) if Kd.ndim == 2 else Kd
    return Kd / (2.0 * np.sqrt(Kc * np.diag(Lambda)))


def _pair_modes(s: np.ndarray, shapes: np.ndarray) -> list[tuple[int, int]]:
    """Group eigenvalues into second-order modes: conjugate pairs, and real roots paired by the
    similarity of their (energy-weighted) Cartesian shapes (both roots of an overdamped mode
    move the same way)."""
    n = len(s)
    used = np.zeros(n, dtype=bool)
    modes: list[tuple[int, int]] = []
    tol = 1e-9 * max(1.0, float(np.max(np.abs(s))))
    for a in range(n):
        if used[a] or abs(s[a].imag) <= tol:
            continue
        b = int(np.argmin(np.abs(s - s[a].conj()) + used * 1e300 + (np.arange(n) == a) * 1e300))
        used[a] = used[b] = True
        modes.append((a, b))
    real = [i for i in range(n) if not used[i]]
    unit = shapes / np.maximum(np.linalg.norm(shapes, axis=0, keepdims=True), 1e-300)
    cand = []
    for ia, a in enumerate(real):
        for b in real[ia + 1 :]:
            cand.append((abs(np.vdot(unit[:, a], unit[:, b])), a, b))
    for _, a, b in sorted(cand, reverse=True):
        if not used[a] and not used[b]:
            used[a] = used[b] = True
            modes.append((a, b))
    return modes


def _assign(s: np.ndarray, dx: np.ndarray, lam_diag: np.ndarray, total: np.ndarray):
    """Assign modes to axes by kinetic-energy participation |δx_i|² Λ_ii / (total energy)."""
    weights = np.sqrt(lam_diag)[:, None]
    part = np.abs(dx) ** 2 * lam_diag[:, None] / np.maximum(total, 1e-300)
    modes = _pair_modes(s, dx * weights)
    P = np.array([[part[i, a] + part[i, b] for (a, b) in modes] for i in range(6)])
    rows, cols = linear_sum_assignment(-P)
    pairs = np.zeros((6, 2), dtype=complex)
    for r, c in zip(rows, cols):
        a, b = modes[c]
        pairs[r] = (s[a], s[b])
    return pairs


def _summary(pairs: np.ndarray, s_all: np.ndarray, stable: bool, discrete: bool) -> AxisModes:
    zeta = np.empty(6)
    wn = np.empty(6)
    for a in range(6):
        zeta[a], wn[a] = zeta_from_pair(pairs[a, 0], pairs[a, 1])
    unstable = tuple(AXES[a] for a in range(6) if np.any(pairs[a].real >= 0))
    return AxisModes(
        zeta=zeta,
        wn_rad_s=wn,
        eigenvalues=pairs,
        all_eigenvalues=s_all,
        stable=stable,
        unstable_axes=unstable,
        discrete=discrete,
    )


def axis_modes(lm: LoopModel, discrete: bool = False) -> AxisModes:
    """Eigenvalues of the joint-space closed loop (continuous, or the 1 kHz sampled loop mapped by
    s = ln z / T) assigned to the axes x y z i j k; the rest are nullspace posture and delay modes."""
    sys = discrete_closed_loop(lm) if discrete else continuous_closed_loop(lm)
    ev, V = np.linalg.eig(np.asarray(sys.A))
    if discrete:
        stable = bool(np.all(np.abs(ev) < 1.0))
        keep = np.abs(ev) > 1e-8  # pure-delay poles at z = 0 have no continuous counterpart
        ev, V = ev[keep], V[:, keep]
        s = np.log(ev.astype(complex)) / lm.dt
    else:
        stable = bool(np.all(ev.real < 0.0))
        s = ev
    Vq = V[:7, :]
    dx = lm.J @ Vq
    total = np.real(np.einsum("im,ij,jm->m", Vq.conj(), lm.M, Vq))
    return _summary(_assign(s, dx, np.diag(lm.Lambda), total), s, stable, discrete)


def cartesian_modes(Lambda: np.ndarray, Kc, Kd) -> AxisModes:
    """Modes of Λ ẍ + Kd ẋ + Kc x = 0 (the task-space model alone, no nullspace, continuous)."""
    Kc = np.diag(np.asarray(Kc, float))
    Kd = np.asarray(Kd, float)
    Kd = np.diag(Kd) if Kd.ndim == 1 else Kd
    A = np.block([[np.zeros((6, 6)), np.eye(6)], [-np.linalg.solve(Lambda, Kc), -np.linalg.solve(Lambda, Kd)]])
    ev, V = np.linalg.eig(A)
    dx = V[:6, :]
    total = np.real(np.einsum("im,ij,jm->m", dx.conj(), Lambda, dx))
    return _summary(_assign(ev, dx, np.diag(Lambda), total), ev, bool(np.all(ev.real < 0)), False)


def sampled_damper_stable(Kd: float, inertia: float, dt: float) -> bool:
    """Hand criterion for one axis dominated by its damper, sampled with a one-cycle delay:
    v_{k+1} = v_k - a v_{k-1}, a = Kd T / λ; stable iff a < 1 (roots of z² - z + a)."""
    return Kd * dt / inertia < 1.0


def min_rotor_inertia_for_sampled_stability(
    q_rad, Kc, Kd=None, joint: int | None = None, params=None, hi_kg_m2: float = 1.0, tol: float = 1e-4
) -> float:
    """Smallest reflected rotor inertia on ``joint`` (0-based; None = the same on every joint) that makes the 1 kHz
    sampled loop stable in free space (bisection on the full model); inf if even ``hi`` fails,
    0 if the URDF model is stable as it is. A what-if: the shared Panda model has no rotor inertia."""
    from .loop import build_loop

    def stable(a: float) -> bool:
        arm = np.full(7, a) if joint is None else np.zeros(7)
        if joint is not None:
            arm[joint] = a
        lm = build_loop(q_rad, Kc=Kc, Kd=Kd, contact=False, params=params, rotor_inertia_kg_m2=arm)
        return axis_modes(lm, discrete=True).stable

    if stable(0.0):
        return 0.0
    if not stable(hi_kg_m2):
        return float("inf")
    lo, hi = 0.0, hi_kg_m2
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if stable(mid) else (mid, hi)
    return hi
