"""Compiled per-point loops of AnthropomorphicPhantom.labels (numba), bit for bit the numpy
evaluation's labels.

Why the odd split: numpy's float64 exp, pow and cos (SIMD, AVX-512 here) round differently from
the C library's that numba calls (1 ulp on ~2-5 % of arguments, measured), and a label depends on
comparisons of the height. So the arithmetic (IEEE +, -, *, /, min/max: the same in both) is
compiled, in the same order as phantom.py's numpy expressions, while every transcendental is
still numpy's, called once over all the arguments of a batch: the heights are numpy's exactly.
numpy's labels cost ~60 array operations per call (~0.5 us a point at a frame's 10^4 points);
this ~0.1 us.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["CODE_ORDER", "height_exact", "labels_exact"]

CODE_ORDER = ("air", "tissue", "skin", "fat", "muscle", "thyroid", "bone")
"""The labels the kernels write besides the tubes', in the order of their ``codes`` argument (the
codes themselves are phantom.LABELS', passed in, so they live in one place)."""


@njit(cache=True, inline="always", error_model="numpy")
def _ss(t):
    """_smoothstep of one value: np.clip(t, 0, 1) then t t (3 - 2 t)."""
    t = min(max(t, 0.0), 1.0)
    return t * t * (3.0 - 2.0 * t)


@njit(cache=True, inline="always", error_model="numpy")
def _plan(x, y, midline):
    """(u, |u|, s, r) of a point: the terms both passes of the height share (u across the
    midline, s the neck weight, r the distance across the body's half width)."""
    u = x - midline
    au = abs(u)
    s = _ss((y - 0.0) / 0.05)
    half_width = 0.175 * (1 - s) + 0.075 * s
    r = min(max(au / half_width, 0.0), 1.0)
    return u, au, s, r


@njit(cache=True, error_model="numpy")
def _height_args(x, y, midline, args):
    """The transcendental functions' arguments of the height at each point: args[k] (k < 7) goes
    to exp, args[7] to pow(., 0.55), args[8] to cos (the expressions of phantom.height).
    Returns how many points have chest weight 1 - s != 0 and neck weight s != 0: a term weighted
    by an exact 0 adds only a signed zero, which leaves the final height unchanged (bed + max(z,
    0)), so its exp/cos need not be taken when no point of the batch has that weight."""
    n_chest = 0
    n_neck = 0
    for i in range(x.size):
        s = _ss((y[i] - 0.0) / 0.05)
        n_chest += s != 1.0
        n_neck += s != 0.0
    for i in range(x.size):
        yy = y[i]
        u, au, s, r = _plan(x[i], yy, midline)
        args[7, i] = 1.0 - r * r
        v = u / 0.014
        args[0, i] = -v * v
        v = (au - 0.075) / 0.04
        args[1, i] = -v * v
        v = (yy + 0.11) / 0.07
        args[2, i] = -v * v
        args[8, i] = 2 * np.pi * (yy + 0.02) / 0.026
        clav_y = 0.004 + 0.12 * max(au - 0.025, 0.0)
        v = (yy - clav_y) / 0.007
        args[3, i] = -v * v
        v = u / 0.011
        args[4, i] = -v * v
        v = (yy - 0.115) / 0.018
        args[5, i] = -v * v
        scm_x = 0.012 + 0.22 * max(0.17 - yy, 0.0)
        v = (au - scm_x) / 0.008
        args[6, i] = -v * v
    return n_chest, n_neck


@njit(cache=True, error_model="numpy")
def _height_combine(x, y, midline, bed_z, y_lo, y_hi, f, out):
    """phantom.height from the transcendentals f (exp of args[:7], pow, cos), term by term in
    numpy's order (each ``z +=`` a separate rounding)."""
    for i in range(x.size):
        yy = y[i]
        u, au, s, r = _plan(x[i], yy, midline)
        top = 0.115 * (1 - s) + 0.088 * s + 0.008 * (1 - s) * _ss(-yy / 0.2)
        z = top * f[7, i]
        chest = 1.0 - s
        if chest != 0.0:  # (else f[0..2], f[8] may not have been taken)
            z += chest * (-0.0035 * f[0, i])
            z += chest * 0.006 * f[1, i] * f[2, i]
            z += chest * 0.0012 * f[8, i] * _ss((au - 0.02) / 0.03) * _ss(-yy / 0.04)
        z += 0.0055 * f[3, i] * _ss((au - 0.02) / 0.015) * _ss((0.17 - au) / 0.03)
        if s != 0.0:  # (else f[4..6])
            z += s * 0.007 * f[4, i] * f[5, i]
            z += s * 0.0035 * f[6, i] * _ss((0.2 - yy) / 0.03)
        inside = (r < 1.0) and (yy >= y_lo) and (yy <= y_hi)
        out[i] = bed_z + max(z, 0.0) if inside else bed_z


def height_exact(x: np.ndarray, y: np.ndarray, midline: float, bed_z: float, y_range) -> np.ndarray:
    """AnthropomorphicPhantom.height of 1-D float64 arrays x, y, bit for bit (module doc)."""
    n = x.size
    buf = np.empty((9, n))
    n_chest, n_neck = _height_args(x, y, midline, buf)
    if n_chest:
        np.exp(buf[0:3], out=buf[0:3])
        np.cos(buf[8], out=buf[8])
    np.exp(buf[3], out=buf[3])
    if n_neck:
        np.exp(buf[4:7], out=buf[4:7])
    np.power(buf[7], 0.55, out=buf[7])
    out = np.empty(n)
    _height_combine(x, y, midline, bed_z, float(y_range[0]), float(y_range[1]), buf, out)
    return out


