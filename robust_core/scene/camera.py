"""A simulated 640 x 480 structured-light depth camera like the Intel RealSense SR305.

Model (camera frame C = optical frame: z_C along the optical axis, x_C along the image columns,
y_C along the rows; depth = z_C):

* Pinhole intrinsics. fx = fy = 475 px, principal point at the image centre. The SR305 is the
  SR300's coded-light depth module; librealsense reports SR300/SR305 VGA depth intrinsics of
  fx ~ fy ~ 475 px, which is the datasheet field of view (69 deg x 54 deg, +-3/+-2 deg):
  320 / tan(34.5 deg) = 466 px and 240 / tan(27 deg) = 471 px; 475 px gives 68.0 x 53.6 deg.
* Range 0.2-1.5 m (datasheet); a surface outside it gives a missing pixel.
* Depth noise of a triangulating sensor, sigma_z = k z^2 (z = depth; from z = f b / d with a
  disparity error sigma_d: sigma_z = z^2 sigma_d / (f b); Khoshelham & Elberink, Sensors 2012,
  for the Kinect's structured light). k = 0.003 1/m is our estimate for the SR305's short
  baseline: 0.12 mm at 0.2 m, 0.48 mm at 0.4 m (sub-millimetre at the working distance, as
  reported for the SR300), 3 mm at 1 m, 6.8 mm at 1.5 m. The noise moves a point along its
  viewing ray.
* Missing pixels: out of range, grazing incidence (angle between the viewing ray and the
  surface normal above 75 deg: the projected pattern is not decoded), and random dropouts
  (1 % of the pixels, the speckle/decoding failures of a real frame).

The camera ray-casts a height-field surface z = h(x, y) in B (both phantoms of
``robust_core.scene.phantom`` and a :class:`~robust_core.scene.phantom.HeightField`). The surface is
sampled on a 1 mm grid over the camera's footprint (a :class:`Scene`, made once per surface and pose);
its cells are rasterised into a depth buffer, each cell against the pixels in the bounding box
of its projected corners, with the ray/bilinear-patch intersection in closed form (a quadratic
in t along the ray), so every pixel gets the first crossing of its ray with the grid's bilinear
surface. Where a cell's interpolation error estimate exceeds ``refine_above_m`` (1-3 % of the
hits) the hit is refined by a secant step on the exact h. The kernels are C (camera_kernels.c,
compiled on first use into models/build/kernel/ by robust_core.native; a C compiler is needed).

It is mounted on the flange by T_F_C (``ToolParams.T_F_C``); clouds are produced in C and, by
eq. (1) (what ``geometry.frames.camera_to_base`` computes, here per point in the compiled kernel), in B.
"""

from __future__ import annotations

import functools
import hashlib
import threading
import weakref
from collections import OrderedDict
from dataclasses import dataclass

import numpy as np

from ..errors import UserError
from ..geometry.frames import inv_T, make_T
from ..params import ToolParams
from .phantom import SCAN_REGIONS, HeightField, default_phantom

__all__ = [
    "DepthCamera",
    "Capture",
    "Scene",
    "default_capture",
    "default_capture_pose",
    "default_capture_joints",
    "capture_default_cloud",
    "DEFAULT_CAMERA_B_M",
    "default_scan_region_limits",
    "cached_scene",
    "SCENE_CACHE_SIZE",
]

_SKIN_RGB = np.array([224.0, 172.0, 150.0])
"""Skin tone of the '3D-RGB' cloud (RGB, 0-255): a stated assumption, only for display."""

DEFAULT_CAMERA_B_M = (0.50, -0.01, 0.54)
"""Optical centre of the default capture in B (m): over the midline, between chest and neck,
0.39 m above the highest chest skin and 0.42 m above the neck (one capture covers all four
SCAN_REGIONS with a margin of more than 2 g)."""


