"""Segmentation: the paper's EPF + 3-means pipeline on simulated neck scans, and its IoU."""

import numpy as np
import pytest

from robust_core.errors import UserError
from robust_core.imaging.segmentation import jugular_iou, segment_improved, segment_paper
from robust_core.imaging.ultrasound import PRESETS, simulate_record
from robust_core.params import ToolParams
from robust_core.scene.phantom import LABELS, default_phantom
from robust_core.scene.sweeps import sweep_record

T_F_U = ToolParams().T_F_U


@pytest.fixture(scope="module")
def scan1():
    ph = default_phantom()
    rec = sweep_record(ph, 0.533, 0.09, 0.15, 16, T_F_U, press_m=0.002)
    imgs, labs = simulate_record(rec, "setting1", with_labels=True)
    return rec, imgs, labs


def test_iou_of_known_masks():
    truth = np.zeros((2, 20, 20), dtype=np.uint8)
    truth[:, 5:15, 5:15] = LABELS["jugular_lumen"]
    cls = np.full((2, 20, 20), 2, dtype=np.int8)
    cls[0, 5:15, 5:10] = 0  # half the mask: IoU 1/2
    cls[1, 5:15, 5:15] = 0
    cls[1, 0:5, :] = 0  # outside the rectangle: not counted
    r = jugular_iou(cls, truth)
    assert r["iou"] == pytest.approx(150 / 200)
    assert r["iou_mean_per_frame"] == pytest.approx(0.75)
    with pytest.raises(UserError, match="shape"):
        jugular_iou(cls[:1], truth)


@pytest.mark.slow
def test_paper_pipeline_on_setting1(scan1):
    rec, imgs, labs = scan1
    seg = segment_paper(imgs, rec.frame_T_B_F, T_F_U)
    # cluster naming rule: lumen darkest, wall brightest
    grey = seg.centroids[:, 3:].mean(axis=1)
    assert grey[0] < grey[2] < grey[1]
    # zero columns are never segmented
    zero = ~imgs.any(axis=1)
    assert np.all(seg.classes.transpose(0, 2, 1)[zero] == -1)
    r = jugular_iou(seg.classes, labs)
    assert r["n_frames_evaluated"] == 16
    assert r["iou"] > 0.8  # measured 0.86 on the 120-frame sweep; the paper's best is 0.89
    # the anechoic lumens (blood at -30 dB) fall into the darkest cluster; it is not only lumen
    # over the whole image, since the TGC's residual loss makes deep tissue dark too (issue 16)
    lum = seg.classes == 0
    inside = np.isin(labs, [LABELS["jugular_lumen"], LABELS["carotid_lumen"]])
    assert (lum & inside).sum() / inside.sum() > 0.85
    improved = segment_improved(imgs, rec.frame_T_B_F, T_F_U, dynamic_range_dB=PRESETS["setting1"].dynamic_range_dB)
    assert jugular_iou(improved.classes, labs)["iou"] > r["iou"]


def test_no_valid_pixels(scan1):
    rec, imgs, _ = scan1
    with pytest.raises(UserError, match="no valid pixels"):
        segment_paper(np.zeros_like(imgs), rec.frame_T_B_F, T_F_U)


@pytest.mark.slow
def test_compiled_assignment_equals_the_numpy_nearest_centroid(scan1):
    """Every valid pixel goes to the centroid the plain numpy float32 expression picks (the one
    segment_paper used before its loop was compiled), bit for bit; the improved segmentation
    from a given paper segmentation equals the one that segments again."""
    from robust_core.imaging.reconstruction import frame_pixels_B, zero_columns

    rec, imgs, _ = scan1
    seg = segment_paper(imgs, rec.frame_T_B_F, T_F_U, keep_filtered=True)
    T_B_U = rec.frame_T_B_F @ T_F_U
    valid = ~zero_columns(imgs)
    order = np.argsort(seg.centroids[:, 3:].mean(axis=1))
    assert list(order) == [0, 2, 1]  # ordered lumen, wall, tissue: darkest, brightest, middle
    c = seg.centroids.astype(np.float32)
    for k in range(imgs.shape[0]):
        P = frame_pixels_B(T_B_U[k], valid_columns=valid[k]).astype(np.float32).reshape(-1, 3)
        g = seg.filtered[k][:, valid[k]].astype(np.float32).reshape(-1, 1) * (1.0 / 255.0)
        F = np.concatenate([P, np.repeat(g, 3, axis=1)], axis=1)
        want = np.argmin(((F[:, None, :] - c[None]) ** 2).sum(axis=2), axis=1).astype(np.int8)
        np.testing.assert_array_equal(seg.classes[k][:, valid[k]].ravel(), want)
    dr = PRESETS["setting1"].dynamic_range_dB
    before = seg.classes.copy()
    again = segment_improved(imgs, rec.frame_T_B_F, T_F_U, dynamic_range_dB=dr)
    reused = segment_improved(imgs, rec.frame_T_B_F, T_F_U, dynamic_range_dB=dr, paper=seg)
    np.testing.assert_array_equal(again.classes, reused.classes)
    np.testing.assert_array_equal(seg.classes, before)  # the paper's segmentation is left as it was
    assert not np.array_equal(reused.classes, before)