@njit(cache=True, error_model="numpy")
def _round_half_even(v):
    """np.round of one float (half to even)."""
    f = math.floor(v)
    d = v - f
    if d > 0.5 or (d == 0.5 and f % 2.0 != 0.0):
        return f + 1.0
    return f


@njit(cache=True, error_model="numpy")
def _layers(x, y, z, h, midline, bed_z, skin_m, fat_m, muscle_m, tubes, codes, lab, near, cx):
    """Labels up to the tubes (air/tissue, muscle, fat, skin, thyroid; their codes ``codes``, in
    the order of CODE_ORDER) and, per tube t, which points are within its reach (near[t]) with the
    centre's x (cx[t]) for the height lookup."""
    for i in range(x.size):
        xi, yi, zi, hi = x[i], y[i], z[i], h[i]
        inside = zi <= hi
        body = inside and (hi > bed_z)
        d = hi - zi
        lab[i] = codes[1] if inside else codes[0]
        u = xi - midline
        au = abs(u)
        if body:
            scm = (yi > 0.03) and (au > 0.010) and (au < 0.048)
            pec = (yi < -0.01) and (au > 0.022) and (au < 0.16)
            if (scm or pec) and d > fat_m and d <= muscle_m:
                lab[i] = codes[4]
            if d > skin_m and d <= fat_m:
                lab[i] = codes[3]
            if d <= skin_m:
                lab[i] = codes[2]
            if au <= 0.011 and abs(yi - 0.105) <= 0.022 and abs(d - 0.014) <= 0.0055:
                q = (yi - 0.105) / 0.022
                w = (d - 0.0140) / 0.0055
                rest = q * q + w * w
                a = (u + 0.0055) / 0.0055
                b = (u - 0.0055) / 0.0055
                if a * a + rest <= 1.0 or b * b + rest <= 1.0:
                    lab[i] = codes[5]
        for t in range(tubes.shape[0]):
            xc0 = tubes[t, 0] + tubes[t, 1] * yi
            near[t, i] = (
                inside
                and yi >= tubes[t, 7]
                and yi <= tubes[t, 8]
                and abs(xi - xc0) <= max(tubes[t, 3], tubes[t, 4]) + tubes[t, 5]
            )
            cx[t, i] = xc0


@njit(cache=True, error_model="numpy")
def _tubes_bones(x, y, z, h, midline, tubes, codes, near, hc, lab):
    """The tubes' walls and lumens (hc[t]: the skin height over tube t's centre at the point's
    y), then the ribs and the clavicles (codes[6]), in phantom.labels' order."""
    for i in range(x.size):
        xi, yi, zi, hi = x[i], y[i], z[i], h[i]
        for t in range(tubes.shape[0]):
            if not near[t, i]:
                continue
            xc = tubes[t, 0] + tubes[t, 1] * yi
            zc = hc[t, i] - tubes[t, 2]
            a, b, wall = tubes[t, 3], tubes[t, 4], tubes[t, 5]
            # in the lumen's own axes (cos, sin of its angle: 1, 0 for an upright lumen)
            ca, sa = tubes[t, 10], tubes[t, 11]
            du = ca * (xi - xc) + sa * (zi - zc)
            dv = ca * (zi - zc) - sa * (xi - xc)
            p = du / (a + wall)
            q = dv / (b + wall)
            if p * p + q * q <= 1.0:
                lab[i] = np.uint8(tubes[t, 6])
            p = du / a
            q = dv / b
            if p * p + q * q <= 1.0:
                lab[i] = np.uint8(tubes[t, 9])
        au = abs(xi - midline)
        if yi < -0.02 and au > 0.02 and au < 0.15 and abs(zi - (hi - 0.014)) <= 0.004:
            rib_y = -0.02 - 0.026 * _round_half_even((-0.02 - yi) / 0.026)
            p = (yi - rib_y) / 0.006
            q = (zi - (hi - 0.014)) / 0.004
            if p * p + q * q <= 1.0:
                lab[i] = codes[6]
        if au > 0.025 and au < 0.16 and abs(zi - (hi - 0.010)) <= 0.006:
            clav_y = 0.004 + 0.12 * max(au - 0.025, 0.0)
            p = (yi - clav_y) / 0.007
            q = (zi - (hi - 0.010)) / 0.006
            if p * p + q * q <= 1.0:
                lab[i] = codes[6]


def labels_exact(x, y, z, midline, bed_z, y_range, skin_m, fat_m, muscle_m, tubes, codes) -> np.ndarray:
    """AnthropomorphicPhantom.labels of 1-D float64 x, y, z (z with the body offset taken off),
    bit for bit. ``tubes`` (n, 12): x_at_y0, x_slope, depth, a, b, wall, wall_label, y_min,
    y_max, lumen_label, cos and sin of the lumen's angle; ``codes``: phantom.LABELS of the names in CODE_ORDER (int64)."""
    n = x.size
    h = height_exact(x, y, midline, bed_z, y_range)
    lab = np.empty(n, dtype=np.uint8)
    nt = tubes.shape[0]
    near = np.empty((nt, n), dtype=np.bool_)
    cx = np.empty((nt, n))
    _layers(x, y, z, h, midline, bed_z, skin_m, fat_m, muscle_m, tubes, codes, lab, near, cx)
    hc = np.zeros((nt, n))
    for t in range(nt):
        idx = np.flatnonzero(near[t])
        if idx.size:
            hc[t, idx] = height_exact(cx[t, idx], y[idx], midline, bed_z, y_range)
    _tubes_bones(x, y, z, h, midline, tubes, codes, near, hc, lab)
    return lab
