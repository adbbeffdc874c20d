/*
 * PhantomContact: viscoelastic contact of the probe face with the (moving) phantom skin.
 * The variables (value references, ModelData's first members) are generated from
 * models/variables.py.
 */
#ifndef PHANTOM_CONTACT_CONFIG_H
#define PHANTOM_CONTACT_CONFIG_H

#include <stdbool.h>

#include "model_variables.h" /* generated from models/variables.py */

/* Rows of samples across the face thickness, at y_U = -t/2 and +t/2 (the face's edges). */
#define N_ROWS 2
/* Refuse surface files beyond this many grid points (8 bytes each): a corrupt header. */
#define MAX_GRID_POINTS 50000000LL

typedef struct {
    MODEL_VARIABLE_FIELDS
    /* surface grid (loaded at exitInitializationMode) */
    int nx, ny;
    double x0, y0, dx, dy;
    double *z;           /* nx*ny heights, x fastest; NULL = flat z = 0 */
    /* body-motion profile (loaded at exitInitializationMode): mt[0..mn-1] times, mt[mn..2mn-1]
       displacements; NULL = the built-in sine */
    int mn;
    bool mperiodic;
    double *mt;
    bool initialized;    /* outputs can be computed */
    bool dirty;          /* an input changed since the outputs were computed */
} ModelData;

/* A set input or tunable parameter (k, c, mu) marks the outputs stale (model.h). */
#define HAS_AFTER_SET

/* Refuse motion files beyond this many rows (robust_core/scene/body_motion.py MAX_MOTION_ROWS). */
#define MAX_MOTION_ROWS 1000000
/* Heap buffers copied with the FMU state (model.h): the surface grid and the motion profile. */
#define MODEL_OWNED_BUFFERS X(z, d->z ? (size_t)d->nx * (size_t)d->ny * sizeof(double) : 0) \
                            X(mt, d->mt ? 2 * (size_t)d->mn * sizeof(double) : 0)

#endif
