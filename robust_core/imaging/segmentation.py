"""Tissue segmentation of the reconstructed US data (Section II.D, Fig. 6; evaluation of Fig. 10).

The paper's pipeline (:func:`segment_paper`):

1. Each grey image is turned into RGB and filtered with OpenCV's ``edgePreservingFilter``
   (the "EPF" of [34], Gastal & Oliveira's domain transform), neighbourhood sigma_s = 60 and
   edge-preserving threshold sigma_r = 0.15 (Section III). ``flags=cv2.RECURS_FILTER``: the
   domain transform's recursive filter, OpenCV's default, which the paper's two stated
   parameters leave unchanged (it names no filter flag).
2. The valid pixels (the intensity check's zero columns left out) go to B by eq. (2).
3. K-means with 3 clusters on XYZRGB points, as PCL's Kmeans on a PointXYZRGB cloud: position
   in metres, colour scaled to [0, 1] (``colour_scale`` = 1/255). A colour difference between
   tissues is ~0.3-0.6, a position difference within one structure a few millimetres
   (~0.005), so colour dominates locally, and position only matters across tens of millimetres
   ("the impact of point position grows with the distance between clustered points").
   The centroids are fitted on a random sample of the points (``n_fit``; cv2.kmeans, k-means++
   seeding, several attempts) and every point is then assigned to its nearest centroid.
4. Clusters are named by their centroid's mean colour: darkest = lumen (blood), brightest =
   wall, the middle one = tissue.

Evaluation (:func:`jugular_iou`), as the paper: in every frame the ground-truth jugular mask
(here the phantom's exact lumen labels instead of a manual outline) has a bounding rectangle;
within it, pixels segmented 'lumen' are compared to the mask. IoU = sum of intersections /
sum of unions over all rectangles (the 3D volume's Jaccard coefficient); the per-frame mean is
reported too.

An improved variant (:func:`segment_improved`, see there) is reported separately: the same EPF
and 3-means, with the lumen boundary placed at the linear-amplitude midpoint instead of the
log-grey midpoint, and a morphological opening/closing of the lumen class.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from ..errors import UserError
from ..params import ImageParams
from ..scene.phantom import LABELS
from .reconstruction import _affine_terms, check_images, zero_columns

__all__ = [
    "EPF_SIGMA_S",
    "EPF_SIGMA_R",
    "CLASS_NAMES",
    "epf",
    "Segmentation",
    "segment_paper",
    "segment_improved",
    "jugular_iou",
    "CLASS_RGB",
]

EPF_SIGMA_S = 60.0
"""Neighbourhood size sigma_s of the EPF (Section III)."""
EPF_SIGMA_R = 0.15
"""Edge-preserving threshold sigma_r of the EPF (Section III)."""
EPF_FLAGS = cv2.RECURS_FILTER
CLASS_NAMES = ("lumen", "wall", "tissue")
"""Class index -> name of the segmentation; -1 = not segmented (zero column)."""
CLASS_RGB = np.array([[220, 40, 40], [40, 200, 60], [50, 90, 230]], dtype=np.uint8)
"""Segmentation colours: lumen red, wall green, tissue blue (those of Fig. 6d)."""


def epf(
    image: np.ndarray, sigma_s: float = EPF_SIGMA_S, sigma_r: float = EPF_SIGMA_R, flags: int = EPF_FLAGS
) -> np.ndarray:
    """Grey (rows, cols) uint8 -> RGB -> OpenCV edge-preserving filter; (rows, cols, 3) uint8."""
    rgb = cv2.cvtColor(np.ascontiguousarray(image), cv2.COLOR_GRAY2BGR)
    return cv2.edgePreservingFilter(rgb, flags=flags, sigma_s=sigma_s, sigma_r=sigma_r)


@dataclass
class Segmentation:
    classes: np.ndarray
    """(N, rows, cols) int8: 0 lumen, 1 wall, 2 tissue, -1 not segmented (zero column)."""
    centroids: np.ndarray
    """(3, 6) K-means centroids (x, y, z in m; r, g, b scaled), ordered lumen, wall, tissue."""
    n_points: int
    """Points clustered (valid pixels)."""
    filtered: np.ndarray | None = None
    """(N, rows, cols) uint8 grey of the EPF output (its three channels are equal)."""


def _fit_features(
    filt: np.ndarray,
    T_B_U: np.ndarray,
    cols: np.ndarray,
    image: ImageParams,
    sel: np.ndarray,
    colour_scale: float,
    position_scale: float,
) -> np.ndarray:
    """(len(sel), 6) float32 XYZRGB features of one frame's valid pixels numbered ``sel`` (row
    major over rows x valid columns ``cols``): eq. (2) positions, the EPF grey thrice."""
    row_t, col_t = _affine_terms(T_B_U, image, np.zeros(3), 1.0)
    r, j = np.divmod(sel, cols.size)
    P = ((row_t[:, r] + col_t[:, cols[j]]).T * position_scale).astype(np.float32)
    g = filt[r, cols[j]].astype(np.float32)[:, None] * colour_scale
    return np.concatenate([P, np.repeat(g, 3, axis=1)], axis=1)


def _fit_sample(filt, T_B_U, valid, per_frame, image, n_fit, seed, colour_scale, position_scale) -> np.ndarray:
    """The XYZRGB features (float32) of min(n_fit, valid pixels) pixels drawn uniformly over all
    valid pixels: frame-wise counts ``per_frame``, then the features of those pixels only."""
    rng = np.random.default_rng(seed)
    n_valid = int(per_frame.sum())
    pick = np.sort(rng.choice(n_valid, size=min(n_fit, n_valid), replace=False))
    starts = np.r_[0, np.cumsum(per_frame)]
    fit = []
    for k in np.nonzero(per_frame)[0]:
        sel = pick[(pick >= starts[k]) & (pick < starts[k + 1])] - starts[k]
        if sel.size:
            fit.append(
                _fit_features(filt[k], T_B_U[k], np.nonzero(valid[k])[0], image, sel, colour_scale, position_scale)
            )
    return np.concatenate(fit).astype(np.float32)


def segment_paper(
    images: np.ndarray,
    T_B_F: np.ndarray,
    T_F_U: np.ndarray,
    image: ImageParams = ImageParams(),
    *,
    n_fit: int = 200_000,
    seed: int = 0,
    colour_scale: float = 1.0 / 255.0,
    position_scale: float = 1.0,
    attempts: int = 3,
    keep_filtered: bool = False,
) -> Segmentation:
    """The paper's segmentation (module doc): EPF -> eq. (2) -> 3-means on XYZRGB -> names."""
    from ._segkernels import assign_frame

    T_B_F = np.asarray(T_B_F, dtype=float)
    images = check_images(images, T_B_F.shape[0], image)
    T_B_U = T_B_F @ np.asarray(T_F_U, dtype=float)
    valid = ~zero_columns(images)
    n_valid = int(valid.sum()) * image.n_rows
    if n_valid < 3:
        raise UserError("segmentation: no valid pixels (every column is zero)")
    # R = G = B for a grey input; a frame without contact is all zero, and so is its EPF output
    filt = np.zeros_like(images)
    for k in np.nonzero(valid.any(axis=1))[0]:
        filt[k] = epf(images[k])[..., 0]
    per_frame = valid.sum(axis=1) * image.n_rows
    data = _fit_sample(filt, T_B_U, valid, per_frame, image, n_fit, seed, colour_scale, position_scale)
    cv2.setRNGSeed(seed)
    crit = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 100, 1e-6)
    _, _, centres = cv2.kmeans(data, 3, None, crit, attempts, cv2.KMEANS_PP_CENTERS)
    order = np.argsort(centres[:, 3:].mean(axis=1))  # dark -> bright
    named = np.empty(3, dtype=int)
    named[order[0]], named[order[2]], named[order[1]] = 0, 1, 2  # lumen, wall, tissue
    classes = np.full(images.shape, -1, dtype=np.int8)
    # every valid pixel to its nearest centroid (squared distance in float32, a compiled loop)
    c32 = np.ascontiguousarray(centres, dtype=np.float32)
    for k in np.nonzero(per_frame)[0]:
        row_t, col_t = _affine_terms(T_B_U[k], image, np.zeros(3), 1.0)
        cols = np.nonzero(valid[k])[0]
        assign_frame(
            row_t,
            np.ascontiguousarray(col_t[:, cols]),
            cols,
            filt[k],
            c32,
            named.astype(np.int8),
            np.float32(colour_scale),
            float(position_scale),
            classes[k],
        )
    ordered = np.empty_like(centres)
    for c in range(3):
        ordered[named[c]] = centres[c]
    return Segmentation(classes=classes, centroids=ordered, n_points=n_valid, filtered=filt if keep_filtered else None)


