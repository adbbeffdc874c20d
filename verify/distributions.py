"""Uncertain parameters of a verify spec: bounded distributions, sampled through their quantile
function, epistemic intervals (a fixed value nobody knows: no distribution), and the exact
(Clopper-Pearson) bounds of a violation probability.

One model of uncertain inputs serves ``robust validate`` and ``robust verify``: a Parameter is the
spec's spelling of a ``robust_core.uncertainty.Uncertain`` (:meth:`Parameter.to_uncertain`: the
same natures, a source, and the same truncated distributions, ``uncertainty.truncated_ppf``, so
"lognormal" means (mu, sigma of ln x) truncated to [low, high] in both).

Every distribution lives on its bounds [low, high]: ``uniform``; ``normal`` (mean, std) and
``lognormal`` (mu, sigma of ln x) truncated to the bounds; ``triangular`` (mode). Samples are
x = F⁻¹(u) of the truncated distribution, u uniform on [0, 1): Monte Carlo draws u with
``numpy.random.default_rng(seed)``, the Sobol design (SALib) gives u, the optimiser searches x
in the box directly.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from robust_core.binomial import clopper_pearson, one_sided_bounds
from robust_core.errors import UserError
from robust_core.uncertainty import Uncertain, base_distribution, truncated_ppf

__all__ = ["Parameter", "DISTRIBUTIONS", "NATURES", "clopper_pearson", "one_sided_bounds", "sample_unit", "to_points"]

NATURES = ("aleatory", "epistemic")
"""aleatory: varies run to run, drawn from its distribution; epistemic: one fixed value inside an
interval that nobody knows, never drawn: the verdict is taken at the worst of the interval's corners."""

DISTRIBUTIONS = {
    "uniform": (),
    "normal": ("mean", "std"),
    "lognormal": ("mu", "sigma"),
    "triangular": ("mode",),
}
"""distribution -> its shape keys (besides low, high)."""


@dataclass(frozen=True)
class Parameter:
    key: str
    """Dotted SimParams key (SI units, as its name says)."""
    distribution: str
    low: float
    high: float
    shape: dict[str, float] = field(default_factory=dict)
    nominal: float | None = None
    nature: str = "aleatory"
    """'aleatory' (``distribution`` holds) or 'epistemic' (an interval: ``distribution`` is 'interval')."""
    source: str = ""
    """Where the range comes from (the spec's ``source`` key: a citation, a measurement, or
    "assumption: reason"); empty when the spec gives none (reported as such)."""

    @property
    def epistemic(self) -> bool:
        return self.nature == "epistemic"

    def check(self) -> None:
        """UserError naming the key for a distribution that does not fit its bounds."""
        k, lo, hi = self.key, self.low, self.high
        if not (np.isfinite(lo) and np.isfinite(hi)) or not lo < hi:
            raise UserError(f"parameter {k!r}: need finite low < high, got low = {lo!r}, high = {hi!r}")
        s = self.shape
        if self.epistemic:
            return
        if self.distribution == "normal":
            if not s["std"] > 0:
                raise UserError(f"parameter {k!r}: std must be > 0, got {s['std']!r}")
            if not lo <= s["mean"] <= hi:
                raise UserError(f"parameter {k!r}: mean {s['mean']!r} is outside its bounds [{lo!r}, {hi!r}]")
        elif self.distribution == "lognormal":
            if lo <= 0:
                raise UserError(f"parameter {k!r}: a lognormal needs low > 0, got {lo!r}")
            if not s["sigma"] > 0:
                raise UserError(f"parameter {k!r}: sigma must be > 0, got {s['sigma']!r}")
            if not lo <= np.exp(s["mu"]) <= hi:
                raise UserError(
                    f"parameter {k!r}: the median exp(mu) = {np.exp(s['mu']):.6g} is outside its "
                    f"bounds [{lo!r}, {hi!r}]"
                )
        elif self.distribution == "triangular":
            if not lo <= s["mode"] <= hi:
                raise UserError(f"parameter {k!r}: mode {s['mode']!r} is outside its bounds [{lo!r}, {hi!r}]")
        mass = self._cdf(hi) - self._cdf(lo)
        if not mass > 1e-12:
            raise UserError(f"parameter {k!r}: the {self.distribution} distribution has no mass inside its bounds")

    def _args(self) -> tuple[float, float]:
        """(a, b) of ``uncertainty.base_distribution`` for this distribution."""
        s = self.shape
        return {
            "uniform": (self.low, self.high),
            "normal": (s.get("mean", 0.0), s.get("std", 1.0)),
            "lognormal": (s.get("mu", 0.0), s.get("sigma", 1.0)),
            "triangular": (s.get("mode", self.low), 0.0),
        }[self.distribution]

    def _dist(self):
        return base_distribution(self.distribution, *self._args(), self.low, self.high, self.key)

    def _cdf(self, x: float) -> float:
        return float(self._dist().cdf(x))

    def ppf(self, u: np.ndarray) -> np.ndarray:
        """Quantiles of the distribution truncated to [low, high] at u in [0, 1]."""
        return truncated_ppf(self.distribution, *self._args(), self.low, self.high, u, self.key)

    def to_uncertain(self) -> Uncertain:
        """This parameter in the one model of uncertain inputs (robust_core.uncertainty)."""
        source = self.source or "assumption: the verify spec gives no source for this range"
        if self.epistemic:
            return Uncertain(
                self.key, self.key, "epistemic", "", source, low=self.low, high=self.high, nominal=self.nominal
            )
        a, b = self._args()
        return Uncertain(
            self.key,
            self.key,
            "aleatory",
            "",
            source,
            dist=self.distribution,
            a=a,
            b=b,
            low=self.low,
            high=self.high,
            nominal=self.nominal,
        )


def sample_unit(n: int, dim: int, seed: int) -> np.ndarray:
    """(n, dim) independent uniforms on [0, 1) from ``seed``."""
    return np.random.default_rng(seed).random((n, dim))


def to_points(params: list[Parameter], u: np.ndarray) -> list[dict[str, float]]:
    """Parameter points (key -> value) from unit-cube rows u (n, len(params)); an epistemic
    parameter maps u linearly onto its interval (used only by the box searches and the Sobol
    design, which state that they treat an interval as uniform)."""
    cols = [
        p.low + np.asarray(u[:, i], dtype=float) * (p.high - p.low) if p.epistemic else p.ppf(u[:, i])
        for i, p in enumerate(params)
    ]
    return [{p.key: float(c[j]) for p, c in zip(params, cols)} for j in range(u.shape[0])]
