/*
 * PandaImpedance: the Panda plant and its Cartesian impedance controller (Section II.C).
 *
 * Plant: rigid-body dynamics of the Panda URDF with the tool (CasADi-generated C of
 * models/codegen_panda.py), plus a reflected rotor inertia (joint_armature) on the diagonal:
 *     (M(q) + A) ddq + C(q,dq) dq + g(q) = tau + J_W(q)^T F_ext,
 * integrated by semi-implicit Euler, dq += hs ddq, q += hs dq, in equal substeps hs of at most
 * plant_step (default 1 ms = control_period): each stretch between controller updates (a whole
 * control period when h >= control_period, else the communication step h) is cut into
 * ceil(stretch / plant_step - 1e-9) substeps, so controller instants always fall on substep
 * boundaries. M, C dq, g and J_W^T F_ext are re-evaluated at every substep; F_ext is the
 * communication step's held input.
 * The robot compensates gravity itself (as the real Panda does), so tau = τ_r + g(q) and the
 * controller's τ_r excludes gravity. The tool (mass, COM, frame U) is compiled in from
 * robust_core.params.ToolParams by the code generator; the controller's model equals the plant.
 *
 * Controller, at the multiples of control_period counted from the start time, whatever the
 * communication step h (h a whole multiple of control_period, or control_period a whole
 * multiple of h); its torque is held in between (zero-order hold), eq. (6) in U:
 *     e_U   = [R^T (p_ref - p); 2 vec(quat^-1 ⊗ q_ref)]          (towards the reference)
 *     x'_U  = [ṗ_U; ω_U] = J_U dq
 *     F_U   = Kc e_U - Kd x'_U                                   (eq. 6, Kc of eq. 7)
 *     τ_r   = J_U^T F_U + N (k_ns (q0 - q) - 2 sqrt(k_ns) dq) + C(q,dq) dq
 *     N     = I - J_U^T (J_U J_U^T + ε I)^-1 J_U                 (franka_ros' nullspace term)
 * (this law is generated from models/panda_symbolic.py, the one the analysis linearises; ε =
 * PANDA_NULLSPACE_REGULARISATION keeps N defined at a singularity)
 * Kd, damping_mode 0: eq. (8), Kd = diag(2 sqrt(Kc)) (critical only for unit inertia);
 *     damping_mode 1: critical for the actual Cartesian inertia Λ = (J_U (M+A)^-1 J_U^T)^-1,
 *     D = Λ^(1/2) (2 ζ K_n^(1/2)) Λ^(1/2) with K_n = Λ^(-1/2) Kc Λ^(-1/2) (symmetric roots), so
 *     that Λ ẍ + D ẋ + Kc x = 0 has every mode at damping ratio ζ (critical_damping.h, the one
 *     implementation, which analysis.loop.kd_critical runs too).
 * Then the torque-rate limit on τ_r (tau_rate_max * period per tick, as franka_ros'
 * saturateTorqueRate) and the joint torque limits on tau = τ_r + g.
 *
 * The robot's chain (robust_core.params.RobotParams, functions in panda_chain.h), each switchable:
 * - torque_delay 1: the τ_r computed from the state at tick k is applied from tick k+1 (the FCI
 *   loop's one-cycle delay, as analysis/loop.py's sampled loop); the robot adds its gravity
 *   compensation at the state it applies the torque in.
 * - friction_scale: the residual r(dq) = friction_scale * τ_Gaz(dq) of the robot's own friction
 *   compensation, τ_Gaz the joint friction identified by Gaz et al. (IEEE RA-L 2019), in the plant
 *   as (M + A) ddq + C dq + g + r = tau + J_W^T F_ext. Derivation (sources: robust_core.uncertainty's
 *   robot.friction_scale entry). The real joint: motor and gear friction τ_fm before the link-side
 *   torque sensor, τ_J = τ_motor - A ddq - τ_fm, and bearing friction τ_fl after it,
 *   M ddq + C dq + g + τ_fl = τ_J + J_W^T F_ext. The user's torque is "desired joint-level torques
 *   without gravity and friction" (libfranka, franka::Torques); the robot adds its gravity model and
 *   its friction compensation τ̂_f (its own model, unpublished) and closes its torque loop on the
 *   link-side sensors; nobody can send torques without them (libfranka issue #9, maintainer). What
 *   the link feels beyond the commanded torque is therefore only the residual
 *   r = (τ_fm + τ_fl - τ̂_f), the part the loop and the model leave, not the full friction: reported
 *   as too weak compensation at low speed (franka_ros issue #249), and Gaz et al.'s τ_Gaz, identified
 *   from a robot running this compensation, is read as that residual (FrankaEmikaPandaDynModel
 *   issue #6: 1-2 orders below other arms' friction). Neither τ_fm, τ_fl nor τ̂_f is published, so
 *   only r is a parameter: its scale is an epistemic interval (UNCERTAIN). Where r sits relative to
 *   the sensors is a branch (friction_link_side, below): what the sensors see follows from it.
 * - joint_limits: inelastic stops at the URDF (datasheet) joint limits.
 * - tool_mass_error, tool_com_error: the robot's tool model (ĝ = g + Δg) differs from the real
 *   tool; it is used for the gravity compensation, tau = τ_r + ĝ(q), and for the wrench estimate.
 *
 * F_true: the wrench the probe EXERTS on the environment (= -F_ext), at the probe origin,
 * expressed in U (ground truth). F_meas: what the robot reports, quantised to force_resolution;
 * pushing into the body along z_U gives F_meas[3] > 0 (the paper's F_zU of eq. 9).
 * force_estimate 0: F_meas = F_true rounded. force_estimate 1 (the Panda's estimate): the
 * link-side torque sensors read, with the residual r (τ_f below) on the link side of the sensor
 * (friction_link_side 1: bearing side, after the sensor), τ_J = tau - A ddq = M ddq + C dq + g +
 * τ_f - J_W^T F_ext: the sensors carry the torque that r then takes away, and the estimate inherits
 * -τ_f; with r on the motor side (friction_link_side 0: the torque loop's shortfall, before the
 * sensor), τ_J = tau - A ddq - τ_f is exactly what the link gets and the estimate loses the
 * -τ_f term below, plus bias and 1 kHz
 * white noise (tau_sensor_noise, seeded by noise_seed: bit-reproducible), quantised to
 * tau_sensor_resolution; the robot subtracts its model, τ̂_ext = M ddq + C dq + ĝ - τ_J,meas =
 * J_W^T F_ext + Δg - τ_f - (τ_J,meas - τ_J) (its link model M, C equals the plant's; only the
 * tool differs, and its inertia error is neglected), and maps it to the probe through
 * pinv(J_W^T): F̂ = (J_W J_W^T)^-1 J_W τ̂_ext. force_offset_removed: the estimate at the start
 * (exitInitializationMode, at rest in free space) is subtracted from every later one, as a user
 * zeroes the wrench before a task; the sensor offsets and the tool-model error then act only
 * through how their map changes with the posture.
 *
 * Observation branches (robust_core.params.OBSERVATION_BRANCH_KEYS): friction_link_side and
 * force_offset_removed change what the robot REPORTS and nothing it does. Derivation, from the
 * code below: friction_link_side is read only in estimate_wrenches (f_seen: whether the sensors
 * carry r); the plant always feels r (plant_substep reads friction_scale alone: r is by
 * definition the residual the link feels, the branch only says which side of the sensor it
 * acts on). force_offset_removed is read only in start_state, to fill F_offset_U, which only
 * F_meas reads. Neither the controller (control: state, references, Kc, Kd), the torque
 * (apply_torque: ĝ from the tool model, not the estimate), the noise draws (one per joint per
 * tick, whatever the branch) nor the plant reads F_meas, F_est_U or F_offset_U; and no other FMU
 * does (cosim/system.py CONNECTIONS: Contact reads p, quat, v, w; Motion p, quat). So q, dq,
 * tau, p, quat, F_ext (and every other output) are the same for every value of the two, bit for
 * bit, and each combination's F_meas is a function of that one trajectory, its noise draws and
 * the combination. F_zU_obs[1 + 2 o + s] (o = force_offset_removed, s = friction_link_side) is
 * F_meas[3] as a run with (o, s) set would report it: both sides' estimates from the same
 * tau_ext terms (one J_W J_W^T factorisation, the same operations per side), each side's start
 * estimate as its offset, the same rounding; so one co-simulation serves all four branches
 * (tests/test_observation_branches.py compares it with the four runs, bit for bit). A new
 * parameter that acts on the estimate only may join them; one that acts on the link may not.
 */
