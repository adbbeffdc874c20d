/*
 * MotionGenerator (Fig. 4): steers the reference (p_ref, q_ref) of the impedance controller
 * along the discrete path poses Γ.
 *
 * Each communication step h:
 *   1. target = path pose i shifted by delta_z along its z_U (into the body); before pose 0,
 *      first pose 0 lifted by approach_height along -z_U (no offset), reached in free space;
 *   2. a carrot pose moves straight towards the target, position and orientation (slerp)
 *      arriving together, at most v_max (m/s) and w_max (rad/s);
 *   3. the internal model θm follows the carrot by the damped pseudoinverse IK of eq. (5),
 *      Δθ = J_B^T (J_B J_B^T + ψ I)^-1 e_B with the space (base-aligned) Jacobian J_B at the
 *      probe and the pose error e_B in B, iterated (at most IK_MAX_ITER) and kept inside the
 *      joint limits; the outputs are p_ref, q_ref = FK(θm);
 *   4. the next pose becomes the target once the carrot has reached the current one and the
 *      ACTUAL probe's xy error in the frame of path pose i (no offset) is below
 *      switch_radius; after the last pose, done.
 * The carrot starts at FK(q0), the probe's initial pose (cosim sets q0 of both FMUs from one
 * IK solution). The switch needs only the actual position; the actual orientation input
 * (quat) is accepted and checked for the interface but does not enter the motion.
 * The reference moves at constant speed on each segment (speed steps at the poses); the
 * impedance loop filters it.
 */
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "model.h"
#include "panda_math.h"

#define CSV_HEADER "index,row,x_m,y_m,z_m,qw,qx,qy,qz"
#define REACHED_M 1e-9
#define REACHED_RAD 1e-9

/* ---- kinematics of the internal model --------------------------------------------------- */

static void fk(const double *theta, double *p, double *R) {
    double T[16];
    const double *arg[1] = {theta};
    double *res[3] = {p, R, T};
    double w[panda_fk_SZ_W + 1];
    long long iw[panda_fk_SZ_IW + 1];
    panda_fk(arg, res, iw, w, 0);
}

/* FK and the base-aligned Jacobian J_W at the probe in one evaluation (shared subexpressions). */
static void fk_jac(const double *theta, double *p, double *R, double *J_W) {
    const double *arg[1] = {theta};
    double *res[3] = {p, R, J_W};
    double w[panda_fkjac_SZ_W + 1];
    long long iw[panda_fkjac_SZ_IW + 1];
    panda_fkjac(arg, res, iw, w, 0);
}

static void joint_limits(double *lo, double *hi) {
    double *res[2] = {lo, hi};
    double w[panda_limits_SZ_W + 1];
    long long iw[panda_limits_SZ_IW + 1];
    panda_limits(NULL, res, iw, w, 0);
}

/* FK, its quaternion and J_W at θm, kept with the θm they belong to: each step's first IK
   iteration is at the θm the previous step's last one left (the carrot moved, θm did not), so
   it needs no kinematics; the cached values are those a new evaluation would give, bit for bit. */
static void kinematics(ModelData *d) {
    if (d->kin_valid && memcmp(d->kin_theta, d->theta, sizeof d->theta) == 0) return;
    fk_jac(d->theta, d->kin_p, d->kin_R, d->kin_J);
    pm_quat_from_R(d->kin_R, d->kin_q);
    memcpy(d->kin_theta, d->theta, sizeof d->theta);
    d->kin_valid = true;
}

/* Pose error (in B) from θm's probe pose to (p, q): [p - p(θ); R(θ) 2 vec(q(θ)^-1 ⊗ q)], from
   the kinematics at θm (d->kin_*). */
static double pose_error(ModelData *d, const double *p, const double *q, double *e) {
    double el[3], n = 0.0;
    int i, j;
    kinematics(d);
    pm_quat_error(d->kin_q, q, el);
    for (i = 0; i < 3; i++) {
        double s = 0.0;
        for (j = 0; j < 3; j++) s += d->kin_R[i + 3 * j] * el[j];
        e[i] = p[i] - d->kin_p[i];
        e[3 + i] = s;
    }
    for (i = 0; i < 6; i++) n += e[i] * e[i];
    return sqrt(n);
}

