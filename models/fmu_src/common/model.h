/*
 * Shared Co-Simulation glue of the RobUSt-sim FMUs, in the manner of modelica/Reference-FMUs:
 * one version-neutral core (cosimulation.c) and one thin API file per FMI version
 * (fmi2Functions.c for FMI 2.0, fmi3Functions.c for FMI 3.0), both over each FMU's model.c.
 *
 * The variables are declared once, in models/variables.py (and robust_core/params.py for the
 * parameters of the one parameter set); the build generates from them, per FMU:
 *   model_variables.h - MODEL_IDENTIFIER, INSTANTIATION_TOKEN (the GUID of modelDescription.xml),
 *                       typedef enum { vr_... } ValueReference; MODEL_VARIABLE_FIELDS
 *   model_variables.c - model_variables[] (the table below) and model_start_values().
 * Each FMU folder provides:
 *   config.h  - includes model_variables.h; typedef struct { MODEL_VARIABLE_FIELDS ... } ModelData;
 *               optionally MODEL_OWNED_BUFFERS: the heap buffers of ModelData beyond the String
 *               variables, X(member, size in bytes), copied with the FMU state;
 *               optionally HAS_AFTER_SET: model.c defines model_after_set (else a set value is
 *               only read at the next doStep or get);
 *   model.c   - the model only: the model_* functions declared below.
 *
 * The models speak FMI 2.0's status type (fmi2Status, from fmi2FunctionTypes.h: types only, no
 * function is declared) in both builds; fmi3Functions.c maps it to fmi3Status one to one.
 *
 * The glue owns the call sequence (state machine), argument checks, the communication
 * step check, time, the FMU state (get/set/serialise), file names relative to the FMU's
 * resources folder, and the get/set of every declared variable: one range check with one
 * wording, fixed parameters refused after initialisation, outputs never set, strings copied and
 * owned. The model never sees an illegal call; it only hooks in where it must (model_before_get:
 * bring outputs up to date; model_after_set: note a changed input).
 *
 * The dependency is one way: the glue calls the model_* functions declared at the end of this
 * file and passes in what the model must know of the glue's state (in Initialization Mode or
 * stepping; the number of the step), so a model reads no member of ModelInstance but `data`
 * and never the state machine. A model calls only the services declared for it here
 * (model_time, model_resolve_file, model_request_termination, logError/logStatus/logInfo: the
 * FMI logger is the caller's, held by the glue); tests/test_layers.py checks both.
 *
 * Time: model_time() = startTime + nSteps * stepSize. During model_do_step() it is the start
 * of the step (t_n); the glue increments nSteps only after the model returned fmi2OK, so
 * afterwards it is t_n + h.
 */
#ifndef ROBUST_MODEL_H
#define ROBUST_MODEL_H

#include <math.h>
#include <stdbool.h>
#include <stddef.h>

/* Strict C99 (-std=c99 -pedantic) has no M_PI: <math.h> defines it only as an extension. */
#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

#include "fmi2FunctionTypes.h"
#include "config.h"

#ifndef MODEL_OWNED_BUFFERS
#define MODEL_OWNED_BUFFERS
#endif

typedef enum { T_REAL, T_INTEGER, T_BOOLEAN, T_STRING } VariableType;
typedef enum { C_PARAMETER, C_INPUT, C_OUTPUT } VariableCausality;

/* One scalar variable; the generated model_variables[] is indexed by value reference. */
typedef struct {
    fmi2ValueReference vr;
    const char *name;            /* "k", "p[3]" */
    VariableType type;           /* ModelData member: double, int, bool or char * (owned) */
    VariableCausality causality;
    bool fixed;                  /* variability fixed: not settable after exitInitializationMode */
    size_t offset;               /* offsetof(ModelData, member) (+ element) */
    double min, max;             /* range (Real, Integer); -/+INFINITY when none */
    bool min_open;               /* min itself is refused */
} VariableInfo;

