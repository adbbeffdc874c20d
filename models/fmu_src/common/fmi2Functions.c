/*
 * FMI 2.0 Co-Simulation API of the RobUSt-sim FMUs: a thin layer over the version-neutral core
 * (cosimulation.c, see model.h). It converts FMI 2.0's types (fmi2Boolean is an int, the
 * resource location a file URI) and states the FMI 2.0 call masks (state machine, 4.2.4).
 *
 * Only the fmi2* functions are exported (FMI2_Export in fmi2Functions.h sets default
 * visibility; everything else is compiled with -fvisibility=hidden).
 */
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "model.h"

#define CAST(c) ((ModelInstance *)(c))

/* The FMI 2.0 Co-Simulation state table (FMI 2.0.4, 4.2.4, "allowed function calls"), over
   the states this FMU can be in: instantiated, Initialization Mode, stepComplete, stepFailed
   (doStep returned fmi2Discard: the model asked to end the simulation), terminated and error
   (a doStep returned fmi2Error). stepInProgress and stepCanceled never occur: doStep is
   synchronous and never returns fmi2Pending. tests/test_fmu_state_table.py holds the table
   as the standard prints it and calls every cell. */
#define MASK_Get       (S_INIT | S_STEP | S_FAIL | S_TERM | S_ERR) /* conditions 2, 8, 7 */
/* conditions 1, 3, 6; condition 1 leaves inputs out in instantiated (no initial attribute), but
   it binds the master: fmpy's simulate_fmu sets inputs' start values there and Reference-FMUs
   take them, so inputs are taken there too, not refused */
#define MASK_Set       (S_INST | S_INIT | S_STEP)
#define MASK_Status    (S_STEP | S_FAIL | S_TERM)                  /* fmi2Get*Status */
#define MASK_DirDer    (S_INIT | S_STEP | S_FAIL | S_TERM | S_ERR) /* fmi2GetDirectionalDerivative */
#define MASK_InDer     (S_INST | S_INIT | S_STEP)                  /* fmi2SetRealInputDerivatives */
#define MASK_OutDer    (S_STEP | S_FAIL | S_TERM | S_ERR)          /* fmi2GetRealOutputDerivatives */

const GlueMasks glue_masks = {
    S_INST,          /* fmi2SetupExperiment */
    S_INST,          /* fmi2EnterInitializationMode */
    S_INIT,          /* fmi2ExitInitializationMode */
    S_STEP | S_FAIL, /* fmi2Terminate */
    S_ALL,           /* fmi2Reset (as fmi2FreeInstance) */
    MASK_Get,
    MASK_Set,
    S_STEP,          /* fmi2DoStep */
    S_ALL,           /* fmi2GetFMUstate: all but stepInProgress (8, 7: for debugging only) */
    S_ALL,           /* fmi2SetFMUstate, and Free/SerializedSize/Serialize/DeSerialize */
    "StepComplete",
};

static void logger2(const ModelInstance *inst, fmi2Status status, const char *category, const char *message) {
    fmi2CallbackLogger fn = (fmi2CallbackLogger)inst->logFn;
    /* the message as the format, as the Reference-FMUs do: loggers without varargs (ctypes)
       read it as it is */
    if (fn) fn((fmi2ComponentEnvironment)inst->logEnv, inst->instanceName, status, category, message);
}

static int hex(char c) {
    return c >= '0' && c <= '9' ? c - '0' : c >= 'a' && c <= 'f' ? c - 'a' + 10 : c >= 'A' && c <= 'F' ? c - 'A' + 10 : -1;
}

/* The folder of a file URI (file:///a/b, file:/a/b, file://localhost/a/b; %XX decoded), or NULL
   when there is none; malloc'd. */
static char *uri_path(const char *uri) {
    const char *p;
    char *out, *w;
    if (!uri || strncmp(uri, "file:", 5) != 0) return NULL;
    p = uri + 5;
    if (strncmp(p, "///", 3) == 0) p += 2;
    else if (strncmp(p, "//localhost/", 12) == 0) p += 11;
    else if (strncmp(p, "//", 2) == 0) return NULL; /* another host */
    if (*p != '/') return NULL;
    out = w = (char *)malloc(strlen(p) + 1);
    if (!out) return NULL;
    for (; *p; p++) {
        if (*p == '%' && hex(p[1]) >= 0 && hex(p[2]) >= 0) {
            *w++ = (char)(16 * hex(p[1]) + hex(p[2]));
            p += 2;
        } else {
            *w++ = *p;
        }
    }
    *w = '\0';
    return out;
}

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }

