/*
 * The version-neutral core of the RobUSt-sim Co-Simulation glue (see model.h): the call-sequence
 * state machine, argument checks, time from a step counter, the communication-step check, the
 * FMU state, file names against the resources folder, and logging through the caller's logger.
 * fmi2Functions.c and fmi3Functions.c are thin API layers over it.
 */
#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "model.h"

/* A communication point may differ from the model time by rounding only: the masters in
   this project compute t = t0 + n*h, fmpy's simulate_fmu its step as a difference of two
   such times, so a thousandth of a step is far above rounding and far below a real miss. */
#define COMM_POINT_TOL_STEPS 1e-3
/* Relative tolerance on the step size: rounding of (n+1)h - nh at t/h up to ~1e7. */
#define STEP_SIZE_REL_TOL 1e-6

static const char *state_name(ModelState s) {
    switch (s) {
    case Instantiated: return "Instantiated";
    case InitializationMode: return "InitializationMode";
    case StepComplete: return glue_masks.name_step;
    case Error: return "Error";
    case Terminated: return "Terminated";
    case StepFailed: return "StepFailed";
    }
    return "unknown";
}

void model_request_termination(ModelInstance *inst) {
    inst->terminateRequested = true;
}

double model_time(const ModelInstance *inst) {
    return inst->startTime + (double)inst->nSteps * inst->stepSize;
}

static void vlog(ModelInstance *inst, fmi2Status status, const char *category, const char *fmt, va_list ap) {
    /* A stack buffer: no allocation, so logging is safe on any path, including out-of-memory. */
    char buf[1024];
    if (!inst || !inst->log) return;
    vsnprintf(buf, sizeof buf, fmt, ap);
    inst->log(inst, status, category, buf);
}

void logError(ModelInstance *inst, const char *fmt, ...) {
    va_list ap;
    va_start(ap, fmt);
    vlog(inst, fmi2Error, "logStatusError", fmt, ap);
    va_end(ap);
}

void logStatus(ModelInstance *inst, fmi2Status status, const char *fmt, ...) {
    va_list ap;
    va_start(ap, fmt);
    vlog(inst, status, status >= fmi2Discard ? "logStatusError" : "logAll", fmt, ap);
    va_end(ap);
}

void logInfo(ModelInstance *inst, const char *fmt, ...) {
    va_list ap;
    if (!inst || !inst->loggingOn) return;
    va_start(ap, fmt);
    vlog(inst, fmi2OK, "logAll", fmt, ap);
    va_end(ap);
}

char *model_resolve_file(const ModelInstance *inst, const char *name) {
    size_t nd = inst->resourceDir && name[0] != '/' ? strlen(inst->resourceDir) : 0;
    char *out = (char *)malloc(nd + strlen(name) + 1);
    if (!out) return NULL;
    if (nd) memcpy(out, inst->resourceDir, nd);
    strcpy(out + nd, name);
    return out;
}

/* Common entry check: a non-NULL instance in a state where the call is legal. */
bool glue_allowed(ModelInstance *inst, const char *fn, unsigned mask) {
    if (!inst) return false;
    if (!((1u << inst->state) & mask)) {
        logError(inst, "%s: illegal call in state %s", fn, state_name(inst->state));
        return false;
    }
    return true;
}

fmi2Status glue_unsupported(ModelInstance *inst, const char *fn) {
    if (!inst) return fmi2Error;
    logError(inst, "%s: not supported by " MODEL_IDENTIFIER, fn);
    return fmi2Error;
}

static bool arrays_ok(ModelInstance *inst, const char *fn, const void *vr, size_t nvr, const void *value) {
    if (nvr > 0 && (!vr || !value)) {
        logError(inst, "%s: vr[] or value[] is NULL with nvr = %zu", fn, nvr);
        return false;
    }
    return true;
}

/* The declared variable vr of type `type`, or NULL after logging why not. */
static const VariableInfo *lookup(ModelInstance *inst, const char *fn, fmi2ValueReference vr, VariableType type) {
    static const char *const type_names[] = {"Real", "Integer", "Boolean", "String"};
    const VariableInfo *v;
    if (vr >= N_VARIABLES) {
        logError(inst, "%s: unknown value reference %u", fn, (unsigned)vr);
        return NULL;
    }
    v = &model_variables[vr];
    if (v->type != type) {
        logError(inst, "%s: value reference %u (%s) is of type %s, not %s", fn, (unsigned)vr, v->name,
                 type_names[v->type], type_names[type]);
        return NULL;
    }
    return v;
}