typedef enum {
    Instantiated,       /* after instantiate / reset: parameters may be set */
    InitializationMode, /* between enter- and exitInitializationMode */
    StepComplete,       /* ready for doStep (FMI 3.0: Step Mode) */
    Error,              /* a doStep returned an error: only getters (diagnostics), reset, free,
                           or restoring an FMU state taken before (FMI 2.0 2.1.3 and its "error"
                           column of 4.2.4; FMI 3.0 2.3.1: the state Terminated, entered by an
                           error, whose calls its table allows) */
    Terminated,         /* after terminate: getters, reset, free */
    StepFailed          /* FMI 2.0 only: doStep returned fmi2Discard because the model asked to
                           end the simulation (fmi2Terminated status true); terminate, getters,
                           status queries, reset, free, FMU state */
} ModelState;

struct ModelInstance;
/* The caller's logger, behind one signature for both FMI versions (set by the API file). */
typedef void (*GlueLogger)(const struct ModelInstance *inst, fmi2Status status, const char *category,
                           const char *message);

typedef struct ModelInstance {
    const char *instanceName;   /* owned copy */
    GlueLogger log;             /* NULL: no logger */
    void *logEnv;               /* the caller's environment pointer for its logger */
    void (*logFn)(void);        /* the caller's logger function, cast back by `log` */
    char *resourceDir;          /* the FMU's resources folder with a trailing '/', owned; NULL if unknown */
    ModelState state;
    double startTime;           /* s, from setupExperiment / enterInitializationMode (default 0) */
    double stepSize;            /* s; 0 until fixed by the first doStep, or set by the model
                                   (from a parameter) before the first doStep */
    long long nSteps;           /* completed communication steps */
    bool loggingOn;             /* setDebugLogging; errors are logged regardless */
    bool terminateRequested;    /* the model asked the master to end the simulation at the end of
                                   the last step (model_request_termination): FMI 3.0
                                   terminateSimulation, FMI 2.0 fmi2Discard + fmi2Terminated */
    ModelData data;
} ModelInstance;

/* Called by model_do_step: the simulation should end at the end of this step (the step
   itself completes). The glue reports it the way the FMI version says (see terminateRequested). */
void model_request_termination(ModelInstance *inst);

/* The calls each state allows, as bit masks of S_* below: the FMI version's state table,
   defined by its API file (fmi2Functions.c: FMI 2.0 4.2.4; fmi3Functions.c: FMI 3.0 2.3 and
   4.2), read by the core's checks. */
typedef struct {
    unsigned setup, enter_init, exit_init, terminate, reset, get, set, do_step;
    unsigned get_state, set_state;  /* fmi*GetFMUstate, fmi*SetFMUstate */
    const char *name_step;          /* the state StepComplete's name in this version */
} GlueMasks;
extern const GlueMasks glue_masks;

/* startTime + nSteps * stepSize (s). */
double model_time(const ModelInstance *inst);

/* Messages go only through the FMI logger callback (never stdout); printf-style. */
void logError(ModelInstance *inst, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 2, 3)))
#endif
    ;
/* A message with the given status (a Discard's reason), whatever the logging setting. */
void logStatus(ModelInstance *inst, fmi2Status status, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 3, 4)))
#endif
    ;
void logInfo(ModelInstance *inst, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 2, 3)))
#endif
    ;

/* A file parameter's value as a path to open: absolute paths as they are, relative ones
   against the FMU's resources folder (so an SSP importer may pack the file into the FMU and
   name it "path.csv" whatever its working directory), or as they are when no resources folder
   is known. Returns a malloc'd string (the caller frees it), NULL when out of memory. */
char *model_resolve_file(const ModelInstance *inst, const char *name);

/* ---- the version-neutral core (cosimulation.c), called by fmi2Functions.c / fmi3Functions.c */

ModelInstance *glue_instantiate(const char *instanceName, const char *token, const char *resourceDir,
                                bool loggingOn, GlueLogger log, void *logEnv, void (*logFn)(void));
