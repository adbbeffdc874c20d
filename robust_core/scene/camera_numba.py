"""The depth camera's ray-caster kernels compiled by numba: the implementation before the C port
(``camera_kernels.c``, which computes the same operations in the same order), kept verbatim as
the fallback without a C compiler and as the reference tests/test_camera_kernels.py compares
the C kernels against. See robust_core/scene/camera.py for the model.
"""

from __future__ import annotations

import functools

import numpy as np

__all__ = ["kernels"]


@functools.cache
def kernels():
    """(pixel_rays, zbuffer, incidence, select, emit), compiled by numba on first use (and cached
    on disk beside this module, so a later process loads them in well under a second)."""
    import numba

    # error_model="numpy": IEEE division (inf, nan) without Python's zero-division checks
    jit = numba.njit(cache=True, nogil=True, error_model="numpy")

    @jit
    def pixel_rays(R, fx, fy, cx, cy, W, H):
        """(H W, 5) ray direction d in B of every pixel, scaled to unit depth z_C, and 1/d_x, 1/d_y."""
        d = np.empty((H * W, 5))
        for r in range(H):
            yr = (r - cy) / fy
            for c in range(W):
                xr = (c - cx) / fx
                k = r * W + c
                for a in range(3):
                    d[k, a] = R[a, 0] * xr + R[a, 1] * yr + R[a, 2]
                d[k, 3], d[k, 4] = 1.0 / d[k, 0], 1.0 / d[k, 1]
        return d

    @jit
    def zbuffer(z, x0, y0, dx, dy, cell_err, err_max, R, o, fx, fy, cx, cy, d, W, H, t_min, z_near):
        """First hit t (= depth z_C) of every pixel's ray o + t d with the bilinear height field z
        (inf: none), by rasterising its cells into a depth buffer: each cell is tested against the
        pixels in the bounding box of its corners' projections, in closed form (along a ray the
        bilinear height is a quadratic in t). Also, per pixel, whether the hit cell's
        cell_err exceeds err_max."""
        ny, nx = z.shape
        u = np.empty((ny, nx))
        v = np.empty((ny, nx))
        zc = np.empty((ny, nx))
        for j in range(ny):
            for i in range(nx):
                px, py, pz = x0 + i * dx - o[0], y0 + j * dy - o[1], z[j, i] - o[2]
                zz = R[0, 2] * px + R[1, 2] * py + R[2, 2] * pz
                zc[j, i] = zz
                if zz > 0.0:
                    u[j, i] = fx * (R[0, 0] * px + R[1, 0] * py + R[2, 0] * pz) / zz + cx
                    v[j, i] = fy * (R[0, 1] * px + R[1, 1] * py + R[2, 1] * pz) / zz + cy
        t = np.full(H * W, np.inf)
        coarse = np.zeros(H * W, dtype=np.bool_)
        for j in range(ny - 1):
            for i in range(nx - 1):
                if min(zc[j, i], zc[j, i + 1], zc[j + 1, i], zc[j + 1, i + 1]) < z_near:
                    continue  # at or behind the optical centre: no pixel's ray meets it in range
                # a bilinear patch lies in the convex hull of its corners: the bounding box of
                # their projections holds every pixel whose ray can hit it
                u0, u1, u2, u3 = u[j, i], u[j, i + 1], u[j + 1, i], u[j + 1, i + 1]
                v0, v1, v2, v3 = v[j, i], v[j, i + 1], v[j + 1, i], v[j + 1, i + 1]
                c0 = max(0, int(np.ceil(min(u0, u1, u2, u3) - 1e-6)))
                c1 = min(W - 1, int(np.floor(max(u0, u1, u2, u3) + 1e-6)))
                r0 = max(0, int(np.ceil(min(v0, v1, v2, v3) - 1e-6)))
                r1 = min(H - 1, int(np.floor(max(v0, v1, v2, v3) + 1e-6)))
                if c0 > c1 or r0 > r1:
                    continue
                # over the cell h = z00 + a s + b w + c s w (s, w in [0, 1]); along the ray
                # s = s0 + t ds, w = w0 + t dw, so f = ray height - h = A t^2 + B t + C
                X0, Y0 = x0 + i * dx - o[0], y0 + j * dy - o[1]
                z00 = z[j, i]
                a = z[j, i + 1] - z00
                b = z[j + 1, i] - z00
                c = z00 - z[j, i + 1] - z[j + 1, i] + z[j + 1, i + 1]
                e_cell = cell_err[j, i] > err_max
                s0, w0 = -X0 / dx, -Y0 / dy
                C = o[2] - z00 - a * s0 - b * w0 - c * s0 * w0
                a_, b_ = (a + c * w0) / dx, (b + c * s0) / dy
                c_ = -c / (dx * dy)
                for r in range(r0, r1 + 1):
                    for k in range(r * W + c0, r * W + c1 + 1):
                        rx, ry, rz = d[k, 0], d[k, 1], d[k, 2]
                        # the ray's t-interval over the cell, cut at the best hit so far
                        te, tx = t_min, t[k]
                        if rx != 0.0:
                            ta, tb = X0 * d[k, 3], (X0 + dx) * d[k, 3]
                            te, tx = max(te, min(ta, tb)), min(tx, max(ta, tb))
                        elif X0 > 0.0 or X0 + dx < 0.0:
                            continue
                        if ry != 0.0:
                            ta, tb = Y0 * d[k, 4], (Y0 + dy) * d[k, 4]
                            te, tx = max(te, min(ta, tb)), min(tx, max(ta, tb))
                        elif Y0 > 0.0 or Y0 + dy < 0.0:
                            continue
                        if te > tx:
                            continue
                        A = c_ * rx * ry
                        B = rz - a_ * rx - b_ * ry
                        fe = (A * te + B) * te + C
                        if fe <= 0.0:
                            # below the surface on entering: the crossing is here, or in a cell
                            # nearer the camera, which then holds the smaller t
                            t[k], coarse[k] = te, e_cell
                            continue
                        # the first root tau in (0, L] of A tau^2 + Bp tau + fe (fe > 0): there is
                        # one if f <= 0 at the exit, or if f dips below zero inside the interval
                        Bp = 2.0 * A * te + B
                        L = tx - te
                        if (A * L + Bp) * L + fe > 0.0:
                            if A <= 0.0 or Bp >= 0.0 or -Bp > 2.0 * A * L or Bp * Bp < 4.0 * A * fe:
                                continue
                        if A == 0.0:
                            t[k], coarse[k] = te - fe / Bp, e_cell
                            continue
                        disc = max(Bp * Bp - 4.0 * A * fe, 0.0)
                        q = -0.5 * (Bp + np.copysign(np.sqrt(disc), Bp))
                        # the two roots are q / A and fe / q; fe / q is the smaller positive one
                        # when Bp < 0 (q > 0), which a root in (0, L] with fe > 0 needs unless A < 0
                        tau = fe / q
                        if A < 0.0 and not 0.0 < tau <= L:
                            tau = q / A
                        t[k], coarse[k] = te + min(max(tau, 0.0), L), e_cell
        return t, coarse

    @jit
    def incidence(z, x0, y0, dx, dy, gx, gy, o, d, t):
        """cos of the angle between each hit pixel's ray and the surface normal (NaN: no hit),
        the normal from the gradient (gx, gy) at the nodes interpolated bilinearly at the hit."""
        ny, nx = z.shape
        out = np.full(t.size, np.nan)
        for k in range(t.size):
            if not np.isfinite(t[k]):
                continue
            rx, ry, rz = d[k, 0], d[k, 1], d[k, 2]
            fxg = min(max((o[0] + t[k] * rx - x0) / dx, 0.0), nx - 1.000001)
            fyg = min(max((o[1] + t[k] * ry - y0) / dy, 0.0), ny - 1.000001)
            i, j = int(np.floor(fxg)), int(np.floor(fyg))
            tx, ty = fxg - i, fyg - j
            w00, w10, w01, w11 = (1 - tx) * (1 - ty), tx * (1 - ty), (1 - tx) * ty, tx * ty
            hx = w00 * gx[j, i] + w10 * gx[j, i + 1] + w01 * gx[j + 1, i] + w11 * gx[j + 1, i + 1]
            hy = w00 * gy[j, i] + w10 * gy[j, i + 1] + w01 * gy[j + 1, i] + w11 * gy[j + 1, i + 1]
            nrm = np.sqrt(hx * hx + hy * hy + 1.0) * np.sqrt(rx * rx + ry * ry + rz * rz)
            out[k] = (hx * rx + hy * ry - rz) / nrm
        return out

    @jit
    def select(t, cos_inc, u, t_lo, t_hi, cos_max, p_drop):
        """The pixels kept (flat indices), their depth and incidence, and the missing-pixel counts
        (no hit, out of range, grazing, dropout), in pixel order; u is one uniform draw per pixel."""
        keep = np.empty(t.size, dtype=np.int64)
        n = m = n_range = n_grazing = n_drop = 0
        for k in range(t.size):
            if not np.isfinite(t[k]):
                continue
            if t[k] < t_lo or t[k] > t_hi:
                n_range += 1
            elif cos_inc[k] < cos_max:
                n_grazing += 1
            elif u[k] < p_drop:
                n_drop += 1
            else:
                keep[n] = k
                n += 1
            m += 1
        keep = keep[:n]
        return keep, t[keep], cos_inc[keep], (t.size - m, n_range, n_grazing, n_drop)

    @jit
    def emit(idx, t, cos_inc, R, o, fx, fy, cx, cy, W, H, skin):
        """The frame's arrays from the kept pixels idx at depths t: depth image, points in C and,
        by eq. (1) p_B = R_B_C p_C + o_B (T_B_C = T_B_F T_F_C), in B; the pixels; and the colour,
        the skin tone shaded by incidence, 0.35 + 0.65 max(cos, 0)."""
        n = idx.size
        depth = np.full(H * W, np.nan)
        p_C, p_B = np.empty((n, 3)), np.empty((n, 3))
        pixels = np.empty((n, 2), dtype=np.int64)
        colors = np.empty((n, 3), dtype=np.uint8)
        for m in range(n):
            k = idx[m]
            r, c = k // W, k % W
            depth[k] = t[m]
            x, y, z = (c - cx) / fx * t[m], (r - cy) / fy * t[m], t[m]
            p_C[m, 0], p_C[m, 1], p_C[m, 2] = x, y, z
            for a in range(3):
                p_B[m, a] = R[a, 0] * x + R[a, 1] * y + R[a, 2] * z + o[a]
            pixels[m, 0], pixels[m, 1] = r, c
            shade = 0.35 + 0.65 * min(max(cos_inc[m], 0.0), 1.0)
            for a in range(3):
                colors[m, a] = np.uint8(min(max(skin[a] * shade, 0.0), 255.0))
        return depth.reshape(H, W), p_C, p_B, pixels, colors

    return pixel_rays, zbuffer, incidence, select, emit
