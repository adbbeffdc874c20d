"""The run report's ultrasound frame figures, drawn from the imaging stage's example frames.

``images/frame_NNNN.png`` is documented (robust_core.io.run_folder ``IMAGES_DIR``) as four
panels side by side, B-mode | EPF | segmentation | truth, each ``image.n_columns`` x
``image.n_rows`` pixels, 4-pixel white separators between them. The report cuts that layout
apart (it reads only the layout and the class colours ``CLASS_RGB``, never particular pixel
values) and draws each panel with its own title, axes in mm (lateral x_U across the face,
depth from the face, eq. 2) and a colour bar or legend, and the segmentation separately: the
detected and the true jugular lumen outlined on the B-mode image with the frame's IoU (the
paper's, robust_core.imaging.segmentation.jugular_iou). The face's coupling comes from the scan
record (``ScanRecord.column_contact``): image columns whose face samples do not touch the skin
are shaded and the frame marked partially coupled.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from robust_core.params import ImageParams

from .document import Figure, figure_from_matplotlib

__all__ = ["example_frame_files", "split_panels", "frame_panels_figure", "segmentation_figure", "Coupling"]

SEPARATOR_PX = 4
N_PANELS = 4
_FRAME = re.compile(r"frame_(\d+)\.png$")


class Coupling:
    """Which image columns of a frame lie under face samples touching the skin."""

    def __init__(self, columns: np.ndarray | None):
        self.columns = None if columns is None else np.asarray(columns, dtype=bool)

    @property
    def fraction(self) -> float | None:
        return None if self.columns is None else float(self.columns.mean())

    def label(self, width_mm: float) -> str:
        f = self.fraction
        if f is None:
            return "coupling unknown (no scan record)"
        if f == 0:
            return "NOT COUPLED: no part of the face touches the skin"
        if f < 1:
            return f"PARTIALLY COUPLED: {f * width_mm:.0f} of {width_mm:.0f} mm of the face on the skin"
        return "fully coupled"


def example_frame_files(images_dir: Path) -> list[tuple[int, Path]]:
    """(frame index, path) of the example frames, in frame order."""
    out = []
    for p in sorted(images_dir.glob("frame_*.png")):
        m = _FRAME.search(p.name)
        if m:
            out.append((int(m.group(1)), p))
    return out


def split_panels(png: bytes, image: ImageParams) -> list[np.ndarray] | None:
    """The four RGB panels of an example frame, or None if the PNG is not that layout."""
    import cv2

    arr = cv2.imdecode(np.frombuffer(png, np.uint8), cv2.IMREAD_COLOR)
    if arr is None:
        return None
    arr = arr[..., ::-1]
    w, h = image.n_columns, image.n_rows
    if arr.shape[:2] != (h, N_PANELS * w + (N_PANELS - 1) * SEPARATOR_PX):
        return None
    return [np.ascontiguousarray(arr[:, i * (w + SEPARATOR_PX) : i * (w + SEPARATOR_PX) + w]) for i in range(N_PANELS)]


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _extent(image: ImageParams) -> list[float]:
    """imshow extent in mm: lateral x_U from -w/2 to w/2 across the face, depth 0 at the face (top)."""
    half = 0.5e3 * image.width_m
    return [-half, half, 1e3 * image.depth_m, 0.0]


def _mark_uncoupled(ax, coupling: Coupling, image: ImageParams) -> None:
    if coupling.columns is None or coupling.columns.all():
        return
    w_mm = 1e3 * image.width_m / image.n_columns
    x0 = -0.5e3 * image.width_m
    edges = np.flatnonzero(np.diff(np.r_[0, (~coupling.columns).astype(int), 0]))
    for a, b in zip(edges[::2], edges[1::2]):
        ax.axvspan(x0 + a * w_mm, x0 + b * w_mm, facecolor="none", edgecolor="tab:orange", hatch="//", lw=0)


def _axes_mm(ax) -> None:
    ax.set_xlabel("lateral x_U (mm)")
    ax.set_ylabel("depth (mm)")


def frame_panels_figure(
    k: int, t_s: float | None, panels: list[np.ndarray], image: ImageParams, coupling: Coupling
) -> Figure:
    """B-mode, EPF-filtered, K-means classes and ground truth of frame k as four titled panels."""
    from matplotlib.patches import Patch

    from robust_core.imaging.segmentation import CLASS_NAMES, CLASS_RGB

    plt = _plt()
    fig, axes = plt.subplots(1, 4, figsize=(12.5, 4.6), sharey=True)
    ext = _extent(image)
    for ax, panel, title, bar in (
        (axes[0], panels[0], "B-mode", "grey level (log-compressed echo, 0-255)"),
        (axes[1], panels[1], "EPF-filtered", "grey level after the edge-preserving filter"),
    ):
        im = ax.imshow(panel[..., 0], cmap="gray", vmin=0, vmax=255, extent=ext, aspect="equal")
        fig.colorbar(im, ax=ax, fraction=0.08, pad=0.02).set_label(bar, fontsize=7)
        ax.set_title(title, fontsize=9)
    axes[2].imshow(panels[2], extent=ext, aspect="equal")
    axes[2].set_title("K-means classes", fontsize=9)
    axes[2].legend(
        handles=[Patch(color=CLASS_RGB[i] / 255, label=n) for i, n in enumerate(CLASS_NAMES)]
        + [Patch(color="k", label="not segmented")],
        fontsize=6,
        loc="lower right",
    )
    axes[3].imshow(panels[3], extent=ext, aspect="equal")
    axes[3].set_title("ground truth (jugular)", fontsize=9)
    truth_empty = not panels[3].any()
    axes[3].legend(
        handles=[
            Patch(color=CLASS_RGB[0] / 255, label="jugular lumen"),
            Patch(color=CLASS_RGB[1] / 255, label="jugular wall"),
        ],
        fontsize=6,
        loc="lower right",
    )
    if truth_empty:
        axes[3].text(
            0, 0.5e3 * image.depth_m, "no jugular\nin this frame", color="w", ha="center", va="center", fontsize=9
        )
    for ax in axes:
        _mark_uncoupled(ax, coupling, image)
        _axes_mm(ax)
    when = f" at t = {t_s:.2f} s" if t_s is not None else ""
    label = coupling.label(1e3 * image.width_m)
    fig.suptitle(f"frame {k}{when}: {label}", fontsize=10)
    fig.tight_layout()
    note = (
        "; hatched: columns whose face samples do not touch the skin (no echo there)"
        if coupling.fraction is not None and coupling.fraction < 1
        else ""
    )
    return figure_from_matplotlib(
        fig, f"frame {k}{when}: B-mode, EPF-filtered, K-means classes and ground truth ({label}){note}"
    )


def _masks(panels: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    from robust_core.imaging.segmentation import CLASS_RGB

    detected = np.all(panels[2] == CLASS_RGB[0], axis=-1)
    truth = np.all(panels[3] == CLASS_RGB[0], axis=-1)
    return detected, truth


def frame_iou(panels: list[np.ndarray]) -> float | None:
    """The paper's IoU of the frame (jugular_iou on this one frame), None without a true lumen."""
    from robust_core.imaging.segmentation import jugular_iou
    from robust_core.scene.phantom import LABELS

    detected, truth = _masks(panels)
    if not truth.any():
        return None
    classes = np.where(detected, 0, 2)[None]
    labels = np.where(truth, LABELS["jugular_lumen"], 0)[None]
    return float(jugular_iou(classes, labels)["iou"])