static bool settable(ModelInstance *inst, const char *fn, const VariableInfo *v) {
    if (v->causality == C_OUTPUT) {
        logError(inst, "%s: value reference %u (%s) is an output and cannot be set", fn, (unsigned)v->vr, v->name);
        return false;
    }
    if (inst->state == StepComplete && v->fixed) {
        logError(inst, "%s: value reference %u (%s) is a fixed parameter and cannot be set after "
                 "exitInitializationMode", fn, (unsigned)v->vr, v->name);
        return false;
    }
    return true;
}

#if defined(__GNUC__)
#define COLD __attribute__((cold, noinline))
#else
#define COLD
#endif

/* The message of a failed range check, out of line: a master sets inputs every step, and the
   formatting buffer would otherwise cost every set a stack frame and a canary. */
static COLD void range_error(ModelInstance *inst, const VariableInfo *v, double x) {
    const char *kind = v->causality == C_INPUT ? "input" : "parameter";
    char need[96];
    if (v->type == T_INTEGER && !isinf(v->min) && !isinf(v->max))
        snprintf(need, sizeof need, "an integer in [%g, %g]", v->min, v->max);
    else if (v->type == T_INTEGER)
        snprintf(need, sizeof need, "an integer %s %g", isinf(v->min) ? "<=" : ">=", isinf(v->min) ? v->max : v->min);
    else if (!isinf(v->min) && !isinf(v->max))
        snprintf(need, sizeof need, "finite and in %s%g, %g]", v->min_open ? "(" : "[", v->min, v->max);
    else if (!isinf(v->min))
        snprintf(need, sizeof need, "finite and %s %g", v->min_open ? ">" : ">=", v->min);
    else if (!isinf(v->max))
        snprintf(need, sizeof need, "finite and <= %g", v->max);
    else
        snprintf(need, sizeof need, "finite");
    logError(inst, "%s %s = %g is invalid: must be %s", kind, v->name, x, need);
}

/* The one range check: Reals finite and within [min, max] (min exclusive if min_open),
   Integers within [min, max]; one wording for every model. */
static inline bool in_range(ModelInstance *inst, const VariableInfo *v, double x) {
    bool lo = isinf(v->min) || (v->min_open ? x > v->min : x >= v->min);
    bool hi = isinf(v->max) || x <= v->max;
    if ((v->type != T_REAL || isfinite(x)) && lo && hi) return true;
    range_error(inst, v, x);
    return false;
}

#define FIELD(inst, v, T) ((T *)((char *)&(inst)->data + (v)->offset))

static void free_strings(ModelInstance *inst) {
    size_t i;
    for (i = 0; i < N_VARIABLES; i++)
        if (model_variables[i].type == T_STRING) {
            char **p = FIELD(inst, &model_variables[i], char *);
            free(*p);
            *p = NULL;
        }
}

static void start(ModelInstance *inst) {
    memset(&inst->data, 0, sizeof inst->data);
    inst->state = Instantiated;
    inst->startTime = 0.0;
    inst->stepSize = 0.0;
    inst->nSteps = 0;
    inst->terminateRequested = false;
    model_start_values(&inst->data);
}

/* ---- creation, logging, life cycle ------------------------------------------------------ */

ModelInstance *glue_instantiate(const char *instanceName, const char *token, const char *resourceDir,
                                bool loggingOn, GlueLogger log, void *logEnv, void (*logFn)(void)) {
    ModelInstance tmp, *inst;
    memset(&tmp, 0, sizeof tmp);
    tmp.instanceName = instanceName;
    tmp.log = log;
    tmp.logEnv = logEnv;
    tmp.logFn = logFn;
    if (!token || strcmp(token, INSTANTIATION_TOKEN) != 0) {
        logError(&tmp, "instantiate: the instantiation token (GUID) does not match modelDescription.xml "
                 "(expected " INSTANTIATION_TOKEN ")");
        return NULL;
    }
    inst = (ModelInstance *)calloc(1, sizeof *inst);
    if (inst) {
        *inst = tmp;
        inst->instanceName = (char *)malloc(strlen(instanceName) + 1);
        inst->resourceDir = resourceDir ? (char *)malloc(strlen(resourceDir) + 2) : NULL;
    }
    if (!inst || !inst->instanceName || (resourceDir && !inst->resourceDir)) {
        if (inst) {
            free((void *)inst->instanceName);
            free(inst->resourceDir);
            free(inst);
        }
        logError(&tmp, "instantiate: out of memory");
        return NULL;
    }
    strcpy((char *)inst->instanceName, instanceName);
    if (resourceDir) {
        size_t n = strlen(resourceDir);
        strcpy(inst->resourceDir, resourceDir);
        if (n == 0 || resourceDir[n - 1] != '/') strcat(inst->resourceDir, "/");
    }
    inst->loggingOn = loggingOn;
    start(inst);
    return inst;
}

