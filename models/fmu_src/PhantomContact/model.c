/*
 * PhantomContact: the probe face pressed into the phantom's skin (Section II.C of the paper,
 * the viscoelastic contact of Fig. 4, the registration error e of eq. (9)).
 *
 * Geometry (all in the robot base frame B, SI units):
 *   - The registered skin is the height field h(x, y) of the surface file (bilinear between
 *     grid points; its gradient is the bilinear one of the cell, so normals are consistent with
 *     the heights; outside the grid the height is clamped to the border value and the gradient
 *     along the clamped direction is zero). surface_file = "" means a built-in flat skin z = 0,
 *     unbounded, so the FMU runs with its defaults alone.
 *   - The body moves vertically: o(t) = amp sin(2 pi t / period + phase) (surface_offset), or,
 *     when motion_file names a profile (robust_core/scene/body_motion.py), o(t) linear between
 *     its rows (t_i, dz_i), do/dt the segment's slope; before the first row dz_0 holds, after
 *     the last dz_n holds (do/dt = 0) or, periodic, the table repeats with period t_n - t_0.
 *   - Registration error e (eq. 9): the TRUE skin, which the probe meets, lies e below the
 *     registered one along -z_B: H(x, y, t) = h(x, y) + o(t) - e. (On a level skin this is the
 *     shift along the inward normal of params.py; on a slope it is the vertical shift.)
 *
 * Sampling: N = n_samples columns across the face width, x_U,k = -w/2 + k w/(N-1), in
 * N_ROWS = 2 rows at y_U = -t/2 and +t/2 (the face's two long edges, so that a probe tilted
 * about x_U feels a restoring torque), z_U = 0. Each of the M = 2N samples carries 1/M of the
 * face's stiffness and damping, so a level face pressed d into a level skin feels exactly k d.
 *
 * Per sample k at P_k = p + R s_k moving with V_k = v + w x (R s_k):
 *   n_k  = (-h_x, -h_y, 1)/|.|           outward skin normal below the sample
 *   d_k  = (H(x_k, y_k, t) - z_k) n_z     penetration along the normal (tangent-plane distance)
 *   dd_k = -(V_k - S) . n_k               penetration rate, S = (0, 0, do/dt) the skin velocity
 *   Kelvin-Voigt:  f_k = (k/M) d_k + (c/M) dd_k
 *   Hunt-Crossley: f_k = (k/M) d_k^n (1 + alpha dd_k)
 *   f_k = 0 when d_k <= 0, and f_k = max(f_k, 0): the skin never pulls.
 *   friction: -mu f_k tanh(|v_t|/v_s) v_t/|v_t|, v_t the tangential part of V_k - S.
 * Outputs:
 *   F[1..6]          sum of the sample forces, and their moments about the probe origin, in B
 *   penetration      max_k d_k (m; negative = the whole face is clear of the skin, by that gap)
 *   contact_fraction fraction of the N columns with at least one touching sample (d_k > 0)
 *   contact_first/last  first/last touching column index (0..N-1, along +x_U), -1 if none
 *   surface_offset   o(t) (m)
 *   F_normal         -F_force . z_U: the contact force component pushing the probe back along
 *                    its axis (N, >= 0 in normal contact), what the robot's force along z_U reads
 * Outputs are those at the end of each step, t_n + h, for the inputs held over the step; they
 * are recomputed on read whenever an input was set since, so that they always match the inputs.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "model.h"

#define SURFACE_MAGIC "ROBUST-HEIGHTFIELD 1\n"
#define SURFACE_MAGIC_LEN 21
#define SURFACE_HEADER_LEN (SURFACE_MAGIC_LEN + 2 * 4 + 4 * 8)

#define D (&inst->data)

void model_free(ModelInstance *inst) {
    free(D->z);
    D->z = NULL;
    free(D->mt);
    D->mt = NULL;
}

/* ---- surface ------------------------------------------------------------------------- */

static fmi2Status read_surface(ModelInstance *inst, const char *path);

