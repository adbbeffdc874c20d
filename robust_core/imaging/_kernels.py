"""Compiled inner loops of the imaging models (numba): the body-fixed scatterer field's splatting
and the volume's nearest-neighbour insertion. Plain loops over arrays; the physics and the
parameters are in ultrasound.py and reconstruction.py, which call these.
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = [
    "accumulate_down",
    "hash_u64",
    "insert_frame",
    "lateral_filter",
    "mean_and_grey",
    "pixel_points_rc",
    "splat_scatterers",
]

_M1 = np.uint64(0x9E3779B97F4A7C15)
_M2 = np.uint64(0xC2B2AE3D27D4EB4F)
_M3 = np.uint64(0x165667B19E3779F9)
_F1 = np.uint64(0xBF58476D1CE4E5B9)
_F2 = np.uint64(0x94D049BB133111EB)
_INV32 = 2.0**-32
_MASK16 = np.uint64((1 << 16) - 1)
_INV16 = 2.0**-16
_INV24 = 2.0**-24
# the carrier phase exp(-i 2 k z) from a table (4096 steps per turn, linear between them: error
# < 1.2e-6 of the amplitude, below float32's resolution of the accumulated field): np.cos and
# np.sin were ~40 % of the splat's time
_NPH = 4096
_PH_SCALE = _NPH / (2.0 * np.pi)
_COS = np.cos(np.arange(_NPH + 1) * 2.0 * np.pi / _NPH)
_SIN = np.sin(np.arange(_NPH + 1) * 2.0 * np.pi / _NPH)


@njit(cache=True, inline="always")
def hash_u64(i, j, k, seed):
    """splitmix64 finaliser of a lattice point (i, j, k) and a seed: 64 well-mixed bits."""
    x = np.uint64(i) * _M1 + np.uint64(j) * _M2 + np.uint64(k) * _M3 + np.uint64(seed)
    x ^= x >> np.uint64(30)
    x *= _F1
    x ^= x >> np.uint64(27)
    x *= _F2
    x ^= x >> np.uint64(31)
    return x


# long: one numba kernel whose nested loops (cell columns, then the cells of a column) must stay
# one function for the JIT: the per-column set-up feeds the per-cell loop's registers, and with
# fastmath a split into called functions would let the compiler reorder the sums differently
# (the frames are compared bit for bit with the stored references).
@njit(cache=True, fastmath=True)
def splat_scatterers(
    o,
    ex,
    ey,
    ez,
    push_px,
    cell_m,
    cell_a_m,
    half_slab_m,
    slab_row,
    slab_env,
    keep_row,
    seed,
    axis,
    lo,
    hi,
    n_rows,
    n_cols,
    pix_w,
    pix_h,
    width_m,
    gain,
    elev_sigma_m,
    elev_norm,
    pad,
    two_k,
    elev_table,
    amp,
    ax_pad,
    out,
):
    """Add every body-fixed scatterer of the elevation slab |y_U| <= slab_row[row] to the
    complex field (``half_slab_m``: the largest of slab_row; ``slab_env[r]``: the largest
    slab_row over the rows a column of cells crossing the plane at row r reaches).

    Thinned by depth: a column of cells crossing the image plane at row r keeps each cell with
    probability p = ``keep_row[r]`` (a uniform of the cell's hash below p; its amplitude times
    1/sqrt(p): the same mean energy), so that where the elevation beam is wide the scatterers
    summed per pixel stay few. The kept cells depend on the body and the column's crossing
    depth only: an elevation or lateral shift of the probe keeps them (the speckle decorrelates
    as the beam says), an axial one changes p smoothly (a 1 mm shift at 35 mm changes p by
    ~5 %).

    One scatterer per body-fixed cell (pitch ``cell_m`` along the two B axes u, v nearest the
    image plane, ``cell_a_m`` along the third, a) at its own hashed position in the
    cell, stratified: along each (u, v) column of cells the scatterers take the four (u, v)
    quarters of their cells in turn (from a hashed start), so that the ~4 cells of a column in
    the slab, projected onto the image plane, cover their cell's footprint evenly. The expected
    field correlation is that of uniform random positions (any position law with a uniform
    marginal gives rho int h h'), only the pixel-to-pixel fluctuation of the summed PSF energy,
    a finite-density artefact, is smaller: envelope SNR at 13 MHz 1.81 -> 1.86 (measured), for
    no time; with a circular complex Gaussian amplitude (row h >> 52 of the table ``amp``,
    (4096, 2) float32: re, im of 4096 seeded samples; position and row from one 64-bit hash).
    Cells are
    enumerated along the B axis ``axis`` most normal to the image plane, over the (u, v) cell
    box ``lo``..``hi`` of the other two axes. A scatterer at depth z (plus the column's push) and
    lateral x lands at row rf = z/h, column cf = (x + v/2)/w; it is weighted by its pixel's
    ``gain`` (echogenicity x loss x TGC), the elevation profile exp(-y^2/2 sigma_e^2) / norm of its
    row, the carrier phase exp(-i 2 k z), and spread laterally by the row's sub-pixel kernel
    bilinearly onto the laterally 2x oversampled grid ``out`` (column 2 cf + ``pad``; (rows,
    columns, 2) float32, re and im side by side so that a scatterer's four updates per row share
    a cache line), and axially linearly between the half-rows 2 rf + ``ax_pad`` and the next
    (the grid is axially 2x oversampled too, with ``ax_pad`` half-rows of margin above and
    below); :func:`lateral_filter` then applies the axial and the lateral PSF.
    """
    au = (axis + 1) % 3
    av = (axis + 2) % 3
    na = ey[axis]
    nu = ey[au]
    nv = ey[av]
    half_k = pad // 2
    spread = (abs(nu) + abs(nv)) * cell_m / abs(na)
    # a scatterer of a column lies within reach of the column's plane crossing
    col_reach = 2.0 * (half_slab_m / abs(na) + spread + cell_a_m)
    x_in = 0.5 * width_m + (half_k + 1) * pix_w
    z_in_lo = -np.max(push_px) * pix_h - (0.5 * ax_pad + 2.0) * pix_h
    z_in_hi = n_rows * pix_h + (0.5 * ax_pad + 1.0) * pix_h
    x_reach = x_in + col_reach
    z_lo = z_in_lo - col_reach
    z_hi = z_in_hi + col_reach
    ex_a = abs(ex[axis])
    ez_a = abs(ez[axis])
    inv_sig = 64.0 / elev_sigma_m
    inv_norm = 1.0 / elev_norm
    inv_h = 1.0 / pix_h
    for iu in range(lo[0], hi[0] + 1):
        for iv in range(lo[1], hi[1] + 1):
            cu = (iu + 0.5) * cell_m - o[au]
            cv = (iv + 0.5) * cell_m - o[av]
            # the plane ey . (q - o) = 0 crosses this (u, v) column at a = a_mid
            a_mid = o[axis] - (nu * cu + nv * cv) / na
            # the column's crossing of the plane, in the image: skip columns outside it
            ca = a_mid - o[axis]
            xm = ex[au] * cu + ex[av] * cv + ex[axis] * ca
            zm = ez[au] * cu + ez[av] * cv + ez[axis] * ca
            if abs(xm) > x_reach or zm < z_lo or zm > z_hi:
                continue
            # this column's slab (the widest its cells can need) and keep probability, by the
            # row where it crosses the plane
            rm = min(max(int(np.floor(zm * inv_h + 0.5)), 0), n_rows - 1)
            col_slab = slab_env[rm]
            p_keep = keep_row[rm]
            amp_keep = 1.0 / np.sqrt(p_keep)
            # cells overlapping the slab's a-range over this column's (u, v) extent
            reach = col_slab / abs(na) + 0.5 * spread
            # the column's own reach in the image (its cells lie within reach along a, within
            # a cell's (u, v) extent across): skip it if that misses the image
            off = reach + cell_a_m
            if (
                abs(xm) > x_in + ex_a * off + 2.0 * cell_m
                or zm < z_in_lo - ez_a * off - 2.0 * cell_m
                or zm > z_in_hi + ez_a * off + 2.0 * cell_m
            ):
                continue
            ia0 = int(np.floor((a_mid - reach) / cell_a_m))
            ia1 = int(np.floor((a_mid + reach) / cell_a_m))
            hc = hash_u64(iu, iv, 0, seed + np.uint64(0x2545F4914F6CDD1D))
            # the column's quadrant offset (stratified positions, see the doc)
            q0 = np.int64(hc & np.uint64(3))
            # thinning to p in (2^-(l+1), 2^-l]: the cells ia = a_off mod 2^(l+1) all, those
            # = a_off + 2^l mod 2^(l+1) with probability pq = p 2^(l+1) - 1, each enumerated by
            # its stride (the cost goes with the cells kept); nested in l, so p changes smoothly
            lvl = 0
            while p_keep * (1 << (lvl + 1)) <= 1.0 and lvl < 20:
                lvl += 1
            stride = np.int64(1) << lvl
            pq = p_keep * (1 << (lvl + 1)) - 1.0
            a_off = np.int64((hc >> np.uint64(8)) & np.uint64(0xFFFFF))
            start = ia0 + ((a_off - ia0) & (stride - 1))
            for ia in range(start, ia1 + 1, stride):
                # one hash per cell: three 16-bit uniforms for the position (3.4 nm steps at
                # 0.22 mm), the top 12 bits for the amplitude's row (one hash fewer: ~5 %)
                h1 = hash_u64(iu, iv, ia, seed)
                if p_keep < 1.0 and ((ia - a_off) >> lvl) & 1:
                    # the keep uniform: the hash's bits remixed (a multiply's top 24 bits)
                    if np.int64((h1 * _F2) >> np.uint64(40)) * _INV24 >= pq:
                        continue
                fu = np.int64(h1 & _MASK16) * _INV16  # int64: a one-instruction conversion
                fv = np.int64((h1 >> np.uint64(16)) & _MASK16) * _INV16
                # the quarter: ia's 2-bit digits folded by xor, so that every stride's cells
                # visit the four quarters in each aligned run of four (stratified at any l)
                qf = ia ^ (ia >> 2) ^ (ia >> 4) ^ (ia >> 6) ^ (ia >> 8) ^ (ia >> 10) ^ (ia >> 12) ^ (ia >> 14)
                q = (qf + q0) & 3
                fu = ((q & 1) + fu) * 0.5
                fv = ((q >> 1) + fv) * 0.5
                fa = np.int64((h1 >> np.uint64(32)) & _MASK16) * _INV16
                qu = (iu + fu) * cell_m - o[au]
                qv = (iv + fv) * cell_m - o[av]
                qa = (ia + fa) * cell_a_m - o[axis]
                y = nu * qu + nv * qv + na * qa
                if abs(y) > col_slab:
                    continue
                x = ex[au] * qu + ex[av] * qv + ex[axis] * qa
                cf = (x + 0.5 * width_m) / pix_w
                c0 = int(np.floor(cf + 0.5))
                if c0 < -half_k or c0 > n_cols - 1 + half_k:
                    continue
                cp = min(max(c0, 0), n_cols - 1)
                z = ez[au] * qu + ez[av] * qv + ez[axis] * qa + push_px[cp] * pix_h
                rf = z / pix_h
                # half-row index (grid row 2 rf + ax_pad) and its linear split
                h2r = 2.0 * rf + ax_pad
                r0 = int(np.floor(h2r))
                if r0 < 0 or r0 + 1 >= out.shape[0]:
                    continue
                fr = h2r - r0
                rn = min(max(int(np.floor(rf + 0.5)), 0), n_rows - 1)
                g = gain[rn, cp]
                if g == 0.0 or abs(y) > slab_row[rn]:
                    continue
                # elevation weight exp(-u^2/2), u = |y|/sigma, from a table (1/64 steps, linear)
                u = abs(y) * inv_sig[rn]
                iu0 = int(u)
                if iu0 >= elev_table.size - 1:
                    continue
                fw = u - iu0
                w = g * (elev_table[iu0] * (1.0 - fw) + elev_table[iu0 + 1] * fw) * inv_norm[rn] * amp_keep
                # the cell's circular complex Gaussian amplitude (a seeded table, hashed index),
                # turned by the carrier phase exp(-i 2 k z)
                ti = int(h1 >> np.uint64(52))
                ph = two_k * z * _PH_SCALE
                fl = np.floor(ph)
                ip = int(fl) & (_NPH - 1)
                fp = ph - fl
                cph = _COS[ip] + fp * (_COS[ip + 1] - _COS[ip])
                sph = _SIN[ip] + fp * (_SIN[ip + 1] - _SIN[ip])
                a_re = amp[ti, 0]
                a_im = amp[ti, 1]
                are = w * (a_re * cph + a_im * sph)
                aim = w * (a_im * cph - a_re * sph)
                # bilinear onto the half-pixel, half-row grid: column 2 cf + pad, rows r0, r0 + 1
                h2f = 2.0 * cf + pad
                j0 = int(np.floor(h2f))
                fc = h2f - j0
                if j0 < 0 or j0 + 1 >= out.shape[1]:
                    continue
                for step in range(2):
                    rr = r0 + step
                    wr = fr if step else 1.0 - fr
                    ar = are * wr
                    ai = aim * wr
                    out[rr, j0, 0] += ar * (1.0 - fc)
                    out[rr, j0, 1] += ai * (1.0 - fc)
                    out[rr, j0 + 1, 0] += ar * fc
                    out[rr, j0 + 1, 1] += ai * fc


@njit(cache=True, fastmath=True)
def lateral_filter(g, k, row_half, pad, k_ax, ax_pad, noise_scale, noise_re, noise_im, out):
    """Per row, the lateral PSF (row's kernel ``k[r]`` on the half-pixel grid, its half-width
    ``row_half[r]``) evaluated at the pixel centres (half-pixel index 2 c + pad) of the splat
    grid ``g`` (rows, columns, 2: re, im), plus the receiver noise ``noise_scale[r]`` x
    (``noise_re``, ``noise_im``)[r, c]: into ``out`` (n_rows, n_cols, 2).

    Why this shape: the row is split into its even and odd half-pixel samples, so that each tap
    is one contiguous multiply-add over all columns; unsigned indices spare numba's
    negative-index wrap-around, which kept the loop from vectorising (8x fewer instructions).

    ``g`` is axially 2x oversampled (half-rows, ``ax_pad`` of margin) and passed flat per
    half-row ((half-rows, 2 x half-pixel columns): re, im interleaved): row r's input is first
    the axial kernel ``k_ax`` (odd length, half-row taps, centred on half-row 2 r + ax_pad)
    over the half-rows."""
    n_rows, n_cols = out.shape[0], out.shape[1]
    half = (k.shape[1] - 1) // 2
    n_half = g.shape[1] // 4  # 2 n_cols + 2 pad half-px columns x (re, im)
    par_re = np.zeros((2, n_half), dtype=np.float32)
    par_im = np.zeros((2, n_half), dtype=np.float32)
    acc_re = np.zeros(n_cols, dtype=np.float32)
    acc_im = np.zeros(n_cols, dtype=np.float32)
    nc = np.uint64(n_cols)
    half_ax = (k_ax.size - 1) // 2
    n_flat = g.shape[1]  # g: (half-rows, 2 x half-pixel columns) flat
    row = np.zeros(n_flat, dtype=np.float32)
    for r in range(n_rows):
        # axial first, over the contiguous half-rows (one multiply-add per tap and value)
        row[:] = 0.0
        for t in range(k_ax.size):
            src = g[2 * r + ax_pad + t - half_ax]
            ka = k_ax[t]
            for j in range(n_flat):
                row[j] += ka * src[j]
        for j in range(n_half):
            par_re[0, j] = row[4 * j]
            par_re[1, j] = row[4 * j + 2]
            par_im[0, j] = row[4 * j + 1]
            par_im[1, j] = row[4 * j + 3]
        acc_re[:] = 0.0
        acc_im[:] = 0.0
        hk = row_half[r]
        for t in range(half - hk, half + hk + 1):
            off = pad + t - half  # half-pixel index 2 c + off, off >= 0
            src_re = par_re[off & 1]
            src_im = par_im[off & 1]
            s0 = np.uint64(off >> 1)
            kk = np.float32(k[r, t])
            for c in range(nc):
                acc_re[c] += kk * src_re[c + s0]
                acc_im[c] += kk * src_im[c + s0]
        ns = noise_scale[r]
        for c in range(n_cols):
            out[r, c, 0] = acc_re[c] + ns * noise_re[r, c]
            out[r, c, 1] = acc_im[c] + ns * noise_im[r, c]


@njit(cache=True, error_model="numpy")
def pixel_points_rc(t, R, pix_w, pix_h, width_m, r, c, push_m, has_push, out):
    """out[i] = B position of pixel (r[i], c[i]): t + z_U R[:, 2] + x_U R[:, 0], the same
    operations in the same order as ultrasound._points_rc's numpy (bit for bit), without its
    (M, 3) temporaries."""
    for i in range(r.size):
        x_u = c[i] * pix_w - width_m / 2
        z_u = r[i] * pix_h
        if has_push:
            z_u = z_u - push_m[c[i]]
        for k in range(3):
            out[i, k] = t[k] + z_u * R[k, 2] + x_u * R[k, 0]


@njit(cache=True)
def accumulate_down(att, trans):
    """In place, down every column: att[r] = sum of att[0..r] and trans[r] = product of
    trans[0..r] (float32, in order: what np.cumsum / np.cumprod along axis 0 give, bit for bit,
    without their strided walk through the array; no fastmath, so no reordering)."""
    n_rows, n_cols = att.shape
    for r in range(1, n_rows):
        for c in range(n_cols):
            att[r, c] += att[r - 1, c]
    n_rows, n_cols = trans.shape
    for r in range(1, n_rows):
        for c in range(n_cols):
            trans[r, c] *= trans[r - 1, c]


@njit(cache=True)
def insert_frame(row_t, col_t, cols, img, strides, total, count):
    """Nearest-neighbour insertion of one frame's valid columns: voxel index per axis
    rint(row term + column term) (float64, as numpy's rint: half to even), the linear index,
    then sum and count. Returns the pixels inserted."""
    n = 0
    nr = row_t.shape[1]
    for ci in range(cols.size):
        c = cols[ci]
        for r in range(nr):
            i = np.rint(row_t[0, r] + col_t[0, ci])
            j = np.rint(row_t[1, r] + col_t[1, ci])
            k = np.rint(row_t[2, r] + col_t[2, ci])
            lin = int(i * strides[0] + j * strides[1] + k)
            total[lin] += np.float32(img[r, c])
            count[lin] += np.float32(1.0)
            n += 1
    return n


@njit(cache=True)
def mean_and_grey(total, count, mean, grey):
    """mean = total / count where count > 0 else 0 (float32, in place of numpy's divide with a
    mask), grey = uint8(clip(rint(mean), 0, 255)); returns nothing."""
    for i in range(total.size):
        c = count[i]
        if c > 0:
            m = total[i] / c
            mean[i] = m
            g = np.rint(m)
            grey[i] = np.uint8(min(max(g, np.float32(0.0)), np.float32(255.0)))
        else:
            mean[i] = np.float32(0.0)
            grey[i] = np.uint8(0)