void glue_free(ModelInstance *inst) {
    if (!inst) return;
    model_free(inst);
    free_strings(inst);
    free((void *)inst->instanceName);
    free(inst->resourceDir);
    free(inst);
}

fmi2Status glue_set_debug_logging(ModelInstance *inst, const char *fn, bool loggingOn, size_t n,
                                  const char *const categories[]) {
    size_t i;
    if (!inst) return fmi2Error;
    if (n > 0 && !categories) {
        logError(inst, "%s: categories is NULL with nCategories = %zu", fn, n);
        return fmi2Error;
    }
    for (i = 0; i < n; i++) {
        if (!categories[i] || (strcmp(categories[i], "logStatusError") != 0 && strcmp(categories[i], "logAll") != 0)) {
            logError(inst, "%s: unknown log category '%s' (known: logStatusError, logAll)", fn,
                     categories[i] ? categories[i] : "(null)");
            return fmi2Error;
        }
    }
    inst->loggingOn = loggingOn;
    return fmi2OK;
}

fmi2Status glue_setup(ModelInstance *inst, const char *fn, double startTime) {
    if (!glue_allowed(inst, fn, glue_masks.setup)) return fmi2Error;
    if (!isfinite(startTime)) {
        logError(inst, "%s: startTime = %g is not finite", fn, startTime);
        return fmi2Error;
    }
    inst->startTime = startTime;
    return fmi2OK;
}

fmi2Status glue_enter_init(ModelInstance *inst, const char *fn) {
    if (!glue_allowed(inst, fn, glue_masks.enter_init)) return fmi2Error;
    inst->state = InitializationMode; /* the models do their work at exitInitializationMode */
    return fmi2OK;
}

fmi2Status glue_exit_init(ModelInstance *inst, const char *fn) {
    fmi2Status s;
    if (!glue_allowed(inst, fn, glue_masks.exit_init)) return fmi2Error;
    /* On failure the instance stays in InitializationMode: the caller may correct the
       offending parameter and try again, or free/reset. */
    s = model_exit_initialization(inst);
    if (s <= fmi2Warning) inst->state = StepComplete;
    return s;
}

fmi2Status glue_terminate(ModelInstance *inst, const char *fn) {
    if (!glue_allowed(inst, fn, glue_masks.terminate)) return fmi2Error;
    inst->state = Terminated;
    return fmi2OK;
}

fmi2Status glue_reset(ModelInstance *inst, const char *fn) {
    if (!glue_allowed(inst, fn, glue_masks.reset)) return fmi2Error;
    model_free(inst);
    free_strings(inst);
    start(inst);
    return fmi2OK;
}

/* ---- getters and setters ---------------------------------------------------------------- */

static const size_t type_size[] = {sizeof(double), sizeof(int), sizeof(bool), sizeof(const char *)};

fmi2Status glue_get(ModelInstance *inst, const char *fn, const fmi2ValueReference vr[], size_t nvr,
                    VariableType type, void *value) {
    size_t i;
    if (!glue_allowed(inst, fn, glue_masks.get)) return fmi2Error;
    if (!arrays_ok(inst, fn, vr, nvr, value)) return fmi2Error;
    for (i = 0; i < nvr; i++) {
        const VariableInfo *v = lookup(inst, fn, vr[i], type);
        char *out = (char *)value + i * type_size[type];
        fmi2Status s;
        if (!v) return fmi2Error;
        /* Instantiated (FMI 3.0 only): the start values as declared, nothing computed */
        s = inst->state == Instantiated ? fmi2OK : model_before_get(inst, v, inst->state == InitializationMode);
        if (s > fmi2Warning) return s;
        switch (type) {
        case T_REAL: *(double *)out = *FIELD(inst, v, double); break;
        case T_INTEGER: *(int *)out = *FIELD(inst, v, int); break;
        case T_BOOLEAN: *(bool *)out = *FIELD(inst, v, bool); break;
        case T_STRING: {
            const char *p = *FIELD(inst, v, char *);
            *(const char **)out = p ? p : ""; /* valid until the next set of it or free */
            break;
        }
        }
    }
    return fmi2OK;
}