#include <math.h>
#include <string.h>

#include "critical_damping.h"
#include "model.h"
#include "panda_math.h"

/* ---- kinematics, dynamics and outputs ------------------------------------------------- */

static void eval_ctrl(ModelData *d) {
    const double *arg[2] = {d->q, d->dq};
    double *res[7] = {d->p, d->R_U, d->J_U, d->J_W, d->M, d->Cdq, d->g};
    panda_ctrl(arg, res, d->iw_ctrl, d->w_ctrl, 0);
    d->T_B_F_valid = false;
}

static double quantise(double x, double r) {
    return r > 0.0 ? r * floor(x / r + 0.5) : x;
}

static void update_T_B_F(ModelData *d);

static bool tool_model_differs(const ModelData *d) {
    return d->tool_mass_error != 0.0 || d->tool_com_error[0] != 0.0 || d->tool_com_error[1] != 0.0 ||
           d->tool_com_error[2] != 0.0;
}

/* Δg = ĝ - g at the current state (zero when the robot's tool model is right). */
static void tool_gravity_error(ModelData *d, double *dg) {
    if (!tool_model_differs(d)) {
        memset(dg, 0, NJ * sizeof *dg);
        return;
    }
    if (!d->T_B_F_valid) update_T_B_F(d);
    pc_tool_gravity_error(d->J_W, d->p, d->T_B_F, d->tool_mass_error, d->tool_com_error, dg);
}

