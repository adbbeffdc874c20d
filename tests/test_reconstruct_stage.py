"""The imaging stage's ``compress_jugular`` switch on frames of a real co-simulated neck scan.

Six frames of a co-simulated static-neck scan (contact forces from the FMUs, not set by hand) over
the jugular, reconstructed with the switch off and on. Expected from physiology, not from the
code's output: the probe's contact pressure at scan forces (several N on a 10 mm thick face) is
many times the supine jugular's venous pressure of ~1 kPa (7.5 mmHg; Guyton & Hall ch. 15),
and the internal jugular vein is the vessel a light probe press flattens (sonographers tell it
from the carotid so); so a living vein collapses, its lumen in the label volume shrinks and
its IoU falls. Switched off (the paper's phantom), the force changes nothing.
"""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

from robust_core.imaging.reconstruction import read_volume_nrrd
from robust_core.io.record import ScanRecord
from robust_core.params import ContactParams
from robust_core.scene.phantom import LABELS, default_phantom

# every test here is slow: 5 s in all under the full suite's --durations=0 (pytest -m "not slow" skips them)
pytestmark = pytest.mark.slow

N_FRAMES = 6
"""Frames kept of the scan: enough for the K-means and a volume, few enough to be quick."""

VENOUS_PRESSURE_PA = 1000.0
"""The supine jugular's intraluminal pressure, 7.5 mmHg (Guyton & Hall ch. 15): the external
stress at which it starts to collapse."""


def _frames(rec: ScanRecord, idx: np.ndarray) -> ScanRecord:
    per_frame = {
        f: getattr(rec, f)[idx]
        for f in (
            "frame_t_s",
            "frame_T_B_F",
            "frame_contact_first",
            "frame_contact_last",
            "frame_body_offset_z_m",
            "frame_force_U_N",
        )
    }
    if rec.frame_true_force_U_N is not None:
        per_frame["frame_true_force_U_N"] = rec.frame_true_force_U_N[idx]
    return replace(rec, **per_frame)


@pytest.fixture(scope="module")
def contact_record(tmp_path_factory, fmus):
    """N_FRAMES frames of a real static-neck scan, in settled contact, the probe over the jugular."""
    from cosim.run import run_scenario

    scan = tmp_path_factory.mktemp("scan")
    run_scenario("static-neck", scan, fmus=fmus)
    rec = ScanRecord.load(scan)
    jug = default_phantom().tubes[0]
    y = rec.frame_T_B_U[:, 1, 3]
    F = rec.frame_force_U_N[:, 2]
    over = (rec.frame_contact_first >= 0) & (y >= jug.y_min_m) & (y <= jug.y_max_m) & (F > 0)
    ok = np.nonzero(over & (F >= 0.8 * np.median(F[over])))[0]  # settled contact, not the touch-down
    assert ok.size >= N_FRAMES, f"only {ok.size} frames in contact over the jugular"
    return _frames(rec, ok[np.linspace(0, ok.size - 1, N_FRAMES).round().astype(int)])


def _reconstruct(rec: ScanRecord, folder, compress: bool, workers: int):
    from stages.reconstruct import reconstruct_run

    rec.save(folder)
    summary = reconstruct_run(folder, spacing_m=5e-4, ply=False, compress_jugular=compress, workers=workers)
    assert json.loads((folder / "segmentation.json").read_text()) == json.loads(json.dumps(summary))
    labels, _ = read_volume_nrrd(folder / "volume_labels.nrrd")
    return summary, labels


