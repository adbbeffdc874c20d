"""Point clouds as PLY files (binary or ASCII), read and written with ``plyfile``.

A cloud is an (N, 3) array of points in metres, optionally with 8-bit RGB colours, and the
viewpoint it was seen from (the camera's optical centre, in the cloud's own frame, metres).
The viewpoint travels in the PLY header as one comment line ``comment viewpoint x y z``;
the planner uses it to orient the surface normals into the body (PCL's convention:
normals point away from the viewpoint, here into the body).

Reading is strict: a missing, empty or malformed file, a file without a ``vertex`` element
with x, y and z, or a cloud with fewer usable points than asked for raises one
:class:`PointCloudError` naming the file. Non-finite points (a depth camera's missing pixels
written as NaN) are dropped and counted (``PointCloud.n_dropped``).
"""

from __future__ import annotations

import io
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from plyfile import PlyData, PlyElement, PlyParseError

from ..errors import UserError
from .atomic import atomic_write_bytes

__all__ = ["PointCloud", "PointCloudError", "read_ply", "write_ply", "VIEWPOINT_COMMENT"]

VIEWPOINT_COMMENT = "viewpoint"
"""Keyword of the PLY header comment holding the viewpoint: ``comment viewpoint x y z`` (m)."""


class PointCloudError(UserError):
    """A point-cloud file is missing, empty or malformed; the message names the file."""


@dataclass
class PointCloud:
    """Points (N, 3) in metres, optional colours (N, 3) uint8, optional viewpoint (3,) m."""

    points: np.ndarray
    colors: np.ndarray | None = None
    viewpoint: np.ndarray | None = None
    n_dropped: int = 0
    """How many non-finite points were dropped when the file was read."""

    def __len__(self) -> int:
        return int(self.points.shape[0])


def write_ply(
    path: str | os.PathLike,
    points: np.ndarray,
    colors: np.ndarray | None = None,
    viewpoint: np.ndarray | None = None,
    *,
    binary: bool = True,
) -> Path:
    """Write points (N, 3) in metres (float32 x, y, z; uchar red, green, blue if ``colors``)
    to a PLY file, binary little-endian or ASCII, atomically (temporary file + rename).

    ``viewpoint`` (3,) m, if given, is written as the header line ``comment viewpoint x y z``.
    """
    path = Path(path)
    pts = np.asarray(points, dtype=float)
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise PointCloudError(f"{path}: points must have shape (N, 3), got {pts.shape}")
    fields = [("x", "<f4"), ("y", "<f4"), ("z", "<f4")]
    if colors is not None:
        cols = np.asarray(colors)
        if cols.shape != pts.shape:
            raise PointCloudError(f"{path}: colors must have shape {pts.shape}, got {cols.shape}")
        fields += [("red", "u1"), ("green", "u1"), ("blue", "u1")]
    arr = np.empty(pts.shape[0], dtype=fields)
    arr["x"], arr["y"], arr["z"] = pts[:, 0], pts[:, 1], pts[:, 2]
    if colors is not None:
        cols = np.clip(np.asarray(colors), 0, 255).astype(np.uint8)
        arr["red"], arr["green"], arr["blue"] = cols[:, 0], cols[:, 1], cols[:, 2]
    comments = ["RobUSt-sim point cloud, metres"]
    if viewpoint is not None:
        vp = np.asarray(viewpoint, dtype=float).reshape(3)
        if not np.all(np.isfinite(vp)):
            raise PointCloudError(f"{path}: viewpoint must be finite, got {vp}")
        comments.append(f"{VIEWPOINT_COMMENT} {vp[0]:.9g} {vp[1]:.9g} {vp[2]:.9g}")
    ply = PlyData([PlyElement.describe(arr, "vertex")], text=not binary, byte_order="<", comments=comments)
    buf = io.BytesIO()
    ply.write(buf)
    return atomic_write_bytes(path, buf.getvalue())


def _viewpoint_from_comments(path: Path, comments: list[str]) -> np.ndarray | None:
    for c in comments:
        parts = c.split()
        if parts and parts[0] == VIEWPOINT_COMMENT:
            try:
                vp = np.array([float(v) for v in parts[1:]])
            except ValueError:
                vp = np.array([])
            if vp.shape != (3,) or not np.all(np.isfinite(vp)):
                raise PointCloudError(
                    f"{path}: malformed viewpoint comment {c!r} (expected 'viewpoint x y z' in metres)"
                )
            return vp
    return None


def read_ply(path: str | os.PathLike, *, min_points: int = 1) -> PointCloud:
    """Read a PLY point cloud (binary or ASCII) with vertex properties x, y, z in metres.

    Colours are read if the vertex has red, green and blue; the viewpoint from a
    ``comment viewpoint x y z`` header line. Non-finite points are dropped and counted;
    fewer than ``min_points`` remaining raises PointCloudError naming the file.
    """
    path = Path(path)
    try:
        with open(path, "rb") as f:
            head = f.read(4)
            if not head:
                raise PointCloudError(f"point cloud {path}: file is empty")
            f.seek(0)
            ply = PlyData.read(f)
    except PointCloudError:
        raise
    except OSError as exc:
        raise PointCloudError(f"point cloud {path}: {exc.strerror or exc}") from None
    except (PlyParseError, ValueError, TypeError, IndexError, KeyError, EOFError) as exc:
        raise PointCloudError(f"point cloud {path}: not a valid PLY file ({exc})") from None
    names = [el.name for el in ply.elements]
    if "vertex" not in names:
        raise PointCloudError(f"point cloud {path}: no 'vertex' element (has: {', '.join(names) or 'none'})")
    v = ply["vertex"].data
    props = v.dtype.names or ()
    missing = [p for p in ("x", "y", "z") if p not in props]
    if missing:
        raise PointCloudError(
            f"point cloud {path}: vertex element lacks {', '.join(missing)} (has: {', '.join(props) or 'none'})"
        )
    try:
        pts = np.column_stack([np.asarray(v[p], dtype=float) for p in ("x", "y", "z")])
    except (TypeError, ValueError) as exc:
        raise PointCloudError(f"point cloud {path}: x, y, z are not numeric ({exc})") from None
    colors = None
    if all(p in props for p in ("red", "green", "blue")):
        colors = np.column_stack([np.asarray(v[p]) for p in ("red", "green", "blue")]).astype(np.uint8)
    viewpoint = _viewpoint_from_comments(path, list(ply.comments) + list(ply.obj_info))
    ok = np.all(np.isfinite(pts), axis=1)
    n_dropped = int(pts.shape[0] - ok.sum())
    pts = pts[ok]
    if colors is not None:
        colors = colors[ok]
    if pts.shape[0] < min_points:
        what = "no points" if pts.shape[0] == 0 else f"only {pts.shape[0]} points"
        extra = f" after dropping {n_dropped} non-finite (NaN/inf) points" if n_dropped else ""
        raise PointCloudError(f"point cloud {path}: {what}{extra}; need at least {min_points}")
    return PointCloud(points=pts, colors=colors, viewpoint=viewpoint, n_dropped=n_dropped)
