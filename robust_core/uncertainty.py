"""Uncertain parameters of the paper's experiments, each with a distribution from its source,
and the statistics of a Monte Carlo over them (5-95 % bands, pooled run statistics, the share of
variance each effect explains).

A parameter is drawn once per Monte Carlo sample (``scope="sample"``: a property of the set-up
shared by every experiment of that sample, e.g. the phantom's stiffness) or afresh for every run
(``scope="run"``: e.g. the registration error of each scanned surface, the body's motion phase at
the start of each moving run). Draws are seeded per sample (``numpy.random.default_rng([seed,
i])``) so sample i is the same whatever the number of samples: a run with more samples reuses the
finished ones.

New effects (sensor noise, tool-model error, joint friction, ... of the fidelity chain) are more
entries of :data:`UNCERTAIN`; an entry whose key the parameter set does not have is reported as
inactive rather than failing (:func:`active_entries`).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy import stats

from .errors import UserError
from .fitted import fitted
from .params import ContactParams, ImpedanceParams

__all__ = [
    "BAND_HIGH",
    "BAND_LOW",
    "UNCERTAIN",
    "Uncertain",
    "active_entries",
    "band",
    "draw_run",
    "draw_sample",
    "inside_band",
    "pool_runs",
    "variance_shares",
]

BAND_LOW, BAND_HIGH = 0.05, 0.95
"""The predicted band: 5 % and 95 % quantiles of a statistic over the Monte Carlo samples."""


@dataclass(frozen=True)
class Uncertain:
    """One uncertain parameter: dotted SimParams key, distribution, scope and source.

    Distributions (``a``, ``b``): "normal" (mean, sd), "uniform" (low, high), "lognormal"
    (median, sd of the log), "loguniform" (low, high), "bernoulli" (P(true), unused) for a
    switch, "randint" (low, high) for a seed. SI units, as the key's name says.
    """

    key: str
    effect: str
    """Name of the effect in the error budget (entries may share one)."""
    dist: str
    a: float
    b: float
    scope: str
    """"sample" or "run" (module docstring)."""
    source: str
    applies_to: str = "all"
    """Which experiments the parameter belongs to: "all" (every scan), "static", "moving" or
    "accuracy" (the positioning experiment of Fig. 7; key ``accuracy.<AccuracyParams field>``)."""
    repeat: int = 1
    """For a tuple-valued key, the drawn scalar is repeated this many times (e.g. 7 joints)."""
    size: int = 1
    """For a tuple-valued key, this many independent draws (e.g. one bias per joint sensor)."""

    def frozen(self):
        """The scipy.stats frozen distribution."""
        if self.dist == "normal":
            return stats.norm(self.a, self.b)
        if self.dist == "uniform":
            return stats.uniform(self.a, self.b - self.a)
        if self.dist == "lognormal":
            return stats.lognorm(s=self.b, scale=self.a)
        if self.dist == "loguniform":
            return stats.loguniform(self.a, self.b)
        if self.dist == "randint":
            return stats.randint(int(self.a), int(self.b))
        if self.dist == "bernoulli":
            return stats.bernoulli(self.a)
        raise UserError(f"uncertain parameter {self.key}: unknown distribution {self.dist!r}")

    def value(self, u: float | Sequence[float]) -> Any:
        """The parameter value at quantile u in (0, 1) (``size`` quantiles for a vector entry)."""
        if self.size > 1:
            return tuple(self._scalar(x) for x in u)
        x = self._scalar(u)
        return tuple([x] * self.repeat) if self.repeat > 1 else x

    def _scalar(self, u: float) -> float | int:
        x = self.frozen().ppf(u)
        if self.dist == "bernoulli":
            return bool(x)
        return int(x) if self.dist == "randint" else float(x)

    def applies(self, kind: str) -> bool:
        """Whether the parameter belongs to an experiment of ``kind`` ("static", "moving", "accuracy")."""
        return self.applies_to == kind or (self.applies_to == "all" and kind in ("static", "moving"))

    def describe(self) -> dict[str, Any]:
        d = self.frozen()
        return {"key": self.key, "effect": self.effect, "distribution": self.dist, "a": self.a, "b": self.b,
                "scope": self.scope, "applies_to": self.applies_to, "median": float(d.median()),
                "p05": float(d.ppf(BAND_LOW)), "p95": float(d.ppf(BAND_HIGH)), "source": self.source}


def _k_t_entry() -> Uncertain:
    f = fitted("contact.tissue_stiffness_N_per_m")
    return Uncertain(f.key, "tissue stiffness (calibrated)", "lognormal", f.value, f.rel_uncertainty, "sample",
                     f"fitted (robust_core.fitted): {f.value:g} {f.unit}; spread: {f.uncertainty_source}")


def _factor_of_two(key: str, label: str, default: float, unit: str, why: str, repeat: int = 1) -> Uncertain:
    """A log-uniform bracket of a factor of 2 either side of params.py's ``default`` (read from
    the parameter class, so the bracket follows the default instead of copying it)."""
    return Uncertain(key, label, "loguniform", default / 2, 2 * default, "sample",
                     f"{why}; stated assumption: a factor of 2 either side of params.py's {default:g} {unit}.",
                     repeat=repeat)


def _tissue_damping_entry() -> Uncertain:
    return _factor_of_two("contact.tissue_damping_N_s_per_m", "tissue damping",
                          ContactParams().tissue_damping_N_s_per_m, "N s/m",
                          "Kelvin-Voigt c of the tissue under the face (N s/m); no measurement of the "
                          "phantom's loss factor")


def _armature_entry() -> Uncertain:
    a = ImpedanceParams().joint_armature_kg_m2
    if len(set(a)) != 1:  # one scalar drawn for all seven joints
        raise ValueError(f"impedance.joint_armature_kg_m2 default is not one value for all joints: {a}")
    return _factor_of_two("impedance.joint_armature_kg_m2", "joint armature", a[0], "kg m²",
                          "Reflected rotor inertia of every joint (kg m²), one scalar for all seven, about "
                          "MuJoCo Menagerie's Panda (Franka publishes none; issue 11 asks for its sensitivity). "
                          "Below ~0.03 the delayed loop of analysis.loop loses stability", repeat=7)


UNCERTAIN: tuple[Uncertain, ...] = (
    _k_t_entry(),
    Uncertain("contact.registration_error_m", "registration error", "normal", 0.0, 1.5e-3, "run",
              "e of eq. (9) per scanned surface (m). σ = 1.5 mm (stated assumption, summed in quadrature): the "
              "hand-eye calibration's position error 0.6-0.7 mm and its 0.085 deg rotation error over the "
              "~0.45 m camera-to-skin lever (0.67 mm), both from this repo's simulated calibration "
              "(`robust calibrate`, robot 0.1 mm / camera 0.5 mm noise), and ~1 mm of SR305 depth bias at "
              "0.4-0.5 m (coded-light SR300 class; the camera module's noise model is sub-millimetre there). "
              "Per surface because the error's normal component depends on where and how steeply the skin "
              "is seen. The paper's own chain error, 1.19 ± 0.76 mm (Fig. 7), is of the same size."),
    Uncertain("contact.friction_coefficient", "probe-skin friction (gel)", "uniform", 0.02, 0.30, "sample",
              "Coulomb μ between the probe face and gel-covered skin. Stated assumption: from a well-lubricated "
              "hydrogel contact (~0.02) up to partly dried gel (0.3), below dry skin on smooth polymer "
              "(0.2-0.6, Derler & Gerhardt, Tribol. Lett. 45, 2012); params.py's 0.1 lies inside."),
    _tissue_damping_entry(),
    _armature_entry(),
    Uncertain("contact.motion_amplitude_m", "body motion amplitude", "uniform", 0.0245, 0.0255, "sample",
              "Vertical amplitude of the second robot's motion (m): the paper's 25 mm (Sec. III) read to its "
              "last digit (± 0.5 mm); the industrial robot repeats to far better.", applies_to="moving"),
    Uncertain("contact.motion_period_s", "body motion period", "uniform", 2.85, 3.15, "sample",
              "Cycle time of the body's motion (s): the paper's 3 s (Sec. III); ± 5 % stated assumption for the "
              "second robot's programmed cycle including its acceleration phases.", applies_to="moving"),
    Uncertain("contact.motion_phase_rad", "motion phase at start", "uniform", 0.0, 2 * math.pi, "run",
              "Phase of the body's motion when a moving run starts (rad): the paper's runs started at "
              "arbitrary points of the second robot's cycle.", applies_to="moving"),
    # the robot's measurement chain (RobotParams): its docstrings point here, the distributions live here only
    Uncertain("robot.friction_scale", "joint friction (Gaz et al.)", "uniform", 0.5, 1.5, "sample",
              "Scale of the Gaz et al. (IEEE RA-L 2019) identified Panda joint friction: uniform 0.5-1.5, the "
              "assumption of robust_core.params.RobotParams.friction_scale (friction varies with temperature "
              "and unit; Gaz et al. identified one robot)."),
    Uncertain("robot.friction_link_side", "joint friction (Gaz et al.)", "bernoulli", 0.5, 0.0, "sample",
              "Whether the joint friction acts between torque sensor and link (the wrench estimate inherits "
              "it) or between motor and sensor: Bernoulli 0.5, RobotParams.friction_link_side's assumption "
              "(the sources at hand do not settle it)."),
    Uncertain("robot.force_offset_removed", "wrench zeroed at start", "bernoulli", 0.5, 0.0, "sample",
              "Whether the reported wrench was zeroed in free space before the scan: Bernoulli 0.5, "
              "RobotParams.force_offset_removed's assumption (the paper does not say)."),
    Uncertain("robot.torque_sensor_noise_Nm", "torque-sensor noise", "uniform", 0.02, 0.1, "sample",
              "White noise std of each joint torque sensor at 1 kHz (Nm): uniform 0.02-0.1 about the 0.05 Nm "
              "derived in RobotParams.torque_sensor_noise_Nm (datasheet force repeatability 0.15 N over the "
              "3.1 N/Nm map of a joint torque to F_zU at the neck pose)."),
    Uncertain("robot.noise_seed", "torque-sensor noise", "randint", 0, 2 ** 31 - 1, "run",
              "Seed of the sensor noise realisation, fresh per run (aleatory; not a regressor of the budget)."),
    Uncertain("camera.noise_seed", "camera noise (planned path)", "randint", 0, 2 ** 31 - 1, "run",
              "Seed of the depth camera's noise and dropouts in the capture a run's path is planned on, fresh "
              "per run (aleatory; stated assumption: every scan planned on a capture of its own, as the "
              "paper's pipeline captures before it plans). Not a regressor of the budget."),
    Uncertain("robot.torque_sensor_bias_Nm", "torque-sensor bias", "normal", 0.0, 0.25, "run",
              "Constant offset of each joint torque sensor over a run (Nm), independent per joint: normal, std "
              "0.25 Nm, RobotParams.torque_sensor_bias_Nm's assumption (the datasheet's 0.8 N relative force "
              "accuracy, paper Sec. II, read as 1 sigma, over the 3.1 N/Nm map at the neck pose).", size=7),
    Uncertain("robot.torque_sensor_resolution_Nm", "torque-sensor resolution", "uniform", 0.0, 0.02, "sample",
              "Quantum of the joint torque readings (Nm): uniform 0-0.02, RobotParams' assumption (datasheet "
              "order < 0.02 Nm, unverified)."),
    Uncertain("robot.tool_mass_error_kg", "tool-model error", "normal", 0.0, 0.05, "sample",
              "The robot's tool-model mass minus the real tool's (kg): normal, std 0.05 kg, RobotParams' "
              "assumption (a 0.55 kg tool weighed to ~10 %)."),
    Uncertain("robot.tool_com_error_m", "tool-model error", "normal", 0.0, 0.01, "sample",
              "The robot's tool-model COM minus the real tool's, per axis of F (m): normal, std 0.01 m, "
              "RobotParams' assumption (the COM of a hand-assembled holder known to ~1 cm).", size=3),
    Uncertain("accuracy.pose_noise_m", "robot pose error (accuracy)", "loguniform", 1e-4, 5e-4, "sample",
              "Error of the reported flange pose per axis (m), 1 sigma: from the Panda's repeatability "
              "(± 0.1 mm, Franka datasheet) up to a few tenths of a millimetre of absolute accuracy (stated "
              "assumption; robust_core.accuracy's default 0.3 mm lies inside).", applies_to="accuracy"),
    Uncertain("accuracy.speed_of_sound_m_per_s", "speed of sound in gelatin (accuracy)", "uniform", 1500.0, 1580.0,
              "sample", "True speed of sound of the gelatin-water phantom (m/s); the scanner assumes 1540. Stated "
              "assumption bracketing gelatin phantoms of a few to ~20 % gelatin at room temperature "
              "(robust_core.accuracy's default 1520 lies inside).", applies_to="accuracy"),
)
"""The uncertainty table (module docstring); the moving entries bracket the paper's nominal
amplitude and period, PAPER["moving_amplitude_m"] and PAPER["moving_period_s"] (a test checks)."""


def active_entries(known_keys: Iterable[str], table: Sequence[Uncertain] = UNCERTAIN
                   ) -> tuple[list[Uncertain], list[Uncertain]]:
    """(entries whose key the parameter set has, entries it does not have)."""
    known = set(known_keys)
    on = [u for u in table if u.key in known]
    return on, [u for u in table if u.key not in known]


def _draw(entries: Sequence[Uncertain], scope: str, rng: np.random.Generator) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for u in entries:
        if u.scope == scope:
            x = rng.random(u.size).tolist()
            out[u.key] = x[0] if u.size == 1 else x
    return out


def draw_sample(entries: Sequence[Uncertain], seed: int, index: int) -> dict[str, Any]:
    """Quantiles u in (0, 1) of the sample-scoped entries for Monte Carlo sample ``index`` (a
    list of ``size`` quantiles for a vector entry)."""
    return _draw(entries, "sample", np.random.default_rng([int(seed), int(index)]))


def draw_run(entries: Sequence[Uncertain], seed: int, index: int, run: int) -> dict[str, Any]:
    """Quantiles of the run-scoped entries for run ``run`` of sample ``index``."""
    return _draw(entries, "run", np.random.default_rng([int(seed), int(index), 1 + int(run)]))


def band(values: Sequence[float], low: float = BAND_LOW, high: float = BAND_HIGH) -> dict[str, Any]:
    """Median and [low, high] quantiles of ``values`` (NaNs dropped; linear interpolation between
    order statistics, numpy's default, the Hyndman-Fan type 7 estimator), with a distribution-free
    90 % confidence interval of each band end from the binomial law of order statistics."""
    x = np.sort(np.asarray([v for v in values if v is not None and np.isfinite(v)], dtype=float))
    n = int(x.size)
    if n == 0:
        nan = float("nan")
        return {"median": nan, "p05": nan, "p95": nan, "n": 0, "p05_ci": [nan, nan], "p95_ci": [nan, nan]}

    def ci(q: float) -> list[float]:
        lo = int(stats.binom.ppf(0.05, n, q))
        hi = int(stats.binom.ppf(0.95, n, q))
        return [float(x[max(lo - 1, 0)]), float(x[min(hi, n - 1)])]

    return {"median": float(np.quantile(x, 0.5)), "p05": float(np.quantile(x, low)),
            "p95": float(np.quantile(x, high)), "n": n, "p05_ci": ci(low), "p95_ci": ci(high)}


def inside_band(b: dict[str, Any], value: float) -> bool:
    """Whether ``value`` lies in the band [p05, p95] of :func:`band` (False for an empty band)."""
    return bool(b["n"] > 0 and b["p05"] <= value <= b["p95"])


def pool_runs(runs: Sequence[dict[str, float]], prefix: str = "") -> dict[str, float]:
    """Exact mean, std (population), min and max of the union of several runs' force samples
    from each run's count, mean, std, min and max (``n_force_samples``, ``<prefix>mean_force_N``,
    ...): var = Σ n_i (s_i² + m_i²)/N - M²."""
    n = np.array([r["n_force_samples"] for r in runs], dtype=float)
    m = np.array([r[f"{prefix}mean_force_N"] for r in runs], dtype=float)
    s = np.array([r[f"{prefix}std_force_N"] for r in runs], dtype=float)
    N = n.sum()
    if N <= 0:
        nan = float("nan")
        return {"mean_force_N": nan, "std_force_N": nan, "min_force_N": nan, "max_force_N": nan, "n": 0}
    M = float((n * m).sum() / N)
    var = float((n * (s ** 2 + m ** 2)).sum() / N - M ** 2)
    return {"mean_force_N": M, "std_force_N": math.sqrt(max(var, 0.0)),
            "min_force_N": float(min(r[f"{prefix}min_force_N"] for r in runs)),
            "max_force_N": float(max(r[f"{prefix}max_force_N"] for r in runs)), "n": int(N)}


def variance_shares(y: Sequence[float], features: dict[str, np.ndarray]) -> dict[str, Any]:
    """Share of Var(y) each effect explains, first order, by linear regression on the samples.

    ``features[effect]`` is an (n, k) array of that effect's inputs (k > 1 for a run-scoped
    parameter: one column per run; a circular input as its cos and sin). y is regressed on all
    standardised columns by least squares; the share of an effect is Var(X_g β_g)/Var(y) (the
    standardised regression coefficients squared, summed over the effect's columns: Saltelli et
    al., Global Sensitivity Analysis: The Primer, 2008, Sec. 1.2.5). For independent inputs they
    add up to the R² of the fit; 1 - R² is what a linear model does not explain (interactions,
    non-linearity, effects not sampled).
    """
    y = np.asarray(y, dtype=float)
    ok = np.isfinite(y)
    names = list(features)
    cols = [np.asarray(features[k], dtype=float).reshape(len(y), -1) for k in names]
    n = int(ok.sum())
    n_cols = sum(c.shape[1] for c in cols)
    if n < n_cols + 3 or np.std(y[ok]) == 0:
        return {"shares": {k: None for k in names}, "r2": None, "n": n,
                "note": f"too few samples ({n}) for {n_cols} regressors, or y constant"}
    X = np.hstack(cols)[ok]
    sd = X.std(axis=0)
    X = (X - X.mean(axis=0)) / np.where(sd > 0, sd, 1.0)
    yc = y[ok] - y[ok].mean()
    beta, *_ = np.linalg.lstsq(np.hstack([X, np.ones((n, 1))]), yc, rcond=None)
    var_y = float(np.var(yc))
    shares, j = {}, 0
    for k, c in zip(names, cols):
        part = X[:, j:j + c.shape[1]] @ beta[j:j + c.shape[1]]
        shares[k] = float(np.var(part) / var_y)
        j += c.shape[1]
    fit = X @ beta[:-1]
    r2 = float(1.0 - np.var(yc - fit) / var_y)
    return {"shares": shares, "r2": r2, "n": n, "note": "first-order shares by linear regression (SRC²)"}