/* The wrench on the probe (at p, world-aligned) that the robot estimates from its joint torque
   sensors and its model (see the file comment), F_hat[s] with the friction residual on either
   side of the sensors (s = friction_link_side: 0 motor side, 1 link side), both from the one
   state, noise draw and sensor reading: the observation branches; false at a singularity. */
static bool estimate_wrenches(ModelData *d, double F_hat[2][6]) {
    double tau_f[NJ], dg[NJ], tau_ext[2][NJ];
    int i, j, s;
    pc_friction(d->dq, d->friction_scale, tau_f);
    tool_gravity_error(d, dg);
    for (j = 0; j < NJ; j++) {
        double ext = 0.0;
        for (i = 0; i < 6; i++) ext += d->J_W[i + 6 * j] * d->F_ext[i];
        for (s = 0; s < 2; s++) {
            double tj, tj_meas, f_seen = s ? tau_f[j] : 0.0;
            /* link-side torque; motor-side friction is lost before the sensor */
            tj = d->tau[j] - d->joint_armature[j] * d->ddq[j] - (tau_f[j] - f_seen);
            tj_meas = quantise(tj + d->tau_sensor_bias[j] + d->tau_noise[j], d->tau_sensor_resolution);
            tau_ext[s][j] = ext + dg[j] - f_seen - (tj_meas - tj);
        }
    }
    return pc_wrenches_from_torques(d->J_W, 2, &tau_ext[0][0], &F_hat[0][0]);
}

/* F_zU_obs[1 + 2 o + s] (o = force_offset_removed, s = friction_link_side): the z_U force each
   branch would report, from F_zU_est_obs and the start's F_zU_offset_obs, with F_meas's
   arithmetic (its offset 0 when not removed, as F_offset_U is then). */