static fmi2Status set_one(ModelInstance *inst, const char *fn, fmi2ValueReference vr, VariableType type,
                          const void *in) {
    const VariableInfo *v = lookup(inst, fn, vr, type);
    if (!v || !settable(inst, fn, v)) return fmi2Error;
    switch (type) {
    case T_REAL: {
        double x = *(const double *)in;
        if (!in_range(inst, v, x)) return fmi2Error;
        *FIELD(inst, v, double) = x;
        break;
    }
    case T_INTEGER: {
        int x = *(const int *)in;
        if (!in_range(inst, v, (double)x)) return fmi2Error;
        *FIELD(inst, v, int) = x;
        break;
    }
    case T_BOOLEAN: *FIELD(inst, v, bool) = *(const bool *)in; break;
    case T_STRING: {
        const char *x = *(const char *const *)in;
        char *copy, **slot = FIELD(inst, v, char *);
        if (!x) {
            logError(inst, "%s: value for value reference %u is NULL", fn, (unsigned)vr);
            return fmi2Error;
        }
        copy = (char *)malloc(strlen(x) + 1); /* the caller's buffer is not ours */
        if (!copy) {
            logError(inst, "%s: out of memory for %s", fn, v->name);
            return fmi2Error;
        }
        strcpy(copy, x);
        free(*slot);
        *slot = copy;
        break;
    }
    }
#ifdef HAS_AFTER_SET
    model_after_set(inst, v, inst->state == StepComplete);
#endif
    return fmi2OK;
}

fmi2Status glue_set(ModelInstance *inst, const char *fn, const fmi2ValueReference vr[], size_t nvr,
                    VariableType type, const void *value) {
    size_t i;
    if (!glue_allowed(inst, fn, glue_masks.set)) return fmi2Error;
    if (!arrays_ok(inst, fn, vr, nvr, value)) return fmi2Error;
    for (i = 0; i < nvr; i++)
        if (set_one(inst, fn, vr[i], type, (const char *)value + i * type_size[type]) != fmi2OK) return fmi2Error;
    return fmi2OK;
}

/* ---- the step ----------------------------------------------------------------------------- */

static fmi2Status step_error(ModelInstance *inst) {
    inst->state = Error; /* FMI: after an error only reset, free or a restored state */
    return fmi2Error;
}

fmi2Status glue_do_step(ModelInstance *inst, const char *fn, double t_c, double h) {
    double t, tol;
    fmi2Status s;
    if (!glue_allowed(inst, fn, glue_masks.do_step)) return fmi2Error;
    if (!(h > 0.0) || !isfinite(h)) {
        logError(inst, "%s: communicationStepSize h = %g must be finite and > 0", fn, h);
        return step_error(inst);
    }
    if (inst->stepSize > 0.0 && fabs(h - inst->stepSize) > STEP_SIZE_REL_TOL * inst->stepSize) {
        logError(inst, "%s: communicationStepSize h = %.17g differs from the fixed step %.17g "
                 "(" MODEL_IDENTIFIER " runs with a constant step)", fn, h, inst->stepSize);
        return step_error(inst);
    }
    t = model_time(inst);
    tol = COMM_POINT_TOL_STEPS * (inst->stepSize > 0.0 ? inst->stepSize : h);
    if (!isfinite(t_c) || fabs(t_c - t) > tol) {
        logError(inst, "%s: currentCommunicationPoint = %.17g does not match the model time %.17g", fn, t_c, t);
        return step_error(inst);
    }
    if (inst->stepSize == 0.0) inst->stepSize = h;
    /* The model integrates over the fixed step so that time stays startTime + n*h exactly. */
    s = model_do_step(inst, inst->stepSize, inst->nSteps);
    if (s > fmi2Warning) return step_error(inst);
    inst->nSteps++;
    return s;
}

/* ---- FMU state ---------------------------------------------------------------------------
   One self-contained blob: header, ModelData's bytes (pointers meaningless), then each String
   variable and each MODEL_OWNED_BUFFERS buffer as (uint64 length, bytes). The serialised form
   is the blob itself; it is valid for the same build of the same FMU (token and sizes checked). */

#define STATE_MAGIC "RBSTATE1"