def segmentation_figure(
    k: int, t_s: float | None, panels: list[np.ndarray], image: ImageParams, coupling: Coupling
) -> Figure:
    """The detected (K-means lumen class) and the true jugular lumen outlined on the B-mode image."""
    from matplotlib.lines import Line2D

    plt = _plt()
    detected, truth = _masks(panels)
    iou = frame_iou(panels)
    fig, ax = plt.subplots(figsize=(5.0, 6.4))
    ext = _extent(image)
    im = ax.imshow(panels[0][..., 0], cmap="gray", vmin=0, vmax=255, extent=ext, aspect="equal")
    fig.colorbar(im, ax=ax, fraction=0.05, pad=0.02).set_label("grey level (0-255)", fontsize=7)
    ny, nx = detected.shape
    xs = np.linspace(ext[0], ext[1], nx)
    ys = np.linspace(ext[3], ext[2], ny)
    if truth.any():
        _outline_lumens(ax, detected, truth, xs, ys)
    _mark_uncoupled(ax, coupling, image)
    ax.set_ylim(ext[2], ext[3])
    _axes_mm(ax)
    ax.legend(
        handles=[
            Line2D([], [], color="tab:red", label="detected lumen (K-means), in the box"),
            Line2D([], [], color="yellow", ls="--", label="true lumen"),
            Line2D([], [], color="cyan", ls=":", label="IoU box (true lumen's bounds)"),
        ],
        fontsize=7,
        loc="lower right",
    )
    score = f"IoU {iou:.2f}" if iou is not None else "no true lumen in this frame: no IoU"
    when = f", t = {t_s:.2f} s" if t_s is not None else ""
    ax.set_title(f"frame {k}{when}: {score}", fontsize=9)
    fig.tight_layout()
    return figure_from_matplotlib(
        fig,
        f"segmentation of frame {k}: detected and true jugular lumen on the B-mode "
        f"image, outlined inside the true lumen's bounding box where the IoU is computed (the paper's); "
        f"{score}; "
        f"{coupling.label(1e3 * image.width_m)}",
        0.55,
    )


def _outline_lumens(ax, detected: np.ndarray, truth: np.ndarray, xs: np.ndarray, ys: np.ndarray) -> None:
    """The IoU's box (the true lumen's bounding rectangle), the detection outlined inside it and
    the true lumen; ``xs``, ``ys``: the pixel centres, in the image extent's units."""
    from matplotlib.patches import Rectangle

    rr, cc = np.nonzero(truth)
    box = np.zeros_like(detected)
    box[rr.min() : rr.max() + 1, cc.min() : cc.max() + 1] = True
    inside = detected & box
    if inside.any():
        ax.contour(xs, ys, inside.astype(float), levels=[0.5], colors=["tab:red"], linewidths=1.0)
    ax.contour(xs, ys, truth.astype(float), levels=[0.5], colors=["yellow"], linewidths=1.2, linestyles="--")
    px, py = xs[1] - xs[0], ys[1] - ys[0]
    ax.add_patch(
        Rectangle(
            (xs[cc.min()] - px / 2, ys[rr.min()] - py / 2),
            (cc.max() - cc.min() + 1) * px,
            (rr.max() - rr.min() + 1) * py,
            fill=False,
            ec="cyan",
            ls=":",
            lw=1.0,
        )
    )