static void report_observations(ModelData *d) {
    int o, s;
    for (o = 0; o < 2; o++)
        for (s = 0; s < 2; s++)
            d->F_zU_obs[2 * o + s] = quantise(d->F_zU_est_obs[s] - (o ? d->F_zU_offset_obs[s] : 0.0),
                                              d->force_resolution);
}

/* Outputs that depend on the state and the held F_ext: pose, twist, true and reported wrench. */
static void update_outputs(ModelData *d) {
    double F_side[2][6], *F_hat = F_side[d->friction_link_side ? 1 : 0];
    int i, j, s;
    double q[4];
    pm_quat_from_R(d->R_U, q);
    pm_quat_follow(d->quat, q); /* the hemisphere of the previous output: no sign flips */
    memcpy(d->quat, q, sizeof q);
    for (i = 0; i < 3; i++) {
        double sv = 0.0, sw = 0.0;
        for (j = 0; j < NJ; j++) {
            sv += d->J_W[i + 6 * j] * d->dq[j];
            sw += d->J_W[i + 3 + 6 * j] * d->dq[j];
        }
        d->v[i] = sv;
        d->w[i] = sw;
    }
    if (d->force_estimate != 1 || !estimate_wrenches(d, F_side)) {
        memcpy(F_side[0], d->F_ext, sizeof F_side[0]);
        memcpy(F_side[1], d->F_ext, sizeof F_side[1]);
    }
    for (i = 0; i < 3; i++) { /* R^T (-f), R^T (-n): column i of R dotted */
        double f = 0.0, n = 0.0, fh = 0.0, nh = 0.0;
        for (j = 0; j < 3; j++) {
            f -= d->R_U[j + 3 * i] * d->F_ext[j];
            n -= d->R_U[j + 3 * i] * d->F_ext[3 + j];
            fh -= d->R_U[j + 3 * i] * F_hat[j];
            nh -= d->R_U[j + 3 * i] * F_hat[3 + j];
        }
        d->F_true[i] = f;
        d->F_true[3 + i] = n;
        d->F_est_U[i] = fh;
        d->F_est_U[3 + i] = nh;
        d->F_meas[i] = quantise(fh - d->F_offset_U[i], d->force_resolution);
        d->F_meas[3 + i] = quantise(nh - d->F_offset_U[3 + i], d->force_resolution);
    }
    for (s = 0; s < 2; s++) { /* as fh of i = 2 above, for either side */
        double fz = 0.0;
        for (j = 0; j < 3; j++) fz -= d->R_U[j + 3 * 2] * F_side[s][j];
        d->F_zU_est_obs[s] = fz;
    }
    report_observations(d);
}

static void update_T_B_F(ModelData *d) {
    double p[3], R[9], T[16];
    const double *arg[1] = {d->q};
    double *res[3] = {p, R, T};
    double w[panda_fk_SZ_W + 1];
    long long iw[panda_fk_SZ_IW + 1];
    int r, c;
    panda_fk(arg, res, iw, w, 0);
    for (r = 0; r < 4; r++)
        for (c = 0; c < 4; c++) d->T_B_F[4 * r + c] = T[r + 4 * c]; /* row-major out */
    d->T_B_F_valid = true;
}

/* ---- controller ----------------------------------------------------------------------- */

/* C = lower Cholesky factor of Λ^-1 = J_U (M+A)^-1 J_U^T (cd_factor: upper triangle zeroed,
   regularised at a singularity), with X = Lm^-1 J_U^T, Λ^-1 = X^T X. false if not positive
   definite. */
static bool lambda_inverse_factor(const ModelData *d, const double *Lm, double *C) {
    double X[NJ * 6];
    int i, j, k;
    for (j = 0; j < 6; j++) {
        for (k = 0; k < NJ; k++) X[k + NJ * j] = d->J_U[j + 6 * k];
        pm_forward(Lm, NJ, &X[NJ * j]);
    }
    for (j = 0; j < 6; j++)
        for (i = j; i < 6; i++) {
            double s = 0.0;
            for (k = 0; k < NJ; k++) s += X[k + NJ * i] * X[k + NJ * j];
            C[i + 6 * j] = s;
        }
    return cd_factor(C);
}