void glue_free(ModelInstance *inst);
fmi2Status glue_set_debug_logging(ModelInstance *inst, const char *fn, bool loggingOn, size_t n,
                                  const char *const categories[]);
fmi2Status glue_setup(ModelInstance *inst, const char *fn, double startTime);
fmi2Status glue_enter_init(ModelInstance *inst, const char *fn);
fmi2Status glue_exit_init(ModelInstance *inst, const char *fn);
fmi2Status glue_terminate(ModelInstance *inst, const char *fn);
fmi2Status glue_reset(ModelInstance *inst, const char *fn);
/* Get/set nvr variables of one type; value[] of double, int, bool or const char *. */
fmi2Status glue_get(ModelInstance *inst, const char *fn, const fmi2ValueReference vr[], size_t nvr,
                    VariableType type, void *value);
fmi2Status glue_set(ModelInstance *inst, const char *fn, const fmi2ValueReference vr[], size_t nvr,
                    VariableType type, const void *value);
fmi2Status glue_do_step(ModelInstance *inst, const char *fn, double t, double h);
/* State of a getter/doStep-like call (for status inquiries): false after logging. */
bool glue_allowed(ModelInstance *inst, const char *fn, unsigned mask);
fmi2Status glue_unsupported(ModelInstance *inst, const char *fn);
/* FMU state: an opaque, self-contained byte blob (serialised form = the blob). */
fmi2Status glue_get_state(ModelInstance *inst, const char *fn, void **state);
fmi2Status glue_set_state(ModelInstance *inst, const char *fn, const void *state);
fmi2Status glue_free_state(ModelInstance *inst, const char *fn, void **state);
fmi2Status glue_state_size(ModelInstance *inst, const char *fn, const void *state, size_t *size);
fmi2Status glue_serialize_state(ModelInstance *inst, const char *fn, const void *state, unsigned char *out,
                                size_t size);
fmi2Status glue_deserialize_state(ModelInstance *inst, const char *fn, const unsigned char *in, size_t size,
                                  void **state);

/* Bit masks of the states in which each call is legal. */
#define S_INST  (1u << Instantiated)
#define S_INIT  (1u << InitializationMode)
#define S_STEP  (1u << StepComplete)
#define S_ERR   (1u << Error)
#define S_TERM  (1u << Terminated)
#define S_FAIL  (1u << StepFailed)
#define S_ALL   (S_INST | S_INIT | S_STEP | S_ERR | S_TERM | S_FAIL)

/* ---- implemented by each FMU's model.c ------------------------------------------------ */

/* Generated (model_variables.c): the table and the declared start values (data is zeroed before). */
extern const VariableInfo model_variables[N_VARIABLES];
void model_start_values(ModelData *d);

/* Before a get of v (any causality; never in Instantiated): bring it up to date (e.g. outputs
   computed lazily). initializing: the instance is in Initialization Mode (the master asks for
   the initial unknowns). */
fmi2Status model_before_get(ModelInstance *inst, const VariableInfo *v, bool initializing);
#ifdef HAS_AFTER_SET
/* After a set of v was stored (the value passed the declared range check). stepping: the
   instance is past exitInitializationMode (a tunable parameter or an input set between steps);
   false: before it (Instantiated or Initialization Mode). */
void model_after_set(ModelInstance *inst, const VariableInfo *v, bool stepping);
#endif

/* Load files, validate parameters, compute the initial outputs. */
fmi2Status model_exit_initialization(ModelInstance *inst);
/* Advance from model_time(inst) to model_time(inst) + h (s); h already checked by the glue. */
/* n_done: the communication steps completed before this one (0 for the first after
   initialisation; restored with the FMU state). */
fmi2Status model_do_step(ModelInstance *inst, double h, long long n_done);
/* Release what the model allocated beyond the declared variables (the glue frees their
   strings), also before reset; must be safe to call twice. */
void model_free(ModelInstance *inst);

#endif /* ROBUST_MODEL_H */
