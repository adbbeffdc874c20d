"""The validation stage: the Monte Carlo of the paper's experiments (cosim.validation) and its
report, into a folder of its own or a run folder's validation/ (which the run report embeds)."""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

__all__ = ["validation"]


def validation(
    out_dir: str | os.PathLike,
    samples: int,
    *,
    seed: int = 0,
    workers: int = 2,
    scheduler: str | None = None,
    duration_s: float | None = None,
    progress: Callable[[int, int], None] | None = None,
    report: bool = True,
    branches: dict[str, Any] | None = None,
    corners: int = 4,
    corner_samples: int | None = None,
) -> tuple[dict[str, Any], list[Path]]:
    """cosim.validation.validate into out_dir (validation.json, bands.npz, runs/), then
    validation.html and validation.pdf unless ``report`` is False. Returns the JSON's content
    and the report's paths."""
    from cosim.validation import validate

    res = validate(
        out_dir,
        samples,
        seed=seed,
        workers=workers,
        scheduler=scheduler,
        duration_s=duration_s,
        progress=progress,
        branches=branches,
        corners=corners,
        corner_samples=corner_samples,
    )
    paths: list[Path] = []
    if report:
        from reports.validation_report import write_validation_report

        paths = list(write_validation_report(out_dir))
    return res, paths