/* Kd (6x6, column-major) critical for Λ (critical_damping.h, the code analysis.loop.kd_critical
   runs too); the modal basis of the last tick (d->W_modes) is the Jacobi sweeps' warm start.
   Where Λ^-1 is not positive definite, eq. (8). Lm = Cholesky factor of M + A. */
static void critical_damping(ModelData *d, const double *Lm, double *D) {
    double C[36];
    int i;
    if (!lambda_inverse_factor(d, Lm, C)) {
        for (i = 0; i < 36; i++) D[i] = 0.0;
        for (i = 0; i < 6; i++) D[i + 6 * i] = 2.0 * sqrt(d->Kc[i]);
        return;
    }
    cd_damping(C, d->Kc, d->damping_ratio, d->W_modes, D);
}

/* Lm = Cholesky factor of the plant's (and the controller's model) joint inertia M(q) + A. */
static fmi2Status factor_inertia(ModelInstance *inst, double *Lm) {
    ModelData *d = &inst->data;
    int i;
    for (i = 0; i < NJ * NJ; i++) Lm[i] = d->M[i];
    for (i = 0; i < NJ; i++) Lm[i + NJ * i] += d->joint_armature[i];
    if (!pm_cholesky(Lm, NJ)) {
        logError(inst, "joint-space inertia not positive definite at t = %g s (state diverged?)",
                 model_time(inst));
        return fmi2Error;
    }
    return fmi2OK;
}

/* Kd of eq. (6) (6x6, column-major): eq. (8), diag(2 sqrt(Kc)) (damping_mode 0), or critical
   for the Cartesian inertia Λ (damping_mode 1; Lm: factor_inertia at this state). */
static void damping_matrix(ModelData *d, const double *Lm, double *Kd) {
    int i;
    if (d->damping_mode == 1) {
        critical_damping(d, Lm, Kd);
        return;
    }
    memset(Kd, 0, 36 * sizeof *Kd);
    for (i = 0; i < 6; i++) Kd[i + 6 * i] = 2.0 * sqrt(d->Kc[i]);
}

/* The torque-rate limit on τ_r (per controller update, i.e. per control_period), then the joint
   torque limits on τ_r + ĝ (the robot's gravity compensation with its tool model); with
   torque_delay the command of the last tick is applied now and this one is held. */
static void apply_torque(ModelData *d, const double *tau_r) {
    double dg[NJ], dmax = d->tau_rate_max * d->control_period;
    int j;
    tool_gravity_error(d, dg);
    for (j = 0; j < NJ; j++) {
        double ghat = d->g[j] + dg[j];
        double t = d->tau_r_prev[j] + pm_clamp(tau_r[j] - d->tau_r_prev[j], -dmax, dmax);
        double total = pm_clamp(t + ghat, -d->tau_max[j], d->tau_max[j]);
        d->tau_r_prev[j] = total - ghat;
        if (d->torque_delay) {
            d->tau[j] = pm_clamp(d->tau_r_pending[j] + ghat, -d->tau_max[j], d->tau_max[j]);
            d->tau_r_pending[j] = d->tau_r_prev[j];
        } else {
            d->tau[j] = total;
        }
    }
}

/* One controller update at the current state with the held references: d->tau, held until
   the next update. Lm: factor_inertia at this state. The law before the robot's limits is the
   generated panda_impedance (models/panda_symbolic.py's impedance_law_function: eq. 6 with
   the pose error towards q_ref, Kd, the nullspace posture term and the Coriolis compensation),
   the expression the analysis linearises. */
