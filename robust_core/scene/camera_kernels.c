/*
 * The depth camera's ray caster in C (robust_core/scene/camera.py loads it through
 * robust_core/native.py and documents the model). A port of the numba kernels it
 * replaced (kept as robust_core/scene/camera_numba.py, the fallback without a C compiler and
 * the reference tests/test_camera_kernels.py compares against): the same operations in the
 * same order, compiled without fast-math or FMA contraction (-ffp-contract=off), so both give
 * the same bits. Arrays are C-contiguous doubles unless said otherwise; the caller allocates.
 */
#include <math.h>
#include <stdint.h>

static inline double dmin(double a, double b) { return b < a ? b : a; }
static inline double dmax(double a, double b) { return b > a ? b : a; }
static inline double dmin4(double a, double b, double c, double d) { return dmin(dmin(dmin(a, b), c), d); }
static inline double dmax4(double a, double b, double c, double d) { return dmax(dmax(dmax(a, b), c), d); }
static inline long lmax(long a, long b) { return a > b ? a : b; }
static inline long lmin(long a, long b) { return a < b ? a : b; }

/* Cut the ray's t-interval [*te, *tx] to one axis's slab lo <= t r <= lo + w (lo: the cell's
   lower edge relative to the ray's origin; inv = 1/r). False when the ray runs parallel to the
   slab outside it. */
static inline int slab(double r, double lo, double w, double inv, double *te, double *tx) {
    if (r != 0.0) {
        double ta = lo * inv, tb = (lo + w) * inv;
        *te = dmax(*te, dmin(ta, tb));
        *tx = dmin(*tx, dmax(ta, tb));
        return 1;
    }
    return !(lo > 0.0 || lo + w < 0.0);
}

/* d (H W, 5): every pixel's ray direction in B scaled to unit depth z_C, and 1/d_x, 1/d_y. */
void camera_pixel_rays(const double *R, double fx, double fy, double cx, double cy, long W, long H, double *d) {
    for (long r = 0; r < H; r++) {
        double yr = ((double)r - cy) / fy;
        for (long c = 0; c < W; c++) {
            double xr = ((double)c - cx) / fx;
            double *dk = d + 5 * (r * W + c);
            for (int a = 0; a < 3; a++)
                dk[a] = R[3 * a] * xr + R[3 * a + 1] * yr + R[3 * a + 2];
            dk[3] = 1.0 / dk[0];
            dk[4] = 1.0 / dk[1];
        }
    }
}

/* First hit t (= depth z_C; inf: none) of every pixel's ray o + t d with the bilinear height
   field z (ny, nx), by rasterising its cells into a depth buffer; coarse[k] = 1 where the hit
   cell's cell_err (ny - 1, nx - 1) exceeds err_max. u, v, zc: (ny, nx) scratch. t, coarse: (H W). */
