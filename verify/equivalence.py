"""Analysis ≡ co-simulation: the linear analysis (``analysis``) and the PandaImpedance FMU on ONE plant.

Above both ``analysis`` and ``cosim`` (it compares them; neither imports the other). The same
:class:`robust_core.params.SimParams` (incl. ``robot.torque_delay_ticks`` and
``robot.friction_scale``) feeds both sides; what is compared (tests/test_equivalence.py):

- ``cosim.panda_alone.fmu_min_stable_armature`` (the FMU alone, bisection on short runs)
  against ``analysis.damping.min_rotor_inertia_for_sampled_stability`` (eigenvalues of the
  sampled linear loop).
- ``cosim.panda_alone.fmu_step_response`` (a δ step of the reference along z_U in free space):
  its overshoot against :func:`overshoot_from_zeta` of the analysis's ζ_z.
- :func:`armature_study`: the armature swept (0.01-0.3 kg m²) through the analysis (Λ_zz, ζ,
  margins, steady and moving forces) and, optionally, the FMU (stability, step overshoot).

``robust study armature --out DIR`` writes ``DIR/armature_study.json``.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

from cosim.panda_alone import fmu_is_stable, fmu_min_stable_armature, fmu_step_response
from robust_core.errors import UserError
from robust_core.io.atomic import atomic_write_text
from robust_core.params import KC_STATIC, SimParams

__all__ = ["overshoot_from_zeta", "armature_study", "ARMATURE_SWEEP_KG_M2"]

ARMATURE_SWEEP_KG_M2 = (0.01, 0.02, 0.03, 0.05, 0.1, 0.2, 0.3)
"""Reflected rotor inertias of the armature study (kg m²): the issue's 0.01-0.3 range around the
0.1 default (MuJoCo Menagerie) and Drake's FR3 values 0.21-0.61."""


def overshoot_from_zeta(zeta: float) -> float:
    """Fractional overshoot of a second-order step: exp(-π ζ/√(1-ζ²)), 0 for ζ >= 1."""
    return math.exp(-math.pi * zeta / math.sqrt(1.0 - zeta * zeta)) if zeta < 1.0 else 0.0


def _analysis_row(params: SimParams, arm: float, q_static, region: str) -> dict[str, Any]:
    from analysis.damping import axis_modes
    from analysis.loop import build_loop
    from analysis.margins import margins_of
    from analysis.moving import moving_prediction
    from analysis.steady_force import force_kelvin_voigt

    p = params.with_values({"impedance.joint_armature_kg_m2": (arm,) * 7})
    free = build_loop(q_static, Kc=KC_STATIC, contact=False, params=p)
    modes = axis_modes(free, discrete=True)
    lm = build_loop(q_static, Kc=KC_STATIC, contact=True, delta_z_m=p.motion.delta_z_m, e_reg_m=0.0, params=p)
    mov = moving_prediction(region, p)
    k_t = p.contact.tissue_stiffness_N_per_m
    return {
        "armature_kg_m2": arm,
        "lambda_zz_kg": float(free.Lambda[2, 2]),
        "lambda_kk_kg_m2": float(free.Lambda[5, 5]),
        "zeta_z_decoupled": float(2 * math.sqrt(KC_STATIC[2]) / (2 * math.sqrt(KC_STATIC[2] * free.Lambda[2, 2]))),
        "zeta_sampled": [float(z) for z in modes.zeta],
        "least_damped_zeta_sampled": modes.least_damped_zeta,
        "sampled_stable_free": modes.stable,
        "margins_static_contact": margins_of(lm).as_dict(),
        "steady_force_full_robot_N": float(lm.F_eq_N),
        "steady_force_series_springs_N": float(force_kelvin_voigt(KC_STATIC[2], k_t, p.motion.delta_z_m)),
        f"moving_{region}": mov.as_dict(),
    }


def armature_study(
    out: str | Path | None = None,
    armatures=ARMATURE_SWEEP_KG_M2,
    params: SimParams | None = None,
    fmu: str | Path | None = None,
    region: str = "neck",
    moving_region: str = "chest",
    progress: Callable[[str], None] | None = None,
) -> dict[str, Any]:
    """The armature swept through the analysis (and the FMU when ``fmu`` is given) at the first
    pose of ``region`` (static settings) and the moving prediction on ``moving_region``."""
    from analysis.damping import min_rotor_inertia_for_sampled_stability
    from analysis.poses import scan_pose

    params = (params or SimParams()).validate()
    arms = [float(a) for a in armatures]
    if not arms or any(not (math.isfinite(a) and a >= 0) for a in arms):
        raise UserError(f"armature values must be finite and >= 0 kg m^2, got {list(armatures)!r}")
    say = progress or (lambda msg: None)
    q = scan_pose(region, params).q_rad
    rows = []
    for a in arms:
        row = _analysis_row(params, a, q, moving_region)
        if fmu is not None:
            p = params.with_values({"impedance.joint_armature_kg_m2": (a,) * 7, "impedance.Kc": KC_STATIC})
            row["fmu_stable_free"] = fmu_is_stable(fmu, p, q)
            if row["fmu_stable_free"]:
                _, z = fmu_step_response(fmu, p, q)
                row["fmu_step_overshoot"] = float(z.max() - 1.0)
        rows.append(row)
        say(f"armature {a:g} kg m^2 done")
    res = {
        "region": region,
        "moving_region": moving_region,
        "rows": rows,
        "analysis_min_stable_armature_kg_m2": min_rotor_inertia_for_sampled_stability(
            q, KC_STATIC, params=params, hi_kg_m2=0.3, tol=5e-4
        ),
        "robot": {"torque_delay_ticks": params.robot.torque_delay_ticks, "friction_scale": params.robot.friction_scale},
        "note": "free-space sampled loop (ζ, stability) and contact margins at the static settings "
        "(Kc = KC_STATIC, δz = motion.delta_z_m); moving: the linear moving prediction "
        "(KC_MOVING, 80 mm) on moving_region; all at params' robot chain",
    }
    if fmu is not None:
        res["fmu_min_stable_armature_kg_m2"] = fmu_min_stable_armature(fmu, params, q, hi=0.3)
    if out is not None:
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        atomic_write_text(out / "armature_study.json", json.dumps(res, indent=2, sort_keys=True, default=float))
    return res
