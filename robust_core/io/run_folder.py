"""The names of a run folder's artefacts, each written once here.

A run folder is what ``robust scan`` starts and ``robust reconstruct``, ``robust accuracy``,
``robust analyse`` and ``robust run`` add to; other tools read it, so every name below is a
contract (extend, never rename). Writers and readers take the paths from :class:`RunFolder`;
the bare names are module constants for code that addresses one sub-folder on its own (the
accuracy and analysis stages write into a folder given by ``--out``).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

__all__ = [
    "RunFolder",
    "METRICS_JSON",
    "PARAMS_JSON",
    "RESULTS_NPZ",
    "RESULTS_JSON",
    "RECORD_NPZ",
    "PATH_CSV",
    "SYSTEM_SSP",
    "SURFACE_BIN",
    "MOTION_CSV",
    "SURFACE_CLOUD_PLY",
    "PATH_PNG",
    "IMAGES_DIR",
    "VOLUME_SLICES_PNG",
    "VOLUME_NRRD",
    "US_CLOUD_PLY",
    "MULTIMODAL_PLY",
    "SEGMENTATION_PLY",
    "SEGMENTATION_JSON",
    "PAPER_DIR",
    "PAPER_EXPERIMENTS_JSON",
    "CALIBRATION_JSON",
    "ACCURACY_DIR",
    "ACCURACY_JSON",
    "ACCURACY_IMAGES_PNG",
    "ANALYSIS_DIR",
    "ANALYSIS_JSON",
    "REPORT_HTML",
    "REPORT_PDF",
    "STAGES_JSON",
    "VALIDATION_DIR",
    "VALIDATION_JSON",
    "VALIDATION_BANDS_NPZ",
    "VALIDATION_SETTINGS_JSON",
    "VALIDATION_HTML",
    "VALIDATION_PDF",
]

# the scan (cosim.run.run_scenario, cosim.recorder)
METRICS_JSON = "metrics.json"
"""Scalar metrics of the scan (cosim.metrics), the scenario's name under ``scenario``."""
PARAMS_JSON = "params.json"
"""The full parameter set of the run (robust_core.params.SimParams.to_json)."""
RESULTS_NPZ = "results.npz"
"""The recorded signals (cosim.recorder)."""
RESULTS_JSON = "results.json"
"""Their names, units and the FMUs' SHA-256 (cosim.recorder)."""
RECORD_NPZ = "record.npz"
"""The scan record at the frame rate: poses, forces, contact (robust_core.io.record.ScanRecord)."""
PATH_CSV = "path.csv"
"""The planned probe poses (robust_core.scene.planning.ScanPath.to_csv)."""
SYSTEM_SSP = "system.ssp"
"""The co-simulated system (SSP archive, cosim.system.write_ssp)."""
SURFACE_BIN = "surface.bin"
"""The contact FMU's surface height field (robust_core.scene.phantom.write_surface_file)."""
MOTION_CSV = "motion.csv"
"""The contact FMU's body-motion profile, when the scenario's is a table
(robust_core.scene.body_motion.write_motion_file); absent for a still body or the built-in sine."""
# the path picture (stages.path_picture)
SURFACE_CLOUD_PLY = "surface_cloud.ply"
"""The camera cloud the path was planned on (PLY, B, metres)."""
PATH_PNG = "path.png"
"""The planned path drawn over that cloud."""
# imaging (stages.reconstruct)
IMAGES_DIR = "images"
"""Example frames ``frame_NNNN.png`` (B-mode | EPF | segmentation | truth) and the volume's slices."""
VOLUME_SLICES_PNG = "volume_slices.png"
"""Inside IMAGES_DIR: the volume cut at mid y (x-z) and mid x (y-z)."""
VOLUME_NRRD = "volume.nrrd"
VOLUME_MASK_NRRD = "volume_mask.nrrd"
"""Beside VOLUME_NRRD, same grid: 1 where a voxel has data (inserted or hole-filled), 0 where no
frame reached it (an anechoic voxel is 0 in volume.nrrd too)."""
VOLUME_LABELS_NRRD = "volume_labels.nrrd"
"""Beside VOLUME_NRRD, same grid: the ground-truth tissue labels (phantom LABELS) inserted from
the frames' label images, as the images were; 0 where no frame reached."""
US_CLOUD_PLY = "us_cloud.ply"
MULTIMODAL_PLY = "multimodal.ply"
SEGMENTATION_PLY = "segmentation.ply"
SEGMENTATION_JSON = "segmentation.json"
# the paper's force experiments (cosim.studies.paper_experiments) and a study's calibration
PAPER_DIR = "paper"
PAPER_EXPERIMENTS_JSON = "paper_experiments.json"
CALIBRATION_JSON = "calibration.json"
# accuracy (stages.accuracy) and analysis (stages.analyse), each in its own sub-folder
ACCURACY_DIR = "accuracy"
ACCURACY_JSON = "accuracy.json"
ACCURACY_IMAGES_PNG = "accuracy_images.png"
ANALYSIS_DIR = "analysis"
ANALYSIS_JSON = "analysis.json"
# the validation Monte Carlo (robust validate --out DIR; inside a run folder DIR = validation/,
# which the run report then embeds)
VALIDATION_DIR = "validation"
VALIDATION_JSON = "validation.json"
"""rows (one per statistic: paper, median, p05, p95, inside, kind, note), fitted, uncertain, budget."""
VALIDATION_BANDS_NPZ = "bands.npz"
"""Figs. 8-9: per-time 5/50/95 % of force and probe height, and the nominal run, per figure run."""
VALIDATION_SETTINGS_JSON = "validation_settings.json"
"""Seed, run length and FMU checksums of the runs in the folder (a rerun must match them)."""
VALIDATION_HTML = "validation.html"
VALIDATION_PDF = "validation.pdf"
# the report and the pipeline's timings (robust run)
REPORT_HTML = "report.html"
REPORT_PDF = "report.pdf"
STAGES_JSON = "stages.json"
"""Wall time of each stage of ``robust run`` (s, one key per stage that completed), ``complete``
and ``records``: per stage its status, key and output digests (robust_cli.pipeline, ``--resume``)."""