typedef struct {
    char magic[8];
    char token[40];
    uint64_t size;              /* whole blob, bytes */
    uint64_t data_size;         /* sizeof(ModelData) */
    int32_t state;
    int32_t terminateRequested;
    double startTime, stepSize;
    long long nSteps;
} StateHeader;

static size_t state_bytes(const ModelInstance *inst) {
    const ModelData *d = &inst->data;
    size_t n = sizeof(StateHeader) + sizeof(ModelData), i;
    (void)d;
    for (i = 0; i < N_VARIABLES; i++)
        if (model_variables[i].type == T_STRING) {
            const char *p = *(char *const *)((const char *)d + model_variables[i].offset);
            n += 8 + (p ? strlen(p) + 1 : 0);
        }
#define X(member, bytes) n += 8 + (size_t)(bytes);
    MODEL_OWNED_BUFFERS
#undef X
    return n;
}

static unsigned char *put(unsigned char *w, const void *p, size_t n) {
    uint64_t len = p ? (uint64_t)n : 0;
    memcpy(w, &len, 8);
    if (len) memcpy(w + 8, p, n);
    return w + 8 + (size_t)len;
}

fmi2Status glue_get_state(ModelInstance *inst, const char *fn, void **state) {
    StateHeader hd;
    unsigned char *blob, *w;
    const ModelData *d;
    size_t n, i;
    if (!glue_allowed(inst, fn, glue_masks.get_state)) return fmi2Error;
    if (!state) {
        logError(inst, "%s: FMUstate pointer is NULL", fn);
        return fmi2Error;
    }
    d = &inst->data;
    n = state_bytes(inst);
    blob = (unsigned char *)malloc(n);
    if (!blob) {
        logError(inst, "%s: out of memory for a state of %zu bytes", fn, n);
        return fmi2Error;
    }
    memset(&hd, 0, sizeof hd);
    memcpy(hd.magic, STATE_MAGIC, 8);
    strncpy(hd.token, INSTANTIATION_TOKEN, sizeof hd.token - 1);
    hd.size = n;
    hd.data_size = sizeof(ModelData);
    hd.state = (int32_t)inst->state;
    hd.terminateRequested = inst->terminateRequested;
    hd.startTime = inst->startTime;
    hd.stepSize = inst->stepSize;
    hd.nSteps = inst->nSteps;
    memcpy(blob, &hd, sizeof hd);
    memcpy(blob + sizeof hd, d, sizeof(ModelData));
    w = blob + sizeof hd + sizeof(ModelData);
    for (i = 0; i < N_VARIABLES; i++)
        if (model_variables[i].type == T_STRING) {
            const char *p = *(char *const *)((const char *)d + model_variables[i].offset);
            w = put(w, p, p ? strlen(p) + 1 : 0);
        }
#define X(member, bytes) w = put(w, d->member, (size_t)(bytes));
    MODEL_OWNED_BUFFERS
#undef X
    free(*state); /* FMI: a non-NULL *state is overwritten (ours: a blob from here) */
    *state = blob;
    return fmi2OK;
}

/* Check a blob of `size` bytes (size unknown: from its header); false after logging. */
static bool blob_ok(ModelInstance *inst, const char *fn, const unsigned char *blob, size_t size, bool size_known) {
    StateHeader hd;
    if (!blob || (size_known && size < sizeof hd)) {
        logError(inst, "%s: state is NULL or shorter than its header", fn);
        return false;
    }
    memcpy(&hd, blob, sizeof hd);
    if (memcmp(hd.magic, STATE_MAGIC, 8) != 0 || strncmp(hd.token, INSTANTIATION_TOKEN, sizeof hd.token) != 0 ||
        hd.data_size != sizeof(ModelData) || (size_known && hd.size != size) || hd.state < Instantiated ||
        hd.state > StepFailed) {
        logError(inst, "%s: not a state of this FMU (" MODEL_IDENTIFIER " " INSTANTIATION_TOKEN "), or truncated", fn);
        return false;
    }
    return true;
}

/* Read one (length, bytes) item into a fresh buffer (its length in *n); false if it runs past
   the end or memory runs out. */
static bool take(const unsigned char **r, const unsigned char *end, void **out, uint64_t *n) {
    uint64_t len;
    *out = NULL;
    *n = 0;
    if (end - *r < 8) return false;
    memcpy(&len, *r, 8);
    *r += 8;
    if ((uint64_t)(end - *r) < len) return false;
    if (len) {
        *out = malloc((size_t)len);
        if (!*out) return false;
        memcpy(*out, *r, (size_t)len);
        *r += len;
    }
    *n = len;
    return true;
}