@dataclass
class Capture:
    """One depth frame and its point clouds."""

    depth_m: np.ndarray
    """(H, W) depth z_C per pixel (m), NaN where the pixel is missing."""
    points_C: np.ndarray
    """(N, 3) valid points in the camera frame C (m), row-major pixel order."""
    points_B: np.ndarray
    """(N, 3) the same points in B by eq. (1)."""
    colors: np.ndarray
    """(N, 3) uint8 RGB of each point (skin tone shaded by incidence: the '3D-RGB' cloud)."""
    pixels: np.ndarray
    """(N, 2) int (row, column) of each valid point."""
    T_B_F: np.ndarray
    """Flange pose at capture time (4x4)."""
    T_F_C: np.ndarray
    """Camera mounting (4x4)."""
    missing: dict
    """Counts of missing pixels by cause: 'no_hit', 'range', 'grazing', 'dropout'."""

    @property
    def viewpoint_B(self) -> np.ndarray:
        """The optical centre in B (m): the viewpoint the cloud was seen from."""
        return (self.T_B_F @ self.T_F_C)[:3, 3].copy()


@dataclass(frozen=True)
class Scene:
    """A surface as the camera at one pose ray-casts it (:meth:`DepthCamera.sample_scene`): made
    once per surface and pose, used by every capture from there (each with its own noise)."""

    grid: HeightField
    """The surface on a 1 mm grid over the rays' footprint; its bilinear interpolation is what
    the rays hit."""
    grad_x: np.ndarray
    grad_y: np.ndarray
    """dh/dx, dh/dy at the grid's nodes (central differences, np.gradient), for the normals."""
    cell_error_m: np.ndarray
    """(ny - 1, nx - 1) per cell, the bilinear interpolation error estimate (m): the bound
    (dx^2 max|h_xx| + dy^2 max|h_yy|) / 8 with the second differences at the cell's corners."""
    T_B_C: np.ndarray
    """The camera pose it was made for (4x4)."""
    rays_B: np.ndarray
    """(H W, 5) every pixel's ray direction in B scaled to unit depth z_C, and 1/d_x, 1/d_y."""