static fmi2Status load_surface(ModelInstance *inst) {
    const char *name = D->surface_file;
    char *path;
    fmi2Status s;

    free(D->z);
    D->z = NULL;
    if (!name || !name[0]) return fmi2OK; /* built-in flat skin */
    path = model_resolve_file(inst, name); /* relative: in the FMU's resources folder */
    if (!path) {
        logError(inst, "surface_file '%s': out of memory", name);
        return fmi2Error;
    }
    s = read_surface(inst, path);
    free(path);
    return s;
}

/* The header of the height field in f: grid nx x ny from (x0, y0) = g[0..1] with spacing
   (dx, dy) = g[2..3], n = nx ny heights; checks the grid and that the file size holds n
   heights. f stays open either way. */
static fmi2Status read_surface_header(ModelInstance *inst, FILE *f, const char *path, int *nx, int *ny,
                                      double g[4], long long *n) {
    unsigned char head[SURFACE_HEADER_LEN];
    long size;

    if (fread(head, 1, sizeof head, f) != sizeof head ||
        memcmp(head, SURFACE_MAGIC, SURFACE_MAGIC_LEN) != 0) {
        logError(inst, "surface_file '%s': not a RobUSt height field (bad header)", path);
        return fmi2Error;
    }
    memcpy(nx, head + SURFACE_MAGIC_LEN, 4);
    memcpy(ny, head + SURFACE_MAGIC_LEN + 4, 4);
    memcpy(g, head + SURFACE_MAGIC_LEN + 8, 4 * sizeof *g);
    if (*nx < 2 || *ny < 2 || !(g[2] > 0.0) || !(g[3] > 0.0) || !isfinite(g[0]) || !isfinite(g[1]) ||
        !isfinite(g[2]) || !isfinite(g[3])) {
        logError(inst, "surface_file '%s': bad grid nx=%d ny=%d x0=%g y0=%g dx=%g dy=%g "
                 "(need nx, ny >= 2, dx, dy > 0)", path, *nx, *ny, g[0], g[1], g[2], g[3]);
        return fmi2Error;
    }
    *n = (long long)*nx * (long long)*ny;
    if (*n > MAX_GRID_POINTS) {
        logError(inst, "surface_file '%s': grid %d x %d is larger than %lld points", path, *nx, *ny,
                 MAX_GRID_POINTS);
        return fmi2Error;
    }
    if (fseek(f, 0, SEEK_END) != 0 || (size = ftell(f)) < 0 ||
        (long long)size != SURFACE_HEADER_LEN + 8 * *n) {
        logError(inst, "surface_file '%s': expected %lld heights for a %d x %d grid, the file "
                 "size does not match", path, *n, *nx, *ny);
        return fmi2Error;
    }
    return fmi2OK;
}

static fmi2Status read_surface(ModelInstance *inst, const char *path) {
    FILE *f;
    int nx, ny;
    double g[4];
    long long n, i;
    double *z;

    f = fopen(path, "rb");
    if (!f) {
        logError(inst, "surface_file '%s': cannot open for reading", path);
        return fmi2Error;
    }
    if (read_surface_header(inst, f, path, &nx, &ny, g, &n) != fmi2OK) {
        fclose(f);
        return fmi2Error;
    }
    z = (double *)malloc((size_t)n * sizeof *z);
    if (!z) {
        fclose(f);
        logError(inst, "surface_file '%s': out of memory for %lld heights", path, n);
        return fmi2Error;
    }
    if (fseek(f, SURFACE_HEADER_LEN, SEEK_SET) != 0 || fread(z, sizeof *z, (size_t)n, f) != (size_t)n) {
        fclose(f);
        free(z);
        logError(inst, "surface_file '%s': read error", path);
        return fmi2Error;
    }
    fclose(f);
    for (i = 0; i < n; i++) {
        if (!isfinite(z[i])) {
            free(z);
            logError(inst, "surface_file '%s': height %lld is NaN or infinite", path, i);
            return fmi2Error;
        }
    }
    D->nx = nx;
    D->ny = ny;
    D->x0 = g[0];
    D->y0 = g[1];
    D->dx = g[2];
    D->dy = g[3];
    D->z = z;
    logInfo(inst, "surface_file '%s': %d x %d grid loaded", path, nx, ny);
    return fmi2OK;
}

