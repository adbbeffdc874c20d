"""The depth camera's ray-caster kernels in C (``camera_kernels.c``, compiled on first use by
robust_core.native), wrapped for numpy arrays. See robust_core/scene/camera.py for the model.

The one camera kernel (issue 26): the numba port it was checked against bit for bit was slower
(``python benchmarks/bench_camera_kernels.py`` at the commit before its removal: 33.7 ms a
capture in C against 42.6 ms in numba, plus 3.6 s of JIT compiling) and left the tree;
tests/test_camera_kernels.py checks these kernels against a brute-force ray cast in numpy.
"""

from __future__ import annotations

import functools
from ctypes import c_double, c_long, c_void_p
from pathlib import Path

import numpy as np

from ..native import load_library

__all__ = ["SOURCE", "kernels"]

SOURCE = Path(__file__).resolve().with_name("camera_kernels.c")

_D, _L, _P = c_double, c_long, c_void_p


def _ptr(a: np.ndarray) -> int:
    return a.ctypes.data


def _f64(a) -> np.ndarray:
    return np.ascontiguousarray(a, dtype=np.float64)


_SIGNATURES = {
    "camera_pixel_rays": ([_P, _D, _D, _D, _D, _L, _L, _P], None),
    "camera_zbuffer": (
        [_P, _L, _L, _D, _D, _D, _D, _P, _D, _P, _P, _D, _D, _D, _D, _P, _L, _L, _D, _D, _P, _P, _P, _P, _P],
        None,
    ),
    "camera_incidence": ([_L, _L, _D, _D, _D, _D, _P, _P, _P, _P, _P, _L, _P], None),
    "camera_select": ([_P, _P, _P, _L, _D, _D, _D, _D, _P, _P, _P, _P], c_long),
    "camera_emit": ([_P, _P, _P, _L, _P, _P, _D, _D, _D, _D, _L, _P, _P, _P, _P, _P, _P], None),
}
"""The C functions of camera_kernels.c: (argument types, return type)."""


@functools.cache
def kernels():
    """(pixel_rays, zbuffer, incidence, select, emit), or None without a C compiler."""
    lib = load_library(SOURCE)
    if lib is None:
        return None
    fns = {}
    for name, (argtypes, restype) in _SIGNATURES.items():
        fns[name] = getattr(lib, name)
        fns[name].argtypes, fns[name].restype = argtypes, restype
    return (
        functools.partial(_pixel_rays, fns["camera_pixel_rays"]),
        functools.partial(_zbuffer, fns["camera_zbuffer"]),
        functools.partial(_incidence, fns["camera_incidence"]),
        functools.partial(_select, fns["camera_select"]),
        functools.partial(_emit, fns["camera_emit"]),
    )


def _pixel_rays(c_rays, R, fx, fy, cx, cy, W, H):
    """(H W, 5) ray direction d in B of every pixel, scaled to unit depth z_C, and 1/d_x, 1/d_y."""
    R = _f64(R)
    d = np.empty((H * W, 5))
    c_rays(_ptr(R), fx, fy, cx, cy, W, H, _ptr(d))
    return d


def _zbuffer(c_zbuf, z, x0, y0, dx, dy, cell_err, err_max, R, o, fx, fy, cx, cy, d, W, H, t_min, z_near):
    """First hit t of every pixel's ray with the bilinear height field z (inf: none) and
    whether the hit cell's cell_err exceeds err_max (see camera_kernels.c)."""
    z, cell_err, R, o, d = _f64(z), _f64(cell_err), _f64(R), _f64(o), _f64(d)
    ny, nx = z.shape
    u, v, zc = np.empty((ny, nx)), np.empty((ny, nx)), np.empty((ny, nx))
    t = np.empty(H * W)
    coarse = np.empty(H * W, dtype=np.bool_)
    c_zbuf(
        _ptr(z),
        ny,
        nx,
        x0,
        y0,
        dx,
        dy,
        _ptr(cell_err),
        err_max,
        _ptr(R),
        _ptr(o),
        fx,
        fy,
        cx,
        cy,
        _ptr(d),
        W,
        H,
        t_min,
        z_near,
        _ptr(u),
        _ptr(v),
        _ptr(zc),
        _ptr(t),
        _ptr(coarse),
    )
    return t, coarse


def _incidence(c_inc, z, x0, y0, dx, dy, gx, gy, o, d, t):
    """cos of the angle between each hit pixel's ray and the surface normal (NaN: no hit)."""
    gx, gy, o, d, t = _f64(gx), _f64(gy), _f64(o), _f64(d), _f64(t)
    ny, nx = np.shape(z)
    out = np.empty(t.size)
    c_inc(ny, nx, x0, y0, dx, dy, _ptr(gx), _ptr(gy), _ptr(o), _ptr(d), _ptr(t), t.size, _ptr(out))
    return out


def _select(c_sel, t, cos_inc, u, t_lo, t_hi, cos_max, p_drop):
    """The pixels kept (flat indices), their depth and incidence, and the missing-pixel counts
    (no hit, out of range, grazing, dropout), in pixel order."""
    t, cos_inc, u = _f64(t), _f64(cos_inc), _f64(u)
    keep = np.empty(t.size, dtype=np.int64)
    t_out, cos_out = np.empty(t.size), np.empty(t.size)
    counts = np.empty(4, dtype=np.int64)
    n = c_sel(
        _ptr(t),
        _ptr(cos_inc),
        _ptr(u),
        t.size,
        t_lo,
        t_hi,
        cos_max,
        p_drop,
        _ptr(keep),
        _ptr(t_out),
        _ptr(cos_out),
        _ptr(counts),
    )
    return keep[:n], t_out[:n], cos_out[:n], tuple(int(c) for c in counts)  # views: no 3 x 2.4 MB copies


def _emit(c_emit, idx, t, cos_inc, R, o, fx, fy, cx, cy, W, H, skin):
    """Depth image, points in C and B, pixels and colours of the kept pixels (see camera_kernels.c)."""
    idx = np.ascontiguousarray(idx, dtype=np.int64)
    t, cos_inc, R, o, skin = _f64(t), _f64(cos_inc), _f64(R), _f64(o), _f64(skin)
    n = idx.size
    depth = np.full(H * W, np.nan)
    p_C, p_B = np.empty((n, 3)), np.empty((n, 3))
    pixels = np.empty((n, 2), dtype=np.int64)
    colors = np.empty((n, 3), dtype=np.uint8)
    c_emit(
        _ptr(idx),
        _ptr(t),
        _ptr(cos_inc),
        n,
        _ptr(R),
        _ptr(o),
        fx,
        fy,
        cx,
        cy,
        W,
        _ptr(skin),
        _ptr(depth),
        _ptr(p_C),
        _ptr(p_B),
        _ptr(pixels),
        _ptr(colors),
    )
    return depth.reshape(H, W), p_C, p_B, pixels, colors
