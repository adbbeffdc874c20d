"""The paper's reported numbers (Šuligoj et al., IEEE Access 9, 2021), in SI units, once.

These are facts to reproduce or check, not parameters: calibration targets, test bands and the
"paper vs simulation" table of the reports all read them here. Each carries where it is stated.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["PaperValue", "PAPER"]


@dataclass(frozen=True)
class PaperValue:
    key: str
    value: float
    unit: str
    where: str
    description: str
    low: float | None = None
    """Lower end where the paper gives a range (value is then its centre or its mean)."""
    high: float | None = None
    spread: float | None = None
    """± spread (one standard deviation) where the paper gives mean ± std."""


_VALUES = [
    PaperValue(
        "static_mean_force_N",
        6.11,
        "N",
        "Abstract",
        "mean normal force over the four static surfaces (the Conclusion gives 6.17 ± 1.19 N; "
        "the Abstract's value is used)",
        spread=1.18,
    ),
    PaperValue(
        "static_surface_mean_force_range_N",
        6.12,
        "N",
        "Sec. III, Fig. 8",
        "range of the per-surface mean normal force, static scans",
        low=5.31,
        high=6.93,
    ),
    PaperValue(
        "moving_mean_force_N",
        6.63,
        "N",
        "Abstract, Sec. III, Fig. 9",
        "mean normal force on the moving body",
        spread=2.18,
    ),
    PaperValue("moving_min_force_N", 1.58, "N", "Sec. III", "lowest force on the moving body"),
    PaperValue("moving_max_force_N", 11.86, "N", "Sec. III", "highest force on the moving body"),
    PaperValue(
        "positioning_error_mm",
        1.19,
        "mm",
        "Abstract, Sec. III, Fig. 7",
        "mean Euclidean positioning error, 20 shafts in gelatin",
        spread=0.76,
    ),
    PaperValue(
        "best_jugular_iou", 0.89, "", "Abstract, Sec. III, Fig. 10", "best jugular-vein IoU over three US settings"
    ),
    PaperValue("force_accuracy_N", 0.8, "N", "Sec. II", "robot's relative force accuracy"),
    PaperValue("force_resolution_N", 0.05, "N", "Sec. II", "robot's force resolution (upper bound)"),
    PaperValue("force_log_rate_Hz", 20.0, "Hz", "Fig. 8", "force logging rate"),
    PaperValue("moving_amplitude_m", 0.025, "m", "Sec. III, Fig. 9", "vertical motion amplitude of the body"),
    PaperValue("moving_period_s", 3.0, "s", "Sec. III, Fig. 9", "cycle time of the body's motion"),
    PaperValue("moving_duration_s", 22.0, "s", "Sec. III", "duration of each moving-body run"),
]

PAPER: dict[str, PaperValue] = {v.key: v for v in _VALUES}
"""The paper's numbers by key."""
