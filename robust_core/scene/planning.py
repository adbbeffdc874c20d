"""Surface path planning of Fig. 3: four limits ι -> grid σ -> path points ρ (eq. 3) ->
probe orientations ϑ (eq. 4 and the vector to the next path point).

Steps, as in Section II.B of the paper:

(a) Grid. The four limit points ι_1..ι_4 are given in the order row-start of the first row,
    row-end of the first row, row-end of the last row, row-start of the last row. The grid
    points σ lie on straight 3-D lines between them (bilinear interpolation of the four
    limits); the number of points per row and of rows is the smallest for which no spacing
    exceeds g. The spacing that matters is the one between neighbouring *path* points, which
    on a curved surface is longer than the chord between grid points: if a projected
    neighbour spacing exceeds g, one more point per row (or one more row) is added and the
    grid is projected again, so the grid stays the minimal one that satisfies the rule on the
    surface.
(b) Projection, eq. (3): n is the normal of the least-squares plane through the limits (and
    so through the bilinear grid); the path point ρ_i is the cloud point nearest to the ray
    σ_i + t n, argmin_j ||σ_i κ_j × n||. That distance is the distance between the
    projections of σ_i and κ_j onto the plane, so eq. (3) is answered exactly by a
    nearest-neighbour query among the cloud's points projected onto the plane, answered from a
    grid of g-sized cells (:class:`_Cells`: the nearest point within g lies in the 3 x 3 cells
    around the query; beyond g there is no path point anyway), not by a loop over the cloud.
(c) Orientation: z_i is the least-squares plane normal (PCA, smallest eigenvector of the
    covariance, as PCL's ``normal{}``) of the cloud points within g of ρ_i (from the 3 x 3 x 3
    cells of g around it, in the cloud's order), eq. (4), oriented
    into the body, i.e. away from the viewpoint the cloud was seen from (PCL orients normals
    towards the viewpoint; the probe looks the other way). yy_i = ρ_{i+1} - ρ_i, the last point
    of each row reuses the previous yy, returning rows use -yy so that the probe never turns;
    y_i is yy_i made orthogonal to z_i, x_i = y_i × z_i (right-handed).
(d) The poses T_A_i (probe frame U on the surface, no δz offset) in the cloud's frame.

Units: metres throughout; the command line converts from millimetres.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import UserError
from ..geometry.frames import R_from_quat, make_T, quat_from_R
from ..io.atomic import atomic_write_text

__all__ = [
    "PlanningError",
    "ScanPath",
    "plan_path",
    "read_path_csv",
    "CSV_HEADER",
    "grid_counts",
    "grid_points",
    "limits_plane_normal",
    "project_eq3_bruteforce",
    "pca_normal",
]

CSV_HEADER = "index,row,x_m,y_m,z_m,qw,qx,qy,qz"
_MAX_REFINE = 200


class PlanningError(UserError):
    """Bad planner input (cloud, limits, g) or a path that cannot be planned on the cloud."""


@dataclass
class ScanPath:
    """Path poses of the probe frame U on the surface, in scan order, in the cloud's frame."""

    positions: np.ndarray
    """(s, 3) path points ρ_i (m)."""
    T: np.ndarray
    """(s, 4, 4) poses of U in the cloud's frame."""
    quat: np.ndarray
    """(s, 4) orientation of U as unit quaternions (w, x, y, z)."""
    row: np.ndarray
    """(s,) row index of each pose (0 = the first row, from ι_1 to ι_2)."""
    plane_normal: np.ndarray | None = None
    """(3,) the least-squares plane normal n of the limits, oriented away from the viewpoint."""
    n_cols: int = 0
    """Points per row of the final grid."""
    n_rows: int = 0
    """Rows of the final grid."""
    n_neighbours: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))
    """(s,) cloud points within g used for each normal of eq. (4)."""

    def __len__(self) -> int:
        return int(self.positions.shape[0])

    def to_csv(self, path: str | os.PathLike) -> Path:
        """Write ``index,row,x_m,y_m,z_m,qw,qx,qy,qz``, one line per pose, atomically."""
        lines = [CSV_HEADER]
        for i, (p, q, r) in enumerate(zip(self.positions, self.quat, self.row)):
            lines.append(f"{i},{int(r)}," + ",".join(f"{v:.9g}" for v in (*p, *q)))
        return atomic_write_text(path, "\n".join(lines) + "\n")