/* Eq. (5): θm follows the carrot (c_p, c_q); returns the remaining pose error (m, rad). */
static double ik_follow(ModelData *d) {
    double lo[NJ], hi[NJ], e[6], A[36], q[4], residual;
    const double *J = d->kin_J;
    int it, i, j, k;
    joint_limits(lo, hi);
    /* Every exit from this loop leaves θm as the last pose_error saw it, so that evaluation's
       pose is the output FK(θm) and its error the residual: the kinematics once per iteration, and
       not for the first one, at the θm the previous step left. */
    for (it = 0;; it++) {
        residual = pose_error(d, d->c_p, d->c_q, e);
        if (residual < IK_TOL || it == IK_MAX_ITER - 1) break;
        for (j = 0; j < 6; j++) /* the lower triangle: all pm_cholesky reads */
            for (i = j; i < 6; i++) {
                double s = 0.0;
                for (k = 0; k < NJ; k++) s += J[i + 6 * k] * J[j + 6 * k];
                A[i + 6 * j] = s + (i == j ? d->psi : 0.0);
            }
        if (!pm_cholesky(A, 6)) break; /* cannot happen for ψ > 0 */
        pm_chol_solve(A, 6, e);
        for (k = 0; k < NJ; k++) {
            double s = 0.0;
            for (i = 0; i < 6; i++) s += J[i + 6 * k] * e[i];
            d->theta[k] = pm_clamp(d->theta[k] + s, lo[k], hi[k]);
        }
    }
    memcpy(d->p_ref, d->kin_p, sizeof d->p_ref);
    memcpy(q, d->kin_q, sizeof q);
    pm_quat_follow(d->q_ref, q); /* no sign flips: a master may interpolate it */
    memcpy(d->q_ref, q, sizeof q);
    return residual;
}

/* ---- reference motion ------------------------------------------------------------------- */

/* Target of the current phase: pose i + delta_z along its z_U, or the approach pose. */
static void target(const ModelData *d, double *tp, double *tq) {
    const PathPose *P = &d->poses[d->index];
    double R[9], off = d->approaching ? -d->approach_height : d->delta_z;
    int i;
    pm_R_from_quat(P->q, R);
    for (i = 0; i < 3; i++) tp[i] = P->p[i] + off * R[i + 6]; /* column 3 = z_U in B */
    memcpy(tq, P->q, 4 * sizeof(double));
}

/* Move the carrot towards (tp, tq) over h; returns true once it is there. */
static bool move_carrot(ModelData *d, const double *tp, const double *tq, double h) {
    double dp[3], dist = 0.0, qi[4], r[4], vn, angle, T, frac;
    int i;
    for (i = 0; i < 3; i++) {
        dp[i] = tp[i] - d->c_p[i];
        dist += dp[i] * dp[i];
    }
    dist = sqrt(dist);
    qi[0] = d->c_q[0]; qi[1] = -d->c_q[1]; qi[2] = -d->c_q[2]; qi[3] = -d->c_q[3];
    pm_quat_mul(qi, tq, r);                     /* rotation from carrot to target, in carrot */
    if (r[0] < 0.0) { r[0] = -r[0]; r[1] = -r[1]; r[2] = -r[2]; r[3] = -r[3]; }
    vn = sqrt(r[1] * r[1] + r[2] * r[2] + r[3] * r[3]);
    angle = 2.0 * atan2(vn, r[0]);
    if (dist <= REACHED_M && angle <= REACHED_RAD) {
        memcpy(d->c_p, tp, 3 * sizeof(double));
        memcpy(d->c_q, tq, 4 * sizeof(double));
        return true;
    }
    T = dist / d->v_max;                        /* time to arrive at the speed bounds */
    if (angle / d->w_max > T) T = angle / d->w_max;
    frac = h >= T ? 1.0 : h / T;
    for (i = 0; i < 3; i++) d->c_p[i] += frac * dp[i];
    if (frac >= 1.0) {
        memcpy(d->c_q, tq, 4 * sizeof(double));
    } else if (vn > 0.0) {
        double half = 0.5 * frac * angle, s = sin(half) / vn, step[4], out[4];
        step[0] = cos(half); step[1] = s * r[1]; step[2] = s * r[2]; step[3] = s * r[3];
        pm_quat_mul(d->c_q, step, out);
        pm_quat_normalize(out);
        memcpy(d->c_q, out, sizeof out);
    }
    return frac >= 1.0;
}

