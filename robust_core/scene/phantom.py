"""The built-in phantoms: an anthropomorphic neck-and-chest phantom and the gelatin phantom.

Geometry is given directly in the robot base frame B (metres), the body lying supine on a bed
in front of the robot with its long axis along y_B (head towards +y) and its midline at
x = ``MIDLINE_X_M``; z_B points up (anterior), so +x_B is the patient's left. The skin is a height field z = h(x, y): one analytic
function is the single source of geometry for the camera, the planner, the contact FMU (through
the surface file written by :func:`write_surface_file`) and the image formation.

Anatomy (ground truth for imaging and segmentation) is fixed to the body: when the body moves
(the moving-phantom experiment) everything translates with its vertical displacement.

Labels (``LABELS``): 0 air (outside the body), 1 soft tissue (deep connective tissue), 2 skin
(epidermis and dermis), 3 jugular wall, 4 jugular lumen, 5 carotid wall, 6 carotid lumen, 7 bone
(ribs, clavicles), 8 gelatin, 9 positioning shaft (a 5 mm hole in the gelatin, Fig. 7),
10 subcutaneous fat, 11 muscle (sternocleidomastoid over the neck vessels, pectoralis major over
the ribs), 12 thyroid (its two lobes beside the trachea).

Layers under the skin, by depth below the skin surface (typical adult anterior neck, Netter,
Atlas of Human Anatomy, and ultrasound anatomy: skin 1.5-2 mm, subcutaneous fat 2-5 mm, the
sternocleidomastoid 4-10 mm thick over the carotid sheath): skin 0-1.5 mm, fat 1.5-4 mm
everywhere, muscle 4-8.5 mm over the neck vessels and over the chest beside the sternum.
Only the inner anatomy has layers; the skin surface h(x, y) is unchanged by them.

The internal jugular vein is compressible (:meth:`AnthropomorphicPhantom.with_jugular_area`,
:func:`jugular_area_fraction`): the probe's contact pressure, carried to the vessel's depth by
Boussinesq's elastic half-space, collapses it by Shapiro's tube law; the carotid stays round.
"""

from __future__ import annotations

import os
import struct
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from ..errors import UserError
from ..io.atomic import atomic_write_bytes
from ..params import ContactParams

__all__ = [
    "LABELS",
    "MIDLINE_X_M",
    "BED_Z_M",
    "Tube",
    "AnthropomorphicPhantom",
    "GelatinPhantom",
    "ScanRegion",
    "SCAN_REGIONS",
    "TissueSlab",
    "default_phantom",
    "gelatin_phantom",
    "write_surface_file",
    "read_surface_file",
    "SurfaceFileError",
    "HeightField",
    "JugularCompliance",
    "jugular_area_fraction",
    "boussinesq_rect_stress",
    "collapsed_ellipse",
    "squeezed_ellipse",
]

LABELS = {
    "air": 0,
    "tissue": 1,
    "skin": 2,
    "jugular_wall": 3,
    "jugular_lumen": 4,
    "carotid_wall": 5,
    "carotid_lumen": 6,
    "bone": 7,
    "gelatin": 8,
    "shaft": 9,
    "fat": 10,
    "muscle": 11,
    "thyroid": 12,
}
MIDLINE_X_M = 0.50
"""x_B of the body's midline (m)."""
BED_Z_M = 0.03
"""z_B of the bed the phantom lies on (m)."""
SKIN_THICKNESS_M = 0.0015
"""Thickness of the skin (epidermis + dermis, m): 1.5-2 mm on the neck (module doc)."""
FAT_BOTTOM_M = 0.0040
"""Depth below the skin surface where the subcutaneous fat ends (m): 2.5 mm of fat."""
MUSCLE_BOTTOM_M = 0.0085
"""Depth below the skin surface where the muscle layer ends (m): 4.5 mm of muscle over the
carotid sheath (the jugular's wall begins at 9.3 mm)."""


def _smoothstep(t: np.ndarray) -> np.ndarray:
    t = np.clip(t, 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)


def _gauss(u: np.ndarray) -> np.ndarray:
    return np.exp(-u * u)


@dataclass(frozen=True)
class Tube:
    """A vessel running along y_B: centre (x_c(y), depth below skin), elliptical lumen
    semi-axes (a, b) and a wall of constant thickness, all in metres; the a axis at
    ``angle_rad`` from +x_B towards +z_B in the vessel's cross-section (0: a lateral, b vertical)."""

    name: str
    x_at_y0_m: float
    x_slope: float
    """dx_c/dy (the vessel runs slightly obliquely)."""
    depth_m: float
    """Depth of the centre below the skin directly above it."""
    a_m: float
    b_m: float
    wall_m: float
    y_min_m: float
    y_max_m: float
    wall_label: int
    lumen_label: int
    angle_rad: float = 0.0
    """Angle of the lumen's a axis from +x_B towards +z_B (rad): a collapsed lumen lies across
    the push that flattened it (:func:`squeezed_ellipse`)."""

    def centre(self, y: np.ndarray, height) -> tuple[np.ndarray, np.ndarray]:
        xc = self.x_at_y0_m + self.x_slope * y
        zc = height(xc, y) - self.depth_m
        return xc, zc