void camera_zbuffer(const double *z, long ny, long nx, double x0, double y0, double dx, double dy,
                    const double *cell_err, double err_max, const double *R, const double *o,
                    double fx, double fy, double cx, double cy, const double *d, long W, long H,
                    double t_min, double z_near, double *u, double *v, double *zc, double *t, uint8_t *coarse) {
    for (long j = 0; j < ny; j++) {
        for (long i = 0; i < nx; i++) {
            double px = x0 + (double)i * dx - o[0], py = y0 + (double)j * dy - o[1], pz = z[j * nx + i] - o[2];
            double zz = R[2] * px + R[5] * py + R[8] * pz;
            zc[j * nx + i] = zz;
            if (zz > 0.0) {
                u[j * nx + i] = fx * (R[0] * px + R[3] * py + R[6] * pz) / zz + cx;
                v[j * nx + i] = fy * (R[1] * px + R[4] * py + R[7] * pz) / zz + cy;
            }
        }
    }
    for (long k = 0; k < H * W; k++) {
        t[k] = INFINITY;
        coarse[k] = 0;
    }
    for (long j = 0; j < ny - 1; j++) {
        for (long i = 0; i < nx - 1; i++) {
            long p00 = j * nx + i, p01 = p00 + 1, p10 = p00 + nx, p11 = p10 + 1;
            if (dmin4(zc[p00], zc[p01], zc[p10], zc[p11]) < z_near)
                continue; /* at or behind the optical centre: no pixel's ray meets it in range */
            /* a bilinear patch lies in the convex hull of its corners: the bounding box of their
               projections holds every pixel whose ray can hit it */
            double u0 = u[p00], u1 = u[p01], u2 = u[p10], u3 = u[p11];
            double v0 = v[p00], v1 = v[p01], v2 = v[p10], v3 = v[p11];
            long c0 = lmax(0, (long)ceil(dmin4(u0, u1, u2, u3) - 1e-6));
            long c1 = lmin(W - 1, (long)floor(dmax4(u0, u1, u2, u3) + 1e-6));
            long r0 = lmax(0, (long)ceil(dmin4(v0, v1, v2, v3) - 1e-6));
            long r1 = lmin(H - 1, (long)floor(dmax4(v0, v1, v2, v3) + 1e-6));
            if (c0 > c1 || r0 > r1)
                continue;
            /* over the cell h = z00 + a s + b w + c s w (s, w in [0, 1]); along the ray
               s = s0 + t ds, w = w0 + t dw, so f = ray height - h = A t^2 + B t + C */
            double X0 = x0 + (double)i * dx - o[0], Y0 = y0 + (double)j * dy - o[1];
            double z00 = z[p00];
            double a = z[p01] - z00;
            double b = z[p10] - z00;
            double c = z00 - z[p01] - z[p10] + z[p11];
            uint8_t e_cell = cell_err[j * (nx - 1) + i] > err_max;
            double s0 = -X0 / dx, w0 = -Y0 / dy;
            double C = o[2] - z00 - a * s0 - b * w0 - c * s0 * w0;
            double a_ = (a + c * w0) / dx, b_ = (b + c * s0) / dy;
            double c_ = -c / (dx * dy);
            for (long r = r0; r <= r1; r++) {
                for (long k = r * W + c0; k <= r * W + c1; k++) {
                    const double *dk = d + 5 * k;
                    double rx = dk[0], ry = dk[1], rz = dk[2];
                    /* the ray's t-interval over the cell, cut at the best hit so far */
                    double te = t_min, tx = t[k];
                    if (!slab(rx, X0, dx, dk[3], &te, &tx) || !slab(ry, Y0, dy, dk[4], &te, &tx) || te > tx)
                        continue;
                    double A = c_ * rx * ry;
                    double B = rz - a_ * rx - b_ * ry;
                    double fe = (A * te + B) * te + C;
                    if (fe <= 0.0) {
                        /* below the surface on entering: the crossing is here, or in a cell
                           nearer the camera, which then holds the smaller t */
                        t[k] = te;
                        coarse[k] = e_cell;
                        continue;
                    }
                    /* the first root tau in (0, L] of A tau^2 + Bp tau + fe (fe > 0): there is
                       one if f <= 0 at the exit, or if f dips below zero inside the interval */
                    double Bp = 2.0 * A * te + B;
                    double L = tx - te;
                    if ((A * L + Bp) * L + fe > 0.0) {
                        if (A <= 0.0 || Bp >= 0.0 || -Bp > 2.0 * A * L || Bp * Bp < 4.0 * A * fe)
                            continue;
                    }
                    if (A == 0.0) {
                        t[k] = te - fe / Bp;
                        coarse[k] = e_cell;
                        continue;
                    }
                    double disc = dmax(Bp * Bp - 4.0 * A * fe, 0.0);
                    double q = -0.5 * (Bp + copysign(sqrt(disc), Bp));
                    /* the two roots are q / A and fe / q; fe / q is the smaller positive one
                       when Bp < 0 (q > 0), which a root in (0, L] with fe > 0 needs unless A < 0 */
                    double tau = fe / q;
                    if (A < 0.0 && !(0.0 < tau && tau <= L))
                        tau = q / A;
                    t[k] = te + dmin(dmax(tau, 0.0), L);
                    coarse[k] = e_cell;
                }
            }
        }
    }
}

/* out (n): cos of the angle between each hit pixel's ray and the surface normal (NaN: no hit),
   the normal from the gradient (gx, gy) (ny, nx) at the nodes interpolated bilinearly at the hit. */