/* ---- body motion ---------------------------------------------------------------------- */

#define MOTION_MAGIC "ROBUST-MOTION 1 periodic="
#define MOTION_LINE 512

static fmi2Status read_motion(ModelInstance *inst, const char *path);

static fmi2Status load_motion(ModelInstance *inst) {
    const char *name = D->motion_file;
    char *path;
    fmi2Status s;

    free(D->mt);
    D->mt = NULL;
    D->mn = 0;
    if (!name || !name[0]) return fmi2OK; /* the built-in sine */
    path = model_resolve_file(inst, name);
    if (!path) {
        logError(inst, "motion_file '%s': out of memory", name);
        return fmi2Error;
    }
    s = read_motion(inst, path);
    free(path);
    return s;
}

/* The first pass over the profile in f: checks the two header lines, reads the periodic flag
   and counts the non-empty rows after them (2..MAX_MOTION_ROWS). f stays open either way. */
static fmi2Status count_motion_rows(ModelInstance *inst, FILE *f, const char *path, int *periodic,
                                    long *rows) {
    char line[MOTION_LINE];

    if (!fgets(line, sizeof line, f) || strncmp(line, MOTION_MAGIC, strlen(MOTION_MAGIC)) != 0 ||
        (line[strlen(MOTION_MAGIC)] != '0' && line[strlen(MOTION_MAGIC)] != '1') ||
        !fgets(line, sizeof line, f) || strncmp(line, "t_s,dz_m", 8) != 0) {
        logError(inst, "motion_file '%s': not a RobUSt motion profile (bad header)", path);
        return fmi2Error;
    }
    *periodic = 0;
    *rows = 0;
    rewind(f);
    if (fgets(line, sizeof line, f)) *periodic = line[strlen(MOTION_MAGIC)] == '1';
    if (!fgets(line, sizeof line, f)) *rows = -1;
    while (fgets(line, sizeof line, f))
        if (line[0] != '\n' && line[0] != '\0') (*rows)++;
    if (*rows < 2 || *rows > MAX_MOTION_ROWS) {
        logError(inst, "motion_file '%s': %ld rows (need 2..%d)", path, *rows, MAX_MOTION_ROWS);
        return fmi2Error;
    }
    return fmi2OK;
}

/* Rows "t,dz" after the two header lines; two passes: count, then read. */
static fmi2Status read_motion(ModelInstance *inst, const char *path) {
    char line[MOTION_LINE];
    FILE *f = fopen(path, "r");
    long rows, i, no;
    int periodic;
    double *mt;

    if (!f) {
        logError(inst, "motion_file '%s': cannot open for reading", path);
        return fmi2Error;
    }
    if (count_motion_rows(inst, f, path, &periodic, &rows) != fmi2OK) {
        fclose(f);
        return fmi2Error;
    }
    mt = (double *)malloc(2 * (size_t)rows * sizeof *mt);
    if (!mt) {
        fclose(f);
        logError(inst, "motion_file '%s': out of memory for %ld rows", path, rows);
        return fmi2Error;
    }
    rewind(f);
    if (!fgets(line, sizeof line, f) || !fgets(line, sizeof line, f)) rows = -1; /* read above: cannot fail */
    for (i = 0, no = 3; i < rows && fgets(line, sizeof line, f); no++) {
        char *end, *end2;
        if (line[0] == '\n' || line[0] == '\0') continue;
        mt[i] = strtod(line, &end);
        if (end == line || *end != ',') break;
        mt[rows + i] = strtod(end + 1, &end2);
        if (end2 == end + 1 || (*end2 != '\n' && *end2 != '\r' && *end2 != '\0')) break;
        if (!isfinite(mt[i]) || !isfinite(mt[rows + i]) || (i > 0 && !(mt[i] > mt[i - 1]))) {
            fclose(f);
            free(mt);
            logError(inst, "motion_file '%s': line %ld: time not increasing, or NaN or infinity", path, no);
            return fmi2Error;
        }
        i++;
    }
    fclose(f);
    if (i != rows) {
        free(mt);
        logError(inst, "motion_file '%s': line %ld: expected 't,dz' (two numbers)", path, no);
        return fmi2Error;
    }
    D->mt = mt;
    D->mn = (int)rows;
    D->mperiodic = periodic != 0;
    logInfo(inst, "motion_file '%s': %ld rows loaded%s", path, rows, periodic ? ", periodic" : "");
    return fmi2OK;
}