@dataclass(frozen=True)
class RunFolder:
    """The paths of one run folder's artefacts: ``RunFolder(out).metrics`` is ``out/metrics.json``."""

    root: Path

    def __init__(self, root: str | os.PathLike):
        object.__setattr__(self, "root", Path(root))

    def __fspath__(self) -> str:
        return os.fspath(self.root)

    def _p(self, *parts: str) -> Path:
        return self.root.joinpath(*parts)

    metrics = property(lambda self: self._p(METRICS_JSON))
    params = property(lambda self: self._p(PARAMS_JSON))
    results_npz = property(lambda self: self._p(RESULTS_NPZ))
    results_json = property(lambda self: self._p(RESULTS_JSON))
    record = property(lambda self: self._p(RECORD_NPZ))
    path_csv = property(lambda self: self._p(PATH_CSV))
    system_ssp = property(lambda self: self._p(SYSTEM_SSP))
    surface_bin = property(lambda self: self._p(SURFACE_BIN))
    motion_csv = property(lambda self: self._p(MOTION_CSV))
    surface_cloud = property(lambda self: self._p(SURFACE_CLOUD_PLY))
    path_png = property(lambda self: self._p(PATH_PNG))
    images_dir = property(lambda self: self._p(IMAGES_DIR))
    volume_slices_png = property(lambda self: self._p(IMAGES_DIR, VOLUME_SLICES_PNG))
    volume = property(lambda self: self._p(VOLUME_NRRD))
    volume_mask = property(lambda self: self._p(VOLUME_MASK_NRRD))
    volume_labels = property(lambda self: self._p(VOLUME_LABELS_NRRD))
    us_cloud = property(lambda self: self._p(US_CLOUD_PLY))
    multimodal = property(lambda self: self._p(MULTIMODAL_PLY))
    segmentation_ply = property(lambda self: self._p(SEGMENTATION_PLY))
    segmentation = property(lambda self: self._p(SEGMENTATION_JSON))
    paper_dir = property(lambda self: self._p(PAPER_DIR))
    paper_experiments = property(lambda self: self._p(PAPER_DIR, PAPER_EXPERIMENTS_JSON))
    calibration = property(lambda self: self._p(CALIBRATION_JSON))
    accuracy_dir = property(lambda self: self._p(ACCURACY_DIR))
    accuracy = property(lambda self: self._p(ACCURACY_DIR, ACCURACY_JSON))
    analysis_dir = property(lambda self: self._p(ANALYSIS_DIR))
    analysis = property(lambda self: self._p(ANALYSIS_DIR, ANALYSIS_JSON))
    report_html = property(lambda self: self._p(REPORT_HTML))
    report_pdf = property(lambda self: self._p(REPORT_PDF))
    stages = property(lambda self: self._p(STAGES_JSON))
    validation_dir = property(lambda self: self._p(VALIDATION_DIR))
    validation = property(lambda self: self._p(VALIDATION_DIR, VALIDATION_JSON))

    def image_frame(self, k: int) -> Path:
        """IMAGES_DIR/frame_NNNN.png: example frame k."""
        return self._p(IMAGES_DIR, f"frame_{k:04d}.png")

    def segmentation_frame(self, k: int) -> Path:
        """segmentation_frame_NNNN.png: one of two example frames the run report shows."""
        return self._p(f"segmentation_frame_{k:04d}.png")