def segment_improved(
    images: np.ndarray,
    T_B_F: np.ndarray,
    T_F_U: np.ndarray,
    image: ImageParams = ImageParams(),
    *,
    dynamic_range_dB: float = 60.0,
    open_px: int = 5,
    paper: Segmentation | None = None,
    **kw,
) -> Segmentation:
    """The paper's pipeline with two changes (reported separately from it):

    1. The lumen/tissue decision is moved from the midpoint of the two centroids' grey levels
       (log-compressed) to the midpoint of their echo amplitudes (grey undone with the scanner's
       known dynamic range: a = 10^(g DR / (255 * 20))). A blurred edge reaches half its linear
       amplitude at the true boundary; in log grey the midpoint lies far out in the PSF's tail,
       inside the lumen, so the paper's rule shrinks the lumen by the wall's blooming.
    2. Per image, the lumen class is opened with a ``open_px`` disc (speckle-sized dark specks
       out) and closed (holes in the lumen filled).

    ``paper``: :func:`segment_paper` of these images with ``keep_filtered`` and these ``kw``, if
    the caller has it already (it is deterministic: the same EPF and K-means); it is not changed.
    """
    if paper is None:
        seg = segment_paper(images, T_B_F, T_F_U, image, keep_filtered=True, **kw)
    else:
        if paper.filtered is None or paper.classes.shape != np.shape(images):
            raise UserError("segment_improved: 'paper' must be segment_paper of these images with keep_filtered=True")
        seg = Segmentation(
            classes=paper.classes.copy(), centroids=paper.centroids, n_points=paper.n_points, filtered=paper.filtered
        )
    g_lumen, g_tissue = seg.centroids[0, 3:].mean() * 255.0, seg.centroids[2, 3:].mean() * 255.0
    amp = lambda g: 10.0 ** (np.asarray(g, dtype=float) * dynamic_range_dB / (255.0 * 20.0))
    g_cut = 255.0 * 20.0 / dynamic_range_dB * np.log10(0.5 * (amp(g_lumen) + amp(g_tissue)))
    ker = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (open_px, open_px))
    for k in range(seg.classes.shape[0]):
        c = seg.classes[k]
        valid = c >= 0
        lum = ((seg.filtered[k] < g_cut) & valid).astype(np.uint8)
        lum = cv2.morphologyEx(cv2.morphologyEx(lum, cv2.MORPH_OPEN, ker), cv2.MORPH_CLOSE, ker).astype(bool)
        c[(c == 0) & ~lum] = 2
        c[lum & valid] = 0
    return seg