def test_compress_jugular_switch_on_a_contact_record(contact_record, tmp_path):
    rec = contact_record
    cp = ContactParams()
    # the premise, from the recorded forces alone: the mean pressure under the whole face
    pressure = rec.frame_force_U_N[:, 2] / (cp.face_width_m * cp.face_thickness_m)
    assert np.all(pressure > 3 * VENOUS_PRESSURE_PA), pressure

    off, lab_off = _reconstruct(rec, tmp_path / "off", compress=False, workers=2)
    on, lab_on = _reconstruct(rec, tmp_path / "on", compress=True, workers=1)
    lumen = LABELS["jugular_lumen"]

    assert off["jugular_would_collapse_in_a_living_neck"] and on["jugular_would_collapse_in_a_living_neck"]
    assert on["jugular_compressed"] is True and off["jugular_compressed"] is False
    assert on["jugular_area_fraction_min"] < 0.5  # flattened, not merely dented
    # both cases' IoU in both runs; each case's the same whichever run (and process) formed it
    for s in (off, on):
        assert s["iou_jugular_with_compression"] is not None and s["iou_jugular_without_compression"] is not None
    assert off["iou_jugular"] == off["iou_jugular_without_compression"]
    assert on["iou_jugular"] == on["iou_jugular_with_compression"]
    assert on["iou_jugular_with_compression"] == off["iou_jugular_with_compression"]
    assert on["iou_jugular_without_compression"] == off["iou_jugular_without_compression"]
    # a slit lumen (a few per cent of the round one's area) is lost in the wall's blur: a fixed
    # boundary error costs a thin structure most of its IoU (issue 16: 0.85 round, 0.61 at 1.5 mm)
    assert on["iou_jugular_with_compression"] < off["iou_jugular_without_compression"]
    # the label volume follows: the collapsed lumen has well under half the open one's voxels,
    # the carotid (an artery at ~13 kPa) stays as it is
    n_off, n_on = int((lab_off == lumen).sum()), int((lab_on == lumen).sum())
    assert n_off > 0 and n_on < 0.5 * n_off, (n_on, n_off)
    carotid = LABELS["carotid_lumen"]
    assert int((lab_on == carotid).sum()) == int((lab_off == carotid).sum())

    # switched off, the force changes nothing: the same labels as with no force at all, and in
    # the images the open lumen is anechoic (darker than the tissue around it)
    still = replace(rec, frame_force_U_N=np.zeros_like(rec.frame_force_U_N))
    none, lab_none = _reconstruct(still, tmp_path / "none", compress=False, workers=2)
    assert not none["jugular_would_collapse_in_a_living_neck"]
    assert none["iou_jugular_with_compression"] is None and none["iou_jugular"] == off["iou_jugular"]
    np.testing.assert_array_equal(lab_none, lab_off)
    vol, _ = read_volume_nrrd(tmp_path / "off" / "volume.nrrd")
    assert vol[lab_off == lumen].mean() + 20 < vol[lab_off == LABELS["tissue"]].mean()


def test_the_skin_cloud_is_the_capture_the_run_planned_on(tmp_path):
    """Fig. 5(c)'s skin cloud comes from the camera frame of the run's own camera.noise_seed
    (params.json), not always from seed 0's; a folder without the key (written before it
    existed) gets seed 0's, the frame every run was planned on then."""
    from robust_core.io.run_folder import RunFolder
    from robust_core.scene.camera import default_capture
    from stages.reconstruct import _camera_seed, _surface_for

    rf = RunFolder(tmp_path)
    rec = type("Rec", (), {"phantom": "default", "frame_body_offset_z_m": np.zeros(1)})()
    footprint = default_capture(seed=0).points_B[::5000]  # any patch of the skin
    rf.params.write_text(json.dumps({"camera": {"noise_seed": 7}}))
    pts7, _, source = _surface_for(rec, default_phantom(), footprint, _camera_seed(rf))
    assert source == "camera"
    of = lambda seed: set(map(tuple, default_capture(seed=seed).points_B))
    assert set(map(tuple, pts7)) <= of(7)
    assert not set(map(tuple, pts7)) & of(0)  # another noise draw: no point in common
    rf.params.write_text(json.dumps({"impedance": {}}))
    assert _camera_seed(rf) == 0
