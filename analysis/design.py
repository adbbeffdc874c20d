"""Stiffness design along z_U: a CasADi NLP choosing Kz, δz and the z damping d_z.

The force must stay inside a band [F_lo, F_hi] for every tissue stiffness in a range, every
registration error in ±e_max and the body's motion (amplitude A, period T), under a phase margin
and a damping-ratio floor. The model per scenario is the z axis alone: inertia λ (Λ_zz at the
paper's scan poses), the controller Kz, d_z sampled with a one-cycle delay plus ZOH (a pure delay
of 1.5 T_s), the tissue k_t, c_t in contact:
  steady force    F0 = Kz k_t (δz - e)/(Kz + k_t)                      (series springs, eq. 9)
  motion          G(jω) = (k_t + jωc_t)(Kz - λω² + jωd_z)/(Kz + k_t - λω² + jω(d_z + c_t))
  force range     F0 ∓ |G(jω)| A_n inside [F_lo + t, F_hi - t]
  damping         free: ζ = d_z / (2√(Kz λ)) >= ζ_min (the impedance's own damping, what eq. 8 sets);
                  optionally also in contact, (d_z + c_t) / (2 √((Kz + k_t) λ)) >= ζ_min — with 25 mm
                  of motion that makes the band infeasible: damping that stiff resists the body
  phase margin    |1 + L(jω_i)| >= 2 sin(PM_min / 2) on a frequency grid, L = (Kz + jωd_z) e^{-jωτ}/(k_t - λω² + jωc_t)
(the last is the modulus-margin form: a Nyquist curve outside that circle around -1 has at least
PM_min at every gain crossover — slightly conservative, and smooth for the NLP). The objective
maximises t, the distance of the worst-case force from the band's edges. ``ipopt`` solves it.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from robust_core.errors import UserError
from robust_core.paper_values import PAPER
from robust_core.params import (
    DELTA_Z_MOVING_M,
    KC_MOVING,
    KC_STATIC,
    ContactParams,
    ImpedanceParams,
    MotionParams,
    SimParams,
)

__all__ = ["DesignSpec", "DesignResult", "design_stiffness", "evaluate_design", "feasible_map", "paper_settings"]


@dataclass(frozen=True)
class DesignSpec:
    """Inputs of the design; SI units (N, m, s, N/m)."""

    force_band_N: tuple[float, float] = (3.0, 10.0)
    tissue_stiffness_range_N_per_m: tuple[float, float] = (300.0, 1500.0)
    registration_error_m: float = 0.005
    motion_amplitude_m: float = PAPER["moving_amplitude_m"].value
    motion_period_s: float = ContactParams.motion_period_s
    phase_margin_min_deg: float = 45.0
    zeta_min: float = 0.7
    zeta_in_contact: bool = False
    """Also require ζ_min for the robot-on-tissue mode (see the module doc)."""
    inertia_kg: tuple[float, ...] = (6.0,)
    """λ of the z axis at the poses to cover (kg); ``design_stiffness_at_poses`` fills it from Λ_zz."""
    tissue_damping_N_s_per_m: float = ContactParams.tissue_damping_N_s_per_m
    control_period_s: float = ImpedanceParams.control_period_s
    Kz_bounds_N_per_m: tuple[float, float] = (10.0, 3000.0)
    delta_z_bounds_m: tuple[float, float] = (0.002, 0.100)
    """δz is bounded by how far the reference may be put into the body (here 100 mm)."""
    d_z_bounds_N_s_per_m: tuple[float, float] = (0.0, 1000.0)
    n_tissue: int = 5
    n_freq: int = 60

    def validate(self) -> "DesignSpec":
        lo, hi = self.force_band_N
        if not (np.isfinite(lo) and np.isfinite(hi)) or lo < 0 or hi <= lo:
            raise UserError(f"force band must be 0 <= F_lo < F_hi (N), got {self.force_band_N} (empty band)")
        klo, khi = self.tissue_stiffness_range_N_per_m
        if not (np.isfinite(klo) and np.isfinite(khi)):
            raise UserError(f"tissue stiffness range must be finite, got {self.tissue_stiffness_range_N_per_m}")
        if klo < 0 or khi < 0:
            raise UserError(f"tissue stiffness must not be negative, got {self.tissue_stiffness_range_N_per_m}")
        if klo == 0:
            raise UserError("tissue stiffness of zero in the range: no contact force can build up on it")
        if khi < klo:
            raise UserError(f"tissue stiffness range is empty: {self.tissue_stiffness_range_N_per_m}")
        for name, v in (
            ("registration error", self.registration_error_m),
            ("motion amplitude", self.motion_amplitude_m),
        ):
            if not np.isfinite(v) or v < 0:
                raise UserError(f"{name} must be >= 0 m, got {v!r}")
        if not (np.isfinite(self.motion_period_s) and self.motion_period_s > 0):
            raise UserError(f"motion period must be > 0 s, got {self.motion_period_s!r}")
        if not (0 < self.phase_margin_min_deg < 180):
            raise UserError(f"phase margin floor must be in (0, 180) deg, got {self.phase_margin_min_deg!r}")
        if not (self.zeta_min >= 0):
            raise UserError(f"damping-ratio floor must be >= 0, got {self.zeta_min!r}")
        if len(self.inertia_kg) == 0 or any(not (np.isfinite(m) and m > 0) for m in self.inertia_kg):
            raise UserError(f"z inertia must be > 0 kg, got {self.inertia_kg}")
        return self

    @property
    def tissue_grid(self) -> np.ndarray:
        klo, khi = self.tissue_stiffness_range_N_per_m
        return np.geomspace(klo, khi, self.n_tissue) if khi > klo else np.array([klo])

    @property
    def freq_grid(self) -> np.ndarray:
        return np.logspace(-1, np.log10(np.pi / self.control_period_s) - 1e-3, self.n_freq)


@dataclass
class DesignResult:
    Kz_N_per_m: float
    delta_z_m: float
    d_z_N_s_per_m: float
    band_distance_N: float
    """t: worst-case distance of the force from the band's edges (N; < 0 = outside)."""
    success: bool
    status: str
    checks: dict = field(default_factory=dict)

    def as_dict(self) -> dict:
        return {
            "Kz_N_per_m": self.Kz_N_per_m,
            "delta_z_m": self.delta_z_m,
            "delta_z_mm": self.delta_z_m * 1e3,
            "d_z_N_s_per_m": self.d_z_N_s_per_m,
            "band_distance_N": self.band_distance_N,
            "success": self.success,
            "status": self.status,
            "checks": self.checks,
        }


