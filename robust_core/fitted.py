"""Every parameter of RobUSt-sim that was fitted to data, with the data it was fitted on and the
posterior that the calibration data alone give it.

A fitted number is not a prediction: the statistics of its calibration set are reproduced by
construction, so the reports label them "calibrated" (never "agreement") and no test compares a
fitted value with its own calibration data (tests/test_validate.py checks the test sources for
it). Everything else the validation table shows is "predicted".

Calibration set: the paper's pooled mean normal force of the four static scans (Abstract:
``paper_values.PAPER["static_mean_force_N"].value``) and nothing else. The point value of
k_t is params.py's default, found by co-simulation (``robust study calibrate``); its spread
(:func:`posterior`) is computed from the calibration set and from *inputs* that are no paper
row (the robot's datasheet force accuracy and force resolution, paper Sec. II), never from a
predicted statistic: not the static std, not the per-surface range 5.31-6.93 N, no moving
statistic, not the positioning accuracy. A test changes those predicted rows' paper values and
checks that the posterior does not move (issue 21, item 5).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from .paper_values import PAPER, PaperValue
from .params import KC_STATIC, ContactParams

__all__ = ["FITTED", "FittedParameter", "Posterior", "calibration_keys", "fitted", "is_calibrated", "posterior"]

K_T_PRIOR_N_PER_M = (100.0, 10_000.0)
"""Log-uniform prior support of k_t (N/m). Assumption with its reason: under the 38 x 10 mm face a
rigid punch on an elastic half-space has k ≈ 1.13 E √A / (1 - ν²) (ν = 0.5), so 100-10,000 N/m
spans effective moduli of ~4-400 kPa: from the softest gelatin phantoms to stiff muscle. A
finding, not hidden: with Kz = 200 N/m in series, F saturates at Kz δ for a stiff tissue, so the
pooled mean with the datasheet's 0.8 N accuracy does not bound k_t from above; the posterior's
upper quantile is set by this prior's upper end (the lower one by the data)."""


@dataclass(frozen=True)
class Posterior:
    """A one-dimensional posterior on a grid: its median and 5 % / 95 % quantiles (SI)."""

    median: float
    p05: float
    p95: float
    sigma_obs: float
    """Standard deviation of the observation model (N)."""
    method: str

    def as_dict(self) -> dict:
        return {
            "median": self.median,
            "p05": self.p05,
            "p95": self.p95,
            "sigma_obs_N": self.sigma_obs,
            "method": self.method,
        }


SIMULATED_STATIC_MEAN_N = 6.1376
"""The co-simulated pooled static mean at params.py's k_t (N): a measurement here, the nominal
runs of ``robust validate`` (validation.json's ``nominal.static_mean``, friction residual 1, link
side, wrench not zeroed). Measured 6.137 on 2026-12-24 with the FMUs before the scan's end went
through the standard (issue 23: the static scans now stop exactly at done + 0.5 s), and again
after it: 6.13757 (``robust validate --samples 2 --corners 0 --branch robot.friction_link_side=true
--branch robot.force_offset_removed=false``). It anchors the observation model of
:func:`posterior` to the simulation, not to the paper's number."""


