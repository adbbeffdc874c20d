"""Everything ``robust analyse`` reports, as one plain dict (what analysis.json holds).

``analysis_summary`` runs the computations of this package at the paper's poses and settings,
and at the run's own setting (``this_setting``: whatever ``--set`` changed), and returns
JSON-ready numbers; the reports call it (or the functions it calls) directly.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from robust_core.paper_values import PAPER
from robust_core.params import DELTA_Z_MOVING_M, KC_MOVING, KC_STATIC, MotionParams, SimParams

from .damping import axis_modes, cartesian_modes, decoupled_zeta, min_rotor_inertia_for_sampled_stability
from .design import DesignSpec, design_stiffness, evaluate_design, paper_settings
from .loop import AXES, build_loop, kd_critical, kd_eq8
from .margins import margins_of
from .moving import moving_prediction
from .poses import scan_pose
from .steady_force import dforce_de, force_eq9, force_hunt_crossley, force_kelvin_voigt

__all__ = [
    "analysis_summary",
    "damping_at",
    "margins_table",
    "steady_force_summary",
    "design_summary",
    "setting_summary",
    "TISSUE_SWEEP_N_PER_M",
    "TISSUE_SWEEP_RANGE_N_PER_M",
    "MOVING_DELTA_Z_M",
    "STATIC_DELTA_Z_M",
]

TISSUE_SWEEP_RANGE_N_PER_M = (100.0, 5000.0)
"""Softest and stiffest tissue of the margin sweep (N/m), log-spaced between."""
TISSUE_SWEEP_N_PER_M = tuple(float(k) for k in np.geomspace(*TISSUE_SWEEP_RANGE_N_PER_M, 8))
"""Tissue stiffnesses of the margin sweep (N/m)."""
STATIC_DELTA_Z_M = MotionParams().delta_z_m
"""δz of the static scans (Fig. 8)."""
MOVING_DELTA_Z_M = DELTA_Z_MOVING_M
"""δz of the moving scans (Fig. 9)."""


def _f(x):
    return [float(v) for v in np.ravel(x)]


def damping_at(region: str, Kc, delta_z_m: float, params: SimParams) -> dict:
    """ζ per axis at the first pose of ``region``: eq. (8) vs critical for the actual Λ."""
    sp = scan_pose(region, params)
    free8 = build_loop(sp.q_rad, Kc=Kc, contact=False, params=params)
    Lam = free8.Lambda
    Kdc = kd_critical(Kc, Lam, params.impedance.damping_ratio)
    freec = build_loop(sp.q_rad, Kc=Kc, Kd=Kdc, contact=False, params=params)
    out = {
        "region": region,
        "pose_source": sp.source,
        "q_rad": _f(sp.q_rad),
        "T_B_U": sp.T_B_U.tolist(),
        "lambda_diag_kg": _f(np.diag(Lam)),
        "lambda_kg": Lam.tolist(),
        "Kc": _f(Kc),
    }
    out["zeta_eq8_task_space"] = _f(cartesian_modes(Lam, Kc, kd_eq8(Kc)).zeta)
    out["zeta_critical_task_space"] = _f(cartesian_modes(Lam, Kc, Kdc).zeta)
    out["zeta_eq8_decoupled"] = _f(decoupled_zeta(Kc, kd_eq8(Kc), Lam))
    for name, lm in (("eq8", free8), ("critical", freec)):
        c = axis_modes(lm)
        d = axis_modes(lm, discrete=True)
        out[f"zeta_{name}_joint_space"] = _f(c.zeta)
        out[f"zeta_{name}_sampled"] = _f(d.zeta)
        out[f"least_damped_zeta_{name}_joint_space"] = c.least_damped_zeta
        out[f"least_damped_zeta_{name}_sampled"] = d.least_damped_zeta
        out[f"sampled_stable_{name}"] = d.stable
        out[f"sampled_unstable_axes_{name}"] = list(d.unstable_axes)
        out[f"eigenvalues_{name}_rad_s"] = [[z.real, z.imag] for z in np.sort_complex(c.all_eigenvalues)]
    # hand criterion for the k axis (damper-dominated, one-cycle delay): Kd T / Λ_kk < 1
    Kd8 = 2 * np.sqrt(Kc[5])
    out["k_axis_sampled_damper_ratio_eq8"] = float(Kd8 * params.impedance.control_period_s / Lam[5, 5])
    out["k_axis_inertia_needed_for_eq8_kg_m2"] = float(Kd8 * params.impedance.control_period_s)
    out["rotor_inertia_per_joint_for_sampled_eq8_kg_m2"] = min_rotor_inertia_for_sampled_stability(
        sp.q_rad, Kc, params=params, hi_kg_m2=0.25, tol=1e-3
    )
    out["note"] = (
        "task_space: modes of Λ s² + Kd s + Kc; joint_space: the 7-DoF CasADi loop with the "
        "nullspace term; sampled: 1 kHz, ZOH, one-cycle delay, s = ln z / T. Modes are labelled "
        "with the axis carrying most of their kinetic energy; Λ couples x with j and y with i "
        "strongly here, so an overdamped label is a best match, while least_damped_zeta and the "
        "decoupled values (Kd_ii / 2√(Kc_i Λ_ii), = 1/√Λ_ii for eq. 8) are unambiguous."
    )
    return out


def margins_table(
    region: str, params: SimParams, tissue=TISSUE_SWEEP_N_PER_M, progress: Callable[[str], None] | None = None
) -> list[dict]:
    """z-loop margins for both Kc settings, eq. (8) and critical damping, free and across k_t."""
    sp = scan_pose(region, params)
    rows = []
    for setting, Kc, dz in (("static", KC_STATIC, STATIC_DELTA_Z_M), ("moving", KC_MOVING, MOVING_DELTA_Z_M)):
        Lam = build_loop(sp.q_rad, Kc=Kc, contact=False, params=params).Lambda
        for damping, Kd in (("eq8", kd_eq8(Kc)), ("critical", kd_critical(Kc, Lam))):
            for k in (None,) + tuple(tissue):
                lm = build_loop(
                    sp.q_rad, Kc=Kc, Kd=Kd, contact=k is not None, k_t=k, delta_z_m=dz, e_reg_m=0.0, params=params
                )
                m = margins_of(lm).as_dict()
                rows.append({"setting": setting, "damping": damping, "tissue_N_per_m": k, **m})
            if progress:
                progress(f"margins {setting}/{damping} done")
    return rows


def steady_force_summary(params: SimParams, region: str = "neck") -> dict:
    Kz = KC_STATIC[2]
    k_t = params.contact.tissue_stiffness_N_per_m
    e = params.contact.registration_error_m
    sp = scan_pose(region, params)
    lm = build_loop(sp.q_rad, Kc=KC_STATIC, contact=True, k_t=k_t, delta_z_m=STATIC_DELTA_Z_M, e_reg_m=e, params=params)
    dz = np.linspace(0.0, 0.1, 41)
    ee = np.linspace(-0.02, 0.02, 41)
    kk = np.geomspace(100, 5000, 41)
    return {
        "Kz_N_per_m": Kz,
        "delta_z_m": STATIC_DELTA_Z_M,
        "e_m": e,
        "k_t_N_per_m": k_t,
        "steady_force_eq9_N": float(force_eq9(Kz, STATIC_DELTA_Z_M, e)),
        "steady_force_compliant_N": float(force_kelvin_voigt(Kz, k_t, STATIC_DELTA_Z_M, e)),
        "steady_force_hunt_crossley_N": force_hunt_crossley(
            Kz, k_t, params.contact.hunt_crossley_exponent, STATIC_DELTA_Z_M, e
        ),
        "steady_force_full_robot_N": lm.F_eq_N,
        "dF_de_eq9_N_per_m": float(dforce_de(Kz)),
        "dF_de_compliant_N_per_m": float(dforce_de(Kz, k_t)),
        "moving_steady_force_compliant_N": float(force_kelvin_voigt(KC_MOVING[2], k_t, MOVING_DELTA_Z_M, e)),
        "curves": {
            "delta_z_m": _f(dz),
            "F_eq9_vs_delta_z": _f(force_eq9(Kz, dz, e)),
            "F_kv_vs_delta_z": _f(force_kelvin_voigt(Kz, k_t, dz, e)),
            "F_hc_vs_delta_z": [force_hunt_crossley(Kz, k_t, params.contact.hunt_crossley_exponent, d, e) for d in dz],
            "e_m": _f(ee),
            "F_eq9_vs_e": _f(force_eq9(Kz, STATIC_DELTA_Z_M, ee)),
            "F_kv_vs_e": _f(force_kelvin_voigt(Kz, k_t, STATIC_DELTA_Z_M, ee)),
            "k_t_N_per_m": _f(kk),
            "F_kv_vs_k_t": _f(force_kelvin_voigt(Kz, kk, STATIC_DELTA_Z_M, e)),
        },
    }


def setting_summary(params: SimParams, region: str = "neck") -> dict:
    """The run's own setting (params' Kc, damping mode and δz, what ``--set`` changes) at the
    first pose of ``region``, in contact with params' tissue: what the paper's two fixed
    settings are reported beside."""
    Kc = np.asarray(params.impedance.Kc, dtype=float)
    dz = params.motion.delta_z_m
    k_t, e = params.contact.tissue_stiffness_N_per_m, params.contact.registration_error_m
    sp = scan_pose(region, params)
    Lam = build_loop(sp.q_rad, Kc=Kc, contact=False, params=params).Lambda
    Kd = kd_eq8(Kc) if params.impedance.damping == "eq8" else kd_critical(Kc, Lam, params.impedance.damping_ratio)
    lm = build_loop(sp.q_rad, Kc=Kc, Kd=Kd, contact=True, delta_z_m=dz, params=params)
    return {
        "region": region,
        "Kc": _f(Kc),
        "delta_z_m": dz,
        "damping": params.impedance.damping,
        "k_t_N_per_m": k_t,
        "damping_ratio_decoupled": _f(decoupled_zeta(Kc, Kd, Lam)),
        "margins_contact": margins_of(lm).as_dict(),
        "steady_force_compliant_N": float(force_kelvin_voigt(Kc[2], k_t, dz, e)),
        "steady_force_full_robot_N": float(lm.F_eq_N),
    }


def design_summary(params: SimParams, spec: DesignSpec | None = None) -> dict:
    neck = build_loop(scan_pose("neck", params).q_rad, Kc=KC_STATIC, contact=False, params=params).Lambda[2, 2]
    chest = build_loop(scan_pose("chest", params).q_rad, Kc=KC_MOVING, contact=False, params=params).Lambda[2, 2]
    spec = spec or DesignSpec(
        inertia_kg=(float(neck),),
        tissue_damping_N_s_per_m=params.contact.tissue_damping_N_s_per_m,
        control_period_s=params.impedance.control_period_s,
    )
    res = design_stiffness(spec)
    chest_spec = DesignSpec(**{**spec.__dict__, "inertia_kg": (float(chest),)})
    chest_res = design_stiffness(chest_spec)
    return {
        "spec": {k: (list(v) if isinstance(v, tuple) else v) for k, v in spec.__dict__.items()},
        "optimum": res.as_dict(),
        "paper_settings": {
            name: {"Kz_N_per_m": K, "delta_z_m": dz, "d_z_N_s_per_m": d, **evaluate_design(spec, K, dz, d)}
            for name, (K, dz, d) in paper_settings(params).items()
        },
        "chest_pose": {"inertia_kg": float(chest), "optimum": chest_res.as_dict()},
    }


def analysis_summary(
    params: SimParams | None = None,
    progress: Callable[[str], None] | None = None,
    spec: DesignSpec | None = None,
    tissue_sweep=TISSUE_SWEEP_N_PER_M,
) -> dict:
    """All numbers of analysis.json (see stages/analyse.py for the file)."""
    params = (params or SimParams()).validate()
    say = progress or (lambda msg: None)
    static = damping_at("neck", KC_STATIC, STATIC_DELTA_Z_M, params)
    say("damping at the static neck pose")
    chest = damping_at("chest", KC_MOVING, MOVING_DELTA_Z_M, params)
    say("damping at the moving chest pose")
    sp = scan_pose("neck", params)
    m_static, m_crit = _static_margins(sp.q_rad, np.asarray(static["lambda_kg"]), params)
    say("margins at the static settings")
    table = margins_table("neck", params, tissue=tissue_sweep, progress=say)
    force = steady_force_summary(params)
    say("steady-state force")
    moving = {r: moving_prediction(r, params).as_dict() for r in ("chest", "neck")}
    say("moving body")
    design = design_summary(params, spec)
    say("stiffness design")
    this = setting_summary(params)
    say("the run's own setting")
    return {
        "axes": list(AXES),
        "pose": {"region": "neck", "source": sp.source, "T_B_U": sp.T_B_U.tolist()},
        "q_rad": static["q_rad"],
        "lambda_diag_kg": static["lambda_diag_kg"],
        "damping_ratio_eq8": static["zeta_eq8_task_space"],
        "damping_ratio_critical": static["zeta_critical_task_space"],
        "damping_ratio_eq8_decoupled": static["zeta_eq8_decoupled"],
        "damping_static_neck": static,
        "damping_moving_chest": chest,
        "damping_setting_static": params.impedance.damping,
        **_margin_keys(m_static, m_crit, table),
        **_force_and_moving_keys(force, moving),
        "paper": {
            k: {"value": PAPER[k].value, "spread": PAPER[k].spread, "low": PAPER[k].low, "high": PAPER[k].high}
            for k in (
                "static_mean_force_N",
                "static_surface_mean_force_range_N",
                "moving_mean_force_N",
                "moving_min_force_N",
                "moving_max_force_N",
            )
        },
        "design_optimum": design["optimum"],
        "design": design,
        "this_setting": this,
        "params": params.to_dict(),
    }


def _static_margins(q_rad: np.ndarray, Lam: np.ndarray, params: SimParams):
    """Margins in contact at the static settings: with the run's damping setting, and with
    damping critical for the Cartesian inertia ``Lam`` (kg, kg m^2)."""
    Kc = KC_STATIC
    Kd = kd_eq8(Kc) if params.impedance.damping == "eq8" else kd_critical(Kc, Lam, params.impedance.damping_ratio)
    lm = build_loop(q_rad, Kc=Kc, Kd=Kd, contact=True, delta_z_m=STATIC_DELTA_Z_M, params=params)
    lm_c = build_loop(q_rad, Kc=Kc, Kd=kd_critical(Kc, Lam), contact=True, delta_z_m=STATIC_DELTA_Z_M, params=params)
    return margins_of(lm), margins_of(lm_c)


def _margin_keys(m_static, m_crit, table) -> dict:
    return {
        "phase_margin_deg": m_static.as_dict()["phase_margin_deg"],
        "gain_margin_db": m_static.as_dict()["gain_margin_db"],
        "delay_margin_ms": m_static.as_dict()["delay_margin_ms"],
        "margins_static_contact": m_static.as_dict(),
        "margins_static_contact_critical": m_crit.as_dict(),
        "margins_loop_broken_at": "Cartesian wrench command along z_U (SISO; other axes and nullspace closed)",
        "margins_table": table,
        "margins_note": (
            "null margin = no crossing (|L| < 1 everywhere: phase and delay margin infinite); "
            "margins read only where open_loop_unstable_poles == 0; delay margin = min PM_i/ω_i "
            "over all gain crossovers"
        ),
    }


def _force_and_moving_keys(force: dict, moving: dict) -> dict:
    worst = min(moving.values(), key=lambda d: d["min_force_N"])
    return {
        "steady_force_eq9_N": force["steady_force_eq9_N"],
        "steady_force_compliant_N": force["steady_force_compliant_N"],
        "steady_force": force,
        "predicted_moving_min_force_N": worst["min_force_N"],
        "predicted_moving_force_amplitude_N": worst["amplitude_N"],
        "predicted_moving_std_N": worst["std_N"],
        "predicted_moving_mean_force_N": worst["mean_force_N"],
        "predicted_moving_region": worst["region"],
        "moving": moving,
        "moving_note": (
            "linear prediction around the series-spring mean: force = F0 + |G| A_n sin(ωt + φ); "
            "a sinusoid's std is its amplitude/√2, which is what is set beside the paper's "
            f"± {PAPER['moving_mean_force_N'].spread} N "
            "(a std over 6 runs on two surfaces that also holds the path's own variation); "
            "predicted_* is the region with the lower minimum"
        ),
    }
