"""A user's body surface from a mesh file (STL, PLY or OBJ, read by trimesh) as a height field.

The camera, the planner and the contact FMU all work on a skin z = h(x, y) in B. A mesh becomes
one by casting vertical rays: the grid's node (x, y) takes the height of the highest crossing of
the mesh above it (the surface the camera sees and the probe meets). The crossings are found by
rasterising every triangle's xy projection onto the grid (barycentric coordinates, exact for a
piecewise-linear mesh), so no ray library is needed.

Between nodes the contact FMU and the camera interpolate bilinearly; :func:`mesh_height_field`
measures the largest difference between that interpolation and the mesh itself (at the cells'
centres and edge midpoints over the checked area) and refuses a conversion beyond
:data:`MAX_DEVIATION_M`.

The region must be a height field of the mesh: over the checked area (the scan region widened
by half the probe face) every vertical line meets the skin once. Errors (UserError, one each,
naming the file): a missing or unreadable file, an empty mesh, a mesh in mm declared as m
(:data:`MM_AS_M_EXTENT_M`), a hole (a vertical line meeting nothing), an overhang (a line
meeting more than one upward-facing layer, or a downward-facing one first).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import UserError
from .phantom import HeightField, check_grid_size

__all__ = [
    "load_mesh",
    "mesh_height_field",
    "MeshHeightField",
    "rpy_matrix",
    "vertical_hits",
    "MAX_DEVIATION_M",
    "MM_AS_M_EXTENT_M",
]

MAX_DEVIATION_M = 1e-4
"""Largest accepted difference between the height field's bilinear interpolation and the mesh
(m). Assumption: 0.1 mm is 0.25 % of the static press-in δz = 40 mm (the contact force is
proportional to the penetration, so this is at most a 0.25 % force error on a stiff skin) and a
fifth of the camera's 0.48 mm depth noise at the working distance (camera.py)."""
MM_AS_M_EXTENT_M = 3.0
"""A mesh declared in metres whose bounding box is larger than this (m) is taken to be in mm
(assumption: no body surface the Panda can scan spans 3 m; a torso in mm spans hundreds)."""
MIN_EXTENT_M = 0.01
"""A mesh smaller than 10 mm after scaling is refused (assumption: no body surface is that
small; a mesh in m declared as mm lands here)."""
_LAYER_TOL_M = 1e-6
"""Crossings of one vertical line closer than this (m) are one crossing (a shared edge)."""
_CHUNK_PAIRS = 2_000_000
"""(triangle, node) pairs tested at once: bounds the rasteriser's memory (~100 MB)."""


def rpy_matrix(rpy_deg) -> np.ndarray:
    """Fixed-axis roll, pitch, yaw (deg): rotate about x, then y, then z: R = Rz Ry Rx."""
    r, p, y = np.radians(np.asarray(rpy_deg, dtype=float))
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    Rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    Ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    Rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return Rz @ Ry @ Rx


def load_mesh(path: str | os.PathLike, units: str, origin_B_m=(0.0, 0.0, 0.0), rpy_deg=(0.0, 0.0, 0.0)):
    """The mesh at ``path`` as a trimesh.Trimesh with its vertices in B (m): scaled by ``units``
    ('mm' or 'm'), rotated by ``rpy_deg`` and moved to ``origin_B_m``. Triangles are wound
    consistently; on an open sheet, so that most of its projected area faces up (+z_B)."""
    import trimesh

    p = Path(path)
    if not p.is_file():
        raise UserError(f"surface mesh {p}: no such file")
    if units not in ("mm", "m"):
        raise UserError(f"surface mesh {p}: units must be 'mm' or 'm', got {units!r}")
    try:
        mesh = trimesh.load(p, force="mesh", process=True)
    except Exception as exc:  # trimesh raises many types for unreadable files
        raise UserError(f"surface mesh {p}: cannot read it as STL, PLY or OBJ ({exc})") from None
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise UserError(f"surface mesh {p}: the mesh is empty (no triangles)")
    extent = float(np.max(mesh.bounds[1] - mesh.bounds[0]))
    if units == "m" and extent > MM_AS_M_EXTENT_M:
        raise UserError(f'surface mesh {p}: declared in m but spans {extent:g} m; is it in mm? (set units = "mm")')
    scale = 1e-3 if units == "mm" else 1.0
    if extent * scale < MIN_EXTENT_M:
        raise UserError(
            f'surface mesh {p}: spans {extent * scale * 1e3:g} mm in {units}; is it in m? (set units = "m")'
        )
    T = np.eye(4)
    T[:3, :3] = rpy_matrix(rpy_deg) * scale
    T[:3, 3] = np.asarray(origin_B_m, dtype=float)
    mesh.apply_transform(T)
    mesh.fix_normals()  # consistent winding (outward when the mesh is closed)
    if not mesh.is_watertight:
        tri = mesh.triangles
        a2 = _cross2(tri[:, 1, :2] - tri[:, 0, :2], tri[:, 2, :2] - tri[:, 0, :2])
        if a2.sum() < 0:
            mesh.invert()
    return mesh