def _force_terms(Kz, dz, d, k, c, lam, e, A, w, sqrt):
    """F0 and |G(jω)| A for one scenario (works on numpy and CasADi)."""
    F0 = Kz * k * (dz - e) / (Kz + k)
    # (k + jwc)(Kz - λw² + jwd) / (Kz + k - λw² + jw(d + c))
    ar, ai = k, w * c
    br, bi = Kz - lam * w**2, w * d
    nr, ni = ar * br - ai * bi, ar * bi + ai * br
    dr, di = Kz + k - lam * w**2, w * (d + c)
    g = sqrt((nr**2 + ni**2) / (dr**2 + di**2))
    return F0, g * A


def _nyquist_dist2(Kz, d, k, c, lam, w, tau, cos, sin):
    """|1 + L(jω)|², L = (Kz + jωd) e^{-jωτ} / (k - λω² + jωc)."""
    pr, pi_ = k - lam * w**2, w * c
    nr, ni = Kz * cos(w * tau) + w * d * sin(w * tau), w * d * cos(w * tau) - Kz * sin(w * tau)
    # (P + N)/P, |.|² = |P + N|² / |P|²
    return ((pr + nr) ** 2 + (pi_ + ni) ** 2) / (pr**2 + pi_**2)


def evaluate_design(spec: DesignSpec, Kz: float, delta_z: float, d_z: float) -> dict:
    """Worst cases of one setting against ``spec`` (numpy; what the feasible map and checks use)."""
    spec.validate()
    lo, hi = spec.force_band_N
    w_m = 2 * np.pi / spec.motion_period_s
    tau = 1.5 * spec.control_period_s
    c = spec.tissue_damping_N_s_per_m
    fmin, fmax, zmin, dmin = np.inf, -np.inf, np.inf, np.inf
    for lam in spec.inertia_kg:
        zmin = min(zmin, d_z / (2 * np.sqrt(Kz * lam)))
        w = spec.freq_grid
        dmin = min(dmin, float(np.min(_nyquist_dist2(Kz, d_z, 0.0, 0.0, lam, w, tau, np.cos, np.sin))))
        for k in spec.tissue_grid:
            if spec.zeta_in_contact:
                zmin = min(zmin, (d_z + c) / (2 * np.sqrt((Kz + k) * lam)))
            dmin = min(dmin, float(np.min(_nyquist_dist2(Kz, d_z, k, c, lam, w, tau, np.cos, np.sin))))
            for e in (-spec.registration_error_m, spec.registration_error_m):
                F0, amp = _force_terms(Kz, delta_z, d_z, k, c, lam, e, spec.motion_amplitude_m, w_m, np.sqrt)
                fmin, fmax = min(fmin, F0 - amp), max(fmax, F0 + amp)
    need = 2 * np.sin(np.radians(spec.phase_margin_min_deg) / 2)
    tol = 1e-6  # ipopt meets active constraints to ~1e-8; do not call the optimum infeasible for it
    dist = float(np.sqrt(dmin))
    band_ok = bool(fmin >= lo - tol and fmax <= hi + tol)
    zeta_ok = bool(zmin >= spec.zeta_min - tol)
    margin_ok = bool(dist >= need - tol)
    return {
        "F_min_N": float(fmin),
        "F_max_N": float(fmax),
        "zeta_min": float(zmin),
        "nyquist_distance_min": dist,
        "nyquist_distance_needed": float(need),
        "band_ok": band_ok,
        "zeta_ok": zeta_ok,
        "margin_ok": margin_ok,
        "feasible": band_ok and zeta_ok and margin_ok,
    }