void camera_incidence(long ny, long nx, double x0, double y0, double dx, double dy, const double *gx,
                      const double *gy, const double *o, const double *d, const double *t, long n, double *out) {
    for (long k = 0; k < n; k++) {
        if (!isfinite(t[k])) {
            out[k] = NAN;
            continue;
        }
        const double *dk = d + 5 * k;
        double rx = dk[0], ry = dk[1], rz = dk[2];
        double fxg = dmin(dmax((o[0] + t[k] * rx - x0) / dx, 0.0), (double)nx - 1.000001);
        double fyg = dmin(dmax((o[1] + t[k] * ry - y0) / dy, 0.0), (double)ny - 1.000001);
        long i = (long)floor(fxg), j = (long)floor(fyg);
        double tx = fxg - (double)i, ty = fyg - (double)j;
        double w00 = (1 - tx) * (1 - ty), w10 = tx * (1 - ty), w01 = (1 - tx) * ty, w11 = tx * ty;
        long p00 = j * nx + i, p01 = p00 + 1, p10 = p00 + nx, p11 = p10 + 1;
        double hx = w00 * gx[p00] + w10 * gx[p01] + w01 * gx[p10] + w11 * gx[p11];
        double hy = w00 * gy[p00] + w10 * gy[p01] + w01 * gy[p10] + w11 * gy[p11];
        double nrm = sqrt(hx * hx + hy * hy + 1.0) * sqrt(rx * rx + ry * ry + rz * rz);
        out[k] = (hx * rx + hy * ry - rz) / nrm;
    }
}

/* The pixels kept (flat indices into keep, their depth and incidence into t_out, cos_out), in
   pixel order, and the missing-pixel counts (no hit, out of range, grazing, dropout); u is one
   uniform draw per pixel. Returns the number kept. */
long camera_select(const double *t, const double *cos_inc, const double *u, long n, double t_lo, double t_hi,
                   double cos_max, double p_drop, int64_t *keep, double *t_out, double *cos_out, int64_t *counts) {
    long m = 0, kept = 0, n_range = 0, n_grazing = 0, n_drop = 0;
    for (long k = 0; k < n; k++) {
        if (!isfinite(t[k]))
            continue;
        if (t[k] < t_lo || t[k] > t_hi)
            n_range++;
        else if (cos_inc[k] < cos_max)
            n_grazing++;
        else if (u[k] < p_drop)
            n_drop++;
        else {
            keep[kept] = k;
            t_out[kept] = t[k];
            cos_out[kept] = cos_inc[k];
            kept++;
        }
        m++;
    }
    counts[0] = n - m;
    counts[1] = n_range;
    counts[2] = n_grazing;
    counts[3] = n_drop;
    return kept;
}

/* The frame's arrays from the kept pixels idx (n) at depths t: depth image (H W, NaN elsewhere:
   the caller fills it), points in C and, by eq. (1) p_B = R_B_C p_C + o_B, in B (n, 3); the
   pixels (n, 2, int64); the colour (n, 3, uint8), the skin tone shaded by incidence. */
void camera_emit(const int64_t *idx, const double *t, const double *cos_inc, long n, const double *R,
                 const double *o, double fx, double fy, double cx, double cy, long W, const double *skin,
                 double *depth, double *p_C, double *p_B, int64_t *pixels, uint8_t *colors) {
    for (long m = 0; m < n; m++) {
        int64_t k = idx[m];
        int64_t r = k / W, c = k % W;
        depth[k] = t[m];
        double x = ((double)c - cx) / fx * t[m], y = ((double)r - cy) / fy * t[m], zz = t[m];
        p_C[3 * m] = x;
        p_C[3 * m + 1] = y;
        p_C[3 * m + 2] = zz;
        for (int a = 0; a < 3; a++)
            p_B[3 * m + a] = R[3 * a] * x + R[3 * a + 1] * y + R[3 * a + 2] * zz + o[a];
        pixels[2 * m] = r;
        pixels[2 * m + 1] = c;
        double shade = 0.35 + 0.65 * dmin(dmax(cos_inc[m], 0.0), 1.0);
        for (int a = 0; a < 3; a++)
            colors[3 * m + a] = (uint8_t)dmin(dmax(skin[a] * shade, 0.0), 255.0);
    }
}
