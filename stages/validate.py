"""The validation stage: the paper's validation spec run by the verify engine (verify.validation:
the Monte Carlo of the paper's experiments, cosim.validation.run_sets, and its agreement
verdicts) and its report, into a folder of its own or a run folder's validation/ (which the run
report embeds)."""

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
    fmus: dict[str, Path] | None = None,
    branches: dict[str, Any] | None = None,
    corners: int | None = None,
    corner_samples: int | None = None,
    corner_design: str | None = None,
    screen_samples: int | None = None,
) -> tuple[dict[str, Any], list[Path]]:
    """verify.validation.validate into out_dir (validation.json, verdict.json, junit.xml,
    bands.npz, runs/), then validation.html and validation.pdf unless ``report`` is False.
    ``fmus``: the built system (built here when None). Returns the JSON's content and the
    report's paths."""
    from verify.validation import validate

    if fmus is None:
        from models.build import build_fmus

        fmus = build_fmus()
    res = validate(
        out_dir,
        samples,
        fmus=fmus,
        seed=seed,
        workers=workers,
        scheduler=scheduler,
        duration_s=duration_s,
        progress=progress,
        branches=branches,
        corners=corners,
        corner_samples=corner_samples,
        corner_design=corner_design,
        screen_samples=screen_samples,
    )
    paths: list[Path] = []
    if report:
        from reports.validation_report import write_validation_report

        paths = list(write_validation_report(out_dir))
    return res, paths