@dataclass(frozen=True)
class DepthCamera:
    """SR305-like depth camera; see the module docstring for the numbers' sources."""

    width_px: int = 640
    height_px: int = 480
    fx_px: float = 475.0
    fy_px: float = 475.0
    cx_px: float = 319.5
    cy_px: float = 239.5
    min_range_m: float = 0.2
    max_range_m: float = 1.5
    noise_coeff_per_m: float = 0.003
    """k of sigma_z = k z^2 (1/m; sigma and z in m)."""
    max_incidence_deg: float = 75.0
    """Pixels whose ray meets the surface more obliquely than this are missing."""
    dropout_fraction: float = 0.01
    """Fraction of pixels missing at random."""
    refine_above_m: float = 2e-5
    """Hits in grid cells whose interpolation error estimate exceeds this (m) are refined on the
    exact surface. Measured here on the default phantom (straight down and tilted 20 deg): 1-3 %
    of the hits, and the others then lie within 0.045 mm of the skin along its normal (under
    0.1 sigma_z at the 0.4 m working distance)."""

    @property
    def fov_deg(self) -> tuple[float, float]:
        """Horizontal and vertical field of view (deg)."""
        return (
            2 * np.degrees(np.arctan(self.width_px / 2 / self.fx_px)),
            2 * np.degrees(np.arctan(self.height_px / 2 / self.fy_px)),
        )

    def depth_noise_sigma_m(self, z_m: np.ndarray) -> np.ndarray:
        """Standard deviation of the depth at depth z (m): k z^2."""
        return self.noise_coeff_per_m * np.asarray(z_m, dtype=float) ** 2

    def rays_C(self) -> np.ndarray:
        """(H, W, 3) ray direction of every pixel in C, scaled to z_C = 1 (so t = depth)."""
        c, r = np.meshgrid(np.arange(self.width_px), np.arange(self.height_px))
        return np.stack([(c - self.cx_px) / self.fx_px, (r - self.cy_px) / self.fy_px, np.ones(c.shape)], axis=-1)

    # -- capture -------------------------------------------------------------------------------
    def capture(
        self,
        surface,
        T_B_F: np.ndarray,
        T_F_C: np.ndarray | None = None,
        seed: int = 0,
        noise: bool = True,
        scene: Scene | None = None,
    ) -> Capture:
        """Ray-cast ``surface`` (anything with ``height(x, y)`` in B) from the camera on the
        flange at T_B_F; T_F_C defaults to ToolParams().T_F_C. ``seed`` fixes noise and dropouts.
        ``scene``: ``sample_scene(surface, T_B_F @ T_F_C)``, when the caller keeps it for several
        captures from this pose (None: the camera's own, made on the first capture of this
        surface from this pose and kept: :func:`cached_scene`)."""
        T_F_C, T_B_C, scene = self._pose_and_scene(surface, T_B_F, T_F_C, scene)
        rng = np.random.default_rng(seed)
        H, W = self.height_px, self.width_px
        o, R = np.ascontiguousarray(T_B_C[:3, 3]), np.ascontiguousarray(T_B_C[:3, :3])
        _, zbuffer, incidence, select, emit = _kernels()
        intrinsics = (float(self.fx_px), float(self.fy_px), float(self.cx_px), float(self.cy_px))
        d_B, hf = scene.rays_B, scene.grid
        grid = (hf.z_m, float(hf.x0_m), float(hf.y0_m), float(hf.dx_m), float(hf.dy_m))
        # the frame's random draws, in their fixed order, in a second thread while the rays are
        # cast (numpy's generator and the C kernels both release the GIL): same numbers, less wall
        draws = _Draws(rng, H * W, noise)
        hit_t, coarse = zbuffer(
            *grid, scene.cell_error_m, float(self.refine_above_m), R, o, *intrinsics, d_B, W, H, 1e-4, 1e-3
        )
        # where the 1 mm grid bends too much to stand for the surface, one secant step on the
        # exact height (as the ray marcher before it did everywhere)
        coarse = np.flatnonzero(coarse)
        hit_t[coarse] = self._refine(surface, o, d_B[coarse, :3], hit_t[coarse])
        cos_all = incidence(*grid, scene.grad_x, scene.grad_y, o, d_B, hit_t)
        # one dropout draw and one noise draw per pixel: which pixels are kept (a grazing ray
        # more or less) does not shift the noise of the others
        u, normal = draws.result()
        cos_max = float(np.cos(np.radians(self.max_incidence_deg)))
        idx, t, cos_inc, counts = select(
            hit_t, cos_all, u, float(self.min_range_m), float(self.max_range_m), cos_max, float(self.dropout_fraction)
        )
        missing = dict(zip(("no_hit", "range", "grazing", "dropout"), map(int, counts)))
        if noise:
            dt = self.depth_noise_sigma_m(t)
            dt *= normal[idx]
            t += dt
        depth, points_C, points_B, pixels, colors = emit(idx, t, cos_inc, R, o, *intrinsics, W, H, _SKIN_RGB)
        return Capture(
            depth_m=depth,
            points_C=points_C,
            points_B=points_B,
            colors=colors,
            pixels=pixels,
            T_B_F=np.asarray(T_B_F, float).copy(),
            T_F_C=T_F_C.copy(),
            missing=missing,
        )

    def _pose_and_scene(self, surface, T_B_F, T_F_C, scene) -> tuple[np.ndarray, np.ndarray, Scene]:
        """capture's (T_F_C, T_B_C, scene): the defaults filled in, a given scene checked to be
        of this pose."""
        T_F_C = ToolParams().T_F_C if T_F_C is None else np.asarray(T_F_C, float)
        T_B_C = np.asarray(T_B_F, float) @ T_F_C
        if scene is None:
            scene = cached_scene(self, surface, T_B_C)
        elif not np.allclose(scene.T_B_C, T_B_C, rtol=0, atol=1e-12):
            raise UserError("DepthCamera.capture: the scene was sampled for another camera pose than T_B_F T_F_C")
        return T_F_C, T_B_C, scene

    def sample_scene(self, surface, T_B_C: np.ndarray, spacing: float = 0.001) -> Scene:
        """``surface`` sampled on a 1 mm grid over what the rays from the camera at T_B_C can
        reach within the height range of the surface, with its gradient and interpolation error
        (see :class:`Scene`)."""
        o = T_B_C[:3, 3]
        # the image border's rays bound the cone of all rays
        H, W = self.height_px, self.width_px
        r = np.concatenate([np.zeros(W), np.full(W, H - 1.0), np.arange(H), np.arange(H)])
        c = np.concatenate([np.arange(W), np.arange(W), np.zeros(H), np.full(H, W - 1.0)])
        d_C = np.column_stack([(c - self.cx_px) / self.fx_px, (r - self.cy_px) / self.fy_px, np.ones(r.size)])
        d_B = d_C @ T_B_C[:3, :3].T
        xs, ys, Z, _, _ = slab_grid(surface, o, d_B, o + self.max_range_m * d_B, self.max_range_m, spacing)
        Z = np.ascontiguousarray(Z, dtype=float)
        gy, gx = np.gradient(Z, spacing)
        # second differences |z[i-1] - 2 z[i] + z[i+1]| at the nodes (0 on the border), the
        # largest of each cell's four corners
        d2x, d2y = np.zeros_like(Z), np.zeros_like(Z)
        d2x[:, 1:-1] = np.abs(Z[:, :-2] - 2 * Z[:, 1:-1] + Z[:, 2:])
        d2y[1:-1] = np.abs(Z[:-2] - 2 * Z[1:-1] + Z[2:])

        def corners(a):
            return np.maximum(np.maximum(a[:-1, :-1], a[:-1, 1:]), np.maximum(a[1:, :-1], a[1:, 1:]))

        R = np.ascontiguousarray(T_B_C[:3, :3], dtype=float)
        rays = _kernels()[0](R, float(self.fx_px), float(self.fy_px), float(self.cx_px), float(self.cy_px), W, H)
        return Scene(
            HeightField(xs[0], ys[0], spacing, spacing, Z),
            np.ascontiguousarray(gx),
            np.ascontiguousarray(gy),
            (corners(d2x) + corners(d2y)) / 8,
            np.array(T_B_C, dtype=float),
            rays,
        )

    @staticmethod
    def _refine(surface, o, d, t, delta=2e-4) -> np.ndarray:
        """One secant step on the exact height h around the grid hit (the grid is 1 mm)."""
        f = lambda tt: o[2] + tt * d[:, 2] - surface.height(o[0] + tt * d[:, 0], o[1] + tt * d[:, 1])
        t0, t1 = t - delta, t + delta
        f0, f1 = f(t0), f(t1)
        denom = f1 - f0
        with np.errstate(divide="ignore", invalid="ignore"):
            ts = t0 - f0 * (t1 - t0) / denom
        good = np.isfinite(ts) & (np.abs(denom) > 1e-12)
        return np.where(good, np.clip(ts, t - 5 * delta, t + 5 * delta), t)