def posterior(
    paper: Mapping[str, PaperValue] = PAPER,
    k0: float | None = None,
    Kz: float = KC_STATIC[2],
    n_grid: int = 4001,
    simulated_N: float = SIMULATED_STATIC_MEAN_N,
) -> Posterior:
    """Posterior of k_t (N/m) from the calibration set only, by quadrature on a log grid.

    Observation model: F_obs = F(k) + ε, ε ~ N(0, σ²), with F(k) the series-spring law
    F = Kz k δ/(Kz + k) (eq. 7's Kz in series with the tissue) scaled through the co-simulated
    calibration point, F(k) = F_sim · s(k)/s(k0), s(k) = Kz k/(Kz + k) (k0: params.py's fitted
    value, F_sim = SIMULATED_STATIC_MEAN_N the co-simulation's pooled mean there). σ² = a² + r²/12: a the datasheet's relative
    force accuracy (a bias common to the whole pooled mean, read as 1 sigma) and r its force
    resolution (uniform quantisation). Prior: log-uniform on K_T_PRIOR_N_PER_M. Reads only
    ``static_mean_force_N``, ``force_accuracy_N`` and ``force_resolution_N`` of ``paper``."""
    k0 = ContactParams().tissue_stiffness_N_per_m if k0 is None else float(k0)
    F_obs = paper["static_mean_force_N"].value
    sigma = math.hypot(paper["force_accuracy_N"].value, paper["force_resolution_N"].value / math.sqrt(12.0))
    lnk = np.linspace(math.log(K_T_PRIOR_N_PER_M[0]), math.log(K_T_PRIOR_N_PER_M[1]), n_grid)
    k = np.exp(lnk)
    F = simulated_N * (Kz * k / (Kz + k)) / (Kz * k0 / (Kz + k0))
    logp = -0.5 * ((F - F_obs) / sigma) ** 2  # log-uniform prior: flat in ln k
    w = np.exp(logp - logp.max())
    cdf = np.cumsum(w)
    cdf /= cdf[-1]
    q = [float(np.exp(np.interp(p, cdf, lnk))) for p in (0.05, 0.5, 0.95)]
    return Posterior(
        median=q[1],
        p05=q[0],
        p95=q[2],
        sigma_obs=sigma,
        method="grid quadrature of the posterior of ln k_t (4001 points) under a log-uniform "
        "prior, Gaussian observation of the pooled static mean with σ² = accuracy² + "
        "resolution²/12 (paper Sec. II), series-spring law through the co-simulated point",
    )


@dataclass(frozen=True)
class FittedParameter:
    key: str
    """Dotted key of robust_core.params.SimParams."""
    value: float
    unit: str
    calibration_set: tuple[str, ...]
    """Keys of paper_values.PAPER the value was fitted to."""
    method: str
    date: str
    """When the fit was last run (UTC, ISO 8601)."""
    study: str
    """How to run the fit again."""
    uncertainty_source: str

    @property
    def posterior(self) -> Posterior:
        return posterior(k0=self.value)

    @property
    def rel_uncertainty(self) -> float:
        """Half the width of the posterior's 90 % interval in ln k over 1.645 (a sigma of ln k)."""
        p = self.posterior
        return math.log(p.p95 / p.p05) / (2 * 1.645)

    def as_dict(self) -> dict:
        return {
            "key": self.key,
            "value": self.value,
            "unit": self.unit,
            "calibration_set": [
                {"paper_key": k, "value": PAPER[k].value, "unit": PAPER[k].unit, "where": PAPER[k].where}
                for k in self.calibration_set
            ],
            "method": self.method,
            "date": self.date,
            "study": self.study,
            "rel_uncertainty": self.rel_uncertainty,
            "uncertainty_source": self.uncertainty_source,
            "posterior": self.posterior.as_dict(),
        }


FITTED: tuple[FittedParameter, ...] = (
    FittedParameter(
        key="contact.tissue_stiffness_N_per_m",
        value=ContactParams().tissue_stiffness_N_per_m,
        unit="N/m",
        calibration_set=("static_mean_force_N",),
        method="closed form F = Kz k (δz - e)/(Kz + k) with e = 0 for the start, one refinement with "
        "the effective e of the first co-simulated round, then secant; each round co-simulates the "
        "four static scans (Fig. 8 settings, the robot's measurement chain at its defaults) and pools "
        "their in-contact 20 Hz robot-reported |F_zU|",
        date="2026-12-15",
        study="robust study calibrate",
        uncertainty_source="robust_core.fitted.posterior: the calibration set and the datasheet's force "
        "accuracy and resolution only (paper Sec. II); no predicted row",
    ),
)
"""The fitted parameters: each value is params.py's default (the number lives there, this says it
was fitted and on what)."""


def fitted(key: str) -> FittedParameter | None:
    """The FittedParameter of dotted key ``key``, or None if it is not fitted."""
    return next((f for f in FITTED if f.key == key), None)


def calibration_keys() -> set[str]:
    """The PAPER keys some fitted parameter was fitted to."""
    return {k for f in FITTED for k in f.calibration_set}


def is_calibrated(paper_key: str) -> bool:
    """True if ``paper_key`` is calibration data: a statistic of it is calibrated, not predicted."""
    return paper_key in calibration_keys()