/* Body offset o(t) and its rate (m, m/s) from the profile, linear between rows. */
static void motion_profile(const ModelData *m, double t, double *off, double *doff) {
    const double *ts = m->mt, *dz = m->mt + m->mn;
    int n = m->mn, lo = 0, hi = n - 1;
    if (m->mperiodic) {
        double T = ts[n - 1] - ts[0];
        t = ts[0] + fmod(t - ts[0], T);
        if (t < ts[0]) t += T;
    }
    if (t <= ts[0]) { *off = dz[0]; *doff = 0.0; return; }
    if (t >= ts[n - 1]) { *off = dz[n - 1]; *doff = 0.0; return; }
    while (hi - lo > 1) { /* ts[lo] <= t < ts[hi] */
        int mid = lo + (hi - lo) / 2;
        if (ts[mid] <= t) lo = mid; else hi = mid;
    }
    *doff = (dz[hi] - dz[lo]) / (ts[hi] - ts[lo]);
    *off = dz[lo] + *doff * (t - ts[lo]);
}

/* Registered height h(x, y) and its gradient (hx, hy), bilinear in the grid cell. */
static void surface(const ModelData *m, double x, double y, double *h, double *hx, double *hy) {
    double fx, fy, tx, ty, z00, z10, z01, z11;
    int i, j;
    bool clamp_x = false, clamp_y = false;
    const double *z = m->z;
    if (!z) {
        *h = *hx = *hy = 0.0;
        return;
    }
    fx = (x - m->x0) / m->dx;
    fy = (y - m->y0) / m->dy;
    if (fx < 0.0) { fx = 0.0; clamp_x = true; }
    if (fx > m->nx - 1) { fx = m->nx - 1; clamp_x = true; }
    if (fy < 0.0) { fy = 0.0; clamp_y = true; }
    if (fy > m->ny - 1) { fy = m->ny - 1; clamp_y = true; }
    i = (int)fx;
    j = (int)fy;
    if (i > m->nx - 2) i = m->nx - 2; /* the last grid line belongs to the last cell */
    if (j > m->ny - 2) j = m->ny - 2;
    tx = fx - i;
    ty = fy - j;
    z00 = z[(size_t)j * m->nx + i];
    z10 = z[(size_t)j * m->nx + i + 1];
    z01 = z[(size_t)(j + 1) * m->nx + i];
    z11 = z[(size_t)(j + 1) * m->nx + i + 1];
    *h = (1 - tx) * (1 - ty) * z00 + tx * (1 - ty) * z10 + (1 - tx) * ty * z01 + tx * ty * z11;
    *hx = clamp_x ? 0.0 : ((1 - ty) * (z10 - z00) + ty * (z11 - z01)) / m->dx;
    *hy = clamp_y ? 0.0 : ((1 - tx) * (z01 - z00) + tx * (z11 - z10)) / m->dy;
}

/* ---- contact ------------------------------------------------------------------------- */