def _cross2(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def vertical_hits(triangles: np.ndarray, xs: np.ndarray, ys: np.ndarray):
    """Every crossing of the vertical lines through the grid nodes (xs[i], ys[j]) with the
    triangles (T, 3, 3) (m): (node = j len(xs) + i, z, upward) arrays, upward when the
    triangle's normal (b - a) x (c - a) has n_z > 0. Triangles seen edge-on are skipped."""
    nx, ny = len(xs), len(ys)
    dx = xs[1] - xs[0] if nx > 1 else 1.0
    dy = ys[1] - ys[0] if ny > 1 else 1.0
    tri = np.asarray(triangles, dtype=float)
    a2 = _cross2(tri[:, 1, :2] - tri[:, 0, :2], tri[:, 2, :2] - tri[:, 0, :2])
    lo, hi = tri[:, :, :2].min(axis=1), tri[:, :, :2].max(axis=1)
    i0 = np.clip(np.ceil((lo[:, 0] - xs[0]) / dx - 1e-9), 0, nx).astype(np.int64)
    i1 = np.clip(np.floor((hi[:, 0] - xs[0]) / dx + 1e-9), -1, nx - 1).astype(np.int64)
    j0 = np.clip(np.ceil((lo[:, 1] - ys[0]) / dy - 1e-9), 0, ny).astype(np.int64)
    j1 = np.clip(np.floor((hi[:, 1] - ys[0]) / dy + 1e-9), -1, ny - 1).astype(np.int64)
    ni, nj = i1 - i0 + 1, j1 - j0 + 1
    keep = np.flatnonzero((ni > 0) & (nj > 0) & (np.abs(a2) > 1e-18))
    counts = (ni * nj)[keep]
    out_node, out_z, out_up = [], [], []
    start = 0
    while start < len(keep):
        csum = np.cumsum(counts[start:])
        stop = start + max(1, int(np.searchsorted(csum, _CHUNK_PAIRS, side="right")))
        k = keep[start:stop]
        c = counts[start:stop]
        t = np.repeat(k, c)
        local = np.arange(int(c.sum())) - np.repeat(np.cumsum(c) - c, c)
        ii = i0[t] + local % ni[t]
        jj = j0[t] + local // ni[t]
        px, py = xs[ii], ys[jj]
        A, B, C = tri[t, 0], tri[t, 1], tri[t, 2]
        d = a2[t]
        w1 = ((B[:, 0] - px) * (C[:, 1] - py) - (B[:, 1] - py) * (C[:, 0] - px)) / d
        w2 = ((C[:, 0] - px) * (A[:, 1] - py) - (C[:, 1] - py) * (A[:, 0] - px)) / d
        w3 = 1.0 - w1 - w2
        inside = (w1 >= -1e-9) & (w2 >= -1e-9) & (w3 >= -1e-9)
        z = w1 * A[:, 2] + w2 * B[:, 2] + w3 * C[:, 2]
        out_node.append((jj * nx + ii)[inside])
        out_z.append(z[inside])
        out_up.append((d > 0)[inside])
        start = stop
    if not out_node:
        return np.zeros(0, np.int64), np.zeros(0), np.zeros(0, bool)
    return np.concatenate(out_node), np.concatenate(out_z), np.concatenate(out_up)


def _top_and_layers(triangles, xs, ys):
    """(top z (ny, nx), NaN where no crossing; the top crossing faces up (ny, nx) bool; upward
    layers (ny, nx) int) over the grid xs, ys."""
    node, z, up = vertical_hits(triangles, xs, ys)
    n = len(xs) * len(ys)
    top = np.full(n, -np.inf)
    np.maximum.at(top, node, z)
    order = np.lexsort((-z, node))  # per node, highest crossing first
    node, z, up = node[order], z[order], up[order]
    first = np.ones(len(node), bool)
    first[1:] = node[1:] != node[:-1]
    top_up = np.zeros(n, bool)
    top_up[node[first]] = up[first]
    new = first.copy()  # a crossing distinct from the one above it
    new[1:] |= np.abs(z[1:] - z[:-1]) > _LAYER_TOL_M
    layers = np.zeros(n, np.int64)
    np.add.at(layers, node[new & up], 1)
    top[~np.isfinite(top)] = np.nan
    shape = (len(ys), len(xs))
    return top.reshape(shape), top_up.reshape(shape), layers.reshape(shape)


@dataclass(frozen=True)
class MeshHeightField:
    """A mesh sampled as the skin z = h(x, y): what the camera renders and the contact FMU loads."""

    grid: HeightField
    deviation_m: float
    """Largest |bilinear interpolation of the grid - mesh| over the checked area (m)."""
    z_bottom_m: float
    """The mesh's lowest point (m): the height given to grid nodes off the mesh."""

    def height(self, x, y):
        return self.grid.height(x, y)


def _deviation(grid: HeightField, tri, cx: np.ndarray, cy: np.ndarray, spacing_m: float) -> float:
    """Largest |bilinear height - the mesh's height| (m) at the centres and edge midpoints of
    the grid cells between the nodes cx, cy of the check box."""
    dev = 0.0
    for ox, oy in ((0.5, 0.5), (0.5, 0.0), (0.0, 0.5)):
        px, py = cx[:-1] + ox * spacing_m if ox else cx, cy[:-1] + oy * spacing_m if oy else cy
        if len(px) < 2 or len(py) < 2:
            continue
        exact, _, _ = _top_and_layers(tri, px, py)
        X, Y = np.meshgrid(px, py)
        diff = np.abs(grid.height(X, Y) - exact)
        if np.isfinite(diff).any():
            dev = max(dev, float(np.nanmax(diff)))
    return dev


def mesh_height_field(
    mesh, check_lo_B_m, check_hi_B_m, margin_m: float, spacing_m: float, name: str = "surface mesh"
) -> MeshHeightField:
    """The mesh's skin on a ``spacing_m`` grid over the box [check_lo, check_hi] (x, y in B, m)
    widened by ``margin_m`` (clipped to the mesh's footprint; nodes there off the mesh get its
    lowest height). The box itself must be a height field of the mesh (module docstring);
    UserError naming ``name`` and the first offending point otherwise."""
    lo = np.asarray(check_lo_B_m, float)
    hi = np.asarray(check_hi_B_m, float)
    blo, bhi = mesh.bounds[0][:2], mesh.bounds[1][:2]
    glo = np.maximum(lo - margin_m, blo)
    ghi = np.minimum(hi + margin_m, bhi)
    if np.any(lo < blo - 1e-9) or np.any(hi > bhi + 1e-9):
        raise UserError(
            f"{name}: the region (widened by half the probe face: x {lo[0] * 1e3:.1f}..{hi[0] * 1e3:.1f} mm, "
            f"y {lo[1] * 1e3:.1f}..{hi[1] * 1e3:.1f} mm in B) runs off the mesh, which spans "
            f"x {blo[0] * 1e3:.1f}..{bhi[0] * 1e3:.1f} mm, y {blo[1] * 1e3:.1f}..{bhi[1] * 1e3:.1f} mm"
        )
    check_grid_size((glo[0], ghi[0]), (glo[1], ghi[1]), spacing_m)
    # the grid's nodes on the spacing lattice through glo: the check box is covered by nodes
    nx = int(math.floor((ghi[0] - glo[0]) / spacing_m + 1e-9)) + 1
    ny = int(math.floor((ghi[1] - glo[1]) / spacing_m + 1e-9)) + 1
    xs = glo[0] + spacing_m * np.arange(max(nx, 2))
    ys = glo[1] + spacing_m * np.arange(max(ny, 2))
    tri = mesh.triangles
    top, top_up, layers = _top_and_layers(tri, xs, ys)
    inx = (xs >= lo[0] - 1e-12) & (xs <= hi[0] + 1e-12)
    iny = (ys >= lo[1] - 1e-12) & (ys <= hi[1] + 1e-12)
    box = iny[:, None] & inx[None, :]

    def where(mask):
        j, i = np.argwhere(mask)[0]
        return f"(x, y) = ({xs[i] * 1e3:.1f}, {ys[j] * 1e3:.1f}) mm in B"

    hole = box & np.isnan(top)
    if hole.any():
        raise UserError(
            f"{name}: not a surface over the region: a hole (no skin) at {where(hole)}; the probe "
            "face needs skin over the region widened by half its width"
        )
    over = box & ((layers > 1) | ~top_up)
    if over.any():
        raise UserError(
            f"{name}: not a height field over the region: an overhang (the vertical line meets the "
            f"skin more than once, or its underside first) at {where(over)}"
        )
    z_bottom = float(mesh.bounds[0][2])
    Z = np.where(np.isnan(top), z_bottom, top)
    grid = HeightField(float(xs[0]), float(ys[0]), spacing_m, spacing_m, Z)
    dev = _deviation(grid, tri, xs[inx], ys[iny], spacing_m)
    if dev > MAX_DEVIATION_M:
        raise UserError(
            f"{name}: its height field at {spacing_m * 1e3:g} mm deviates from the mesh by "
            f"{dev * 1e3:.3f} mm, more than {MAX_DEVIATION_M * 1e3:g} mm (MAX_DEVIATION_M); "
            "give a finer [surface] grid_mm"
        )
    return MeshHeightField(grid, dev, z_bottom)
