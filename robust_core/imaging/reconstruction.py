"""3D ultrasound reconstruction (Section II.D, Fig. 5): intensity check, eq. (2), point cloud,
voxel volume and the multi-modal data set.

- Intensity check (Fig. 5a): a column whose pixels are all zero was not in contact with the
  skin; it is found from the images themselves and its pixels never become 3D points.
- Eq. (2): pixel (c, r) -> p_B = T_B_F T_F_U [c w - v/2, 0, r h, 1]^T. Per frame this is an
  affine map of (c, r), so voxel coordinates are computed as row term + column term (one
  broadcast add per axis) instead of a 4x4 product per pixel.
- Volume: nearest-neighbour insertion (each pixel into the voxel containing it) with mean
  compounding (sum / count; a compiled loop, robust_core.imaging._kernels.insert_frame), then
  hole filling as the PLUS toolkit's
  vtkPlusFillHolesInVolume does: each empty voxel with enough filled neighbours in a cubic
  kernel gets their mean, kernels 3 then 5.
- NRRD output in millimetres, 'right-anterior-superior' (3D Slicer's world space). B maps to
  it by a rotation: R = -x_B, A = +z_B, S = +y_B (the body lies supine, head towards +y_B,
  anterior = up = +z_B, so in the right-handed B the patient's left is +x_B). Voxel axes i, j, k
  run along x_B, y_B, z_B; the header's space directions and origin carry the rotation.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import UserError
from ..geometry.frames import FrameError, check_rigid
from ..params import ImageParams

__all__ = [
    "ReconstructionError",
    "zero_columns",
    "check_images",
    "frame_pixels_B",
    "Volume",
    "reconstruct_volume",
    "fill_holes",
    "us_point_cloud",
    "write_us_cloud",
    "write_volume_nrrd",
    "read_volume_nrrd",
    "multimodal_cloud",
    "write_multimodal",
    "R_RAS_B",
    "volume_bytes_needed",
    "surface_cloud",
    "VOXEL_SPACING_M",
    "CLOUD_STRIDE",
    "write_mask_nrrd",
    "label_volume",
]

R_RAS_B = np.array([[-1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 1.0, 0.0]])
"""Rotation taking B coordinates to RAS (p_RAS = R_RAS_B p_B); det = +1."""

VOXEL_SPACING_M = 3e-4
"""Default voxel size (m): 0.3 mm, about two image pixels laterally (0.15 mm) and axially."""
CLOUD_STRIDE = 4
"""Default: every 4th row and column of the images goes into the PLY clouds (~40 MB for 440 frames)."""

NRRD_GZIP_LEVEL = 6
"""zlib level of the NRRDs' gzip encoding: zlib's own default. Measured on the default run's
volume (269 x 439 x 306 voxels): 0.56 s and 13.56 MB at 6, 1.61 s and 13.50 MB at pynrrd's
default 9; the voxels read back are the same at any level."""

BYTES_PER_VOXEL = 32
"""Peak working memory per voxel: float32 sum, count and mean, four float32 buffers of the
hole filling, masks and the uint8 output."""


class ReconstructionError(UserError):
    """Images or poses unfit for reconstruction, or a volume too large for memory."""


def check_images(images: np.ndarray, n_frames: int, image: ImageParams = ImageParams()) -> np.ndarray:
    """Images as (N, n_rows, n_columns) uint8, else ReconstructionError naming the problem."""
    images = np.asarray(images)
    want = (n_frames, image.n_rows, image.n_columns)
    if images.ndim != 3 or images.shape != want:
        raise ReconstructionError(f"images: expected shape {want} (frames, rows, columns), got {images.shape}")
    if images.dtype != np.uint8:
        raise ReconstructionError(f"images: expected 8-bit grey (uint8), got {images.dtype}")
    return images


def zero_columns(images: np.ndarray) -> np.ndarray:
    """The intensity check: (N, n_columns) bool, True for a column whose pixels are all zero."""
    images = np.asarray(images)
    return ~images.any(axis=1)


def _check_poses(T_B_F: np.ndarray, T_F_U: np.ndarray) -> np.ndarray:
    try:
        check_rigid(T_B_F, "flange poses T_B_F", tol=1e-5)
        check_rigid(T_F_U, "T_F_U", tol=1e-5)
    except FrameError as exc:
        raise ReconstructionError(str(exc)) from None
    return np.asarray(T_B_F, dtype=float) @ np.asarray(T_F_U, dtype=float)


def _affine_terms(T_B_U: np.ndarray, image: ImageParams, origin_m: np.ndarray, spacing_m: float):
    """Per-axis row and column terms: voxel coordinate a = row[a][r] + col[a][c] (float64)."""
    rows = np.arange(image.n_rows) * image.pixel_height_m
    cols = np.arange(image.n_columns) * image.pixel_width_m - image.width_m / 2
    R, p = T_B_U[:3, :3], T_B_U[:3, 3]
    row_t = ((p - origin_m)[:, None] + R[:, 2:3] * rows[None, :]) / spacing_m  # (3, n_rows)
    col_t = (R[:, 0:1] * cols[None, :]) / spacing_m  # (3, n_columns)
    return row_t, col_t


def frame_pixels_B(T_B_U: np.ndarray, image: ImageParams = ImageParams(), valid_columns=None):
    """Eq. (2) for one frame: (n_rows, n_valid, 3) pixel positions in B (m)."""
    row_t, col_t = _affine_terms(T_B_U, image, np.zeros(3), 1.0)
    if valid_columns is not None:
        col_t = col_t[:, np.asarray(valid_columns, dtype=bool)]
    return np.moveaxis(row_t[:, :, None] + col_t[:, None, :], 0, -1)


def _bounds(T_B_U: np.ndarray, valid: np.ndarray, image: ImageParams) -> tuple[np.ndarray, np.ndarray]:
    """Bounding box in B of all valid pixels (corners of each frame's valid column span)."""
    lo = np.full(3, np.inf)
    hi = np.full(3, -np.inf)
    for k in range(T_B_U.shape[0]):
        cols = np.nonzero(valid[k])[0]
        if cols.size == 0:
            continue
        c = np.array([cols[0], cols[-1], cols[0], cols[-1]], dtype=float)
        r = np.array([0, 0, image.n_rows - 1, image.n_rows - 1], dtype=float)
        x_U = c * image.pixel_width_m - image.width_m / 2
        z_U = r * image.pixel_height_m
        P = T_B_U[k, :3, 3] + np.outer(x_U, T_B_U[k, :3, 0]) + np.outer(z_U, T_B_U[k, :3, 2])
        lo = np.minimum(lo, P.min(axis=0))
        hi = np.maximum(hi, P.max(axis=0))
    return lo, hi


def volume_bytes_needed(shape: tuple[int, int, int]) -> int:
    return int(np.prod(shape, dtype=np.int64)) * BYTES_PER_VOXEL


def _available_bytes() -> int:
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    return 4 << 30


@dataclass
class Volume:
    """A voxel volume on a grid aligned with B: voxel (i, j, k) centred at origin + s (i, j, k)."""

    data: np.ndarray
    """(nx, ny, nz) uint8 compounded intensities, index order (i, j, k) = (x_B, y_B, z_B)."""
    count: np.ndarray
    """(nx, ny, nz) float32 pixels inserted per voxel (0 = empty before hole filling)."""
    filled: np.ndarray
    """(nx, ny, nz) bool: the voxel has a value (inserted or filled)."""
    origin_B_m: np.ndarray
    spacing_m: float
    n_pixels: int
    """Pixels inserted."""

    def centres_B(self, ijk: np.ndarray) -> np.ndarray:
        return self.origin_B_m + np.asarray(ijk, dtype=float) * self.spacing_m


def _insert_frames(images, T_B_U, valid, image, lo, spacing_m, shape):
    """Every valid pixel of every frame summed into its nearest voxel of the grid ``shape`` from
    ``lo`` at ``spacing_m`` (m): (total, count) flat float32, and the number of pixels inserted."""
    from ._kernels import insert_frame

    nx, ny, nz = shape
    nvox = nx * ny * nz
    # float32 accumulators are exact here (integer sums < 2^24); the voxel index per axis is
    # rint(row term + column term) in float64, the linear index exact below 2^53
    total = np.zeros(nvox, dtype=np.float32)
    count = np.zeros(nvox, dtype=np.float32)
    n_pixels = 0
    strides = np.array([float(ny * nz), float(nz), 1.0])  # C order of (i, j, k)
    for k in range(T_B_U.shape[0]):
        cols = valid[k]
        if not cols.any():
            continue
        row_t, col_t = _affine_terms(T_B_U[k], image, lo, spacing_m)
        idx = np.nonzero(cols)[0]
        n_pixels += insert_frame(row_t, np.ascontiguousarray(col_t[:, idx]), idx, images[k], strides, total, count)
    return total, count, n_pixels


def reconstruct_volume(
    images: np.ndarray,
    T_B_F: np.ndarray,
    T_F_U: np.ndarray,
    spacing_m: float = VOXEL_SPACING_M,
    image: ImageParams = ImageParams(),
    fill: bool = True,
    max_bytes: int | None = None,
) -> Volume:
    """Nearest-neighbour insertion of all valid pixels with mean compounding, then hole filling.

    ``max_bytes`` caps the working memory (default: half the available memory); a volume that
    would need more raises ReconstructionError before anything is allocated.
    """
    T_B_F = np.asarray(T_B_F, dtype=float)
    if T_B_F.ndim != 3 or T_B_F.shape[1:] != (4, 4) or T_B_F.shape[0] == 0:
        raise ReconstructionError(f"flange poses T_B_F: expected shape (N, 4, 4) with N >= 1, got {T_B_F.shape}")
    images = check_images(images, T_B_F.shape[0], image)
    if not (np.isfinite(spacing_m) and spacing_m > 0):
        raise ReconstructionError(f"voxel spacing must be > 0, got {spacing_m!r} m")
    T_B_U = _check_poses(T_B_F, T_F_U)
    valid = ~zero_columns(images)
    if not valid.any():
        raise ReconstructionError("images: every column of every frame is zero (no contact); nothing to reconstruct")
    lo, hi = _bounds(T_B_U, valid, image)
    shape = tuple(int(n) for n in np.floor((hi - lo) / spacing_m).astype(np.int64) + 2)
    need = volume_bytes_needed(shape)
    limit = _available_bytes() // 2 if max_bytes is None else int(max_bytes)
    if need > limit:
        raise ReconstructionError(
            f"volume of {shape[0]} x {shape[1]} x {shape[2]} voxels at {spacing_m * 1e3:.3g} mm needs "
            f"{need / 2**30:.2f} GiB, more than the {limit / 2**30:.2f} GiB allowed; use a larger voxel spacing"
        )
    total, count, n_pixels = _insert_frames(images, T_B_U, valid, image, lo, spacing_m, shape)
    nvox = total.size
    from ._kernels import mean_and_grey

    filled = count > 0
    mean = np.empty(nvox, dtype=np.float32)
    grey = np.empty(nvox, dtype=np.uint8)
    mean_and_grey(total, count, mean, grey)
    mean = mean.reshape(shape)
    filled = filled.reshape(shape)
    if fill:
        mean, filled_after = fill_holes(mean, filled)
        data = np.clip(np.rint(mean), 0, 255).astype(np.uint8)
    else:
        filled_after = filled
        data = grey.reshape(shape)
    return Volume(
        data=data,
        count=count.reshape(shape),
        filled=filled_after,
        origin_B_m=lo,
        spacing_m=float(spacing_m),
        n_pixels=n_pixels,
    )


def label_volume(
    labels: np.ndarray,
    vol: Volume,
    T_B_F: np.ndarray,
    T_F_U: np.ndarray,
    images: np.ndarray,
    image: ImageParams = ImageParams(),
) -> np.ndarray:
    """(nx, ny, nz) uint8 ground-truth labels in ``vol``'s grid: each frame's label image
    inserted by the same nearest-neighbour map as its B-mode image (valid columns only); a voxel
    several frames reach keeps the largest label (deterministic; label values are names, not
    intensities); 0 where no frame reached (the coverage, as :attr:`Volume.count`)."""
    T_B_U = _check_poses(np.asarray(T_B_F, dtype=float), T_F_U)
    valid = ~zero_columns(images)
    nx, ny, nz = vol.data.shape
    out = np.zeros(nx * ny * nz, dtype=np.uint8)
    for k in range(T_B_U.shape[0]):
        cols = valid[k]
        if not cols.any():
            continue
        row_t, col_t = _affine_terms(T_B_U[k], image, vol.origin_B_m, vol.spacing_m)
        col_t = col_t[:, cols]
        lin = (
            (
                np.rint(row_t[0][:, None] + col_t[0][None, :]) * float(ny * nz)
                + np.rint(row_t[1][:, None] + col_t[1][None, :]) * float(nz)
                + np.rint(row_t[2][:, None] + col_t[2][None, :])
            )
            .ravel()
            .astype(np.intp)
        )
        np.maximum.at(out, lin, np.asarray(labels[k])[:, cols].ravel())
    return out.reshape(vol.data.shape)


def fill_holes(values: np.ndarray, filled: np.ndarray, kernels=(3, 5), min_fraction: float = 0.25):
    """PLUS-style hole filling: an empty voxel whose cubic neighbourhood (size 3, then 5) has at
    least ``min_fraction`` filled voxels takes their mean. Returns (values, filled)."""
    from scipy.ndimage import uniform_filter

    values = values.astype(np.float32, copy=True)
    filled = filled.copy()
    for size in kernels:
        w = filled.astype(np.float32)
        s = uniform_filter(values * w, size=size, mode="constant")
        n = uniform_filter(w, size=size, mode="constant")
        hole = (~filled) & (n >= min_fraction - 1e-6)
        values[hole] = s[hole] / n[hole]
        filled |= hole
    return values, filled


def us_point_cloud(
    images: np.ndarray, T_B_F: np.ndarray, T_F_U: np.ndarray, image: ImageParams = ImageParams(), stride: int = 1
) -> tuple[np.ndarray, np.ndarray]:
    """The 3D intensity point cloud: (M, 3) positions in B (m) of the valid pixels (every
    ``stride``-th row and column) and their (M,) uint8 intensities."""
    T_B_F = np.asarray(T_B_F, dtype=float)
    images = check_images(images, T_B_F.shape[0], image)
    T_B_U = _check_poses(T_B_F, T_F_U)
    valid = ~zero_columns(images)
    pts, vals = [], []
    rows = np.arange(0, image.n_rows, stride)
    for k in range(T_B_U.shape[0]):
        cols = np.zeros(image.n_columns, dtype=bool)
        cols[::stride] = True
        cols &= valid[k]
        if not cols.any():
            continue
        P = frame_pixels_B(T_B_U[k], image, cols)[rows]
        pts.append(P.reshape(-1, 3))
        vals.append(images[k][rows][:, cols].ravel())
    if not pts:
        return np.zeros((0, 3)), np.zeros(0, dtype=np.uint8)
    return np.concatenate(pts), np.concatenate(vals)


def write_us_cloud(path: str | os.PathLike, points: np.ndarray, intensity: np.ndarray) -> Path:
    """PLY (metres) of the US cloud, intensity as grey RGB (the foundation's PLY writer)."""
    from ..io.pointcloud import write_ply

    g = np.asarray(intensity, dtype=np.uint8)
    return write_ply(path, points, np.column_stack([g, g, g]))


def nrrd_header(vol: Volume) -> dict:
    """NRRD header: RAS space, millimetres; voxel axes along x_B, y_B, z_B (see module doc)."""
    s_mm = vol.spacing_m * 1e3
    dirs = (R_RAS_B * s_mm).T  # row a = direction of voxel axis a in RAS mm
    return {
        "type": "uint8",
        "dimension": 3,
        "space": "right-anterior-superior",
        "space directions": dirs,
        "space origin": R_RAS_B @ vol.origin_B_m * 1e3,
        "kinds": ["domain", "domain", "domain"],
        "encoding": "gzip",
        "space units": ["mm", "mm", "mm"],
    }


def write_volume_nrrd(path: str | os.PathLike, vol: Volume) -> Path:
    """Write the volume as NRRD (pynrrd; gzip) through a temporary file and a rename."""
    return write_mask_nrrd(path, vol, vol.data)


def write_mask_nrrd(path: str | os.PathLike, vol: Volume, data: np.ndarray) -> Path:
    """Write a uint8 array in ``vol``'s grid (a coverage mask or a label volume) as NRRD with the
    volume's header (same space, directions, origin), atomically."""
    import nrrd

    data = np.asarray(data)
    if data.shape != vol.data.shape:
        raise ReconstructionError(f"{path}: array of shape {data.shape} is not the volume's {vol.data.shape}")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        nrrd.write(
            str(tmp), data.astype(np.uint8), nrrd_header(vol), index_order="F", compression_level=NRRD_GZIP_LEVEL
        )
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    return path


def read_volume_nrrd(path: str | os.PathLike) -> tuple[np.ndarray, dict]:
    import nrrd

    path = Path(path)
    if not path.is_file():
        raise ReconstructionError(f"volume {path}: file not found")
    try:
        return nrrd.read(str(path), index_order="F")
    except Exception as exc:
        raise ReconstructionError(f"volume {path}: not a readable NRRD ({exc})") from None


def surface_cloud(phantom, x_range_m, y_range_m, spacing_m: float = 1e-3, body_offset_z_m: float = 0.0):
    """A skin point cloud sampled from the phantom's height field, skin-coloured (the gelatin
    block's skin for Fig. 5(c), which the default camera capture does not see)."""
    xs = np.arange(x_range_m[0], x_range_m[1] + spacing_m / 2, spacing_m)
    ys = np.arange(y_range_m[0], y_range_m[1] + spacing_m / 2, spacing_m)
    X, Y = np.meshgrid(xs, ys)
    Z = phantom.height(X, Y) + body_offset_z_m
    pts = np.column_stack([X.ravel(), Y.ravel(), Z.ravel()])
    col = np.tile(np.array([[224, 172, 140]], dtype=np.uint8), (pts.shape[0], 1))
    return pts, col


def multimodal_cloud(
    surface_points: np.ndarray, surface_colors: np.ndarray | None, us_points: np.ndarray, us_intensity: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Fig. 5(c): the surface cloud (RGB) and the US cloud (grey) in B, one array pair."""
    sp = np.asarray(surface_points, dtype=float)
    if surface_colors is None:
        surface_colors = np.tile(np.array([[224, 172, 140]], dtype=np.uint8), (sp.shape[0], 1))
    g = np.asarray(us_intensity, dtype=np.uint8)
    pts = np.concatenate([sp, np.asarray(us_points, dtype=float)])
    col = np.concatenate([np.asarray(surface_colors, dtype=np.uint8), np.column_stack([g, g, g])])
    return pts, col


def write_multimodal(path: str | os.PathLike, surface_points, surface_colors, us_points, us_intensity) -> Path:
    from ..io.pointcloud import write_ply

    pts, col = multimodal_cloud(surface_points, surface_colors, us_points, us_intensity)
    return write_ply(path, pts, col)