def read_path_csv(path: str | os.PathLike) -> ScanPath:
    """Read a path written by :meth:`ScanPath.to_csv`; PlanningError naming the file and line."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise PlanningError(f"path file {path}: {getattr(exc, 'strerror', None) or exc}") from None
    lines = [ln.strip() for ln in text.splitlines() if ln.strip()]
    if not lines:
        raise PlanningError(f"path file {path}: file is empty")
    if lines[0].replace(" ", "") != CSV_HEADER:
        raise PlanningError(f"path file {path}: header must be {CSV_HEADER!r}, got {lines[0]!r}")
    if len(lines) < 2:
        raise PlanningError(f"path file {path}: no poses after the header")
    rows, idx, vals = [], [], []
    for k, ln in enumerate(lines[1:], start=2):
        parts = ln.split(",")
        if len(parts) != 9:
            raise PlanningError(f"path file {path}, line {k}: expected 9 fields, got {len(parts)}")
        try:
            i, r = int(parts[0]), int(parts[1])
            v = [float(x) for x in parts[2:]]
        except ValueError:
            raise PlanningError(f"path file {path}, line {k}: not a number in {ln!r}") from None
        if not all(math.isfinite(x) for x in v):
            raise PlanningError(f"path file {path}, line {k}: NaN or infinity")
        qn = math.sqrt(sum(x * x for x in v[3:]))
        if abs(qn - 1.0) > 1e-4:
            raise PlanningError(f"path file {path}, line {k}: quaternion norm {qn:.6f} is not 1")
        if i != k - 2:
            raise PlanningError(f"path file {path}, line {k}: index {i}, expected {k - 2}")
        idx.append(i)
        rows.append(r)
        vals.append(v)
    arr = np.array(vals)
    quat = arr[:, 3:] / np.linalg.norm(arr[:, 3:], axis=1, keepdims=True)
    R = R_from_quat(quat)
    T = np.tile(np.eye(4), (len(arr), 1, 1))
    T[:, :3, :3] = R
    T[:, :3, 3] = arr[:, :3]
    return ScanPath(positions=arr[:, :3].copy(), T=T, quat=quat, row=np.array(rows, dtype=int))


# -- grid (Fig. 3a) ------------------------------------------------------------------------------
def grid_counts(limits: np.ndarray, g_m: float) -> tuple[int, int]:
    """Minimal (points per row, rows) so that no spacing of the bilinear grid exceeds g.

    Along a row the spacing is largest on the longer of the two row edges (ι1ι2, ι4ι3), across
    rows on the longer of the two side edges (ι1ι4, ι2ι3): the bilinear blend of two edges is
    never longer than the longer of them.
    """
    L = np.asarray(limits, dtype=float)
    along = max(np.linalg.norm(L[1] - L[0]), np.linalg.norm(L[2] - L[3]))
    across = max(np.linalg.norm(L[3] - L[0]), np.linalg.norm(L[2] - L[1]))
    n_cols = max(2, math.ceil(along / g_m - 1e-9) + 1)
    n_rows = max(1, math.ceil(across / g_m - 1e-9) + 1)
    return n_cols, n_rows


def grid_points(limits: np.ndarray, n_cols: int, n_rows: int) -> np.ndarray:
    """(n_rows, n_cols, 3) grid σ, linearly spaced on straight lines between the limits."""
    L = np.asarray(limits, dtype=float)
    u = np.linspace(0.0, 1.0, n_cols)[None, :, None]
    v = (np.linspace(0.0, 1.0, n_rows) if n_rows > 1 else np.zeros(1))[:, None, None]
    return (1 - u) * (1 - v) * L[0] + u * (1 - v) * L[1] + u * v * L[2] + (1 - u) * v * L[3]


def limits_plane_normal(limits: np.ndarray) -> np.ndarray:
    """Unit normal n of the least-squares plane through the limits (smallest singular vector).

    The bilinear grid is an affine image of the same four points, so its least-squares plane
    normal is the same direction for a flat quadrilateral and close to it otherwise.
    """
    L = np.asarray(limits, dtype=float)
    _, s, vt = np.linalg.svd(L - L.mean(axis=0))
    return vt[2] / np.linalg.norm(vt[2])


def pca_normal(neighbours: np.ndarray) -> np.ndarray:
    """Least-squares plane normal of points (k, 3): eigenvector of the smallest eigenvalue of
    their covariance (PCL's ``computePointNormal``), eq. (4). Sign is arbitrary."""
    d = neighbours - neighbours.mean(axis=0)
    _, vecs = np.linalg.eigh(np.einsum("ki,kj->ij", d, d))  # einsum: no BLAS threads to wake
    return vecs[:, 0]


def project_eq3_bruteforce(points: np.ndarray, sigma: np.ndarray, n: np.ndarray) -> np.ndarray:
    """Eq. (3) by brute force: for each grid point σ_i the index of argmin_j ||σ_i κ_j × n||.

    O(s N); the reference implementation the k-d tree planner is checked and timed against.
    """
    out = np.empty(len(sigma), dtype=int)
    for i, s in enumerate(np.asarray(sigma, dtype=float)):
        out[i] = int(np.argmin(np.linalg.norm(np.cross(points - s, n), axis=1)))
    return out


# -- neighbour queries ---------------------------------------------------------------------------
class _Cells:
    """Points (N, k) binned into cubic cells of edge ``size``, for queries within a radius of a
    point: every neighbour within ``reach`` cells' edges lies in the (2 reach + 1)^k cells around
    the query's. The few queries of a plan (tens to thousands) need no tree; the cells also cost
    no scipy.spatial import (a quarter of a second at start-up)."""

    def __init__(self, points: np.ndarray, size: float) -> None:
        self.points, self.size = points, float(size)
        self.lo = points.min(axis=0)
        cell = np.floor((points - self.lo) / self.size).astype(np.int64)
        self.shape = [int(n) for n in cell.max(axis=0) + 1]
        if math.prod(self.shape) >= 2**62:
            raise PlanningError(
                f"g = {size:g} m is too small for a cloud spanning "
                f"{_mm(points.max(axis=0) - self.lo)} (more than 2^62 cells)"
            )
        key = np.ravel_multi_index(cell.T, self.shape)
        self.order = np.argsort(key, kind="stable")
        self.keys = key[self.order]

    def candidates(self, q: np.ndarray, reach: int) -> np.ndarray:
        """Indices of the points in the cells within ``reach`` cells of q's (per axis): all those
        within reach * size of q, in cell order."""
        c = [int(v) for v in np.floor((q - self.lo) / self.size)]
        shape = self.shape
        lo_last, hi_last = max(c[-1] - reach, 0), min(c[-1] + reach, shape[-1] - 1)
        # cells adjacent along the last axis have adjacent keys: one key range per cell of the
        # leading axes (row-major keys)
        bases = [0] if lo_last <= hi_last else []
        for ci, n, n_after in zip(c[:-1], shape[:-1], shape[1:]):
            rows = range(max(ci - reach, 0), min(ci + reach, n - 1) + 1)
            bases = [(b + h) * n_after for b in bases for h in rows]
        if not bases:
            return np.zeros(0, dtype=np.int64)
        bounds = np.searchsorted(self.keys, [(b + lo_last, b + hi_last + 1) for b in bases])
        return np.concatenate([self.order[i:j] for i, j in bounds])

    def nearest(self, queries: np.ndarray, radius: float) -> tuple[np.ndarray, np.ndarray]:
        """Per query the distance to and index of the nearest point, (inf, -1) if none is within
        ``radius``. The neighbouring cells first (the nearest point of a dense cloud is there),
        the whole radius only if they hold none within one cell's edge."""
        dist, idx = np.full(len(queries), np.inf), np.full(len(queries), -1, dtype=np.int64)
        far = math.ceil(radius / self.size - 1e-9)
        for i, q in enumerate(queries):
            for reach, bound in ((1, self.size), (far, radius)):
                cand = self.candidates(q, reach)
                if cand.size:
                    d2 = _sq_dist(self.points[cand], q)
                    m = int(np.argmin(d2))
                    if d2[m] <= bound * bound:
                        dist[i], idx[i] = math.sqrt(d2[m]), cand[m]
                        break
        return dist, idx

    def within(self, q: np.ndarray, radius: float) -> np.ndarray:
        """Indices (ascending) of the points within ``radius`` of q."""
        cand = self.candidates(q, math.ceil(radius / self.size - 1e-9))
        return np.sort(cand[_sq_dist(self.points[cand], q) <= radius * radius])


def _sq_dist(points: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Squared distances of points (n, k) from q (k,)."""
    d = points - q
    return np.einsum("ij,ij->i", d, d)  # einsum: no BLAS threads to wake, no (n, k) square


# -- the planner ---------------------------------------------------------------------------------
def _mm(p: np.ndarray) -> str:
    return "(" + ", ".join(f"{v * 1e3:.1f}" for v in p) + ") mm"


def _check_inputs(points, limits, g_m, viewpoint, min_neighbours, source):
    pts = np.asarray(points, dtype=float)
    if pts.size == 0:
        raise PlanningError(f"{source}: point cloud is empty")
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise PlanningError(f"{source}: points must have shape (N, 3), got {pts.shape}")
    ok = np.all(np.isfinite(pts), axis=1)
    if not ok.all():
        pts = pts[ok]
    if len(pts) < max(3, min_neighbours):
        raise PlanningError(
            f"{source}: only {len(pts)} finite points "
            f"({int((~ok).sum())} NaN/inf dropped); need at least {max(3, min_neighbours)}"
        )
    L = np.asarray(limits, dtype=float)
    if L.ndim != 2 or L.shape[1] != 3:
        raise PlanningError(f"limits: expected 4 points (x, y, z), got an array of shape {L.shape}")
    if L.shape[0] != 4:
        raise PlanningError(f"limits: expected exactly 4 limit points, got {L.shape[0]}")
    if not np.all(np.isfinite(L)):
        raise PlanningError("limits: contain NaN or infinity")
    try:
        g = float(g_m)
    except (TypeError, ValueError):
        raise PlanningError(f"g: must be a number, got {g_m!r}") from None
    if not (math.isfinite(g) and g > 0):
        raise PlanningError(f"g: must be > 0, got {g_m!r} m")
    vp = np.zeros(3) if viewpoint is None else np.asarray(viewpoint, dtype=float).reshape(-1)
    if vp.shape != (3,) or not np.all(np.isfinite(vp)):
        raise PlanningError(f"viewpoint: expected 3 finite coordinates, got {viewpoint!r}")
    if int(min_neighbours) < 3:
        raise PlanningError(f"min_neighbours: must be >= 3 for a plane fit, got {min_neighbours}")
    return pts, L, g, vp, int(min_neighbours)


def plan_path(
    points: np.ndarray,
    limits: np.ndarray,
    g_m: float,
    viewpoint: np.ndarray | None = None,
    min_neighbours: int = 10,
    *,
    source: str = "point cloud",
) -> ScanPath:
    """Plan the scan path of Fig. 3 over a point cloud.

    points: (N, 3) cloud {κ} (m); limits: (4, 3) ι in the order row-start/row-end of the first
    row, row-end/row-start of the last row (m); g_m: largest spacing between neighbouring path
    points and the radius of the normal's neighbourhood (m); viewpoint: where the cloud was seen
    from (default: the cloud frame's origin), z_U points away from it; min_neighbours: fewest
    cloud points within g for a normal. ``source`` names the cloud in error messages.
    Returns the poses in the cloud's frame. Raises PlanningError naming the bad input.
    """
    pts, L, g, vp, min_nb = _check_inputs(points, limits, g_m, viewpoint, min_neighbours, source)
    n, e1, e2 = _patch_frame(L, vp)
    centre = L.mean(axis=0)
    basis = np.column_stack([e1, e2])
    sub, cells2, cells3 = _crop(pts, L, g, basis, source)
    _check_limits_near_cloud(pts, L, g, cells3, source)
    rho, n_cols, n_rows = _project_grid(L, g, centre, basis, sub, cells2, source)

    # scan order: serpentine, odd rows return
    order = []
    for r in range(n_rows):
        cols = range(n_cols) if r % 2 == 0 else range(n_cols - 1, -1, -1)
        order.extend((r, c) for c in cols)
    P = np.array([rho[r, c] for r, c in order])
    rows = np.array([r for r, _ in order], dtype=int)

    Z, counts = _normals(P, rows, sub, cells3, g, vp, min_nb, source)
    Rs = _orientations(P, Z, n_rows, n_cols, g, source)
    quat = quat_from_R(Rs)
    T = np.array([make_T(R, p) for R, p in zip(Rs, P)])
    return ScanPath(
        positions=P, T=T, quat=quat, row=rows, plane_normal=n, n_cols=n_cols, n_rows=n_rows, n_neighbours=counts
    )


def _patch_frame(L: np.ndarray, vp: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The limits' plane: its normal n (pointing away from the viewpoint vp), e1 along the rows,
    e2 = n x e1 across them. Raises PlanningError if the limits span no area or no row."""
    sv = np.linalg.svd(L - L.mean(axis=0), compute_uv=False)
    if sv[1] < 1e-6 * max(sv[0], 1e-12) or sv[0] < 1e-9:
        raise PlanningError(
            f"limits: the four limits {', '.join(_mm(p) for p in L)} are collinear or coincide; they must span an area"
        )
    n = limits_plane_normal(L)
    centre = L.mean(axis=0)
    if np.dot(n, centre - vp) < 0:
        n = -n
    e1 = (L[1] - L[0]) + (L[2] - L[3])
    e1 = e1 - np.dot(e1, n) * n
    if np.linalg.norm(e1) < 1e-9:
        raise PlanningError(
            "limits: the rows (limit 1 -> 2, limit 4 -> 3) have no length or run along "
            "the plane normal; no scan direction"
        )
    e1 /= np.linalg.norm(e1)
    return n, e1, np.cross(n, e1)


def _crop(pts, L, g, basis, source):
    """The cloud points that can matter and their cell indices: (sub, cells2, cells3).

    Only the patch plus a margin g can matter: eq. (3) must hit within g of the ray (checked
    later), eq. (4) looks g around a path point. Points are cropped by their projection on
    the plane (u along the rows, v across), which contains every point within g in 3-D."""
    centre = L.mean(axis=0)
    # einsum rather than a BLAS matmul: on a busy 2-core machine OpenBLAS's threads cost ~3x
    uv_all = np.einsum("ni,ij->nj", pts, basis) - centre @ basis
    uv_lim = (L - centre) @ basis
    lo = uv_lim.min(axis=0) - g
    hi = uv_lim.max(axis=0) + g
    u, v = uv_all[:, 0], uv_all[:, 1]
    near = (u >= lo[0]) & (u <= hi[0]) & (v >= lo[1]) & (v <= hi[1])
    sub = pts[near]
    if len(sub) == 0:
        raise PlanningError(
            f"{source}: no cloud point lies within g = {g * 1e3:.1f} mm of the "
            f"area between the limits {', '.join(_mm(p) for p in L)}"
        )
    uv = uv_all[near]
    # cells of g / 4 in the plane (eq. 3's nearest point is mostly within one), g / 2 in 3-D
    # (eq. 4's neighbourhood of g): fewer points to test than cells of g
    return sub, _Cells(uv, g / 4), _Cells(sub, g / 2)


def _check_limits_near_cloud(pts, L, g, cells3, source) -> None:
    """Every limit within 2 g of the cloud, else PlanningError naming the limit."""
    d_lim, _ = cells3.nearest(L, g)
    for k, d in enumerate(d_lim):
        if d > g:  # the crop holds every point within g of a limit; beyond that ask the whole cloud
            d = float(np.sqrt(np.min(np.sum((pts - L[k]) ** 2, axis=1))))
        if not d <= 2.0 * g:
            raise PlanningError(
                f"limits: limit {k + 1} at {_mm(L[k])} is {d * 1e3:.1f} mm from the nearest "
                f"point of {source}, farther than 2*g = {2 * g * 1e3:.1f} mm"
            )


def _project_grid(L, g, centre, basis, sub, cells2, source):
    """Eq. (3): the grid σ between the limits projected onto the cloud, refined until
    neighbouring path points are within g. Returns (rho (n_rows, n_cols, 3), n_cols, n_rows)."""
    n_cols, n_rows = grid_counts(L, g)
    for _ in range(_MAX_REFINE):
        sigma = grid_points(L, n_cols, n_rows)
        d_ray, j = cells2.nearest((sigma.reshape(-1, 3) - centre) @ basis, g)
        worst = int(np.argmax(d_ray))
        if d_ray[worst] > g:
            raise PlanningError(
                f"{source}: grid point {_mm(sigma.reshape(-1, 3)[worst])} has no cloud point "
                f"within g = {g * 1e3:.1f} mm of its projection ray (a hole in the cloud?)"
            )
        rho = sub[j].reshape(n_rows, n_cols, 3)
        step_row = np.linalg.norm(np.diff(rho, axis=1), axis=2).max(initial=0.0)
        step_col = np.linalg.norm(np.diff(rho, axis=0), axis=2).max(initial=0.0)
        g_tol = g * (1.0 + 1e-9)  # rounding of exactly-g spacings
        if step_row <= g_tol and step_col <= g_tol:
            return rho, n_cols, n_rows
        n_cols += int(step_row > g_tol)
        n_rows += int(step_col > g_tol)
    raise PlanningError(
        f"{source}: could not keep neighbouring path points within g = {g * 1e3:.1f} mm (cloud too sparse for this g?)"
    )


def _normals(P, rows, sub, cells3, g, vp, min_nb, source):
    """Eq. (4): the PCA normal of the cloud points within g (strictly) of each path point,
    pointing away from the viewpoint. Returns (Z (n, 3), neighbour counts (n,))."""
    radius = np.nextafter(g, 0.0)
    nbrs = [cells3.within(p, radius) for p in P]
    Z = np.empty_like(P)
    counts = np.array([len(ix) for ix in nbrs], dtype=int)
    for i, ix in enumerate(nbrs):
        if counts[i] < min_nb:
            raise PlanningError(
                f"{source}: path point {i} (row {rows[i]}) at {_mm(P[i])} has only {counts[i]} "
                f"cloud points within g = {g * 1e3:.1f} mm; a surface normal (eq. 4) needs "
                f"at least {min_nb}"
            )
        z = pca_normal(sub[ix])
        Z[i] = z if np.dot(z, P[i] - vp) > 0 else -z
    return Z, counts


def _orientations(P, Z, n_rows, n_cols, g, source) -> np.ndarray:
    """The probe orientations of Fig. 3c (n, 3, 3): z_U the normal, y_U along the row's scan
    direction (the last point of a row keeps its predecessor's), x_U = y_U x z_U."""
    Rs = np.empty((len(P), 3, 3))
    start = 0
    for r in range(n_rows):
        stop = start + n_cols
        yy = None
        for i in range(start, stop):
            if i + 1 < stop:
                yy = P[i + 1] - P[i]
            if yy is None:  # a one-point row cannot happen: n_cols >= 2
                raise PlanningError("limits: a row has a single point")
            d = -yy if r % 2 == 1 else yy
            y = d - np.dot(d, Z[i]) * Z[i]
            ny = np.linalg.norm(y)
            if ny < 1e-9:
                raise PlanningError(
                    f"{source}: path points {i} and {i + 1} coincide or lie along the normal; "
                    f"no scan direction (g = {g * 1e3:.1f} mm too small for the cloud?)"
                )
            y /= ny
            Rs[i] = np.column_stack([np.cross(y, Z[i]), y, Z[i]])
        start = stop
    return Rs