def jugular_iou(
    classes: np.ndarray, truth_labels: np.ndarray, margin_px: int = 0, lumen_label: int = LABELS["jugular_lumen"]
) -> dict:
    """The paper's IoU: per frame, in the bounding rectangle (grown by ``margin_px``) of the true
    jugular lumen mask, segmented-lumen pixels vs the mask. Returns the volume IoU (sums over
    frames), the mean of per-frame IoUs and the number of frames evaluated."""
    classes = np.asarray(classes)
    truth_labels = np.asarray(truth_labels)
    if classes.shape != truth_labels.shape:
        raise UserError(f"segmentation {classes.shape} and ground truth {truth_labels.shape} differ in shape")
    inter = union = 0
    per = []
    for k in range(classes.shape[0]):
        t = truth_labels[k] == lumen_label
        if not t.any():
            continue
        rr, cc = np.nonzero(t)
        r0, r1 = max(rr.min() - margin_px, 0), rr.max() + margin_px + 1
        c0, c1 = max(cc.min() - margin_px, 0), cc.max() + margin_px + 1
        tt = t[r0:r1, c0:c1]
        pp = classes[k, r0:r1, c0:c1] == 0
        i = int(np.sum(tt & pp))
        u = int(np.sum(tt | pp))
        inter += i
        union += u
        per.append(i / u if u else 0.0)
    return {
        "iou": inter / union if union else float("nan"),
        "iou_mean_per_frame": float(np.mean(per)) if per else float("nan"),
        "n_frames_evaluated": len(per),
    }
