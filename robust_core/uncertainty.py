"""The uncertain inputs of the paper's experiments, one model for ``robust validate`` and
``robust verify`` (a verify spec's [parameters] become :class:`Uncertain` entries through
verify.distributions.Parameter.to_uncertain; the validation spec reads this table), and the
statistics of a Monte Carlo over them.

Every entry has a *nature* (issue 21, item 1) and a non-empty *source* (a citation, a
measurement in this repo, or "assumption: reason"):

- ``aleatory``: varies run to run or sample to sample (noise, motion phase, a bias draw); a
  distribution, truncated to [low, high], drawn by :meth:`Uncertain.ppf`.
- ``epistemic``: one fixed value nobody knows (a friction residual, the tissue's damping); an
  interval [low, high] and a nominal value. Never drawn at random: a run holds it at its nominal
  value or at a corner of the interval (cosim.validation's design).
- ``branch``: a modelling choice the sources do not settle (a switch); a list of
  :class:`Branch` values, each declared plausible or not with its source. Never drawn: every
  evaluated branch is a run set of its own. The observation-only branches
  (robust_core.params.OBSERVATION_BRANCH_KEYS: where the friction residual sits relative to the
  sensors, whether the wrench was zeroed) act on the reported wrench alone, not on the
  trajectory, so one co-simulation reports all their combinations (PandaImpedance.F_zU_obs) and
  their run sets can be read off the same runs (cosim.metrics.metrics_as_branch).

An aleatory parameter is drawn once per Monte Carlo sample (``scope="sample"``: shared by every
experiment of that sample) or afresh for every run (``scope="run"``: e.g. the registration error
of each scanned surface). Draws are seeded per sample (``numpy.random.default_rng([seed, i])``) so
sample i is the same whatever the number of samples and whatever the branch or epistemic point
(common random numbers: branches differ only by the branch).

"lognormal" means (mu, sigma) of ln x, truncated to [low, high], as verify/distributions.py
means it. An entry whose key the parameter set does not have is reported as inactive rather
than failing (:func:`active_entries`).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy import stats

from .errors import UserError
from .fitted import fitted
from .params import ContactParams, ImpedanceParams

__all__ = [
    "BAND_CI",
    "BAND_HIGH",
    "BAND_LOW",
    "NATURES",
    "UNCERTAIN",
    "Branch",
    "Uncertain",
    "active_entries",
    "band",
    "base_distribution",
    "branch_entries",
    "check_table",
    "draw_run",
    "draw_sample",
    "epistemic_entries",
    "inside_band",
    "interval_score",
    "parse_branch",
    "truncated_ppf",
    "pool_runs",
    "variance_shares",
]

BAND_LOW, BAND_HIGH = 0.05, 0.95
"""The predicted band: 5 % and 95 % quantiles of a statistic over the Monte Carlo samples."""
BAND_CI = 0.90
"""Confidence of the sampling interval of each band end (:func:`band`; its ``p05_ci``, ``p95_ci``)."""

NATURES = ("aleatory", "epistemic", "branch")
_DISTS = ("normal", "uniform", "lognormal", "loguniform", "randint", "triangular")


def base_distribution(
    dist: str, a: float, b: float, low: float | None = None, high: float | None = None, key: str = "?"
):
    """The scipy distribution of ``dist`` before truncation, from its parameters (a, b):
    "normal" (mean, sd), "uniform" (low, high), "lognormal" (mu, sigma of ln x), "loguniform"
    (low, high), "randint" (low, high), "triangular" (mode, unused) on [low, high]. The one
    definition robust validate's table and robust verify's specs draw from."""
    if dist == "normal":
        return stats.norm(a, b)
    if dist == "uniform":
        return stats.uniform(a, b - a)
    if dist == "lognormal":
        return stats.lognorm(s=b, scale=math.exp(a))
    if dist == "loguniform":
        return stats.loguniform(a, b)
    if dist == "randint":
        return stats.randint(int(a), int(b))
    if dist == "triangular":
        return stats.triang((a - low) / (high - low), loc=low, scale=high - low)
    raise UserError(f"uncertain input {key}: unknown distribution {dist!r} (one of {', '.join(_DISTS)})")


def truncated_ppf(dist: str, a: float, b: float, low: float, high: float, u: np.ndarray, key: str = "?") -> np.ndarray:
    """Quantiles at u (array in [0, 1]) of ``dist`` (base_distribution) truncated to [low, high]:
    F⁻¹(F(low) + u (F(high) - F(low))), clipped to the bounds against rounding."""
    d = base_distribution(dist, a, b, low, high, key)
    lo, hi = d.cdf(low), d.cdf(high)
    return np.clip(d.ppf(lo + np.asarray(u, dtype=float) * (hi - lo)), low, high)


@dataclass(frozen=True)
class Branch:
    """One value of a branch entry: whether the sources leave it plausible, and which source."""

    value: Any
    plausible: bool
    source: str


@dataclass(frozen=True)
class Uncertain:
    """One uncertain input: dotted SimParams key, nature, unit and source, and its distribution
    (aleatory: ``dist`` with parameters ``a``, ``b``, truncated to [``low``, ``high``]), interval
    (epistemic: [``low``, ``high``] and ``nominal``) or ``branches`` (branch).

    Distributions (``a``, ``b``): "normal" (mean, sd), "uniform" (low, high), "lognormal" (mu,
    sigma of ln x), "loguniform" (low, high), "randint" (low, high) for a seed. SI units, as the
    key's name says.
    """

    key: str
    effect: str
    """Name of the effect in the error budget (entries may share one)."""
    nature: str
    unit: str
    source: str
    dist: str = ""
    a: float = 0.0
    b: float = 0.0
    low: float | None = None
    high: float | None = None
    nominal: Any = None
    """Epistemic: the value of the branch runs (params.py's default or the scenario's own if None)."""
    branches: tuple[Branch, ...] = ()
    scope: str = "sample"
    """"sample" or "run" (module docstring; aleatory entries only)."""
    applies_to: str = "all"
    """Which experiments the parameter belongs to: "all" (every scan), "static", "moving" or
    "accuracy" (the positioning experiment of Fig. 7; key ``accuracy.<AccuracyParams field>``)."""
    repeat: int = 1
    """For a tuple-valued key, the scalar value is repeated this many times (e.g. 7 joints)."""
    size: int = 1
    """For a tuple-valued key, this many independent draws (e.g. one bias per joint sensor)."""
    default_branch: Any = field(default=None)
    """Branch: the value params.py uses (the top-level rows of validation.json are this branch's)."""

    def check(self) -> None:
        """One clear UserError for an entry that cannot be evaluated (before any run)."""
        where = f"uncertain input {self.key}"
        if self.nature not in NATURES:
            raise UserError(f"{where}: nature {self.nature!r} is not one of {', '.join(NATURES)}")
        if not self.source.strip():
            raise UserError(f"{where}: empty source (cite one, or write 'assumption: reason')")
        if self.nature == "branch":
            if len(self.branches) < 2 or not any(b.plausible for b in self.branches):
                raise UserError(f"{where}: a branch entry needs two or more branches, one plausible")
            if self.default_branch not in [b.value for b in self.branches]:
                raise UserError(f"{where}: default branch {self.default_branch!r} is not one of its branches")
            return
        if self.low is None or self.high is None or not self.low <= self.high:
            raise UserError(f"{where}: range low = {self.low!r} > high = {self.high!r} (or missing)")
        if self.nature == "epistemic":
            if self.nominal is not None and not self.low <= self.nominal <= self.high:
                raise UserError(f"{where}: nominal {self.nominal!r} outside its interval [{self.low:g}, {self.high:g}]")
            return
        if self.dist not in _DISTS:
            raise UserError(f"{where}: unknown distribution {self.dist!r} (one of {', '.join(_DISTS)})")
        if self.dist in ("normal", "lognormal") and not self.b > 0:
            raise UserError(f"{where}: {self.dist} needs sigma > 0, got {self.b!r}")
        if self.dist in ("uniform", "loguniform", "randint") and not self.a < self.b:
            raise UserError(f"{where}: {self.dist} needs a < b, got {self.a!r}, {self.b!r}")
        if self.dist == "loguniform" and not self.a > 0:
            raise UserError(f"{where}: loguniform needs a > 0, got {self.a!r}")
        d = self._base()
        lo, hi = d.cdf(self.low), d.cdf(self.high)
        if not hi > lo:
            raise UserError(
                f"{where}: the truncation [{self.low:g}, {self.high:g}] holds no probability of "
                f"its {self.dist} distribution (outside its support)"
            )

    def _base(self):
        return base_distribution(self.dist, self.a, self.b, self.low, self.high, self.key)

    def ppf(self, u: float) -> float | int:
        """The aleatory value at quantile u in (0, 1) of the distribution truncated to [low, high]."""
        if self.nature != "aleatory":
            raise ValueError(f"{self.key} is {self.nature}: it has no distribution to draw from")
        x = float(truncated_ppf(self.dist, self.a, self.b, self.low, self.high, np.asarray([u]), self.key)[0])
        return int(x) if self.dist == "randint" else x

    def value(self, u: float | Sequence[float]) -> Any:
        """The aleatory value at quantile u (``size`` quantiles for a vector entry)."""
        if self.size > 1:
            return tuple(self.ppf(x) for x in u)
        return self.expand(self.ppf(u))

    def expand(self, x: Any) -> Any:
        """A scalar as the key's value: repeated ``repeat`` or ``size`` times for a tuple key."""
        n = max(self.repeat, self.size)
        return tuple([x] * n) if n > 1 else x

    def applies(self, kind: str) -> bool:
        """Whether the parameter belongs to an experiment of ``kind`` ("static", "moving", "accuracy")."""
        return self.applies_to == kind or (self.applies_to == "all" and kind in ("static", "moving"))

    def describe(self) -> dict[str, Any]:
        out: dict[str, Any] = {
            "key": self.key,
            "effect": self.effect,
            "nature": self.nature,
            "unit": self.unit,
            "scope": self.scope,
            "applies_to": self.applies_to,
            "source": self.source,
        }
        if self.nature == "aleatory":
            d = self._base()
            lo, hi = d.cdf(self.low), d.cdf(self.high)
            out.update(
                {
                    "distribution": self.dist,
                    "a": self.a,
                    "b": self.b,
                    "low": self.low,
                    "high": self.high,
                    "median": float(d.ppf(lo + 0.5 * (hi - lo))),
                    "p05": self.ppf(BAND_LOW),
                    "p95": self.ppf(BAND_HIGH),
                }
            )
        elif self.nature == "epistemic":
            out.update({"distribution": "interval", "low": self.low, "high": self.high, "nominal": self.nominal})
        else:
            out.update(
                {
                    "distribution": "branches",
                    "default": self.default_branch,
                    "branches": [
                        {"value": b.value, "plausible": b.plausible, "source": b.source} for b in self.branches
                    ],
                }
            )
        return out

    def summary(self) -> str:
        """Distribution, interval or branches in one line (``robust validate --list-uncertain``)."""
        if self.nature == "aleatory":
            return f"{self.dist}({self.a:g}, {self.b:g}) on [{self.low:g}, {self.high:g}] {self.scope}"
        if self.nature == "epistemic":
            nom = "scenario's" if self.nominal is None else f"{self.nominal:g}"
            return f"[{self.low:g}, {self.high:g}] nominal {nom}"
        return " | ".join(
            f"{_fmt(b.value)}{'' if b.plausible else ' (implausible)'}"
            f"{' (default)' if b.value == self.default_branch else ''}"
            for b in self.branches
        )


def _fmt(v: Any) -> str:
    return str(v).lower() if isinstance(v, bool) else str(v)


def _k_t_entry() -> Uncertain:
    f = fitted("contact.tissue_stiffness_N_per_m")
    p = f.posterior
    return Uncertain(
        f.key,
        "tissue stiffness (calibrated)",
        "epistemic",
        "N/m",
        f"fitted (robust_core.fitted, {f.study}): {f.value:g} {f.unit} on the pooled static mean; "
        f"interval = the posterior's 5-95 % ({p.method}); its upper end is set by the prior "
        "(robust_core.fitted.K_T_PRIOR_N_PER_M)",
        low=p.p05,
        high=p.p95,
        nominal=f.value,
    )


def _factor_of_two(key: str, label: str, default: float, unit: str, why: str, repeat: int = 1) -> Uncertain:
    """An interval of a factor of 2 either side of params.py's ``default`` (read from the
    parameter class, so the interval follows the default instead of copying it)."""
    return Uncertain(
        key,
        label,
        "epistemic",
        unit,
        f"assumption: {why}; a factor of 2 either side of params.py's {default:g} {unit}.",
        low=default / 2,
        high=2 * default,
        nominal=default,
        repeat=repeat,
    )


def _tissue_damping_entry() -> Uncertain:
    return _factor_of_two(
        "contact.tissue_damping_N_s_per_m",
        "tissue damping",
        ContactParams().tissue_damping_N_s_per_m,
        "N s/m",
        "Kelvin-Voigt c of the tissue under the face; no measurement of the phantom's loss factor",
    )


def _armature_entry() -> Uncertain:
    a = ImpedanceParams().joint_armature_kg_m2
    if len(set(a)) != 1:  # one scalar for all seven joints
        raise ValueError(f"impedance.joint_armature_kg_m2 default is not one value for all joints: {a}")
    return _factor_of_two(
        "impedance.joint_armature_kg_m2",
        "joint armature",
        a[0],
        "kg m²",
        "reflected rotor inertia of every joint, one scalar for all seven, about MuJoCo "
        "Menagerie's Panda (Franka publishes none). Below ~0.03 the delayed loop of "
        "analysis.loop loses stability",
        repeat=7,
    )


_FRICTION_SOURCE = (
    "Residual of the robot's internal friction compensation, as a scale of Gaz et al.'s identified τ_f (IEEE "
    "RA-L 2019); derivation in models/fmu_src/PandaImpedance/model.c. Low end 0: libfranka's franka::Torques "
    "are 'desired joint-level torques without gravity and friction' (the robot compensates friction itself; "
    "libfranka issue #9, maintainer: no way to send torques without the gravity and friction compensation "
    "the robot adds). Nominal 1: Gaz et al. identified τ_f from the torques of a robot running that "
    "compensation, so their τ_f is what the compensation leaves (FrankaEmikaPandaDynModel issue #6: the "
    "identified friction is 1-2 orders below other arms', read there as motor and gear friction already "
    "compensated; unconfirmed, the authors were referred to). A residual > 0 at low speed is what franka_ros "
    "issue #249 reports (commanded τ_J_d ≠ 0, no motion: 'the friction compensation is too weak'). High end "
    "1.5: assumption: Gaz et al. identified one unit at one temperature"
)

_LINK_SIDE = (
    Branch(
        True,
        True,
        "the residual acts between the link-side torque sensor and the link: the sensors read "
        "the torque before it, the wrench estimate inherits -r (FrankaEmikaPandaDynModel issue "
        "#6's reading: identified friction sits after the link-side sensor)",
    ),
    Branch(
        False,
        True,
        "the residual acts between motor and sensor (the torque loop's tracking error): the "
        "estimate is free of it. Not excluded by any source at hand (issue #6 is unanswered)",
    ),
)

_OFFSET = (
    Branch(
        False,
        True,
        "the reported wrench is used as the robot gives it: libfranka's O_F_ext_hat_K carries "
        "no automatic zeroing; the paper does not say it zeroed",
    ),
    Branch(
        True,
        True,
        "the wrench zeroed in free space before the scan, as users commonly do; the paper "
        "(Šuligoj et al. 2021) does not say either way",
    ),
)


UNCERTAIN: tuple[Uncertain, ...] = (
    _k_t_entry(),
    Uncertain(
        "contact.registration_error_m",
        "registration error",
        "aleatory",
        "m",
        "e of eq. (9) per scanned surface (m). σ = 1.5 mm (assumption: summed in quadrature): the "
        "hand-eye calibration's position error 0.6-0.7 mm and its 0.085 deg rotation error over the "
        "~0.45 m camera-to-skin lever (0.67 mm), both from this repo's simulated calibration "
        "(`robust calibrate`, robot 0.1 mm / camera 0.5 mm noise), and ~1 mm of SR305 depth bias at "
        "0.4-0.5 m. Per surface because the error's normal component depends on where and how steeply "
        "the skin is seen; truncated at 3 σ. The paper's own chain error, 1.19 ± 0.76 mm (Fig. 7), is "
        "of the same size.",
        dist="normal",
        a=0.0,
        b=1.5e-3,
        low=-4.5e-3,
        high=4.5e-3,
        scope="run",
    ),
    Uncertain(
        "contact.friction_coefficient",
        "probe-skin friction (gel)",
        "epistemic",
        "1",
        "assumption: Coulomb μ between the probe face and gel-covered skin, from a well-lubricated "
        "hydrogel contact (~0.02) up to partly dried gel (0.3), below dry skin on smooth polymer "
        "(0.2-0.6, Derler & Gerhardt, Tribol. Lett. 45, 2012); params.py's 0.1 nominal.",
        low=0.02,
        high=0.30,
        nominal=ContactParams().friction_coefficient,
    ),
    _tissue_damping_entry(),
    _armature_entry(),
    Uncertain(
        "contact.motion_amplitude_m",
        "body motion amplitude",
        "epistemic",
        "m",
        "the paper's 25 mm (Sec. III) read to its last digit (± 0.5 mm); the industrial robot "
        "repeats to far better, so one fixed unknown value.",
        low=0.0245,
        high=0.0255,
        nominal=0.025,
        applies_to="moving",
    ),
    Uncertain(
        "contact.motion_period_s",
        "body motion period",
        "epistemic",
        "s",
        "the paper's 3 s (Sec. III); assumption: ± 5 % for the second robot's programmed cycle "
        "including its acceleration phases.",
        low=2.85,
        high=3.15,
        nominal=3.0,
        applies_to="moving",
    ),
    Uncertain(
        "contact.motion_phase_rad",
        "motion phase at start",
        "aleatory",
        "rad",
        "the paper's runs started at arbitrary points of the second robot's cycle (Sec. III).",
        dist="uniform",
        a=0.0,
        b=2 * math.pi,
        low=0.0,
        high=2 * math.pi,
        scope="run",
        applies_to="moving",
    ),
    # the robot's measurement chain (RobotParams): its docstrings point here, the ranges live here only
    Uncertain(
        "robot.friction_scale",
        "joint friction residual",
        "epistemic",
        "1",
        _FRICTION_SOURCE,
        low=0.0,
        high=1.5,
        nominal=1.0,
    ),
    Uncertain(
        "robot.friction_link_side",
        "friction residual placement",
        "branch",
        "",
        "where the friction residual sits relative to the link-side torque sensors; the sources do not "
        "settle it (FrankaEmikaPandaDynModel issue #6, open)",
        branches=_LINK_SIDE,
        default_branch=True,
    ),
    Uncertain(
        "robot.force_offset_removed",
        "wrench zeroed at start",
        "branch",
        "",
        "whether the reported wrench was zeroed in free space before the scan; the paper does not say",
        branches=_OFFSET,
        default_branch=False,
    ),
    Uncertain(
        "robot.torque_sensor_noise_Nm",
        "torque-sensor noise",
        "epistemic",
        "N m",
        "white noise std of each joint torque sensor at 1 kHz: assumption: 0.02-0.1 about the 0.05 Nm "
        "derived in RobotParams.torque_sensor_noise_Nm (datasheet force repeatability 0.15 N over the "
        "3.1 N/Nm map of a joint torque to F_zU at the neck pose).",
        low=0.02,
        high=0.1,
        nominal=0.05,
    ),
    Uncertain(
        "robot.noise_seed",
        "torque-sensor noise",
        "aleatory",
        "",
        "seed of the sensor noise realisation, fresh per run (not a regressor of the budget).",
        dist="randint",
        a=0,
        b=2**31 - 1,
        low=0,
        high=2**31 - 2,
        scope="run",
    ),
    Uncertain(
        "camera.noise_seed",
        "camera noise (planned path)",
        "aleatory",
        "",
        "seed of the depth camera's noise and dropouts in the capture a run's path is planned on, fresh "
        "per run (assumption: every scan planned on a capture of its own, as the paper's pipeline "
        "captures before it plans). Not a regressor of the budget.",
        dist="randint",
        a=0,
        b=2**31 - 1,
        low=0,
        high=2**31 - 2,
        scope="run",
    ),
    Uncertain(
        "robot.torque_sensor_bias_Nm",
        "torque-sensor bias",
        "aleatory",
        "N m",
        "constant offset of each joint torque sensor over a run, independent per joint (a new warm-up "
        "state per run): normal, std 0.25 Nm, the datasheet's 0.8 N relative force accuracy (paper Sec. "
        "II) read as 1 sigma over the 3.1 N/Nm map at the neck pose; truncated at 3 σ.",
        dist="normal",
        a=0.0,
        b=0.25,
        low=-0.75,
        high=0.75,
        scope="run",
        size=7,
    ),
    Uncertain(
        "robot.torque_sensor_resolution_Nm",
        "torque-sensor resolution",
        "epistemic",
        "N m",
        "assumption: quantum of the joint torque readings, datasheet order < 0.02 Nm (unverified).",
        low=0.0,
        high=0.02,
        nominal=0.0,
    ),
    Uncertain(
        "robot.tool_mass_error_kg",
        "tool-model error",
        "epistemic",
        "kg",
        "assumption: the robot's tool-model mass minus the real tool's, a 0.55 kg tool weighed to ~10 % "
        "(± 2 x 0.05 kg).",
        low=-0.1,
        high=0.1,
        nominal=0.0,
    ),
    Uncertain(
        "robot.tool_com_error_m",
        "tool-model error",
        "epistemic",
        "m",
        "assumption: the robot's tool-model COM minus the real tool's, per axis of F, a hand-assembled "
        "holder's COM known to ~1 cm (± 2 cm; one corner value for all three axes).",
        low=-0.02,
        high=0.02,
        nominal=0.0,
        repeat=3,
    ),
    Uncertain(
        "accuracy.pose_noise_m",
        "robot pose error (accuracy)",
        "epistemic",
        "m",
        "error of the reported flange pose per axis, 1 sigma: from the Panda's repeatability (± 0.1 mm, "
        "Franka datasheet) up to a few tenths of a millimetre of absolute accuracy (assumption; "
        "robust_core.accuracy's default 0.3 mm nominal).",
        low=1e-4,
        high=5e-4,
        nominal=3e-4,
        applies_to="accuracy",
    ),
    Uncertain(
        "accuracy.speed_of_sound_m_per_s",
        "speed of sound in gelatin (accuracy)",
        "epistemic",
        "m/s",
        "assumption: true speed of sound of the gelatin-water phantom, bracketing gelatin phantoms of a "
        "few to ~20 % gelatin at room temperature (the scanner assumes 1540; robust_core.accuracy's "
        "default 1520 nominal).",
        low=1500.0,
        high=1580.0,
        nominal=1520.0,
        applies_to="accuracy",
    ),
)
"""The uncertainty table (module docstring); the moving entries bracket the paper's nominal
amplitude and period, PAPER["moving_amplitude_m"] and PAPER["moving_period_s"] (a test checks)."""


def check_table(table: Sequence[Uncertain]) -> None:
    """Every entry checked (:meth:`Uncertain.check`) and no key twice: one UserError, before any run."""
    seen: set[str] = set()
    for u in table:
        u.check()
        if u.key in seen:
            raise UserError(f"uncertain input {u.key}: listed twice")
        seen.add(u.key)


def branch_entries(table: Sequence[Uncertain]) -> list[Uncertain]:
    return [u for u in table if u.nature == "branch"]


def epistemic_entries(table: Sequence[Uncertain]) -> list[Uncertain]:
    return [u for u in table if u.nature == "epistemic"]


def parse_branch(text: str, table: Sequence[Uncertain] = UNCERTAIN) -> tuple[str, Any]:
    """``KEY=VALUE`` of ``--branch`` as (key, value): one UserError naming an unknown key, a key
    that is no branch, or a value none of its branches has (booleans as true/false)."""
    key, sep, raw = text.partition("=")
    key, raw = key.strip(), raw.strip()
    if not sep or not key or not raw:
        raise UserError(f"--branch {text!r}: expected KEY=VALUE")
    by = {u.key: u for u in table}
    if key not in by:
        raise UserError(f"--branch {key}: no uncertain input of that name (see robust validate --list-uncertain)")
    u = by[key]
    if u.nature != "branch":
        raise UserError(f"--branch {key}: is {u.nature}, not a branch")
    for b in u.branches:
        if _fmt(b.value) == raw.lower():
            return key, b.value
    raise UserError(f"--branch {key}={raw}: not one of its branches ({', '.join(_fmt(b.value) for b in u.branches)})")


def interval_score(obs: float, low: float, high: float, alpha: float = 1 - (BAND_HIGH - BAND_LOW)) -> float:
    """Interval score of the central (1 - alpha) band [low, high] against ``obs`` (Gneiting &
    Raftery 2007, eq. 43; scoringrules' implementation): (high - low) + 2/alpha times the miss.
    Lower is better; NaN for an empty band."""
    if not (math.isfinite(low) and math.isfinite(high) and math.isfinite(obs)):
        return float("nan")
    import scoringrules as sr

    return float(sr.interval_score(obs, low, high, alpha))


def active_entries(
    known_keys: Iterable[str], table: Sequence[Uncertain] = UNCERTAIN
) -> tuple[list[Uncertain], list[Uncertain]]:
    """(entries whose key the parameter set has, entries it does not have)."""
    known = set(known_keys)
    on = [u for u in table if u.key in known]
    return on, [u for u in table if u.key not in known]


def _draw(entries: Sequence[Uncertain], scope: str, rng: np.random.Generator) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for u in entries:
        if u.nature == "aleatory" and u.scope == scope:  # epistemic and branch entries are never drawn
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
        # [x_(l), x_(u)] (1-based) with l, u - 1 the binomial 5 % and 95 % points of the count below
        # the quantile; an order statistic past either end is no bound at all (too few samples)
        tail = (1.0 - BAND_CI) / 2
        lo = int(stats.binom.ppf(tail, n, q))
        hi = int(stats.binom.ppf(1.0 - tail, n, q))
        return [float(x[lo - 1]) if lo >= 1 else -math.inf, float(x[hi]) if hi < n else math.inf]

    return {
        "median": float(np.quantile(x, 0.5)),
        "p05": float(np.quantile(x, low)),
        "p95": float(np.quantile(x, high)),
        "n": n,
        "p05_ci": ci(low),
        "p95_ci": ci(high),
    }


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
    var = float((n * (s**2 + m**2)).sum() / N - M**2)
    return {
        "mean_force_N": M,
        "std_force_N": math.sqrt(max(var, 0.0)),
        "min_force_N": float(min(r[f"{prefix}min_force_N"] for r in runs)),
        "max_force_N": float(max(r[f"{prefix}max_force_N"] for r in runs)),
        "n": int(N),
    }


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
    if not cols:
        return {"shares": {}, "r2": None, "n": n, "note": "no aleatory input acts on this statistic"}
    if n < n_cols + 3 or np.std(y[ok]) == 0:
        return {
            "shares": {k: None for k in names},
            "r2": None,
            "n": n,
            "note": f"too few samples ({n}) for {n_cols} regressors, or y constant",
        }
    X = np.hstack(cols)[ok]
    sd = X.std(axis=0)
    X = (X - X.mean(axis=0)) / np.where(sd > 0, sd, 1.0)
    yc = y[ok] - y[ok].mean()
    beta, *_ = np.linalg.lstsq(np.hstack([X, np.ones((n, 1))]), yc, rcond=None)
    var_y = float(np.var(yc))
    shares, j = {}, 0
    for k, c in zip(names, cols):
        part = X[:, j : j + c.shape[1]] @ beta[j : j + c.shape[1]]
        shares[k] = float(np.var(part) / var_y)
        j += c.shape[1]
    fit = X @ beta[:-1]
    r2 = float(1.0 - np.var(yc - fit) / var_y)
    return {"shares": shares, "r2": r2, "n": n, "note": "first-order shares by linear regression (SRC²)"}
