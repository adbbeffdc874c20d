"""Figures of the run report that are drawn from the run's files (the stages' own PNGs are
embedded as they are)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from robust_core.io.atomic import atomic_write_bytes

from .document import Figure, figure_from_matplotlib

__all__ = ["force_figure", "volume_slices_figure", "path_figure_png", "band_figure"]


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def force_figure(
    t_s: np.ndarray,
    force_z_N: np.ndarray,
    *,
    probe_z_m: np.ndarray | None = None,
    title: str,
    band_N: tuple[float, float] | None = None,
) -> Figure:
    """Normal force along z_U over time at the logging rate (like Figs. 8 and 9); with the probe's
    height in B beside it for a moving body (Fig. 9)."""
    plt = _plt()
    rows = 2 if probe_z_m is not None else 1
    fig, axes = plt.subplots(rows, 1, figsize=(7.5, 2.6 * rows), sharex=True, squeeze=False)
    ax = axes[0, 0]
    ax.plot(t_s, force_z_N, lw=1.0, color="tab:blue", label="|F_zU| (20 Hz)")
    if band_N:
        ax.axhspan(*band_N, color="tab:green", alpha=0.12, label=f"paper: {band_N[0]:.2f}-{band_N[1]:.2f} N")
    ax.set_ylabel("force (N)")
    ax.grid(alpha=0.3)
    ax.legend(loc="upper right", fontsize=8)
    ax.set_title(title)
    if probe_z_m is not None:
        axes[1, 0].plot(t_s, 1e3 * probe_z_m, lw=1.0, color="tab:orange")
        axes[1, 0].set_ylabel("probe z_B (mm)")
        axes[1, 0].grid(alpha=0.3)
    axes[-1, 0].set_xlabel("time (s)")
    return figure_from_matplotlib(fig, title)


def volume_slices_figure(volume: np.ndarray, spacing_mm: np.ndarray, caption: str) -> Figure:
    """Three orthogonal slices through the centre of the reconstructed volume (axes i, j, k of
    the NRRD grid, lengths in mm from the grid's corner), one grey scale for all three."""
    plt = _plt()
    vol = np.asarray(volume, dtype=float)
    ci, cj, ck = np.array(vol.shape) // 2
    fig, axes = plt.subplots(1, 3, figsize=(11, 3.6))
    sx, sy, sz = (float(s) for s in spacing_mm)
    vmax = float(np.nanmax(vol)) if vol.size and np.isfinite(vol).any() else 1.0
    for ax, img, ext, name, xl, yl in (
        (axes[0], vol[ci, :, :].T, [0, vol.shape[1] * sy, 0, vol.shape[2] * sz], f"i = {ci} (j-k plane)", "j", "k"),
        (axes[1], vol[:, cj, :].T, [0, vol.shape[0] * sx, 0, vol.shape[2] * sz], f"j = {cj} (i-k plane)", "i", "k"),
        (axes[2], vol[:, :, ck].T, [0, vol.shape[0] * sx, 0, vol.shape[1] * sy], f"k = {ck} (i-j plane)", "i", "j"),
    ):
        im = ax.imshow(img, origin="lower", cmap="gray", extent=ext, aspect="equal", vmin=0, vmax=vmax)
        ax.set_title(name, fontsize=9)
        ax.set_xlabel(f"{xl} (mm)")
        ax.set_ylabel(f"{yl} (mm)")
    fig.colorbar(im, ax=list(axes), fraction=0.02, pad=0.02).set_label("voxel grey level", fontsize=8)
    return figure_from_matplotlib(fig, caption)


def path_figure_png(
    points: np.ndarray, path, limits: np.ndarray | None, out_png: Path, title: str = "", axis_len_m: float = 0.015
) -> Path:
    """PNG of the path over the cloud near it: a 3-D view and a top view, z_U (blue) and
    y_U (green) drawn at every pose, the limits in red. Written atomically."""
    plt = _plt()
    extent = limits if limits is not None else path.positions
    lo = extent[:, :2].min(axis=0) - 0.04
    hi = extent[:, :2].max(axis=0) + 0.04
    near = np.all((points[:, :2] >= lo) & (points[:, :2] <= hi), axis=1)
    cloud = points[near][:: max(1, int(near.sum() // 15000))]
    P = path.positions
    Z = path.T[:, :3, 2] * axis_len_m
    Y = path.T[:, :3, 1] * axis_len_m
    fig = plt.figure(figsize=(12, 5.5))
    _path_3d(fig.add_subplot(1, 2, 1, projection="3d"), cloud, P, Z, Y, limits)
    _path_top(fig, fig.add_subplot(1, 2, 2), cloud, P, Z, Y, limits)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return atomic_write_bytes(out_png, figure_from_matplotlib(fig, title).png)


def _path_3d(ax, cloud: np.ndarray, P: np.ndarray, Z: np.ndarray, Y: np.ndarray, limits) -> None:
    """path_figure_png's 3-D view (all inputs in m, drawn in mm)."""
    mm = 1e3
    ax.scatter(cloud[:, 0] * mm, cloud[:, 1] * mm, cloud[:, 2] * mm, c=cloud[:, 2], s=0.5, cmap="copper", alpha=0.4)
    ax.plot(P[:, 0] * mm, P[:, 1] * mm, P[:, 2] * mm, "-o", color="k", ms=3, lw=1)
    ax.quiver(P[:, 0] * mm, P[:, 1] * mm, P[:, 2] * mm, Z[:, 0] * mm, Z[:, 1] * mm, Z[:, 2] * mm, color="b")
    ax.quiver(P[:, 0] * mm, P[:, 1] * mm, P[:, 2] * mm, Y[:, 0] * mm, Y[:, 1] * mm, Y[:, 2] * mm, color="g")
    if limits is not None:
        ax.scatter(limits[:, 0] * mm, limits[:, 1] * mm, limits[:, 2] * mm, color="r", s=25)
    ax.set_xlabel("x_B (mm)")
    ax.set_ylabel("y_B (mm)")
    ax.set_zlabel("z_B (mm)")
    ax.set_title("path poses: z_U blue, y_U green")


def _path_top(fig, ax2, cloud: np.ndarray, P: np.ndarray, Z: np.ndarray, Y: np.ndarray, limits) -> None:
    """path_figure_png's top view (all inputs in m, drawn in mm)."""
    mm = 1e3
    sc = ax2.scatter(cloud[:, 0] * mm, cloud[:, 1] * mm, c=cloud[:, 2] * mm, s=0.5, cmap="copper")
    fig.colorbar(sc, ax=ax2, label="z_B (mm)")
    ax2.plot(P[:, 0] * mm, P[:, 1] * mm, "-o", color="k", ms=3, lw=1, label="scan order")
    ax2.quiver(
        P[:, 0] * mm,
        P[:, 1] * mm,
        Y[:, 0] * mm,
        Y[:, 1] * mm,
        color="g",
        angles="xy",
        scale_units="xy",
        scale=1,
        width=0.004,
        label="y_U",
    )
    ax2.quiver(
        P[:, 0] * mm,
        P[:, 1] * mm,
        Z[:, 0] * mm,
        Z[:, 1] * mm,
        color="b",
        angles="xy",
        scale_units="xy",
        scale=1,
        width=0.004,
        label="z_U (top view)",
    )
    if limits is not None:
        ax2.plot(*np.vstack([limits, limits[:1]])[:, :2].T * mm, "r--", lw=1, label="limits")
    ax2.set_aspect("equal")
    ax2.set_xlabel("x_B (mm)")
    ax2.set_ylabel("y_B (mm)")
    ax2.legend(loc="upper right", fontsize=7)
    ax2.set_title("top view")


def band_figure(panels: list[dict], title: str, caption: str) -> Figure:
    """Figs. 8-9 style: per panel (one run) the force over time on top and the probe's height in B
    below, each with the Monte Carlo's 5-95 % band, its median and the nominal run; horizontal
    lines mark the paper's statistics. A panel: ``name``, ``t_s``, ``force_N_p05/p50/p95``,
    ``probe_z_m_p05/p50/p95``, optional ``nominal_t_s``/``nominal_force_N``/``nominal_probe_z_m``,
    and ``paper_lines``: [(value_N, label, style)]."""
    plt = _plt()
    n = len(panels)
    fig, axes = plt.subplots(2, n, figsize=(3.4 * n, 5.2), sharex="col", squeeze=False)
    for j, p in enumerate(panels):
        for row, (key, scale, ylabel) in enumerate(
            (("force_N", 1.0, "|F_zU| (N)"), ("probe_z_m", 1e3, "probe z_B (mm)"))
        ):
            ax = axes[row, j]
            t = p["t_s"]
            ax.fill_between(
                t,
                scale * p[f"{key}_p05"],
                scale * p[f"{key}_p95"],
                color="tab:blue",
                alpha=0.25,
                lw=0,
                label="predicted 5-95 %",
            )
            ax.plot(t, scale * p[f"{key}_p50"], color="tab:blue", lw=0.8, label="predicted median")
            if p.get("nominal_t_s") is not None:
                nominal = p["nominal_force_N"] if key == "force_N" else p["nominal_probe_z_m"]
                ax.plot(p["nominal_t_s"], scale * nominal, color="k", lw=0.6, alpha=0.8, label="nominal run")
            if row == 0:
                for value, label, style in p.get("paper_lines", []):
                    ax.axhline(value, color="tab:red", ls=style, lw=0.9, label=label)
                ax.set_title(p["name"], fontsize=9)
            ax.set_ylabel(ylabel, fontsize=8 if j else None)
            ax.grid(alpha=0.3)
        axes[0, j].set_xlabel("time (s)", fontsize=7)
        axes[1, j].set_xlabel("time (s)")
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=min(len(labels), 6), fontsize=7, frameon=False)
    fig.suptitle(title)
    fig.tight_layout(rect=(0, 0.05, 1, 1))
    return figure_from_matplotlib(fig, caption)
