/*
 * MotionGenerator: the internal kinematic model θm of Fig. 4, the damped pseudoinverse IK of
 * eq. (5) and the smooth reference between the discrete path poses. The variables are generated
 * from models/variables.py.
 */
#ifndef MOTION_GENERATOR_CONFIG_H
#define MOTION_GENERATOR_CONFIG_H

#include <stdbool.h>

#include "panda_dynamics.h"

#include "model_variables.h" /* generated from models/variables.py */

#define NJ 7
/* Refuse path files beyond this many poses (a wrong file, not a scan path). */
#define MAX_POSES 1000000
/* IK iterations of eq. (5) per communication step at most, and their tolerance. */
#define IK_MAX_ITER 20
#define IK_TOL 1e-10
/* IK residual (m and rad, combined) beyond which a path pose counts as out of reach. */
#define IK_LOST 5e-3

typedef struct {
    double p[3], q[4];      /* path pose: probe frame U on the surface, in B */
    int line;               /* its line in path_file, for messages */
} PathPose;

typedef struct {
    MODEL_VARIABLE_FIELDS
    /* path (loaded at exitInitializationMode) */
    PathPose *poses;
    int n_poses;
    /* state */
    double theta[NJ];       /* θm */
    double c_p[3], c_q[4];  /* the rate-limited pose the model tracks */
    bool approaching;       /* still moving to pose 0 lifted by approach_height */
    /* the kinematics at kin_theta (model.c, kinematics()): probe position, R, quaternion, J_W */
    double kin_theta[NJ], kin_p[3], kin_R[9], kin_q[4], kin_J[6 * NJ];
    bool kin_valid;
    bool initialized;
    long long done_steps;   /* completed communication steps when done became true; -1 before */
    bool init_path_loaded;  /* Initialization Mode: the path of path_file as set is loaded */
} ModelData;

/* model_after_set: a path_file set in Initialization Mode is read again for the initial
   outputs (the actual pose is read at the next doStep or get). */
#define HAS_AFTER_SET

/* Heap buffers copied with the FMU state (model.h): the path poses. */
#define MODEL_OWNED_BUFFERS X(poses, (size_t)d->n_poses * sizeof(PathPose))

#endif