SCENE_CACHE_SIZE = 4
"""Scenes the camera keeps (each ~15 MB: every pixel's ray and the surface's 1 mm grid): a few
surfaces and poses, the most recently used."""
_scenes: OrderedDict = OrderedDict()
_scenes_lock = threading.Lock()


def _surface_key(surface) -> tuple:
    """What identifies a surface for the cache: its ``scene_key`` if it has one (a value naming
    its skin: every instance with that key has the same height function); otherwise the object
    (entries go when it is collected) and, for a height field (or a surface holding one as
    ``grid``), its grid's bytes, so a grid changed in place is a new surface."""
    value = getattr(surface, "scene_key", None)
    if value is not None:
        return ("value", value)
    hf = surface if isinstance(surface, HeightField) else getattr(surface, "grid", None)
    if isinstance(hf, HeightField):
        z = np.ascontiguousarray(hf.z_m)
        digest = hashlib.blake2b(z.view(np.uint8), digest_size=16).hexdigest()
        return (id(surface), float(hf.x0_m), float(hf.y0_m), float(hf.dx_m), float(hf.dy_m), z.shape, digest)
    return (id(surface),)


def _forget(sid: int) -> None:
    with _scenes_lock:
        for k in [k for k in _scenes if k[1][0] == sid]:
            del _scenes[k]