static void control(ModelData *d, const double *Lm) {
    double Kd[36], tau_r[NJ], k_ns = d->nullspace_stiffness;
    double w[panda_impedance_SZ_W + 1];
    long long iw[panda_impedance_SZ_IW + 1];
    const double *arg[12] = {d->J_U, d->p, d->R_U, d->q, d->dq, d->Cdq, d->p_ref, d->q_ref_unit, d->Kc, Kd, d->q0,
                             &k_ns};
    double *res[1] = {tau_r};
    int j;
    damping_matrix(d, Lm, Kd);
    panda_impedance(arg, res, iw, w, 0);
    apply_torque(d, tau_r);
    /* the torque sensors' noise of this tick (1 kHz samples) */
    for (j = 0; j < NJ; j++)
        d->tau_noise[j] = d->tau_sensor_noise > 0.0 ? d->tau_sensor_noise * pc_rng_normal(&d->rng) : 0.0;
}

/* One plant substep of hs seconds with the held torque and F_ext: (M + A) ddq = tau +
   J_W^T F_ext - C dq - g - τ_f(dq), semi-implicit Euler, then the joint stops; then the
   dynamics at the new state. */
static fmi2Status plant_substep(ModelInstance *inst, const double *Lm, double hs) {
    ModelData *d = &inst->data;
    double rhs[NJ], tau_f[NJ];
    int i, j;
    if (d->friction_scale > 0.0) pc_friction(d->dq, d->friction_scale, tau_f);
    else memset(tau_f, 0, sizeof tau_f);
    for (j = 0; j < NJ; j++) {
        double s = d->tau[j] - d->Cdq[j] - d->g[j] - tau_f[j];
        for (i = 0; i < 6; i++) s += d->J_W[i + 6 * j] * d->F_ext[i];
        rhs[j] = s;
    }
    pm_chol_solve(Lm, NJ, rhs);
    memcpy(d->ddq, rhs, sizeof d->ddq);
    for (j = 0; j < NJ; j++) {
        d->dq[j] += hs * rhs[j];
        d->q[j] += hs * d->dq[j];
        if (!isfinite(d->q[j]) || !isfinite(d->dq[j])) {
            logError(inst, "state diverged (q[%d] not finite) at t = %g s", j + 1, model_time(inst));
            return fmi2Error;
        }
    }
    if (d->joint_limits) pc_joint_stops(d->q, d->dq);
    eval_ctrl(d);
    return fmi2OK;
}

/* A stretch of `len` seconds that starts at a controller instant (control_now) or inside a
   control period: the controller update if due, then ceil(len / plant_step - 1e-9) equal
   plant substeps. */
static fmi2Status stretch(ModelInstance *inst, double len, bool control_now) {
    ModelData *d = &inst->data;
    double Lm[NJ * NJ], hs;
    long long m = (long long)ceil(len / d->plant_step - 1e-9), i;
    if (m < 1) m = 1;
    hs = len / (double)m;
    for (i = 0; i < m; i++) {
        if (factor_inertia(inst, Lm) != fmi2OK) return fmi2Error;
        if (i == 0 && control_now) control(d, Lm);
        if (plant_substep(inst, Lm, hs) != fmi2OK) return fmi2Error;
    }
    return fmi2OK;
}

/* ---- variables ------------------------------------------------------------------------ */

/* The ranges of each parameter are checked when it is set (models/variables.py); this is the
   one check across two of them. */
static fmi2Status check_all(ModelInstance *inst) {
    ModelData *d = &inst->data;
    if (d->plant_step > d->control_period * (1.0 + 1e-9)) {
        logError(inst, "parameter plant_step = %g s must be <= control_period = %g s (the plant "
                 "substeps must fit between controller updates)", d->plant_step, d->control_period);
        return fmi2Error;
    }
    return fmi2OK;
}

/* The start state and its outputs, from q0 and the inputs and parameters as set: at rest at q0,
   the robot holding itself up with its own model ĝ, the wrench estimate zeroed if asked. What
   exitInitializationMode fixes, and what Initialization Mode's getters return (FMI 2.0 4.2.4,
   FMI 3.0 2.3.3: the initial unknowns computed from the current knowns). */
