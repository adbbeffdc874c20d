/*
 * The real robot's chain around the impedance controller (robust_core.params.RobotParams):
 * a reproducible Gaussian noise source, the joint friction of Gaz et al. (IEEE RA-L 2019),
 * the joint position stops, the gravity torque of the robot's own (wrong) tool model, and the
 * wrench the robot estimates from its joint torque sensors. Self-contained functions on plain
 * arrays (column-major 6x7 Jacobians as CasADi writes them); no allocation, no I/O.
 */
#ifndef PANDA_CHAIN_H
#define PANDA_CHAIN_H

#include <math.h>
#include <stdbool.h>
#include <stdint.h>

#include "panda_dynamics.h"
#include "panda_math.h"

/* ---- reproducible noise: splitmix64 (Steele, Lea, Flood 2014) + Box-Muller ---------------- */

typedef struct {
    uint64_t state;
    double spare;
    bool has_spare;
} PcRng;

static inline void pc_rng_seed(PcRng *r, uint64_t seed) {
    r->state = seed * 0x9E3779B97F4A7C15ULL + 0x2545F4914F6CDD1DULL;
    r->has_spare = false;
    r->spare = 0.0;
}

static inline uint64_t pc_rng_next(PcRng *r) {
    uint64_t z = (r->state += 0x9E3779B97F4A7C15ULL);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
    return z ^ (z >> 31);
}

/* uniform in (0, 1]: never 0, so log() below is finite */
static inline double pc_rng_uniform(PcRng *r) {
    return ((double)(pc_rng_next(r) >> 11) + 1.0) * (1.0 / 9007199254740992.0);
}

/* standard normal (Box-Muller, both variates used) */
static inline double pc_rng_normal(PcRng *r) {
    double u1, u2, rad;
    if (r->has_spare) {
        r->has_spare = false;
        return r->spare;
    }
    u1 = pc_rng_uniform(r);
    u2 = pc_rng_uniform(r);
    rad = sqrt(-2.0 * log(u1));
    r->spare = rad * sin(6.283185307179586 * u2);
    r->has_spare = true;
    return rad * cos(6.283185307179586 * u2);
}

/* ---- joint friction and stops ---------------------------------------------------------- */

/* τ_f (7) of Gaz et al. 2019 at dq, times scale: the torque the joint loses,
   (M + A) ddq + C dq + g + τ_f = τ + J^T F_ext. */
static inline void pc_friction(const double *dq, double scale, double *tau_f) {
    const double *arg[1] = {dq};
    double *res[1] = {tau_f};
    double w[panda_friction_SZ_W + 1];
    long long iw[panda_friction_SZ_IW + 1];
    int j;
    panda_friction(arg, res, iw, w, 0);
    for (j = 0; j < 7; j++) tau_f[j] *= scale;
}

/* Inelastic stops at the URDF limits: a joint past a limit is put on it and its velocity into
   the limit removed. Returns the number of joints held at a stop. */
static inline int pc_joint_stops(double *q, double *dq) {
    double qmin[7], qmax[7];
    double *res[2] = {qmin, qmax};
    double w[panda_limits_SZ_W + 1];
    long long iw[panda_limits_SZ_IW + 1];
    int j, n = 0;
    panda_limits(NULL, res, iw, w, 0);
    for (j = 0; j < 7; j++) {
        if (q[j] > qmax[j]) {
            q[j] = qmax[j];
            if (dq[j] > 0.0) dq[j] = 0.0;
            n++;
        } else if (q[j] < qmin[j]) {
            q[j] = qmin[j];
            if (dq[j] < 0.0) dq[j] = 0.0;
            n++;
        }
    }
    return n;
}

/* ---- the robot's tool model ------------------------------------------------------------ */

/* Δg = ĝ(q) - g(q) (7): gravity torque of the robot's tool model (mass m + dm, COM c + dc in F)
   minus that of the real tool (m, c compiled in, panda_tool). A point load of mass m at x needs
   τ = J_x^T (0, 0, m g) with J_x = J_W shifted from the probe origin p_U to x, i.e.
   τ = J_W^T [f; (x - p_U) × f]. J_W (6x7, at p_U, world-aligned), p_U (3), T_B_F (row-major). */
static inline void pc_tool_gravity_error(const double *J_W, const double *p_U, const double *T_B_F,
                                         double dm, const double *dc, double *dg) {
    double m, c[3], mass_res[1], *res[2] = {mass_res, c};
    double w[panda_tool_SZ_W + 1], r[3], fz_hat, fz, wr[6];
    long long iw[panda_tool_SZ_IW + 1];
    int i, j;
    panda_tool(NULL, res, iw, w, 0);
    m = mass_res[0];
    fz = m * PANDA_GRAVITY_M_PER_S2;
    fz_hat = (m + dm) * PANDA_GRAVITY_M_PER_S2;
    /* moment about p_U of the two loads: Σ ± (x - p_U) × (0, 0, f) = (r_y f, -r_x f, 0) */
    wr[0] = 0.0;
    wr[1] = 0.0;
    wr[2] = fz_hat - fz;
    wr[3] = wr[4] = wr[5] = 0.0;
    for (i = 0; i < 3; i++) { /* model load: x̂ = p_F + R_F (c + dc) */
        double s = T_B_F[4 * i + 3] - p_U[i];
        for (j = 0; j < 3; j++) s += T_B_F[4 * i + j] * (c[j] + dc[j]);
        r[i] = s;
    }
    wr[3] += r[1] * fz_hat;
    wr[4] -= r[0] * fz_hat;
    for (i = 0; i < 3; i++) { /* real load: x = p_F + R_F c */
        double s = T_B_F[4 * i + 3] - p_U[i];
        for (j = 0; j < 3; j++) s += T_B_F[4 * i + j] * c[j];
        r[i] = s;
    }
    wr[3] -= r[1] * fz;
    wr[4] += r[0] * fz;
    for (j = 0; j < 7; j++) {
        double s = 0.0;
        for (i = 0; i < 6; i++) s += J_W[i + 6 * j] * wr[i];
        dg[j] = s;
    }
}

/* ---- the wrench estimate --------------------------------------------------------------- */

/* F (n x 6, one wrench after the other): the wrenches on the probe at p_U, world-aligned, that
   best explain each of the n external joint torque vectors tau_ext (n x 7) in least squares:
   F = pinv(J_W^T) tau_ext = (J_W J_W^T)^-1 J_W tau_ext (the 7-joint arm: J_W^T has full column
   rank away from singularities). J_W J_W^T is factored once for all n; each wrench gets the same
   operations as if it were solved alone. False at a singularity (then every F is left zero). */
static inline bool pc_wrenches_from_torques(const double *J_W, int n, const double *tau_ext, double *F) {
    double A[36];
    int i, j, k, r;
    for (j = 0; j < 6; j++)
        for (i = 0; i < 6; i++) {
            double s = 0.0;
            for (k = 0; k < 7; k++) s += J_W[i + 6 * k] * J_W[j + 6 * k];
            A[i + 6 * j] = s;
        }
    for (r = 0; r < n; r++)
        for (i = 0; i < 6; i++) {
            double s = 0.0;
            for (k = 0; k < 7; k++) s += J_W[i + 6 * k] * tau_ext[7 * r + k];
            F[6 * r + i] = s;
        }
    if (!pm_cholesky(A, 6)) {
        for (i = 0; i < 6 * n; i++) F[i] = 0.0;
        return false;
    }
    for (r = 0; r < n; r++) pm_chol_solve(A, 6, &F[6 * r]);
    return true;
}

#endif