class AnthropomorphicPhantom:
    """Neck and upper chest of an adult, supine: skin height field plus inner anatomy.

    The skin is uneven as a real one: an elliptical torso that narrows into the neck over the
    clavicles, a sternal groove, rib undulation, pectoral swell, a thyroid cartilage bump and
    the two sternocleidomastoid ridges.
    """

    x_range_m = (0.28, 0.72)
    y_range_m = (-0.25, 0.22)
    scene_key = ("AnthropomorphicPhantom.height", x_range_m, y_range_m)
    """The skin as the camera's scene cache knows it (camera.cached_scene): ``height`` is a
    function of the class alone, so every instance shares one cached scene per pose."""

    def __init__(self) -> None:
        x0 = MIDLINE_X_M
        # Supine, head at +y, anterior +z: +x is the patient's LEFT (RAS: R = -x_B). These are
        # the left internal jugular vein and common carotid; the jugular lies lateral to the carotid.
        self.tubes = (
            Tube(
                "jugular",
                x0 + 0.028,
                0.04,
                0.0145,
                0.0060,
                0.0042,
                0.0010,
                -0.01,
                0.21,
                LABELS["jugular_wall"],
                LABELS["jugular_lumen"],
            ),
            Tube(
                "carotid",
                x0 + 0.016,
                0.02,
                0.0235,
                0.0036,
                0.0036,
                0.0012,
                -0.01,
                0.21,
                LABELS["carotid_wall"],
                LABELS["carotid_lumen"],
            ),
        )

    # -- skin ----------------------------------------------------------------------------------
    def height(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Skin height z_B = h(x, y) (m); BED_Z_M outside the body.

        The one definition of the skin (issue 26): robust_core.scene._phantom_kernels evaluates
        it compiled (:meth:`height_1d`, inside :meth:`labels`) in the same operations, tested
        bit for bit against this one (tests/test_phantom.py)."""
        x = np.asarray(x, dtype=float)
        y = np.asarray(y, dtype=float)
        u = x - MIDLINE_X_M
        # cross-section blends from chest (y < 0) to neck (y > 0.05)
        s = _smoothstep((y - 0.0) / 0.05)
        half_width = 0.175 * (1 - s) + 0.075 * s
        top = 0.115 * (1 - s) + 0.088 * s + 0.008 * (1 - s) * _smoothstep(-y / 0.2)
        r = np.clip(np.abs(u) / half_width, 0.0, 1.0)
        z = top * (1.0 - r * r) ** 0.55
        # chest relief: sternal groove, pectoral swell, ribs (fading towards the midline)
        chest = 1.0 - s
        z += chest * (-0.0035 * _gauss(u / 0.014))
        z += chest * 0.006 * _gauss((np.abs(u) - 0.075) / 0.04) * _gauss((y + 0.11) / 0.07)
        z += (
            chest
            * 0.0012
            * np.cos(2 * np.pi * (y + 0.02) / 0.026)
            * _smoothstep((np.abs(u) - 0.02) / 0.03)
            * _smoothstep(-y / 0.04)
        )
        # clavicles: ridges rising laterally from the sternal notch
        clav_y = 0.004 + 0.12 * np.maximum(np.abs(u) - 0.025, 0.0)
        z += (
            0.0055
            * _gauss((y - clav_y) / 0.007)
            * _smoothstep((np.abs(u) - 0.02) / 0.015)
            * _smoothstep((0.17 - np.abs(u)) / 0.03)
        )
        # neck relief: thyroid cartilage and sternocleidomastoid ridges
        z += s * 0.007 * _gauss(u / 0.011) * _gauss((y - 0.115) / 0.018)
        scm_x = 0.012 + 0.22 * np.maximum(0.17 - y, 0.0)
        z += s * 0.0035 * _gauss((np.abs(u) - scm_x) / 0.008) * _smoothstep((0.2 - y) / 0.03)
        inside = (r < 1.0) & (y >= self.y_range_m[0]) & (y <= self.y_range_m[1])
        return np.where(inside, BED_Z_M + np.maximum(z, 0.0), BED_Z_M)

    def height_1d(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """:meth:`height` of 1-D float arrays, compiled (robust_core.scene._phantom_kernels), bit
        for bit the same: for the per-frame callers (the imaging's tissue push evaluates 256
        points 6 times a frame, where numpy's ~60 array operations cost 0.1 ms a call)."""
        from ._phantom_kernels import height_exact

        return height_exact(
            np.ascontiguousarray(x, dtype=float).ravel(),
            np.ascontiguousarray(y, dtype=float).ravel(),
            MIDLINE_X_M,
            BED_Z_M,
            self.y_range_m,
        )

    def normal(self, x: np.ndarray, y: np.ndarray, eps: float = 1e-5) -> np.ndarray:
        """Outward unit skin normal (..., 3) by central differences of h."""
        x = np.asarray(x, dtype=float)
        y = np.asarray(y, dtype=float)
        hx = (self.height(x + eps, y) - self.height(x - eps, y)) / (2 * eps)
        hy = (self.height(x, y + eps) - self.height(x, y - eps)) / (2 * eps)
        n = np.stack([-hx, -hy, np.ones_like(hx)], axis=-1)
        return n / np.linalg.norm(n, axis=-1, keepdims=True)

    # -- anatomy -------------------------------------------------------------------------------
    def labels(self, p_B: np.ndarray, body_offset_z_m: float = 0.0) -> np.ndarray:
        """Ground-truth label (LABELS) of points p_B (..., 3) in B, the body displaced by
        ``body_offset_z_m`` vertically (the moving-phantom experiment).

        Compiled (robust_core.scene._phantom_kernels: the same arithmetic in the same order, and
        numpy's own exp/pow/cos), bit for bit :meth:`labels_numpy`, the definition, ~5x faster:
        the B-mode simulator labels ~10^4 points a frame."""
        from ._phantom_kernels import CODE_ORDER, labels_exact

        p = np.asarray(p_B, dtype=float)
        if p.shape[-1:] != (3,):
            raise UserError(f"phantom labels: points must have shape (..., 3), got {p.shape}")
        flat = p.reshape(-1, 3)
        x = np.ascontiguousarray(flat[:, 0])
        y = np.ascontiguousarray(flat[:, 1])
        z = flat[:, 2] - body_offset_z_m
        tubes = np.array(
            [
                [
                    t.x_at_y0_m,
                    t.x_slope,
                    t.depth_m,
                    t.a_m,
                    t.b_m,
                    t.wall_m,
                    t.wall_label,
                    t.y_min_m,
                    t.y_max_m,
                    t.lumen_label,
                    np.cos(t.angle_rad),
                    np.sin(t.angle_rad),
                ]
                for t in self.tubes
            ],
            dtype=float,
        ).reshape(-1, 12)
        lab = labels_exact(
            x,
            y,
            z,
            MIDLINE_X_M,
            BED_Z_M,
            self.y_range_m,
            SKIN_THICKNESS_M,
            FAT_BOTTOM_M,
            MUSCLE_BOTTOM_M,
            tubes,
            np.array([LABELS[n] for n in CODE_ORDER], dtype=np.int64),
        )
        return lab.reshape(p.shape[:-1])

    def labels_numpy(self, p_B: np.ndarray, body_offset_z_m: float = 0.0) -> np.ndarray:
        """:meth:`labels` evaluated with numpy array operations: the definition of the anatomy
        (the compiled path is tested equal to it, bit for bit)."""
        p = np.asarray(p_B, dtype=float)
        x, y, z = p[..., 0], p[..., 1], p[..., 2] - body_offset_z_m
        h = self.height(x, y)
        inside = z <= h
        body = inside & (h > BED_Z_M)
        d = h - z  # depth below the skin surface
        lab = np.where(inside, LABELS["tissue"], LABELS["air"]).astype(np.uint8)
        u = x - MIDLINE_X_M
        # muscle: sternocleidomastoid over the neck vessels (10-48 mm lateral, neck), pectoralis
        # beside the sternum (chest); both below the fat
        scm = (y > 0.03) & (np.abs(u) > 0.010) & (np.abs(u) < 0.048)
        pec = (y < -0.01) & (np.abs(u) > 0.022) & (np.abs(u) < 0.16)
        lab[body & (scm | pec) & (d > FAT_BOTTOM_M) & (d <= MUSCLE_BOTTOM_M)] = LABELS["muscle"]
        lab[body & (d > SKIN_THICKNESS_M) & (d <= FAT_BOTTOM_M)] = LABELS["fat"]
        lab[body & (d <= SKIN_THICKNESS_M)] = LABELS["skin"]
        # thyroid lobes: ellipsoids beside the trachea, medial to the carotids (evaluated only
        # in their bounding box)
        au = np.abs(u)
        box = body & (au <= 0.011) & (np.abs(y - 0.105) <= 0.022) & (np.abs(d - 0.014) <= 0.0055)
        if box.any():
            ub, yb, db = u[box], y[box], d[box]
            rest = ((yb - 0.105) / 0.022) ** 2 + ((db - 0.0140) / 0.0055) ** 2
            hit = (((ub + 0.0055) / 0.0055) ** 2 + rest <= 1.0) | (((ub - 0.0055) / 0.0055) ** 2 + rest <= 1.0)
            sub = lab[box]
            sub[hit] = LABELS["thyroid"]
            lab[box] = sub
        self._label_tubes(lab, x, y, z, inside)
        _label_bones(lab, y, z, h, au)
        return lab

    def _label_tubes(self, lab, x, y, z, inside) -> None:
        """labels_numpy's vessels: each tube's wall, then its lumen, written into ``lab`` at the
        points (x, y, z) inside the body."""
        for tube in self.tubes:
            # only points laterally within reach of the tube need its centre (a height call)
            xc0 = tube.x_at_y0_m + tube.x_slope * y
            near = (
                inside
                & (y >= tube.y_min_m)
                & (y <= tube.y_max_m)
                & (np.abs(x - xc0) <= max(tube.a_m, tube.b_m) + tube.wall_m)
            )
            if not near.any():
                continue
            xn, yn, zn = x[near], y[near], z[near]
            xc, zc = tube.centre(yn, self.height)
            # in the lumen's own axes (at angle 0: ca = 1, sa = 0, the same numbers exactly)
            ca, sa = np.cos(tube.angle_rad), np.sin(tube.angle_rad)
            du = ca * (xn - xc) + sa * (zn - zc)
            dv = ca * (zn - zc) - sa * (xn - xc)
            rho_wall = (du / (tube.a_m + tube.wall_m)) ** 2 + (dv / (tube.b_m + tube.wall_m)) ** 2
            rho_lumen = (du / tube.a_m) ** 2 + (dv / tube.b_m) ** 2
            sub = lab[near]
            sub[rho_wall <= 1.0] = tube.wall_label
            sub[rho_lumen <= 1.0] = tube.lumen_label
            lab[near] = sub

    def with_jugular_area(self, area_fraction: float, push_dir_B=None) -> "AnthropomorphicPhantom":
        """This phantom with the jugular's lumen collapsed to ``area_fraction`` (0..1] of its
        rest area by a squeeze along ``push_dir_B`` (3-vector in B, the direction the probe
        pushes, its z_U; None: straight down, -z_B), :func:`squeezed_ellipse`: wall length kept,
        the lumen's far side along the push kept (the vein is pressed against the deeper
        tissue); the carotid and everything else unchanged. The skin, and so the contact,
        camera and planner, are the same."""
        f = float(area_fraction)
        if not (np.isfinite(f) and 0.0 < f <= 1.0):
            raise UserError(f"jugular area fraction must be in (0, 1], got {area_fraction!r}")
        jug = self.tubes[0]
        if f == 1.0:
            return self
        d = np.array([0.0, -1.0])
        if push_dir_B is not None:
            v = np.asarray(push_dir_B, dtype=float).reshape(-1)
            if v.shape != (3,) or not np.all(np.isfinite(v)):
                raise UserError(f"jugular push direction must be a finite 3-vector, got {push_dir_B!r}")
            # its part in the vessel's cross-section (x_B, z_B); a push along the vessel (y_B)
            # alone has none: then straight down
            dxz = v[[0, 2]]
            if np.hypot(*dxz) > 1e-6 * max(np.linalg.norm(v), 1e-300):
                d = dxz / np.hypot(*dxz)
        if d[1] > 0:  # the sense into the body (down)
            d = -d
        a, b, ang, shift = squeezed_ellipse(jug.a_m, jug.b_m, jug.angle_rad, f, d)
        new = object.__new__(type(self))
        new.__dict__.update(self.__dict__)
        # the centre moves by shift (x, z); z through the depth below the skin over the centre
        new.tubes = (
            replace(
                jug, a_m=a, b_m=b, angle_rad=ang, x_at_y0_m=jug.x_at_y0_m + shift[0], depth_m=jug.depth_m - shift[1]
            ),
        ) + tuple(self.tubes[1:])
        return new

    def surface_grid(self, spacing_m: float = 0.001) -> "HeightField":
        """The skin sampled on a regular grid (what the contact FMU loads)."""
        check_grid_size(self.x_range_m, self.y_range_m, spacing_m)
        xs = np.arange(self.x_range_m[0], self.x_range_m[1] + spacing_m / 2, spacing_m)
        ys = np.arange(self.y_range_m[0], self.y_range_m[1] + spacing_m / 2, spacing_m)
        X, Y = np.meshgrid(xs, ys)
        return HeightField(xs[0], ys[0], spacing_m, spacing_m, self.height(X, Y))


MAX_SURFACE_NODES = 20_000_000
"""Most nodes of a surface height field (160 MB of float64 heights, 0.15 mm spacing on the default
phantom; stated assumption: the contact FMU needs nothing finer than the probe's 38 mm face
sampled at its n_face_samples; the default 1 mm grid has ~0.3 M nodes)."""


def check_grid_size(x_range_m, y_range_m, spacing_m: float) -> int:
    """Nodes of a height field over the ranges at ``spacing_m``; UserError if the spacing is not
    > 0 or the grid would exceed MAX_SURFACE_NODES (before anything is allocated)."""
    if not (np.isfinite(spacing_m) and spacing_m > 0):
        raise UserError(f"surface spacing must be > 0 m, got {spacing_m:g}")
    n = int((x_range_m[1] - x_range_m[0]) / spacing_m + 1.5) * int((y_range_m[1] - y_range_m[0]) / spacing_m + 1.5)
    if n > MAX_SURFACE_NODES:
        raise UserError(
            f"surface spacing {spacing_m * 1e3:g} mm gives {n} grid nodes, above the limit of "
            f"{MAX_SURFACE_NODES} (MAX_SURFACE_NODES)"
        )
    return n


def _ellipse_perimeter(a, b):
    """Ramanujan's second approximation of an ellipse's perimeter (relative error < 1e-9 here)."""
    hh = ((a - b) / (a + b)) ** 2
    return np.pi * (a + b) * (1 + 3 * hh / (10 + np.sqrt(4 - 3 * hh)))


def collapsed_ellipse(a_m: float, b_m: float, area_fraction: float) -> tuple[float, float]:
    """Semi-axes (lateral a', vertical b') of an elliptical lumen (a, b; a >= b) squeezed
    vertically to ``area_fraction`` of its area with the wall's length (the perimeter) kept, as a
    thin-walled vein collapses by bending, not stretching (Shapiro 1977): the vessel widens as
    it flattens."""
    from scipy.optimize import brentq

    P0 = _ellipse_perimeter(a_m, b_m)
    A = area_fraction * np.pi * a_m * b_m
    if area_fraction >= 1.0:
        return float(a_m), float(b_m)
    g = lambda bb: _ellipse_perimeter(A / (np.pi * bb), bb) - P0
    # b' from the flat limit (tiny) to b: at b' = b the perimeter is too short, at 0 too long
    bb = brentq(g, 1e-9, b_m, xtol=1e-12)
    return float(A / (np.pi * bb)), float(bb)


def squeezed_ellipse(
    a_m: float, b_m: float, angle_rad: float, area_fraction: float, push_dir_xz
) -> tuple[float, float, float, np.ndarray]:
    """An elliptical lumen (semi-axes a, b, a axis at ``angle_rad`` from +x towards +z)
    squeezed along the unit direction ``push_dir_xz`` (x, z) to ``area_fraction`` of its area,
    with its perimeter kept (Shapiro 1977: a thin-walled vein collapses by bending, not
    stretching, so it widens across the push as it flattens along it).

    The squeeze is the affine map S = s d d^T + w (I - d d^T) (s < 1 along the push d, w > 1
    across it, s w = area_fraction, s from the perimeter), the ellipse p^T M p <= 1 becomes
    p^T S^-T M S^-1 p <= 1. Its far side along d stays put: the centre moves by
    (h - h') d, h = sqrt(d^T M^-1 d) the support of the ellipse along d. For a push along an
    axis of the ellipse this is :func:`collapsed_ellipse`. Returns (a', b', angle', centre
    shift (x, z) in m), a' >= b' (a' across the push)."""
    from scipy.optimize import brentq

    d = np.asarray(push_dir_xz, dtype=float)
    d = d / np.hypot(*d)
    c, s_ = np.cos(angle_rad), np.sin(angle_rad)
    R = np.array([[c, -s_], [s_, c]])
    M = R @ np.diag([1.0 / a_m**2, 1.0 / b_m**2]) @ R.T
    P0 = _ellipse_perimeter(a_m, b_m)
    D = np.outer(d, d)
    I2 = np.eye(2)

    def shape(sq):
        Si = D / sq + (I2 - D) * sq / area_fraction  # S^-1 (w = alpha / s)
        lam, vec = np.linalg.eigh(Si.T @ M @ Si)
        return 1.0 / np.sqrt(lam[0]), 1.0 / np.sqrt(lam[1]), vec[:, 0], Si.T @ M @ Si

    if area_fraction >= 1.0:
        return float(a_m), float(b_m), float(angle_rad), np.zeros(2)
    # s = alpha: a pure squeeze, the perimeter too short; at w = P0 / (4 min(a, b)) too long
    # (the semi-major axis is at least w min(a, b), the perimeter at least 4 times that)
    s_lo = 0.9 * area_fraction * 4.0 * min(a_m, b_m) / P0
    sq = brentq(lambda q: _ellipse_perimeter(*shape(q)[:2]) - P0, s_lo, area_fraction, xtol=1e-15)
    a2, b2, v, M2 = shape(sq)
    ang = float(np.arctan2(v[1], v[0]))
    ang = (ang + np.pi / 2) % np.pi - np.pi / 2  # an axis: mod pi, in [-pi/2, pi/2)
    h0 = np.sqrt(d @ np.linalg.solve(M, d))
    h1 = np.sqrt(d @ np.linalg.solve(M2, d))
    return float(a2), float(b2), ang, (h0 - h1) * d


def boussinesq_rect_stress(pressure_Pa, x0_m, x1_m, y0_m, y1_m, px_m, py_m, depth_m):
    """Vertical stress (Pa) at depth ``depth_m`` under (px, py) of an elastic half-space carrying
    a uniform ``pressure_Pa`` on the rectangle [x0, x1] x [y0, y1] (Boussinesq, integrated by
    Newmark 1935: the corner influence factor I(m, n), m = B/z, n = L/z, superposed with signs
    for a point anywhere)."""
    z = np.maximum(np.asarray(depth_m, dtype=float), 1e-9)

    def corner(bx, by):
        m, n = np.abs(bx) / z, np.abs(by) / z
        s2 = m * m + n * n + 1.0
        r = np.sqrt(s2)
        I = (2 * m * n * r / (s2 + m * m * n * n) * (s2 + 1) / s2 + np.arctan2(2 * m * n * r, s2 - m * m * n * n)) / (
            4 * np.pi
        )
        return np.sign(bx) * np.sign(by) * I

    return pressure_Pa * (
        corner(x1_m - px_m, y1_m - py_m)
        - corner(x0_m - px_m, y1_m - py_m)
        - corner(x1_m - px_m, y0_m - py_m)
        + corner(x0_m - px_m, y0_m - py_m)
    )


@dataclass(frozen=True)
class JugularCompliance:
    """The internal jugular vein's collapse under external pressure: Shapiro's tube law
    (Shapiro, J Biomech Eng 99 (1977) 126-147, the collapse branch)
    p_tm = p_v - sigma = K_p (1 - alpha^(-3/2)) for alpha = A/A_0 < 1, with the phantom's lumen as
    A_0 (round at p_tm >= 0), so alpha = (1 + (sigma - p_v)/K_p)^(-2/3) once the external stress
    sigma exceeds the venous pressure p_v (the collapse pressure)."""

    venous_pressure_Pa: float = 1000.0
    """p_v: the jugular's intraluminal pressure, supine, 7.5 mmHg (1.0 kPa): central venous
    pressure is 2-8 mmHg (Guyton & Hall, Textbook of Medical Physiology, ch. 15) and the IJV of a
    supine adult is a little above it. The external stress that starts its collapse."""
    bending_stiffness_Pa: float = 100.0
    """K_p = E h^3 / (12 (1 - nu^2) R^3) (Shapiro 1977): vein wall E ~ 0.5-1 MPa at low strain,
    h ~ 0.5 mm, R ~ 5.5 mm give 80-170 Pa; 100 Pa assumed (sensitivity: at 5 kPa of external
    stress alpha = 0.07 for 100 Pa, 0.11 for 200 Pa)."""
    min_area_fraction: float = 0.02
    """Floor of alpha: the opposite walls touch, a slit lumen remains (1)."""


def jugular_area_fraction(
    phantom,
    T_B_U: np.ndarray,
    force_z_N: float,
    contact_x_U_m: tuple[float, float],
    body_offset_z_m: float = 0.0,
    face_thickness_m: float = ContactParams.face_thickness_m,
    compliance: JugularCompliance = JugularCompliance(),
) -> float:
    """alpha = A/A_0 of the jugular in the image plane of the probe pose ``T_B_U`` pressing with
    ``force_z_N`` (N, along z_U) over the face span ``contact_x_U_m`` (x_U from, to, m) times
    ``face_thickness_m`` (default: params.ContactParams', the contact FMU's): uniform contact
    pressure, Boussinesq stress at the vessel's centre, the tube law (:class:`JugularCompliance`).
    1.0 when there is no jugular or no pressure."""
    jug = getattr(phantom, "tubes", (None,))[0]
    x0, x1 = float(contact_x_U_m[0]), float(contact_x_U_m[1])
    if jug is None or not (force_z_N > 0) or x1 <= x0:
        return 1.0
    y = float(T_B_U[1, 3])
    if not (jug.y_min_m <= y <= jug.y_max_m):
        return 1.0
    xc, zc = jug.centre(np.array(y), phantom.height)
    q = np.linalg.solve(T_B_U[:3, :3], np.array([float(xc), y, float(zc) + body_offset_z_m]) - T_B_U[:3, 3])
    t = face_thickness_m / 2
    p = force_z_N / ((x1 - x0) * face_thickness_m)
    sigma = float(boussinesq_rect_stress(p, x0, x1, -t, t, q[0], q[1], max(q[2], 0.0)))
    c = compliance
    if sigma <= c.venous_pressure_Pa:
        return 1.0
    alpha = (1.0 + (sigma - c.venous_pressure_Pa) / c.bending_stiffness_Pa) ** (-2.0 / 3.0)
    return float(max(alpha, c.min_area_fraction))


@dataclass(frozen=True)
class ScanRegion:
    """A named scan area: four limit points ι (Fig. 3) in B (m), in the order row-start of the
    first row, row-end of the first row, row-end of the last row, row-start of the last row
    (the planner's limit order)."""

    name: str
    limits_B_m: tuple[tuple[float, float, float], ...]
    description: str


def _region(name: str, x_lo: float, x_hi: float, y_lo: float, y_hi: float, description: str) -> ScanRegion:
    ph = AnthropomorphicPhantom()
    pts = [(x_lo, y_lo), (x_lo, y_hi), (x_hi, y_hi), (x_hi, y_lo)]
    lim = tuple((float(x), float(y), float(ph.height(x, y))) for x, y in pts)
    return ScanRegion(name, lim, description)


_X0 = MIDLINE_X_M
SCAN_REGIONS: dict[str, ScanRegion] = {
    r.name: r
    for r in (
        _region(
            "neck",
            _X0 + 0.008,
            _X0 + 0.045,
            0.060,
            0.180,
            "left side of the neck over the internal jugular vein and the carotid artery",
        ),
        _region(
            "chest", _X0 - 0.110, _X0 - 0.040, -0.190, -0.060, "right upper chest over the pectoral swell and ribs"
        ),
        _region(
            "clavicle", _X0 + 0.030, _X0 + 0.090, -0.045, 0.020, "left clavicle: an uneven ridge between chest and neck"
        ),
        _region("sternum", _X0 - 0.030, _X0 + 0.030, -0.200, -0.080, "the sternum and its groove along the midline"),
    )
}
"""The four static-scan surfaces (Fig. 8); 'neck' and 'chest' are also the moving scans (Fig. 9)."""


class GelatinPhantom:
    """The positioning-accuracy phantom of Fig. 7: a gelatin block with 20 cylindrical shafts
    (5 mm diameter) along y_B at known positions; its top face is flat at ``top_z_m``."""

    diameter_m = 0.005

    def __init__(
        self,
        centre_xy_m: tuple[float, float] = (0.50, -0.05),
        top_z_m: float = 0.12,
        size_m: tuple[float, float, float] = (0.14, 0.12, 0.08),
    ) -> None:
        self.centre_xy_m = centre_xy_m
        self.top_z_m = top_z_m
        self.size_m = size_m
        cx, cy = centre_xy_m
        # 4 columns x 5 depths; each column is staggered in depth so shafts never shadow each other
        xs = cx + np.array([-0.045, -0.015, 0.015, 0.045])
        depths = np.array([0.012, 0.020, 0.028, 0.036, 0.044])
        shafts = []
        for i, xs_i in enumerate(xs):
            for k, d in enumerate(depths):
                dx = (k - 2) * 0.0045 + 0.0015 * i
                shafts.append((xs_i + dx, top_z_m - d - 0.002 * i))
        self.shafts_xz_m = np.array(shafts)
        """(20, 2): x_B and z_B of each shaft axis; each shaft runs along y_B across the block."""
        self.y_range_m = (cy - size_m[1] / 2, cy + size_m[1] / 2)
        self.x_range_m = (cx - size_m[0] / 2, cx + size_m[0] / 2)

    def height(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        y = np.asarray(y, dtype=float)
        inside = (
            (x >= self.x_range_m[0]) & (x <= self.x_range_m[1]) & (y >= self.y_range_m[0]) & (y <= self.y_range_m[1])
        )
        return np.where(inside, self.top_z_m, self.top_z_m - self.size_m[2])

    def normal(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        n = np.zeros(x.shape + (3,))
        n[..., 2] = 1.0
        return n

    def labels(self, p_B: np.ndarray, body_offset_z_m: float = 0.0) -> np.ndarray:
        p = np.asarray(p_B, dtype=float)
        x, y, z = p[..., 0], p[..., 1], p[..., 2] - body_offset_z_m
        inside = (z <= self.height(x, y)) & (z >= self.top_z_m - self.size_m[2])
        lab = np.where(inside, LABELS["gelatin"], LABELS["air"]).astype(np.uint8)
        r2 = (self.diameter_m / 2) ** 2
        for sx, sz in self.shafts_xz_m:
            lab[inside & ((x - sx) ** 2 + (z - sz) ** 2 <= r2)] = LABELS["shaft"]
        return lab

    def shaft_points_B(self, y_m: float) -> np.ndarray:
        """(20, 3) shaft axis points at y_B = y_m: the ground truth of the accuracy experiment."""
        return np.column_stack([self.shafts_xz_m[:, 0], np.full(20, y_m), self.shafts_xz_m[:, 1]])

    def surface_grid(self, spacing_m: float = 0.001) -> "HeightField":
        check_grid_size(
            (self.x_range_m[0] - 0.01, self.x_range_m[1] + 0.01),
            (self.y_range_m[0] - 0.01, self.y_range_m[1] + 0.01),
            spacing_m,
        )
        xs = np.arange(self.x_range_m[0] - 0.01, self.x_range_m[1] + 0.01 + spacing_m / 2, spacing_m)
        ys = np.arange(self.y_range_m[0] - 0.01, self.y_range_m[1] + 0.01 + spacing_m / 2, spacing_m)
        X, Y = np.meshgrid(xs, ys)
        return HeightField(xs[0], ys[0], spacing_m, spacing_m, self.height(X, Y))


@dataclass(frozen=True)
class TissueSlab:
    """A homogeneous half-space of soft tissue under a flat skin at z_B = ``top_m`` (m), no
    anatomy: the target on which speckle statistics (envelope SNR, grain, decorrelation) are
    measured, as a scanner is checked on a uniform phantom. 0.12 m: the default phantom's skin
    height, so a probe pose of it serves here too."""

    top_m: float = 0.12

    def height(self, x, y):
        return np.full(np.shape(x), self.top_m)

    def labels(self, p_B, body_offset_z_m: float = 0.0):
        p = np.asarray(p_B)
        return np.where(p[..., 2] - body_offset_z_m <= self.top_m, LABELS["tissue"], LABELS["air"]).astype(np.uint8)


def default_phantom() -> AnthropomorphicPhantom:
    return AnthropomorphicPhantom()


def gelatin_phantom() -> GelatinPhantom:
    return GelatinPhantom()


# -- the surface file ----------------------------------------------------------------------------
SURFACE_MAGIC = b"ROBUST-HEIGHTFIELD 1\n"


class SurfaceFileError(UserError):
    """A surface file is missing, truncated or malformed; the message names the file."""


@dataclass
class HeightField:
    """A skin surface z = z[j, i] at (x0 + i dx, y0 + j dy), in B, metres."""

    x0_m: float
    y0_m: float
    dx_m: float
    dy_m: float
    z_m: np.ndarray

    def height(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Bilinear interpolation, clamped at the grid's border (as the contact FMU does)."""
        ny, nx = self.z_m.shape
        fx = np.clip((np.asarray(x, dtype=float) - self.x0_m) / self.dx_m, 0.0, nx - 1.000001)
        fy = np.clip((np.asarray(y, dtype=float) - self.y0_m) / self.dy_m, 0.0, ny - 1.000001)
        i = np.floor(fx).astype(int)
        j = np.floor(fy).astype(int)
        tx = fx - i
        ty = fy - j
        z = self.z_m
        return (
            (1 - tx) * (1 - ty) * z[j, i]
            + tx * (1 - ty) * z[j, i + 1]
            + (1 - tx) * ty * z[j + 1, i]
            + tx * ty * z[j + 1, i + 1]
        )


def write_surface_file(path: str | os.PathLike, hf: HeightField) -> Path:
    """Write the surface file that the PhantomContact FMU loads.

    Format (little-endian): the 21-byte line ``ROBUST-HEIGHTFIELD 1\\n``, then int32 nx, int32
    ny, float64 x0, y0, dx, dy (metres, in B), then nx*ny float64 heights z (metres, B),
    row-major with x fastest: z[j*nx + i] is the skin height at (x0 + i dx, y0 + j dy).
    Written to a temporary file and renamed, so a reader never sees half a file.
    """
    path = Path(path)
    z = np.ascontiguousarray(hf.z_m, dtype="<f8")
    if z.ndim != 2 or min(z.shape) < 2 or not np.all(np.isfinite(z)):
        raise SurfaceFileError(f"{path}: height field must be a finite 2-D grid of at least 2x2")
    ny, nx = z.shape
    header = SURFACE_MAGIC + struct.pack("<ii4d", nx, ny, hf.x0_m, hf.y0_m, hf.dx_m, hf.dy_m)
    atomic_write_bytes(path, header + z.tobytes())
    return path


def read_surface_file(path: str | os.PathLike) -> HeightField:
    """Read a surface file written by :func:`write_surface_file`; SurfaceFileError if malformed."""
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise SurfaceFileError(f"surface file {path}: {exc.strerror}") from None
    head = len(SURFACE_MAGIC) + struct.calcsize("<ii4d")
    if not data.startswith(SURFACE_MAGIC) or len(data) < head:
        raise SurfaceFileError(f"surface file {path}: not a RobUSt height field (bad header)")
    nx, ny, x0, y0, dx, dy = struct.unpack_from("<ii4d", data, len(SURFACE_MAGIC))
    if nx < 2 or ny < 2 or not (dx > 0 and dy > 0):
        raise SurfaceFileError(f"surface file {path}: bad grid nx={nx} ny={ny} dx={dx} dy={dy}")
    if len(data) != head + 8 * nx * ny:
        raise SurfaceFileError(f"surface file {path}: expected {nx * ny} heights, file size does not match")
    z = np.frombuffer(data, dtype="<f8", offset=head).reshape(ny, nx).copy()
    if not np.all(np.isfinite(z)):
        raise SurfaceFileError(f"surface file {path}: heights contain NaN or infinity")
    return HeightField(x0, y0, dx, dy, z)


def _label_bones(lab, y, z, h, au) -> None:
    """labels_numpy's bones written into ``lab``: the ribs under the chest (along x, beside the
    sternum) and the clavicles, each evaluated only in its depth band (h the skin height over
    the points, au their distance from the midline; m)."""
    chest = (y < -0.02) & (au > 0.02) & (au < 0.15) & (np.abs(z - (h - 0.014)) <= 0.004)
    if chest.any():
        yc, zc, hc = y[chest], z[chest], h[chest]
        rib_y = -0.02 - 0.026 * np.round((-0.02 - yc) / 0.026)
        sub = lab[chest]
        sub[((yc - rib_y) / 0.006) ** 2 + ((zc - (hc - 0.014)) / 0.004) ** 2 <= 1.0] = LABELS["bone"]
        lab[chest] = sub
    band = (au > 0.025) & (au < 0.16) & (np.abs(z - (h - 0.010)) <= 0.006)
    if band.any():
        yb, zb, hb, ab = y[band], z[band], h[band], au[band]
        clav_y = 0.004 + 0.12 * np.maximum(ab - 0.025, 0.0)
        sub = lab[band]
        sub[((yb - clav_y) / 0.007) ** 2 + ((zb - (hb - 0.010)) / 0.006) ** 2 <= 1.0] = LABELS["bone"]
        lab[band] = sub