/* xy error of the actual probe in the frame of path pose i (no offset). */
static double xy_error(const ModelData *d) {
    const PathPose *P = &d->poses[d->index];
    double R[9], x = 0.0, y = 0.0;
    int j;
    pm_R_from_quat(P->q, R);
    for (j = 0; j < 3; j++) {
        double dj = d->p[j] - P->p[j];
        x += R[j + 0] * dj;
        y += R[j + 3] * dj;
    }
    return sqrt(x * x + y * y);
}

/* ---- the path file ---------------------------------------------------------------------- */

static void free_path(ModelData *d) {
    free(d->poses);
    d->poses = NULL;
    d->n_poses = 0;
}

/* Parse one data line into a pose; on error writes a message (no allocation) and returns false. */
static bool parse_line(char *line, int expect_index, PathPose *out, char *msg, size_t msg_len) {
    double v[7];
    long idx = -1;
    char *s = line, *end;
    int field;
    for (field = 0; field < 9; field++) {
        while (*s == ' ' || *s == '\t') s++;
        errno = 0;
        if (field < 2) {
            long x = strtol(s, &end, 10);
            if (end == s || errno) {
                snprintf(msg, msg_len, "field %d is not an integer", field + 1);
                return false;
            }
            if (field == 0) idx = x;
        } else {
            v[field - 2] = strtod(s, &end);
            if (end == s) {
                snprintf(msg, msg_len, "field %d is not a number", field + 1);
                return false;
            }
            if (!isfinite(v[field - 2])) {
                snprintf(msg, msg_len, "field %d is NaN or infinite", field + 1);
                return false;
            }
        }
        s = end;
        while (*s == ' ' || *s == '\t') s++;
        if (field < 8) {
            if (*s != ',') {
                snprintf(msg, msg_len, "expected 9 comma-separated fields, got %d", field + 1);
                return false;
            }
            s++;
        } else if (*s != '\0') {
            snprintf(msg, msg_len, "expected 9 comma-separated fields, got more");
            return false;
        }
    }
    if (idx != expect_index) {
        snprintf(msg, msg_len, "index %ld, expected %d", idx, expect_index);
        return false;
    }
    {
        double n = sqrt(v[3] * v[3] + v[4] * v[4] + v[5] * v[5] + v[6] * v[6]);
        if (fabs(n - 1.0) > 1e-4) {
            snprintf(msg, msg_len, "quaternion norm %.6f is not 1", n);
            return false;
        }
        memcpy(out->p, v, 3 * sizeof(double));
        memcpy(out->q, &v[3], 4 * sizeof(double));
        pm_quat_normalize(out->q);
    }
    return true;
}

static void strip(char *line) {
    size_t n = strlen(line);
    while (n > 0 && (line[n - 1] == '\n' || line[n - 1] == '\r' || line[n - 1] == ' ' || line[n - 1] == '\t'))
        line[--n] = '\0';
}

static bool blank(const char *s) {
    for (; *s; s++)
        if (*s != ' ' && *s != '\t') return false;
    return true;
}

/* The path file opened for reading (a relative name: in the FMU's resources); NULL after an
   error was logged. */
