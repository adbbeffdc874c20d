/*
 * Kd critical for the Cartesian inertia Λ (PandaImpedance's damping_mode 1), the one
 * implementation of it: model.c includes this header, and analysis.loop.kd_critical compiles the
 * same file (robust_core.native, with CRITICAL_DAMPING_LIBRARY defined) and calls
 * robust_critical_damping, so the FMU and the analysis damp with the same code.
 *
 * D = Λ^(1/2) (2ζ K_n^(1/2)) Λ^(1/2), K_n = Λ^(-1/2) Kc Λ^(-1/2) (symmetric roots), computed
 * without matrix square roots of Λ: with Λ^-1 = C C^T (Cholesky) and S = C^T Kc C = W Ω² W^T,
 * Φ = C W are the modes (Φ^T Λ Φ = I, Φ^T Kc Φ = Ω²) and the same D is
 * Λ Φ (2ζΩ) Φ^T Λ = C^-T W (2ζΩ) W^T C^-1, so that Λ ẍ + D ẋ + Kc x = 0 has every mode at
 * damping ratio ζ. Matrices are 6x6 column-major.
 */
#ifndef CRITICAL_DAMPING_H
#define CRITICAL_DAMPING_H

#include <math.h>
#include <stdbool.h>
#include <string.h>

#include "panda_math.h"

/* In place: Λ^-1 (lower triangle read) -> its lower Cholesky factor C (upper triangle zeroed),
   regularised by 1e-9 on the diagonal where Λ^-1 loses rank (a singular posture). false if even
   that is not positive definite. */
static inline bool cd_factor(double *C) {
    double A[36];
    int i, j;
    memcpy(A, C, sizeof A);
    if (!pm_cholesky(C, 6)) {
        for (j = 0; j < 6; j++)
            for (i = j; i < 6; i++) C[i + 6 * j] = A[i + 6 * j] + (i == j ? 1e-9 : 0.0);
        if (!pm_cholesky(C, 6)) return false;
    }
    for (i = 0; i < 6; i++)
        for (j = i + 1; j < 6; j++) C[i + 6 * j] = 0.0;
    return true;
}

/* Keep the modes' basis G (columns) orthonormal against rounding over many ticks (modified
   Gram-Schmidt). */
static inline void cd_orthonormalise(double *G) {
    int i, j, k;
    for (j = 0; j < 6; j++) {
        double n = 0.0;
        for (k = 0; k < j; k++) {
            double dot = 0.0;
            for (i = 0; i < 6; i++) dot += G[i + 6 * k] * G[i + 6 * j];
            for (i = 0; i < 6; i++) G[i + 6 * j] -= dot * G[i + 6 * k];
        }
        for (i = 0; i < 6; i++) n += G[i + 6 * j] * G[i + 6 * j];
        n = sqrt(n);
        for (i = 0; i < 6; i++) G[i + 6 * j] /= n;
    }
}

/* D for the stiffness diag(Kc) (N/m, Nm/rad) and ratio zeta, given C (cd_factor of Λ^-1). W: the
   modal basis, in and out: the eigenvectors change little from one controller tick to the next,
   so the Jacobi sweeps start from the previous ones (the identity for a first call). */
static inline void cd_damping(const double *C, const double *Kc, double zeta, double *W, double *D) {
    double S[36], T[36], V[36], lam[6], f[6], G[36];
    int i, j, k;
    /* S = C^T Kc C, then T = W^T S W in the previous modal basis */
    for (j = 0; j < 6; j++)
        for (i = 0; i < 6; i++) {
            double s = 0.0;
            for (k = 0; k < 6; k++) s += C[k + 6 * i] * Kc[k] * C[k + 6 * j];
            S[i + 6 * j] = s;
        }
    pm_matmul(S, W, 6, 6, 6, G);
    for (j = 0; j < 6; j++)
        for (i = 0; i < 6; i++) {
            double s = 0.0;
            for (k = 0; k < 6; k++) s += W[k + 6 * i] * G[k + 6 * j];
            T[i + 6 * j] = s;
        }
    pm_sym_eig(T, 6, lam, V);
    pm_matmul(W, V, 6, 6, 6, G);
    cd_orthonormalise(G);
    memcpy(W, G, sizeof G);
    /* G = C^-T W (solve C^T g = w per column), D = G diag(2ζ ω) G^T */
    for (j = 0; j < 6; j++) pm_backward(C, 6, &G[6 * j]);
    for (i = 0; i < 6; i++) f[i] = 2.0 * zeta * sqrt(lam[i] > 0.0 ? lam[i] : 0.0);
    for (j = 0; j < 6; j++)
        for (i = 0; i < 6; i++) {
            double s = 0.0;
            for (k = 0; k < 6; k++) s += G[i + 6 * k] * f[k] * G[j + 6 * k];
            D[i + 6 * j] = s;
        }
}

#ifdef CRITICAL_DAMPING_LIBRARY
/* For analysis.loop.kd_critical: D (6x6) for Λ^-1 (6x6, lower triangle read), Kc (6) and zeta,
   from the identity basis. 0 when Λ^-1 is not positive definite (D untouched), else 1. */
int robust_critical_damping(const double *lambda_inv, const double *Kc, double zeta, double *D) {
    double C[36], W[36];
    int i;
    memcpy(C, lambda_inv, sizeof C);
    if (!cd_factor(C)) return 0;
    memset(W, 0, sizeof W);
    for (i = 0; i < 6; i++) W[i + 6 * i] = 1.0;
    cd_damping(C, Kc, zeta, W, D);
    return 1;
}
#endif

#endif