const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
    return glue_set_debug_logging(CAST(c), "fmi2SetDebugLogging", loggingOn != fmi2False, nCategories, categories);
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn) {
    ModelInstance *inst;
    char *dir;
    (void)visible;
    if (!functions || !instanceName || !instanceName[0]) return NULL;
    if (fmuType != fmi2CoSimulation) {
        if (functions->logger)
            functions->logger(functions->componentEnvironment, instanceName, fmi2Error, "logStatusError",
                              "fmi2Instantiate: " MODEL_IDENTIFIER " supports Co-Simulation only");
        return NULL;
    }
    dir = uri_path(fmuResourceLocation);
    inst = glue_instantiate(instanceName, fmuGUID, dir, loggingOn != fmi2False, logger2,
                            functions->componentEnvironment, (void (*)(void))functions->logger);
    free(dir);
    return inst;
}

void fmi2FreeInstance(fmi2Component c) { glue_free(CAST(c)); }

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    (void)toleranceDefined; (void)tolerance; /* fixed-step models: no tolerance to honour */
    (void)stopTimeDefined; (void)stopTime;
    return glue_setup(CAST(c), "fmi2SetupExperiment", startTime);
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    return glue_enter_init(CAST(c), "fmi2EnterInitializationMode");
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    return glue_exit_init(CAST(c), "fmi2ExitInitializationMode");
}

fmi2Status fmi2Terminate(fmi2Component c) { return glue_terminate(CAST(c), "fmi2Terminate"); }

fmi2Status fmi2Reset(fmi2Component c) { return glue_reset(CAST(c), "fmi2Reset"); }

/* ---- getters and setters: fmi2Real/Integer/String are double/int/const char *; fmi2Boolean
   is an int, converted one by one ------------------------------------------------------------ */

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    return glue_get(CAST(c), "fmi2GetReal", vr, nvr, T_REAL, value);
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[]) {
    return glue_get(CAST(c), "fmi2GetInteger", vr, nvr, T_INTEGER, value);
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[]) {
    return glue_get(CAST(c), "fmi2GetString", vr, nvr, T_STRING, (void *)value);
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[]) {
    size_t i;
    if (nvr > 0 && (!vr || !value)) return glue_get(CAST(c), "fmi2GetBoolean", vr, nvr, T_BOOLEAN, value);
    if (nvr == 0) return glue_get(CAST(c), "fmi2GetBoolean", vr, 0, T_BOOLEAN, value);
    for (i = 0; i < nvr; i++) {
        bool b;
        fmi2Status s = glue_get(CAST(c), "fmi2GetBoolean", &vr[i], 1, T_BOOLEAN, &b);
        if (s > fmi2Warning) return s;
        value[i] = b ? fmi2True : fmi2False;
    }
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]) {
    return glue_set(CAST(c), "fmi2SetReal", vr, nvr, T_REAL, value);
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[]) {
    return glue_set(CAST(c), "fmi2SetInteger", vr, nvr, T_INTEGER, value);
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[]) {
    return glue_set(CAST(c), "fmi2SetString", vr, nvr, T_STRING, (const void *)value);
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[]) {
    size_t i;
    if (nvr == 0 || !vr || !value) return glue_set(CAST(c), "fmi2SetBoolean", vr, nvr, T_BOOLEAN, value);
    for (i = 0; i < nvr; i++) {
        bool b = value[i] != fmi2False;
        if (glue_set(CAST(c), "fmi2SetBoolean", &vr[i], 1, T_BOOLEAN, &b) != fmi2OK) return fmi2Error;
    }
    return fmi2OK;
}

/* ---- co-simulation --------------------------------------------------------------------- */

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    ModelInstance *inst = CAST(c);
    fmi2Status s;
    (void)noSetFMUStatePriorToCurrentPoint; /* states are self-contained blobs: nothing to drop */
    s = glue_do_step(inst, "fmi2DoStep", currentCommunicationPoint, communicationStepSize);
    if (s <= fmi2Warning && inst->terminateRequested) {
        /* FMI 2.0 has no other way for a slave to end the run: the step is complete, doStep
           returns fmi2Discard, fmi2GetBooleanStatus(fmi2Terminated) is true and
           fmi2LastSuccessfulTime the end of this step (4.2.3); the state is stepFailed. */
        inst->state = StepFailed;
        logStatus(inst, fmi2Discard, "fmi2DoStep: " MODEL_IDENTIFIER " ends the simulation at t = %.17g s "
                  "(fmi2GetBooleanStatus(fmi2Terminated) is fmi2True)", model_time(inst));
        return fmi2Discard;
    }
    return s;
}