static FILE *open_path_file(ModelInstance *inst) {
    ModelData *d = &inst->data;
    FILE *f;
    char *path = model_resolve_file(inst, d->path_file);
    if (!path) {
        logError(inst, "path_file '%s': out of memory", d->path_file);
        return NULL;
    }
    f = fopen(path, "r");
    if (!f) logError(inst, "path_file '%s': cannot open %s (%s)", d->path_file, path, strerror(errno));
    free(path);
    return f;
}

/* The first non-blank line must be CSV_HEADER, spaces ignored. */
static bool check_header(ModelInstance *inst, const char *line, int lineno) {
    char compact[1024];
    size_t i, k = 0;
    for (i = 0; line[i]; i++)
        if (line[i] != ' ') compact[k++] = line[i];
    compact[k] = '\0';
    if (strcmp(compact, CSV_HEADER) != 0) {
        logError(inst, "path_file '%s', line %d: header must be '%s', got '%.200s'", inst->data.path_file, lineno,
                 CSV_HEADER, line);
        return false;
    }
    return true;
}

/* One pose line appended to d->poses (grown by doubling; *cap its capacity). */
static bool append_pose(ModelInstance *inst, char *line, int lineno, int *cap) {
    ModelData *d = &inst->data;
    char msg[256];
    if (d->n_poses >= MAX_POSES) {
        logError(inst, "path_file '%s': more than %d poses", d->path_file, MAX_POSES);
        return false;
    }
    if (d->n_poses == *cap) {
        int ncap = *cap ? 2 * *cap : 64;
        PathPose *np = (PathPose *)realloc(d->poses, (size_t)ncap * sizeof *np);
        if (!np) {
            logError(inst, "path_file '%s': out of memory at line %d", d->path_file, lineno);
            return false;
        }
        d->poses = np;
        *cap = ncap;
    }
    if (!parse_line(line, d->n_poses, &d->poses[d->n_poses], msg, sizeof msg)) {
        logError(inst, "path_file '%s', line %d (path row %d): %s", d->path_file, lineno, d->n_poses, msg);
        return false;
    }
    d->poses[d->n_poses].line = lineno;
    d->n_poses++;
    return true;
}

static fmi2Status load_path(ModelInstance *inst) {
    ModelData *d = &inst->data;
    char line[1024];
    FILE *f;
    int cap = 0, lineno = 0;
    bool header = false;
    free_path(d);
    if (!d->path_file || !d->path_file[0]) return fmi2OK; /* no path: hold the start pose */
    if (!(f = open_path_file(inst))) return fmi2Error;
    while (fgets(line, sizeof line, f)) {
        lineno++;
        if (!strchr(line, '\n') && !feof(f)) {
            logError(inst, "path_file '%s', line %d: line longer than %d characters", d->path_file,
                     lineno, (int)sizeof line - 2);
            goto fail;
        }
        strip(line);
        if (blank(line)) continue;
        if (!header) {
            if (!check_header(inst, line, lineno)) goto fail;
            header = true;
        } else if (!append_pose(inst, line, lineno, &cap)) {
            goto fail;
        }
    }
    if (ferror(f)) {
        logError(inst, "path_file '%s': read error at line %d", d->path_file, lineno + 1);
        goto fail;
    }
    fclose(f);
    if (!header || d->n_poses == 0) {
        if (!header) logError(inst, "path_file '%s': file is empty (no header '%s')", d->path_file, CSV_HEADER);
        else logError(inst, "path_file '%s': no poses after the header", d->path_file);
        free_path(d);
        return fmi2Error;
    }
    return fmi2OK;
fail:
    fclose(f);
    free_path(d);
    return fmi2Error;
}

/* ---- FMI model interface ---------------------------------------------------------------- */

/* The ranges are checked when each parameter is set (models/variables.py). */

