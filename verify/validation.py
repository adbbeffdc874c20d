"""``robust validate`` as the verification spec it is: verify/specs/paper_validation.toml, with the
command's options laid over it, run by the verify engine (verify.engine.run_verify, whose
agreement requirements verify.agreement decides)."""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

__all__ = ["PAPER_VALIDATION_SPEC", "validation_spec", "validate"]

PAPER_VALIDATION_SPEC = Path(__file__).parent / "specs" / "paper_validation.toml"
"""The paper's Section III rows as agreement requirements."""


def validation_spec(
    samples: int | None = None,
    *,
    seed: int | None = None,
    workers: int | None = None,
    duration_s: float | None = None,
    table: tuple = (),
    accuracy: bool | None = None,
    branches: dict[str, Any] | None = None,
    corners: int | None = None,
    corner_samples: int | None = None,
    corner_design: str | None = None,
    screen_samples: int | None = None,
):
    """The built-in validation spec with the given values in place of its own (None keeps the file's)."""
    from .spec import load_spec

    # the values are checked where the engine starts (cosim.validation.check_sets), before a file goes
    spec = load_spec(PAPER_VALIDATION_SPEC)
    given = {
        "samples": samples, "seed": seed, "workers": workers, "duration_s": duration_s, "accuracy": accuracy,
        "corners": corners, "corner_samples": corner_samples, "corner_design": corner_design,
        "screen_samples": screen_samples,
    }  # fmt: skip
    spec = dataclasses.replace(spec, **{k: v for k, v in given.items() if v is not None}, uncertain=tuple(table))
    if branches:
        spec = dataclasses.replace(spec, branches={**spec.branches, **branches})
    return spec


def validate(
    out: str | Path,
    samples: int = 200,
    *,
    fmus: dict[str, Path],
    scheduler: str | None = None,
    progress: Callable[[int, int], None] | None = None,
    **options: Any,
) -> dict[str, Any]:
    """The validation into ``out`` (:func:`validation_spec`'s ``options``); returns validation.json's
    content, whose rows carry the engine's verdicts (DIR/verdict.json and junit.xml beside it)."""
    from robust_core.io.run_folder import VALIDATION_JSON

    from .engine import run_verify

    spec = validation_spec(samples, **options)
    run_verify(spec, out, fmus=fmus, scheduler=scheduler, progress=False, on_run=progress)
    return json.loads((Path(out) / VALIDATION_JSON).read_text())