static void start_state(ModelData *d) {
    int i;
    memcpy(d->q, d->q0, sizeof d->q);
    memset(d->dq, 0, sizeof d->dq);
    memset(d->tau_r_prev, 0, sizeof d->tau_r_prev);
    memset(d->tau_r_pending, 0, sizeof d->tau_r_pending);
    memset(d->ddq, 0, sizeof d->ddq);
    memset(d->tau_noise, 0, sizeof d->tau_noise);
    eval_ctrl(d);
    { /* at rest: the robot holds itself up with its own model ĝ */
        double dg[NJ];
        tool_gravity_error(d, dg);
        for (i = 0; i < NJ; i++) d->tau[i] = d->g[i] + dg[i];
    }
    memset(d->F_offset_U, 0, sizeof d->F_offset_U);
    memset(d->F_zU_offset_obs, 0, sizeof d->F_zU_offset_obs);
    update_outputs(d);
    /* each observation branch's offset, as its own run would take it here */
    memcpy(d->F_zU_offset_obs, d->F_zU_est_obs, sizeof d->F_zU_offset_obs);
    report_observations(d);
    if (d->force_offset_removed) { /* the estimate zeroed at the start posture (F_ext as set, noise 0) */
        memcpy(d->F_offset_U, d->F_est_U, sizeof d->F_offset_U);
        update_outputs(d);
    }
}

fmi2Status model_before_get(ModelInstance *inst, const VariableInfo *v, bool initializing) {
    ModelData *d = &inst->data;
    (void)initializing; /* d->initialized says it: false until exitInitializationMode */
    if (v->causality != C_OUTPUT) return fmi2OK;
    if (!d->initialized) start_state(d); /* Initialization Mode: the start state as set so far */
    if (v->vr >= vr_T_B_F && !d->T_B_F_valid) update_T_B_F(d);
    return fmi2OK;
}

fmi2Status model_exit_initialization(ModelInstance *inst) {
    ModelData *d = &inst->data;
    int i;
    if (check_all(inst) != fmi2OK) return fmi2Error;
    pc_rng_seed(&d->rng, (uint64_t)d->noise_seed);
    memset(d->W_modes, 0, sizeof d->W_modes);
    for (i = 0; i < 6; i++) d->W_modes[i + 6 * i] = 1.0;
    start_state(d);
    d->initialized = true;
    return fmi2OK;
}

/* h and control_period: one a whole multiple of the other (1e-9 relative), so that the
   controller instants t0 + k control_period fall on communication points or inside steps at
   fixed offsets. */
fmi2Status model_do_step(ModelInstance *inst, double h, long long n_done) {
    ModelData *d = &inst->data;
    const double Tc = d->control_period;
    double ratio = h >= Tc ? h / Tc : Tc / h;
    long long n = llround(ratio), i;
    if (n < 1 || fabs(ratio - (double)n) > 1e-9 * ratio) {
        logError(inst, "fmi2DoStep: communication step h = %g s must be a whole multiple of "
                 "control_period = %g s (the 1 kHz torque loop) or divide it evenly", h, Tc);
        return fmi2Error;
    }
    memcpy(d->q_ref_unit, d->q_ref, sizeof d->q_ref_unit);
    if (!pm_quat_normalize(d->q_ref_unit)) {
        logError(inst, "input q_ref = (%g, %g, %g, %g) is not a rotation (zero norm)",
                 d->q_ref[0], d->q_ref[1], d->q_ref[2], d->q_ref[3]);
        return fmi2Error;
    }
    if (h >= Tc) { /* n controller updates per step, the inputs held over all (zero-order hold) */
        for (i = 0; i < n; i++) {
            fmi2Status s = stretch(inst, Tc, true);
            if (s != fmi2OK) return s;
        }
    } else { /* one controller update every n steps, held over the n - 1 steps between */
        fmi2Status s = stretch(inst, h, n_done % n == 0);
        if (s != fmi2OK) return s;
    }
    update_outputs(d); /* pose and twist at the new state, F_meas from the held F_ext */
    return fmi2OK;
}

void model_free(ModelInstance *inst) {
    (void)inst; /* nothing allocated */
}