fmi2Status model_before_get(ModelInstance *inst, const VariableInfo *v, bool initializing) {
    ModelData *d = &inst->data;
    if (!d->initialized && 
        ((unsigned)(v->vr - vr_p_ref) < 3u || (unsigned)(v->vr - vr_q_ref) < 4u)) { /* before exitInitializationMode: FK(q0) */
        double R[9];
        fk(d->q0, d->p_ref, R);
        pm_quat_from_R(R, d->q_ref);
    }
    if (!d->initialized && initializing &&
        (v->vr == vr_index || v->vr == vr_done || v->vr == vr_e_xy)) {
        /* the initial unknowns from the path and the actual pose set so far, as
           exitInitializationMode makes them (FMI 2.0 4.2.4, FMI 3.0 2.3.3) */
        if (!d->init_path_loaded) {
            if (load_path(inst) != fmi2OK) return fmi2Error;
            d->init_path_loaded = true;
        }
        d->index = 0;
        d->done = d->n_poses == 0;
        d->e_xy = d->n_poses ? xy_error(d) : 0.0;
    }
    return fmi2OK;
}

void model_after_set(ModelInstance *inst, const VariableInfo *v, bool stepping) {
    (void)stepping;
    if (v->vr == vr_path_file) inst->data.init_path_loaded = false; /* read again when needed */
}

fmi2Status model_exit_initialization(ModelInstance *inst) {
    ModelData *d = &inst->data;
    double R[9];
    if (load_path(inst) != fmi2OK) return fmi2Error;
    memcpy(d->theta, d->q0, sizeof d->theta);
    d->kin_valid = false;
    fk(d->theta, d->c_p, R);
    pm_quat_from_R(R, d->c_q);
    memcpy(d->p_ref, d->c_p, sizeof d->p_ref);
    memcpy(d->q_ref, d->c_q, sizeof d->q_ref);
    d->index = 0;
    d->approaching = true;
    d->done = d->n_poses == 0;
    d->done_steps = d->done ? 0 : -1;
    d->e_xy = d->n_poses ? xy_error(d) : 0.0;
    d->initialized = true;
    return fmi2OK;
}

/* The stop rule: done for stop_delay (whole steps of h) at the end of this step, the step that
   completes count n_done + 1 (n_done: the steps completed before it). Rounded as the project's master
   counts the delay's steps. */
static fmi2Status after_step(ModelInstance *inst, double h, long long n_done) {
    ModelData *d = &inst->data;
    if (d->done && d->done_steps < 0) d->done_steps = n_done + 1;
    if (d->done && d->stop_delay >= 0.0 && n_done + 1 - d->done_steps >= llround(d->stop_delay / h))
        model_request_termination(inst);
    return fmi2OK;
}

static fmi2Status step(ModelInstance *inst, double h);

fmi2Status model_do_step(ModelInstance *inst, double h, long long n_done) {
    fmi2Status s = step(inst, h);
    return s > fmi2Warning ? s : after_step(inst, h, n_done);
}

static fmi2Status step(ModelInstance *inst, double h) {
    ModelData *d = &inst->data;
    double tp[3], tq[4], residual;
    bool arrived;
    if (d->n_poses == 0) return fmi2OK; /* no path: the reference stays at FK(q0) */
    target(d, tp, tq);
    arrived = move_carrot(d, tp, tq, h);
    residual = ik_follow(d);
    if (residual > IK_LOST) {
        /* the carrot moves by v_max h per step, IK follows within micrometres: a residual this
           large means the internal model cannot reach the pose (workspace or joint limits) */
        logError(inst, "path pose %d (path_file '%s', line %d) is out of reach: the internal model "
                 "stays %.1f mm/mrad from the reference at t = %g s", d->index, d->path_file,
                 d->poses[d->index].line, 1e3 * residual, model_time(inst));
        return fmi2Error;
    }
    d->e_xy = xy_error(d);
    if (d->done || !arrived) return fmi2OK;
    if (d->approaching) {
        d->approaching = false; /* descend onto pose 0 (with delta_z) next */
    } else if (d->e_xy < d->switch_radius) {
        if (d->index + 1 < d->n_poses) {
            d->index++;
            d->e_xy = xy_error(d);
        } else {
            d->done = true;
        }
    }
    return fmi2OK;
}

void model_free(ModelInstance *inst) {
    ModelData *d = &inst->data;
    free_path(d);
}