fmi2Status fmi2CancelStep(fmi2Component c) {
    /* legal in stepInProgress only, which never occurs (doStep never returns fmi2Pending) */
    return glue_allowed(CAST(c), "fmi2CancelStep", 0) ? fmi2OK : fmi2Error;
}

/* The checks of a status query: the state (fmi2Error) and value (fmi2Error); a kind other than
   `only` is information the slave cannot give: fmi2Discard (4.2.3), with its reason. NULL and
   *status set when the query is not answered. */
static ModelInstance *status_query(fmi2Component c, const char *fn, fmi2StatusKind s, const void *value,
                                   int only, const char *onlyName, fmi2Status *status) {
    ModelInstance *inst = CAST(c);
    *status = fmi2Error;
    if (!glue_allowed(inst, fn, MASK_Status)) return NULL;
    if (!value) {
        logError(inst, "%s: value is NULL", fn);
        return NULL;
    }
    if ((int)s != only) {
        logStatus(inst, fmi2Discard, "%s: status kind %d is not available (%s; doStep is synchronous and "
                  "never returns fmi2Pending)", fn, (int)s, onlyName);
        *status = fmi2Discard;
        return NULL;
    }
    *status = fmi2OK;
    return inst;
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    fmi2Status st;
    status_query(c, "fmi2GetStatus", s, value, -1, "no fmi2Status kind is available", &st);
    return st;
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    fmi2Status st;
    ModelInstance *inst = status_query(c, "fmi2GetRealStatus", s, value, fmi2LastSuccessfulTime,
                                       "only fmi2LastSuccessfulTime", &st);
    if (inst) *value = model_time(inst);
    return st;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    fmi2Status st;
    status_query(c, "fmi2GetIntegerStatus", s, value, -1, "FMI 2.0 defines no integer status", &st);
    return st;
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    fmi2Status st;
    ModelInstance *inst = status_query(c, "fmi2GetBooleanStatus", s, value, fmi2Terminated, "only fmi2Terminated",
                                       &st);
    if (inst) *value = inst->terminateRequested ? fmi2True : fmi2False;
    return st;
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    fmi2Status st;
    status_query(c, "fmi2GetStringStatus", s, value, -1, "no string status is available", &st);
    return st;
}

/* ---- FMU state --------------------------------------------------------------------------- */

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    return glue_get_state(CAST(c), "fmi2GetFMUstate", FMUstate);
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate) {
    return glue_set_state(CAST(c), "fmi2SetFMUstate", FMUstate);
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    return glue_free_state(CAST(c), "fmi2FreeFMUstate", FMUstate);
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size) {
    return glue_state_size(CAST(c), "fmi2SerializedFMUstateSize", FMUstate, size);
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[], size_t size) {
    return glue_serialize_state(CAST(c), "fmi2SerializeFMUstate", FMUstate, (unsigned char *)serializedState, size);
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *FMUstate) {
    return glue_deserialize_state(CAST(c), "fmi2DeSerializeFMUstate", (const unsigned char *)serializedState,
                                  size, FMUstate);
}

/* ---- capabilities declared false in modelDescription.xml -------------------------------- */

#if defined(__GNUC__)
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wunused-parameter"
#endif
fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[], size_t nUnknown,
                                        const fmi2ValueReference vKnown_ref[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[]) {
    if (!glue_allowed(CAST(c), "fmi2GetDirectionalDerivative", MASK_DirDer)) return fmi2Error;
    return glue_unsupported(CAST(c), "fmi2GetDirectionalDerivative");
}
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    if (!glue_allowed(CAST(c), "fmi2SetRealInputDerivatives", MASK_InDer)) return fmi2Error;
    return glue_unsupported(CAST(c), "fmi2SetRealInputDerivatives");
}
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[]) {
    if (!glue_allowed(CAST(c), "fmi2GetRealOutputDerivatives", MASK_OutDer)) return fmi2Error;
    return glue_unsupported(CAST(c), "fmi2GetRealOutputDerivatives");
}
#if defined(__GNUC__)
#pragma GCC diagnostic pop
#endif
