/*
 * PandaImpedance: the 7-DoF Franka Panda with the ultrasound tool, its 1 kHz Cartesian
 * impedance controller of eq. (6) in the probe frame U, and the robot's own gravity
 * compensation. The variables are generated from models/variables.py.
 */
#ifndef PANDA_IMPEDANCE_CONFIG_H
#define PANDA_IMPEDANCE_CONFIG_H

#include <stdbool.h>

#include "panda_dynamics.h"
#include "panda_chain.h"

#include "model_variables.h" /* generated from models/variables.py */

#define NJ 7

typedef struct {
    MODEL_VARIABLE_FIELDS
    double q_ref_unit[4];        /* q_ref normalised at each doStep; the input reads back as set */
    /* state */
    /* q, dq: outputs (MODEL_VARIABLE_FIELDS) */
    double tau_r_prev[NJ];       /* last commanded τ_r (without gravity), for the rate limit */
    double tau_r_pending[NJ];    /* torque_delay 1: τ_r computed at the last tick, applied at this one */
    double ddq[NJ];              /* joint acceleration of the last plant substep (link-side torque) */
    double tau_noise[NJ];        /* torque sensors' noise drawn at the last controller tick */
    PcRng rng;                   /* the noise source, seeded by noise_seed */
    double F_est_U[6];           /* the robot's wrench estimate in U before rounding and offset */
    double F_offset_U[6];        /* force_offset_removed: the estimate at the start, subtracted */
    double F_zU_est_obs[2];      /* z of the estimate in U per friction_link_side (0, 1), before
                                    rounding and offset: the observation branches */
    double F_zU_offset_obs[2];   /* the same at the start: each branch's offset if removed */
    double W_modes[36];          /* damping_mode 1: last modal basis, warm start of Jacobi */
    /* kinematics and dynamics at (q, dq), from panda_ctrl (CasADi, column-major); the probe
       position is the output p */
    double R_U[9], J_U[6 * NJ], J_W[6 * NJ], M[NJ * NJ], Cdq[NJ], g[NJ];
    double w_ctrl[panda_ctrl_SZ_W + 1];
    long long iw_ctrl[panda_ctrl_SZ_IW + 1];
    bool initialized;
    bool T_B_F_valid;            /* T_B_F computed for the current q */
} ModelData;

/* No HAS_AFTER_SET: inputs are read at the next doStep (zero-order hold). */

#endif
