"""Requirements on the analysis of the impedance loop: ``"phase_margin_deg >= 45"``.

The quantities are those ``robust analyse`` reports for the run's own setting
(``analysis.report_data.setting_summary``: the params' Kc, damping mode, δz and tissue, at the
first pose of the scenario's surface, in contact): the z-loop margins, the least decoupled damping
ratio and the steady normal force of the full robot model. A requirement is ``Q >= b``,
``Q <= b`` (or ``>``, ``<``) or a band ``lo <= Q <= hi``; ρ = Q - b for a lower bound, b - Q for
an upper bound, the smaller of the two for a band, in Q's unit. A margin python-control reports
as infinite (no crossover) has ρ = +inf.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from robust_core.errors import UserError

__all__ = ["QUANTITIES", "AnalysisRequirement", "parse_analysis", "analysis_values", "analysis_rho"]


def _margin(key: str) -> Callable[[dict], float]:
    def get(summary: dict) -> float:
        v = summary["margins_contact"][key]
        return math.inf if v is None else float(v)

    return get


QUANTITIES: dict[str, tuple[str, str, Callable[[dict], float]]] = {
    "phase_margin_deg": ("deg", "phase margin of the z loop in contact", _margin("phase_margin_deg")),
    "gain_margin_db": ("dB", "gain margin of the z loop in contact", _margin("gain_margin_db")),
    "delay_margin_ms": ("ms", "delay margin of the z loop in contact", _margin("delay_margin_ms")),
    "least_damping_ratio": (
        "1",
        "least decoupled damping ratio over the six axes (Kd_ii / 2 sqrt(Kc_i Lambda_ii))",
        lambda s: float(min(s["damping_ratio_decoupled"])),
    ),
    "steady_force_N": (
        "N",
        "steady normal force of the full robot model on the tissue",
        lambda s: float(s["steady_force_full_robot_N"]),
    ),
}
"""name -> (unit, description, getter from setting_summary's dict)."""

_NUM = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"
_ONE = re.compile(rf"^\s*([A-Za-z_]\w*)\s*(>=|<=|>|<)\s*({_NUM})\s*$")
_BAND = re.compile(rf"^\s*({_NUM})\s*(<=|<)\s*([A-Za-z_]\w*)\s*(<=|<)\s*({_NUM})\s*$")


@dataclass(frozen=True)
class AnalysisRequirement:
    text: str
    quantity: str
    low: float | None
    high: float | None

    @property
    def unit(self) -> str:
        return QUANTITIES[self.quantity][0]


def parse_analysis(text: str) -> AnalysisRequirement:
    """``"Q >= b"``, ``"Q <= b"`` or ``"lo <= Q <= hi"``; UserError naming the problem."""
    if not isinstance(text, str):
        raise UserError(f"an analysis requirement is a string like 'phase_margin_deg >= 45', got {text!r}")
    m, b = _ONE.match(text), _BAND.match(text)
    if m:
        q, op, bound = m.group(1), m.group(2), float(m.group(3))
        low, high = (bound, None) if op.startswith(">") else (None, bound)
    elif b:
        q, low, high = b.group(3), float(b.group(1)), float(b.group(5))
        if low > high:
            raise UserError(f"analysis requirement {text!r}: the band's low end {low} is above its high end {high}")
    else:
        raise UserError(
            f"malformed analysis requirement {text!r}: expected 'QUANTITY >= BOUND', "
            "'QUANTITY <= BOUND' or 'LOW <= QUANTITY <= HIGH'"
        )
    if q not in QUANTITIES:
        raise UserError(f"unknown analysis quantity {q!r} in {text!r}; known: {', '.join(QUANTITIES)}")
    return AnalysisRequirement(text, q, low, high)


def analysis_values(params, region: str) -> dict[str, float]:
    """Every quantity of QUANTITIES for ``params`` (a SimParams) at the first pose of ``region``."""
    from analysis.report_data import setting_summary

    summary = setting_summary(params, region)
    return {name: getter(summary) for name, (_, _, getter) in QUANTITIES.items()}


def analysis_rho(req: AnalysisRequirement, values: dict[str, Any]) -> float:
    """ρ = value - low / high - value (the smaller of both for a band)."""
    v = float(values[req.quantity])
    rhos = []
    if req.low is not None:
        rhos.append(v - req.low)
    if req.high is not None:
        rhos.append(req.high - v)
    return float(min(rhos))