def cached_scene(camera: DepthCamera, surface, T_B_C: np.ndarray) -> Scene:
    """``camera.sample_scene(surface, T_B_C)``, made once per camera, surface and pose and kept
    (the :data:`SCENE_CACHE_SIZE` most recent): the capture's default when no scene is given."""
    T_B_C = np.ascontiguousarray(T_B_C, dtype=float)
    key = (camera, _surface_key(surface), T_B_C.tobytes())
    with _scenes_lock:
        scene = _scenes.get(key)
        if scene is not None:
            _scenes.move_to_end(key)
            return scene
    scene = camera.sample_scene(surface, T_B_C)
    if key[1][0] != "value":
        try:  # an entry keyed by the object lives no longer than it (another object may reuse its id)
            weakref.finalize(surface, _forget, id(surface))
        except TypeError:  # not weak-referenceable: not kept
            return scene
    with _scenes_lock:
        _scenes[key] = scene
        while len(_scenes) > SCENE_CACHE_SIZE:
            _scenes.popitem(last=False)
    return scene


class _Draws(threading.Thread):
    """A frame's random numbers drawn in their own thread: ``n`` uniforms (dropouts), then, with
    ``noise``, ``n`` standard normals (depth noise), from ``rng``; :meth:`result` waits for them."""

    def __init__(self, rng: np.random.Generator, n: int, noise: bool):
        super().__init__(name="camera-draws", daemon=True)
        self._rng, self._n, self._noise = rng, n, noise
        self._out: tuple | BaseException | None = None
        self.start()

    def run(self) -> None:
        try:
            u = self._rng.random(self._n)
            self._out = (u, self._rng.standard_normal(self._n) if self._noise else None)
        except BaseException as exc:  # handed to the caller's thread by result()
            self._out = exc

    def result(self) -> tuple[np.ndarray, np.ndarray | None]:
        self.join()
        if isinstance(self._out, BaseException):
            raise self._out
        return self._out


def slab_grid(
    surface, o: np.ndarray, d_B: np.ndarray, ends_B: np.ndarray, max_range_m: float, spacing: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, float, float]:
    """``surface`` sampled ``spacing`` (m) apart over the footprint of the rays o + t d_B within
    the slab [z_lo, z_hi] of its heights: (xs, ys, Z (heights, rows along y), z_lo, z_hi) (m).

    The slab: a coarse 10 mm grid over the footprint of the ray ends ``ends_B`` (at max range),
    its height range widened by 2 mm; the fine grid adds a margin of 2 ``spacing``."""
    coarse = 0.01
    lo_xy = np.minimum(ends_B[:, :2].min(axis=0), o[:2])
    hi_xy = np.maximum(ends_B[:, :2].max(axis=0), o[:2])
    xs = np.arange(lo_xy[0], hi_xy[0] + coarse, coarse)
    ys = np.arange(lo_xy[1], hi_xy[1] + coarse, coarse)
    Zc = surface.height(*np.meshgrid(xs, ys))
    z_lo, z_hi = float(Zc.min()) - 0.002, float(Zc.max()) + 0.002
    # the rays' footprint within the slab (the image corners bound it)
    dd = d_B[d_B[:, 2] < -1e-9]
    t_a = np.clip((z_hi - o[2]) / dd[:, 2], 0.0, max_range_m * 2)
    t_b = np.clip((z_lo - o[2]) / dd[:, 2], 0.0, max_range_m * 2)
    pa = o[:2] + t_a[:, None] * dd[:, :2]
    pb = o[:2] + t_b[:, None] * dd[:, :2]
    lo = np.minimum(pa.min(axis=0), pb.min(axis=0)) - 2 * spacing
    hi = np.maximum(pa.max(axis=0), pb.max(axis=0)) + 2 * spacing
    xs = np.arange(lo[0], hi[0] + spacing, spacing)
    ys = np.arange(lo[1], hi[1] + spacing, spacing)
    return xs, ys, surface.height(*np.meshgrid(xs, ys)), z_lo, z_hi


