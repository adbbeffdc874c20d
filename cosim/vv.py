"""The comparison as validation standards make it (issue 21, item 9): ASME V&V 20-2009's
comparison error and validation uncertainty per paper row, and a credibility summary organised
by ASME V&V 40-2018's factors.

V&V 20 (Sec. 2): E = S - D, the simulation's value S (here the default branch's median) minus
the experiment's D (the paper's number), and u_val = √(u_num² + u_input² + u_D²). |E| ≤ k u_val
(k = 2 here, about 95 %) means the model error δ_model = E ± u_val cannot be told from zero with
this evidence; |E| > k u_val is a model error resolved by the comparison.

- u_num = √(u_mc² + u_step²): u_mc the Monte Carlo's own sampling error of S (the normal
  approximation of the median's standard error from the band), u_step the communication-step
  error of the co-simulated statistics (calculation verification): the nominal experiments run at
  the step h and again at h/2 (cosim.validation.run_sets), δ = S_h - S_h/2, and with the master's
  observed order p = 1 (inputs held between communication points: a first-order scheme)
  Richardson's estimate of S_h's error is |δ| / (2^p - 1) = |δ|, taken as a standard uncertainty;
  Roache's grid convergence index for two resolutions (safety factor 3, Roache 1998) is reported
  beside it as ``gci_step``. The accuracy experiment (Fig. 7) is not co-simulated: u_step = 0.
- u_input: the input uncertainty propagated to S: half the width of the default branch's p-box
  (aleatory band and epistemic corners) over 1.645.
- u_D: the paper's own data uncertainty, from its replicates: a mean over N independent units
  with spread σ has σ/√N (four static surfaces, six moving runs, 20 shafts); a std over N has
  σ/√(2 (N - 1)); an extreme (min, max) has no replicate information, so the datasheet's force
  accuracy (0.8 N, paper Sec. II) stands for it; the per-surface extremes take the SD of the four
  surface means, range / d2(4) (ASTM E2587).
"""

from __future__ import annotations

import math
from typing import Any

from robust_core.paper_values import PAPER

__all__ = ["CREDIBILITY", "comparison_error", "data_uncertainty", "step_uncertainty"]

K_COVERAGE = 2.0


def data_uncertainty(key: str) -> tuple[float, str]:
    """u_D (paper units) of a validation statistic and how it was obtained (module docstring)."""
    st, mv, pos = PAPER["static_mean_force_N"], PAPER["moving_mean_force_N"], PAPER["positioning_error_mm"]
    rng = PAPER["static_surface_mean_force_range_N"]
    acc = PAPER["force_accuracy_N"].value
    table = {
        "static_mean": (st.spread / math.sqrt(4), "std 1.18 N over √4 surfaces"),
        "static_std": (st.spread / math.sqrt(2 * 3), "std of a std over 4 units, σ/√(2·3)"),
        "static_surface_low": ((rng.high - rng.low) / 2.059, "SD of the 4 surface means, range/d2(4)"),
        "static_surface_high": ((rng.high - rng.low) / 2.059, "SD of the 4 surface means, range/d2(4)"),
        "moving_mean": (mv.spread / math.sqrt(6), "std 2.18 N over √6 runs"),
        "moving_std": (mv.spread / math.sqrt(2 * 5), "std of a std over 6 runs, σ/√(2·5)"),
        "moving_min": (acc, "no replicates of an extreme: the datasheet's 0.8 N force accuracy"),
        "moving_max": (acc, "no replicates of an extreme: the datasheet's 0.8 N force accuracy"),
        "positioning_mean": (pos.spread / math.sqrt(20), "std 0.76 mm over √20 shafts"),
        "positioning_std": (pos.spread / math.sqrt(2 * 19), "std of a std over 20 shafts, σ/√(2·19)"),
    }
    return table[key]


STEP_ORDER = 1
"""The master's order in the communication step h (zero-order hold of the exchanged signals)."""
GCI_SAFETY = 3.0
"""Roache's safety factor of the grid convergence index for two resolutions."""


def step_uncertainty(key: str, step_delta: float | None) -> tuple[float, float | None, str]:
    """(u_step, GCI, how) of a statistic from δ = S_h - S_h/2 (module docstring)."""
    if key.startswith("positioning"):
        return 0.0, None, "not co-simulated (the accuracy experiment of Fig. 7)"
    if step_delta is None or not math.isfinite(step_delta):
        return float("nan"), None, "no nominal value at both steps"
    u = abs(step_delta) / (2**STEP_ORDER - 1)
    return u, GCI_SAFETY * u, "Richardson, nominal at h and h/2, order 1"


