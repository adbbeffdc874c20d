"""The accuracy stage: the positioning-accuracy experiment on the gelatin phantom (Fig. 7)."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from robust_core.accuracy import AccuracyParams, run_accuracy, run_accuracy_repeats
from robust_core.io.atomic import atomic_write_bytes, atomic_write_text
from robust_core.io.run_folder import ACCURACY_IMAGES_PNG, ACCURACY_JSON

__all__ = ["accuracy"]


def accuracy(
    out_dir: str | os.PathLike, params: AccuracyParams = AccuracyParams(), repeats: int = 10
) -> dict[str, Any]:
    """``repeats`` experiments pooled (robust_core.accuracy.run_accuracy_repeats) into
    out_dir/accuracy.json, and the four B-mode images of the first into accuracy_images.png
    (out_dir is a run folder's accuracy/ when ``robust run`` calls it). Returns the JSON's content."""
    params = params.validate()
    res = run_accuracy_repeats(params, repeats=repeats)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out / ACCURACY_JSON, json.dumps(res, indent=2))
    first = run_accuracy(params)
    ok, buf = cv2.imencode(".png", np.hstack(first.images))
    if ok:
        atomic_write_bytes(out / ACCURACY_IMAGES_PNG, buf.tobytes())
    return res