# -- the ray caster ------------------------------------------------------------------------------
def _kernels():
    """(pixel_rays, zbuffer, incidence, select, emit): the C kernels (camera_kernels.c, compiled
    on first use; the one camera kernel, benchmarks/bench_camera_kernels.py)."""
    from . import camera_kernels

    k = camera_kernels.kernels()
    if k is None:
        raise UserError(
            "the depth camera needs a C compiler (cc or gcc on PATH) to compile robust_core/scene/camera_kernels.c"
        )
    return k


# -- the default capture -------------------------------------------------------------------------
def default_capture_pose(tool: ToolParams | None = None) -> np.ndarray:
    """Flange pose T_B_F of the default capture: camera optical centre at DEFAULT_CAMERA_B_M,
    looking straight down (z_C = z_F = -z_B) with the image's long side x_C along the body
    (y_B). The camera pose T_B_C is fixed (so the cloud does not depend on the tool); the
    flange follows from the mounting T_F_C (R_F_C = R_z(tool.mount_yaw_rad), Section II.A).
    Reachable: see ``default_capture_joints``."""
    tool = tool or ToolParams()
    R_B_C = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
    T_B_C = make_T(R_B_C, DEFAULT_CAMERA_B_M)
    return T_B_C @ inv_T(tool.T_F_C)


def default_capture_joints(tool: ToolParams | None = None) -> np.ndarray:
    """Panda joint angles (rad) reaching :func:`default_capture_pose` (IK of robust_core.robot.panda)."""
    from ..robot.panda import load_panda

    tool = tool or ToolParams()
    robot = load_panda(tool)
    return robot.ik(default_capture_pose(tool) @ tool.T_F_U)


@functools.cache
def _default_scene() -> Scene:
    """The default phantom as the camera at the default pose sees it, made once per process."""
    return DepthCamera().sample_scene(default_phantom(), default_capture_pose() @ ToolParams().T_F_C)


@functools.lru_cache(maxsize=4)
def _default_capture(seed: int) -> Capture:
    return DepthCamera().capture(default_phantom(), default_capture_pose(), seed=seed, scene=_default_scene())


def default_capture(seed: int = 0) -> Capture:
    """The default phantom's capture from :func:`default_capture_pose` (points and colours),
    computed once per seed and process and shared: read it, do not modify its arrays."""
    return _default_capture(int(seed))


def capture_default_cloud(phantom=None, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """The default phantom's camera cloud in B and the viewpoint it was seen from (contract).

    One capture from :func:`default_capture_pose` (camera 0.39-0.42 m above chest and neck)
    covers all four SCAN_REGIONS (neck, chest, clavicle, sternum); returns
    (points_B (N, 3) m, viewpoint_B (3,) m). The default phantom's scene is sampled once per process
    and its capture computed once per seed; callers get their own copies.
    """
    if phantom is None:
        cap = _default_capture(int(seed))
        return cap.points_B.copy(), cap.viewpoint_B
    cap = DepthCamera().capture(phantom, default_capture_pose(), seed=seed)
    return cap.points_B, cap.viewpoint_B


def default_scan_region_limits(name: str) -> np.ndarray:
    """(4, 3) limits of SCAN_REGIONS[name] in B (m)."""
    return np.array(SCAN_REGIONS[name].limits_B_m)