def comparison_error(row: dict[str, Any], step_delta: float | None = None) -> dict[str, Any]:
    """V&V 20's E, u_num, u_input, u_D, u_val and the verdict of one validation row;
    ``step_delta``: S_h - S_h/2 of the nominal experiments (module docstring)."""
    nan = float("nan")
    S, D = row.get("median"), row["paper"]
    if S is None or not math.isfinite(S):
        return {"E": None, "u_val": None, "verdict": "no data"}
    lo, hi = row.get("pbox_p05", row.get("p05")), row.get("pbox_p95", row.get("p95"))
    u_mc = _median_se(row)
    u_step, gci, step_how = step_uncertainty(row["key"], step_delta)
    u_num = math.sqrt(u_mc**2 + (u_step if math.isfinite(u_step) else 0.0) ** 2)
    u_input = (hi - lo) / (2 * 1.645) if lo is not None and hi is not None else nan
    u_D, how = data_uncertainty(row["key"])
    u_val = math.sqrt(u_num**2 + u_input**2 + u_D**2)
    E = S - D
    verdict = (
        "calibrated (E is zero by construction)"
        if row.get("kind") == "calibrated"
        else "model error not resolved (|E| <= 2 u_val)"
        if abs(E) <= K_COVERAGE * u_val
        else "model error resolved (|E| > 2 u_val)"
    )
    return {
        "E": E,
        "E_rel": E / D if D else None,
        "u_num": u_num,
        "u_num_mc": u_mc,
        "u_num_step": u_step,
        "gci_step": gci,
        "u_num_step_source": step_how,
        "u_input": u_input,
        "u_D": u_D,
        "u_D_source": how,
        "u_val": u_val,
        "k": K_COVERAGE,
        "verdict": verdict,
    }


def _median_se(row: dict[str, Any]) -> float:
    """Sampling error of the median: half its 90 % order-statistic interval over 1.645 (the
    band-end intervals stand in: validation rows carry those of p05 and p95 only)."""
    n = row.get("n_samples") or 0
    lo, hi = row.get("p05"), row.get("p95")
    if not n or lo is None or hi is None:
        return float("nan")
    # SE(median) ≈ 1.2533 σ/√n for a normal spread σ ≈ (p95 - p05)/(2 · 1.645)
    return 1.2533 * (hi - lo) / (2 * 1.645) / math.sqrt(n)


CREDIBILITY: tuple[dict[str, str], ...] = (
    {
        "factor": "code verification",
        "evidence": "FMUs from C checked by fmpy.validation and FMI Cross-Check folders; "
        "the series-spring closed form, Gaz et al.'s friction formula, Pinocchio's Jacobian and statics, scipy "
        "quantiles and truncnorm, Gneiting-Raftery's interval score, scipy's exact binomial interval as "
        "independent truths in the tests",
        "gaps": "no order-of-accuracy study of the semi-implicit Euler plant",
    },
    {
        "factor": "calculation verification",
        "evidence": "communication-step study with the power-bond energy residual "
        "(robust study step); the step error of every co-simulated row in u_num (nominal at h and h/2, "
        "Richardson); Monte Carlo error of every band end as an order-statistic interval",
        "gaps": "two step sizes only (the order p = 1 is the scheme's, not observed from three); the "
        "step error is estimated at the nominal, not per sample",
    },
    {
        "factor": "model form",
        "evidence": "friction as the Panda compensates it with a sourced residual range; "
        "where the residual sits and whether the wrench was zeroed kept as branches, each reported; analysis and "
        "co-simulation agree along the real paths (moving std within 8 %, static pooled mean within 3 %)",
        "gaps": "the robot's own friction model and wrench estimator are unpublished; one tissue model "
        "(Kelvin-Voigt) per run; the body motion taken as a sinusoid",
    },
    {
        "factor": "model inputs",
        "evidence": "every uncertain input with nature and source (robust validate "
        "--list-uncertain); k_t from the calibration set only, by a stated posterior",
        "gaps": "several ranges are assumptions (tissue damping, tool model, sensor noise); the k_t posterior's "
        "upper end is set by its prior",
    },
    {
        "factor": "comparator",
        "evidence": "the paper's numbers with where they are stated (robust_core.paper_values); "
        "u_D from its replicates (4 surfaces, 6 runs, 20 shafts)",
        "gaps": "no raw data: only summary statistics; per-surface means not attributed to surfaces; the moving "
        "runs' phases and the wrench zeroing are not reported",
    },
    {
        "factor": "applicability",
        "evidence": "the comparison is at the paper's own settings (Fig. 8-9 scenarios, Kc, δz, 25 mm / 3 s motion)",
        "gaps": "other phantoms, humans, speeds and impedances are not validated here",
    },
)
"""ASME V&V 40's credibility factors with the evidence this project holds and its gaps."""