/* R of the unit quaternion q / qn (w, x, y, z): the probe's orientation in B. */
static void quat_to_R(const double *q, double qn, double R[3][3]) {
    /* Normalise: a master's quaternion drifts off the unit sphere by rounding. */
    double qw = q[0] / qn, qx = q[1] / qn, qy = q[2] / qn, qz = q[3] / qn;
    R[0][0] = 1 - 2 * (qy * qy + qz * qz); R[0][1] = 2 * (qx * qy - qw * qz); R[0][2] = 2 * (qx * qz + qw * qy);
    R[1][0] = 2 * (qx * qy + qw * qz); R[1][1] = 1 - 2 * (qx * qx + qz * qz); R[1][2] = 2 * (qy * qz - qw * qx);
    R[2][0] = 2 * (qx * qz - qw * qy); R[2][1] = 2 * (qy * qz + qw * qx); R[2][2] = 1 - 2 * (qx * qx + qy * qy);
}

/* Body offset o(t) and its rate (m, m/s): the loaded profile, else the built-in sine. */
static void body_offset(const ModelData *m, double t, double *off, double *doff) {
    double phase;
    if (m->mt) {
        motion_profile(m, t, off, doff);
        return;
    }
    phase = 2.0 * M_PI * t / m->period + m->phase;
    *off = m->amp * sin(phase);
    *doff = m->amp * 2.0 * M_PI / m->period * cos(phase);
}

/* Adds the force of one face sample at a = R s_k from the probe origin, d > 0 into the skin
   whose normal is n (n[2] given, n[0], n[1] set here from the gradient), to fsum and, as a
   torque about the origin, to tsum: the normal law (spring-damper or Hunt-Crossley, shares
   k_m, c_m of the stiffness and damping) plus regularised Coulomb friction. */
static void sample_force(const ModelData *m, const double a[3], double n[3], double hx, double hy,
                         double nrm, double d, double doff, double k_m, double c_m, double fsum[3],
                         double tsum[3]) {
    double V[3], dd, f, vn, vt[3], vtn, Fk[3];
    int i;
    n[0] = -hx / nrm; n[1] = -hy / nrm;
    /* relative velocity of the face point w.r.t. the skin under it */
    V[0] = m->v[0] + m->w[1] * a[2] - m->w[2] * a[1];
    V[1] = m->v[1] + m->w[2] * a[0] - m->w[0] * a[2];
    V[2] = m->v[2] + m->w[0] * a[1] - m->w[1] * a[0] - doff;
    vn = V[0] * n[0] + V[1] * n[1] + V[2] * n[2];
    dd = -vn;
    if (m->model == 0)
        f = k_m * d + c_m * dd;
    else
        f = k_m * pow(d, m->hc_n) * (1.0 + m->hc_alpha * dd);
    if (f < 0.0) f = 0.0; /* the skin pushes, it never pulls */
    for (i = 0; i < 3; i++) Fk[i] = f * n[i];
    for (i = 0; i < 3; i++) vt[i] = V[i] - vn * n[i];
    vtn = sqrt(vt[0] * vt[0] + vt[1] * vt[1] + vt[2] * vt[2]);
    if (vtn > 0.0 && f > 0.0) {
        double s = -m->mu * f * tanh(vtn / m->v_s) / vtn;
        for (i = 0; i < 3; i++) Fk[i] += s * vt[i];
    }
    for (i = 0; i < 3; i++) fsum[i] += Fk[i];
    tsum[0] += a[1] * Fk[2] - a[2] * Fk[1];
    tsum[1] += a[2] * Fk[0] - a[0] * Fk[2];
    tsum[2] += a[0] * Fk[1] - a[1] * Fk[0];
}