fmi2Status glue_set_state(ModelInstance *inst, const char *fn, const void *state) {
    const unsigned char *blob = (const unsigned char *)state, *r, *end;
    StateHeader hd;
    ModelData saved;
    size_t i;
    bool ok = true;
    if (!glue_allowed(inst, fn, glue_masks.set_state)) return fmi2Error;
    if (!blob_ok(inst, fn, blob, 0, false)) return fmi2Error;
    memcpy(&hd, blob, sizeof hd);
    memcpy(&saved, blob + sizeof hd, sizeof saved);
    r = blob + sizeof hd + sizeof saved;
    end = blob + hd.size;
    /* fresh copies of every owned pointer: the blob stays the caller's, and may be set again;
       a string must end in its NUL, a buffer have the size its ModelData says (a corrupt blob
       must not become an out-of-bounds read later) */
    for (i = 0; i < N_VARIABLES; i++)
        if (model_variables[i].type == T_STRING) {
            void **slot = (void **)((char *)&saved + model_variables[i].offset);
            uint64_t n = 0;
            if (ok) ok = take(&r, end, slot, &n); else *slot = NULL;
            if (ok && n > 0 && ((char *)*slot)[n - 1] != '\0') ok = false;
        }
    {
        const ModelData *d = &saved;
        uint64_t n = 0;
        (void)d; (void)n;
#define X(member, bytes) { void *p_ = NULL; if (ok) ok = take(&r, end, &p_, &n) && n == (uint64_t)(bytes); \
                           saved.member = p_; }
        MODEL_OWNED_BUFFERS
#undef X
    }
    if (r != end) ok = false; /* bytes left over: not what this build writes */
    if (!ok) {
        for (i = 0; i < N_VARIABLES; i++)
            if (model_variables[i].type == T_STRING) free(*(void **)((char *)&saved + model_variables[i].offset));
#define X(member, bytes) free(saved.member);
        MODEL_OWNED_BUFFERS
#undef X
        logError(inst, "%s: state is corrupt or out of memory", fn);
        return fmi2Error;
    }
    model_free(inst);
    free_strings(inst);
    inst->data = saved;
    inst->state = (ModelState)hd.state;
    inst->terminateRequested = hd.terminateRequested != 0;
    inst->startTime = hd.startTime;
    inst->stepSize = hd.stepSize;
    inst->nSteps = hd.nSteps;
    return fmi2OK;
}

fmi2Status glue_free_state(ModelInstance *inst, const char *fn, void **state) {
    (void)fn;
    if (!inst) return fmi2Error;
    if (state) {
        free(*state);
        *state = NULL;
    }
    return fmi2OK;
}

fmi2Status glue_state_size(ModelInstance *inst, const char *fn, const void *state, size_t *size) {
    StateHeader hd;
    if (!inst) return fmi2Error;
    if (!size || !blob_ok(inst, fn, (const unsigned char *)state, 0, false)) return fmi2Error;
    memcpy(&hd, state, sizeof hd);
    *size = (size_t)hd.size;
    return fmi2OK;
}

fmi2Status glue_serialize_state(ModelInstance *inst, const char *fn, const void *state, unsigned char *out,
                                size_t size) {
    size_t need;
    if (glue_state_size(inst, fn, state, &need) != fmi2OK) return fmi2Error;
    if (!out || size < need) {
        logError(inst, "%s: buffer of %zu bytes is NULL or smaller than the state (%zu bytes)", fn, size, need);
        return fmi2Error;
    }
    memcpy(out, state, need);
    return fmi2OK;
}

fmi2Status glue_deserialize_state(ModelInstance *inst, const char *fn, const unsigned char *in, size_t size,
                                  void **state) {
    void *blob;
    if (!inst) return fmi2Error;
    if (!state) {
        logError(inst, "%s: FMUstate pointer is NULL", fn);
        return fmi2Error;
    }
    if (!blob_ok(inst, fn, in, size, true)) return fmi2Error;
    blob = malloc(size);
    if (!blob) {
        logError(inst, "%s: out of memory for a state of %zu bytes", fn, size);
        return fmi2Error;
    }
    memcpy(blob, in, size);
    free(*state);
    *state = blob;
    return fmi2OK;
}
