"""Steady-state contact force along z_U: eq. (9) and the tissue's compliance in series.

Eq. (9) as the paper writes it, F = Kz (δz - e), holds for a rigid surface. With a tissue of
stiffness k_t the probe sinks in by d and the spring of the controller is shortened by d:
Kz (δz - e - d) = F_t(d). Kelvin-Voigt at rest, F_t = k_t d, gives the closed form
F = Kz k_t (δz - e) / (Kz + k_t); Hunt-Crossley at rest, F_t = k d^n, is solved numerically
(``scipy.optimize.brentq``). e is the registration error of eq. (9): + means the true skin lies
deeper than the registered one. Forces in N, lengths in m, stiffness in N/m (N/m^n for HC).
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import brentq

from robust_core.errors import UserError

__all__ = ["force_eq9", "force_kelvin_voigt", "force_hunt_crossley", "dforce_de", "check_stiffness"]


def check_stiffness(value, name: str, allow_zero: bool = False) -> np.ndarray:
    v = np.asarray(value, dtype=float)
    if not np.all(np.isfinite(v)):
        raise UserError(f"{name} must be finite, got {value!r}")
    if np.any(v < 0):
        raise UserError(f"{name} must not be negative (a negative stiffness), got {value!r}")
    if not allow_zero and np.any(v == 0):
        raise UserError(f"{name} must be > 0, got {value!r} (zero stiffness: no contact force can build up)")
    return v


def force_eq9(Kz, delta_z, e=0.0):
    """Eq. (9): F = Kz (δz - e), clipped at 0 when δz <= e (contact lost)."""
    Kz = check_stiffness(Kz, "Kz")
    return np.maximum(Kz * (np.asarray(delta_z, float) - np.asarray(e, float)), 0.0)


def force_kelvin_voigt(Kz, k_t, delta_z, e=0.0):
    """Controller spring Kz in series with the tissue k_t: F = Kz k_t (δz - e)/(Kz + k_t), >= 0."""
    Kz = check_stiffness(Kz, "Kz")
    k_t = check_stiffness(k_t, "tissue stiffness k_t")
    return np.maximum(Kz * k_t * (np.asarray(delta_z, float) - np.asarray(e, float)) / (Kz + k_t), 0.0)


def force_hunt_crossley(Kz: float, k: float, n: float, delta_z: float, e: float = 0.0) -> float:
    """Static Hunt-Crossley contact (F = k d^n) in series with Kz: root of Kz (δz - e - d) = k d^n."""
    Kz = float(check_stiffness(Kz, "Kz"))
    k = float(check_stiffness(k, "tissue stiffness k (Hunt-Crossley)"))
    if not (np.isfinite(n) and n > 0):
        raise UserError(f"Hunt-Crossley exponent must be > 0, got {n!r}")
    gap = float(delta_z) - float(e)
    if gap <= 0:
        return 0.0
    d = brentq(lambda d: Kz * (gap - d) - k * d**n, 0.0, gap, xtol=1e-15, rtol=1e-14)
    return float(k * d**n)


def dforce_de(Kz, k_t=None):
    """Sensitivity dF/de (N/m): -Kz for eq. (9), -Kz k_t/(Kz + k_t) with the tissue in series."""
    Kz = check_stiffness(Kz, "Kz")
    if k_t is None:
        return -Kz
    k_t = check_stiffness(k_t, "tissue stiffness k_t")
    return -Kz * k_t / (Kz + k_t)