static fmi2Status compute(ModelInstance *inst, double t) {
    ModelData *m = D;
    const double *q = m->quat;
    double qn = sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
    double R[3][3], off, doff, inv_m, fsum[3] = {0, 0, 0}, tsum[3] = {0, 0, 0};
    double pen = -INFINITY, k_m, c_m, row_off[N_ROWS][3];
    int N = m->n_samples, k, r, i, first = -1, last = -1, touching = 0;

    if (!(qn > 1e-6)) {
        logError(inst, "input quat = (%g, %g, %g, %g) has no rotation (norm %g)", q[0], q[1], q[2], q[3], qn);
        return fmi2Error;
    }
    quat_to_R(q, qn, R);
    body_offset(m, t, &off, &doff);
    inv_m = 1.0 / (double)(N * N_ROWS);
    /* Once per step instead of per sample, in the same floating-point operations: each row's
       offset R[:,1] y_u, each column's R[:,0] x_u, the samples' shares k/M and c/M. */
    k_m = m->k * inv_m;
    c_m = m->c * inv_m;
    for (r = 0; r < N_ROWS; r++)
        for (i = 0; i < 3; i++) row_off[r][i] = R[i][1] * ((r == 0 ? -0.5 : 0.5) * m->face_thickness);

    for (k = 0; k < N; k++) {
        double xu = -0.5 * m->face_width + m->face_width * (double)k / (double)(N - 1);
        double col[3] = {R[0][0] * xu, R[1][0] * xu, R[2][0] * xu};
        bool col_touch = false;
        for (r = 0; r < N_ROWS; r++) {
            double a[3], P[3], h, hx, hy, nrm, n[3], d;
            for (i = 0; i < 3; i++) a[i] = col[i] + row_off[r][i]; /* R s_k, s_k = (xu, yu, 0) */
            for (i = 0; i < 3; i++) P[i] = m->p[i] + a[i];
            surface(m, P[0], P[1], &h, &hx, &hy);
            nrm = sqrt(hx * hx + hy * hy + 1.0);
            n[2] = 1.0 / nrm;
            d = (h + off - m->e_reg - P[2]) * n[2];
            if (d > pen) pen = d;
            if (!(d > 0.0)) continue; /* clear of the skin: no normal, velocity or force needed */
            col_touch = true;
            sample_force(m, a, n, hx, hy, nrm, d, doff, k_m, c_m, fsum, tsum);
        }
        if (col_touch) {
            if (first < 0) first = k;
            last = k;
            touching++;
        }
    }
    memcpy(m->F, fsum, sizeof fsum);
    memcpy(m->F + 3, tsum, sizeof tsum);
    m->penetration = pen;
    m->contact_fraction = (double)touching / (double)N;
    m->contact_first = first;
    m->contact_last = last;
    m->surface_offset = off;
    /* z_U is the third column of R */
    m->F_normal = -(fsum[0] * R[0][2] + fsum[1] * R[1][2] + fsum[2] * R[2][2]);
    m->dirty = false;
    return fmi2OK;
}

/* ---- variables: outputs follow the inputs ------------------------------------------- */

fmi2Status model_before_get(ModelInstance *inst, const VariableInfo *v, bool initializing) {
    if (v->causality != C_OUTPUT) return fmi2OK;
    if (!D->initialized && initializing) {
        /* the initial unknowns from the inputs and parameters set so far, at startTime (FMI 2.0
           4.2.4, FMI 3.0 2.3.3); exitInitializationMode loads the surface again */
        fmi2Status s = load_surface(inst);
        if (s != fmi2OK) return s;
        s = load_motion(inst); /* the body's offset at startTime follows its profile */
        if (s != fmi2OK) return s;
        D->initialized = D->dirty = true;
    }
    if (D->initialized && D->dirty) return compute(inst, model_time(inst));
    return fmi2OK;
}

void model_after_set(ModelInstance *inst, const VariableInfo *v, bool stepping) {
    if (v->causality != C_OUTPUT) D->dirty = true; /* an input, or a tunable parameter (k, c, mu) */
    if ((v->vr == vr_surface_file || v->vr == vr_motion_file) && !stepping)
        D->initialized = false; /* reload */
}

/* ---- life cycle ----------------------------------------------------------------------- */

fmi2Status model_exit_initialization(ModelInstance *inst) {
    fmi2Status s = load_surface(inst);
    if (s != fmi2OK) return s;
    s = load_motion(inst);
    if (s != fmi2OK) return s;
    D->initialized = true;
    return compute(inst, model_time(inst));
}

fmi2Status model_do_step(ModelInstance *inst, double h, long long n_done) {
    (void)n_done;
    /* Algebraic model: nothing to integrate; outputs at the step's end for the held inputs. */
    return compute(inst, model_time(inst) + h);
}
