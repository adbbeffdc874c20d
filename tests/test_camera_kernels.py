"""The camera's C ray caster (robust_core/scene/camera_kernels.c, the one camera kernel since
issue 26: faster than its numba port, benchmarks/bench_camera_kernels.py) against an independent
truth: a brute-force ray cast in numpy of a few hundred pixels on the EXACT surface h(x, y)
(every ray sampled 0.25 mm apart in depth, the first sign change refined by bisection), with no
depth buffer, no 1 mm grid, no bilinear patches and no secant step. Straight down over the default
phantom, tilted 20 deg, over the gelatin block (flat top, sharp edges). The noise and dropout
draws are numpy's, outside the kernels (tests/test_camera.py checks their statistics)."""

import numpy as np
import pytest

from robust_core.geometry.frames import inv_T, make_T
from robust_core.params import ToolParams
from robust_core.scene import camera
from robust_core.scene.phantom import GelatinPhantom, default_phantom

TOOL = ToolParams()
_DOWN = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
_TILT = make_T(np.array([[1, 0, 0], [0, np.cos(0.35), -np.sin(0.35)], [0, np.sin(0.35), np.cos(0.35)]]))
CASES = {
    "down": (default_phantom, lambda: camera.default_capture_pose()),
    "tilted": (default_phantom, lambda: make_T(_DOWN, (0.45, 0.05, 0.5)) @ inv_T(TOOL.T_F_C) @ _TILT),
    "gelatin": (
        GelatinPhantom,
        lambda: make_T(_DOWN, (*GelatinPhantom().centre_xy_m, GelatinPhantom().top_z_m + 0.3)) @ inv_T(TOOL.T_F_C),
    ),
}
N_PIXELS = 300
T_STEP_M = 1e-3
"""Depth sampling of the brute-force cast (m): the surfaces are smooth on this scale (their
finest feature, the 1 mm grid the camera samples them on, is no finer)."""
DEPTH_TOL_M = 5e-5
"""What the camera's depth may differ from the exact crossing (m): 2.5 times its
``refine_above_m`` (2e-5 m), the bilinear interpolation error above which it refines a hit."""


def brute_force_depth(cam, surface, T_B_C, rows, cols):
    """Depth z_C (m) of the first crossing of each pixel's ray with the exact surface, NaN if the
    ray meets none within the camera's range; and the cosine of the incidence angle there."""
    d_C = np.column_stack([(cols - cam.cx_px) / cam.fx_px, (rows - cam.cy_px) / cam.fy_px, np.ones(rows.size)])
    d = d_C @ T_B_C[:3, :3].T  # scaled so that the ray parameter is the depth z_C
    o = T_B_C[:3, 3]
    f = lambda t: o[2] + t * d[:, 2] - surface.height(o[0] + t * d[:, 0], o[1] + t * d[:, 1])
    ts = np.arange(0.5 * cam.min_range_m, cam.max_range_m + 0.1, T_STEP_M)
    above = np.array([f(np.full(rows.size, t)) > 0 for t in ts])  # (n_t, n_px)
    first = np.argmax(above[:-1] & ~above[1:], axis=0)
    hit = (above[:-1] & ~above[1:]).any(axis=0)
    lo, hi = ts[first], ts[first + 1]
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        up = f(mid) > 0
        lo, hi = np.where(up, mid, lo), np.where(up, hi, mid)
    t = np.where(hit, 0.5 * (lo + hi), np.nan)
    p = o + t[:, None] * d
    return t, np.minimum(_cos_incidence(surface, p, d, 1e-6), _cos_incidence(surface, p, d, 2e-3))


def _cos_incidence(surface, p, d, e):
    """cos of the angle between the rays d and the surface normal at p, the gradient by central
    differences ``e`` apart: 1 um (the exact normal) and 2 mm (what the camera sees: its normals
    are the 1 mm grid's central differences, over two cells); the smaller of the two keeps a
    crease or an edge, where they disagree, out of the comparison."""
    gx = (surface.height(p[:, 0] + e, p[:, 1]) - surface.height(p[:, 0] - e, p[:, 1])) / (2 * e)
    gy = (surface.height(p[:, 0], p[:, 1] + e) - surface.height(p[:, 0], p[:, 1] - e)) / (2 * e)
    n = np.column_stack([-gx, -gy, np.ones(len(p))])
    return np.abs(np.sum(n * d, axis=1)) / np.linalg.norm(n, axis=1) / np.linalg.norm(d, axis=1)


@pytest.mark.parametrize("case", list(CASES))
def test_c_ray_caster_matches_a_brute_force_ray_cast(case):
    cam = camera.DepthCamera(dropout_fraction=0.0)
    make_surface, pose = CASES[case]
    surface, T_B_F = make_surface(), pose()
    cap = cam.capture(surface, T_B_F, noise=False)
    T_B_C = T_B_F @ TOOL.T_F_C
    rng = np.random.default_rng(7)
    rows, cols = rng.integers(0, cam.height_px, N_PIXELS), rng.integers(0, cam.width_px, N_PIXELS)
    t, cos_inc = brute_force_depth(cam, surface, T_B_C, rows, cols)
    got = cap.depth_m[rows, cols]
    in_range = np.isfinite(t) & (t >= cam.min_range_m) & (t <= cam.max_range_m)
    clear = in_range & (cos_inc > np.cos(np.radians(cam.max_incidence_deg - 3)))  # not at the grazing cut
    assert clear.sum() > N_PIXELS // 3  # a real frame: most sampled pixels see the surface
    assert np.all(np.isfinite(got[clear])), "the camera misses pixels the brute-force cast hits"
    err = np.abs(got[clear] - t[clear])
    assert err.max() < DEPTH_TOL_M, err.max()  # measured: 1.5e-5 (down), 1.8e-5 (tilted), 6e-17 m (flat top)
    # the cloud: each kept pixel's point in B and in C is its ray at the depth of the image (eq. 1)
    where = np.full((cam.height_px, cam.width_px), -1)
    where[cap.pixels[:, 0], cap.pixels[:, 1]] = np.arange(len(cap.pixels))
    k = where[rows[clear], cols[clear]]
    d_C = (
        np.column_stack([(cols[clear] - cam.cx_px) / cam.fx_px, (rows[clear] - cam.cy_px) / cam.fy_px, np.ones(k.size)])
        * got[clear][:, None]
    )
    np.testing.assert_allclose(cap.points_C[k], d_C, rtol=0, atol=1e-12)
    np.testing.assert_allclose(cap.points_B[k], d_C @ T_B_C[:3, :3].T + T_B_C[:3, 3], rtol=0, atol=1e-12)
    # no depth where the brute-force ray meets no surface in range
    assert np.all(np.isnan(got[~in_range & ~np.isfinite(t)]))