# long: one NLP read top to bottom (scaled unknowns, the damping and Nyquist constraints per inertia,
# tissue and frequency, the solve, the result); ruff format spreads its calls over more lines
def design_stiffness(spec: DesignSpec | None = None) -> DesignResult:
    """Solve the NLP of the module doc with ipopt."""
    spec = (spec or DesignSpec()).validate()
    lo, hi = spec.force_band_N
    w_m = 2 * np.pi / spec.motion_period_s
    tau = 1.5 * spec.control_period_s
    c = spec.tissue_damping_N_s_per_m
    need2 = (2 * np.sin(np.radians(spec.phase_margin_min_deg) / 2)) ** 2
    # scaled unknowns keep ipopt well conditioned: Kz/1000, δz/0.1, d/100
    x = ca.SX.sym("x", 4)
    Kz, dz, d, t = 1000 * x[0], 0.1 * x[1], 100 * x[2], x[3]
    g, lbg, ubg = [], [], []
    for lam in spec.inertia_kg:
        g.append(d / (2 * ca.sqrt(Kz * lam)) - spec.zeta_min)
        lbg.append(0.0)
        ubg.append(ca.inf)
        for w in spec.freq_grid:
            g.append(_nyquist_dist2(Kz, d, 0.0, 0.0, lam, w, tau, ca.cos, ca.sin) - need2)
            lbg.append(0.0)
            ubg.append(ca.inf)
        for k in spec.tissue_grid:
            if spec.zeta_in_contact:
                g.append((d + c) / (2 * ca.sqrt((Kz + k) * lam)) - spec.zeta_min)
                lbg.append(0.0)
                ubg.append(ca.inf)
            for w in spec.freq_grid:
                g.append(_nyquist_dist2(Kz, d, k, c, lam, w, tau, ca.cos, ca.sin) - need2)
                lbg.append(0.0)
                ubg.append(ca.inf)
            for e in (-spec.registration_error_m, spec.registration_error_m):
                F0, amp = _force_terms(Kz, dz, d, k, c, lam, e, spec.motion_amplitude_m, w_m, ca.sqrt)
                g += [F0 - amp - lo - t, hi - t - F0 - amp]
                lbg += [0.0, 0.0]
                ubg += [ca.inf, ca.inf]
    (klo, khi), (dlo, dhi), (clo, chi) = spec.Kz_bounds_N_per_m, spec.delta_z_bounds_m, spec.d_z_bounds_N_s_per_m
    lbx = [klo / 1000, dlo / 0.1, clo / 100, -ca.inf]
    ubx = [khi / 1000, dhi / 0.1, chi / 100, ca.inf]
    nlp = {"x": x, "f": -t, "g": ca.vertcat(*g)}
    solver = ca.nlpsol(
        "stiffness_design",
        "ipopt",
        nlp,
        {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes", "ipopt.max_iter": 500},
    )
    best = None
    # a few starts: the band constraints are not convex in (Kz, δz)
    for x0 in ([0.2, 0.4, 0.3, 0.0], [0.1, 0.8, 0.3, 0.0], [0.05, 0.95, 0.2, 0.0]):
        sol = solver(x0=x0, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
        ok = solver.stats()["success"]
        xs = np.asarray(sol["x"]).ravel()
        if best is None or (ok and (not best[1] or xs[3] > best[0][3])):
            best = (xs, ok, solver.stats()["return_status"])
    xs, ok, status = best
    res = DesignResult(
        Kz_N_per_m=float(1000 * xs[0]),
        delta_z_m=float(0.1 * xs[1]),
        d_z_N_s_per_m=float(100 * xs[2]),
        band_distance_N=float(xs[3]),
        success=bool(ok),
        status=str(status),
    )
    res.checks = evaluate_design(spec, res.Kz_N_per_m, res.delta_z_m, res.d_z_N_s_per_m)
    return res


def paper_settings(params: SimParams | None = None) -> dict[str, tuple[float, float, float]]:
    """(Kz, δz, d_z) of the paper's static (Fig. 8) and moving (Fig. 9) scans, d_z from eq. (8)."""
    return {
        "static (Fig. 8)": (KC_STATIC[2], MotionParams().delta_z_m, 2 * np.sqrt(KC_STATIC[2])),
        "moving (Fig. 9)": (KC_MOVING[2], DELTA_Z_MOVING_M, 2 * np.sqrt(KC_MOVING[2])),
    }


def feasible_map(
    spec: DesignSpec, Kz_grid: np.ndarray, dz_grid: np.ndarray, d_grid: np.ndarray | None = None
) -> np.ndarray:
    """Boolean (len(dz_grid), len(Kz_grid)): some d_z in ``d_grid`` meets every constraint."""
    spec.validate()
    d_grid = np.linspace(0.0, 300.0, 31) if d_grid is None else np.asarray(d_grid, float)
    lo, hi = spec.force_band_N
    w_m = 2 * np.pi / spec.motion_period_s
    tau = 1.5 * spec.control_period_s
    c = spec.tissue_damping_N_s_per_m
    need2 = (2 * np.sin(np.radians(spec.phase_margin_min_deg) / 2)) ** 2
    K = np.asarray(Kz_grid, float)[None, :, None]
    D = d_grid[None, None, :]
    Z = np.asarray(dz_grid, float)[:, None, None]
    ok = np.ones((len(dz_grid), len(Kz_grid), len(d_grid)), dtype=bool)
    w = spec.freq_grid[:, None, None, None]
    for lam in spec.inertia_kg:
        ok &= D / (2 * np.sqrt(K * lam)) >= spec.zeta_min
        ok &= np.all(_nyquist_dist2(K, D, 0.0, 0.0, lam, w, tau, np.cos, np.sin) >= need2, axis=0)
        for k in spec.tissue_grid:
            if spec.zeta_in_contact:
                ok &= (D + c) / (2 * np.sqrt((K + k) * lam)) >= spec.zeta_min
            ok &= np.all(_nyquist_dist2(K, D, k, c, lam, w, tau, np.cos, np.sin) >= need2, axis=0)
            for e in (-spec.registration_error_m, spec.registration_error_m):
                F0, amp = _force_terms(K, Z, D, k, c, lam, e, spec.motion_amplitude_m, w_m, np.sqrt)
                ok &= (F0 - amp >= lo) & (F0 + amp <= hi)
    return ok.any(axis=2)
