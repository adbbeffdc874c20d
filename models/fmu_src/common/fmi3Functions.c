/*
 * FMI 3.0 Co-Simulation API of the RobUSt-sim FMUs: a thin layer over the version-neutral core
 * (cosimulation.c, see model.h), from the same model.c as the FMI 2.0 build, as the
 * modelica/Reference-FMUs do. Scalars only (each vector element its own variable, as in FMI 2.0,
 * so one SSP connects either build); Float64/Int32/Boolean/String map to the core's
 * double/int/bool/const char *; fmi2Status values map one to one to fmi3Status.
 *
 * Co-Simulation without event mode, early return or intermediate update: the states are
 * Instantiated, InitializationMode, StepMode (StepComplete), Terminated and the error state.
 * Every other FMI 3.0 function is exported (the standard requires all) and returns fmi3Error
 * with a logged message.
 */
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"
#include "model.h"

#define CAST(c) ((ModelInstance *)(c))
#define S3(s) ((fmi3Status)(s)) /* fmi2OK..fmi2Fatal = fmi3OK..fmi3Fatal */

/* The FMI 3.0 Co-Simulation state table (FMI 3.0, 2.3 "State Machine and Semantics" and 4.2.1
   "State: Step Mode"; Instantiated, Initialization Mode, Step Mode, Terminated; no event,
   configuration or intermediate update mode), over the states this FMU can be in. After
   fmi3Error the standard's state is Terminated (2.3.1): the core's Error state has exactly
   Terminated's calls here. tests/test_fmu_state_table.py holds the table as the standard's
   text gives it and calls every cell. */
#define S_TERMINATED (S_TERM | S_ERR)

const GlueMasks glue_masks = {
    S_INST,                                 /* the startTime of fmi3EnterInitializationMode */
    S_INST,                                 /* fmi3EnterInitializationMode */
    S_INIT,                                 /* fmi3ExitInitializationMode */
    S_STEP,                                 /* fmi3Terminate: super state Initialized */
    S_ALL,                                  /* fmi3Reset: super state FMU State Settable */
    S_INST | S_INIT | S_STEP | S_TERMINATED, /* fmi3Get{VariableType} (Instantiated: start values) */
    S_INST | S_INIT | S_STEP,               /* fmi3Set{VariableType}: not in Terminated */
    S_STEP,                                 /* fmi3DoStep */
    S_ALL,                                  /* fmi3GetFMUState: super state FMU State Settable */
    S_ALL,                                  /* fmi3SetFMUState, Free/SerializedSize/Serialize/Deserialize */
    "StepMode",
};

static void logger3(const ModelInstance *inst, fmi2Status status, const char *category, const char *message) {
    fmi3LogMessageCallback fn = (fmi3LogMessageCallback)inst->logFn;
    if (fn) fn((fmi3InstanceEnvironment)inst->logEnv, S3(status), category, message);
}

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[]) {
    return S3(glue_set_debug_logging(CAST(instance), "fmi3SetDebugLogging", loggingOn, nCategories, categories));
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken,
                                         fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                         fmi3Boolean eventModeUsed, fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables,
                                         fmi3InstanceEnvironment instanceEnvironment,
                                         fmi3LogMessageCallback logMessage,
                                         fmi3IntermediateUpdateCallback intermediateUpdate) {
    (void)visible; (void)earlyReturnAllowed; (void)requiredIntermediateVariables;
    (void)intermediateUpdate; /* no early return: no intermediate updates are ever made */
    if (!instanceName || !instanceName[0]) return NULL;
    if (eventModeUsed || nRequiredIntermediateVariables > 0) {
        if (logMessage)
            logMessage(instanceEnvironment, fmi3Error, "logStatusError", "fmi3InstantiateCoSimulation: "
                       MODEL_IDENTIFIER " has no event mode and no intermediate variables");
        return NULL;
    }
    /* resourcePath is a native path (FMI 3.0 2.3.1), ending in a separator */
    return glue_instantiate(instanceName, instantiationToken, resourcePath, loggingOn, logger3,
                            instanceEnvironment, (void (*)(void))logMessage);
}

void fmi3FreeInstance(fmi3Instance instance) { glue_free(CAST(instance)); }

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined, fmi3Float64 tolerance,
                                       fmi3Float64 startTime, fmi3Boolean stopTimeDefined, fmi3Float64 stopTime) {
    fmi2Status s;
    (void)toleranceDefined; (void)tolerance; (void)stopTimeDefined; (void)stopTime;
    s = glue_setup(CAST(instance), "fmi3EnterInitializationMode", startTime);
    if (s != fmi2OK) return S3(s);
    return S3(glue_enter_init(CAST(instance), "fmi3EnterInitializationMode"));
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance) {
    return S3(glue_exit_init(CAST(instance), "fmi3ExitInitializationMode"));
}

fmi3Status fmi3Terminate(fmi3Instance instance) { return S3(glue_terminate(CAST(instance), "fmi3Terminate")); }

fmi3Status fmi3Reset(fmi3Instance instance) { return S3(glue_reset(CAST(instance), "fmi3Reset")); }

/* ---- getters and setters: scalars, so nValues must equal nValueReferences --------------- */

static bool counts_ok(ModelInstance *inst, const char *fn, size_t nvr, size_t nValues) {
    if (!inst) return false;
    if (nvr != nValues) {
        logError(inst, "%s: nValues = %zu differs from nValueReferences = %zu (every variable of "
                 MODEL_IDENTIFIER " is a scalar)", fn, nValues, nvr);
        return false;
    }
    return true;
}

#define GET3(FN, T, VT)                                                                              \
    fmi3Status FN(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, T values[],        \
                  size_t nValues) {                                                                  \
        if (!counts_ok(CAST(instance), #FN, nvr, nValues)) return fmi3Error;                         \
        return S3(glue_get(CAST(instance), #FN, vr, nvr, VT, (void *)values));                       \
    }
#define SET3(FN, T, VT)                                                                              \
    fmi3Status FN(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, const T values[],  \
                  size_t nValues) {                                                                  \
        if (!counts_ok(CAST(instance), #FN, nvr, nValues)) return fmi3Error;                         \
        return S3(glue_set(CAST(instance), #FN, vr, nvr, VT, (const void *)values));                 \
    }

/* The independent variable time has the value reference after the declared ones. */
#define VR_TIME N_VARIABLES

fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3Float64 values[],
                          size_t nValues) {
    ModelInstance *inst = CAST(instance);
    size_t i;
    if (!counts_ok(inst, "fmi3GetFloat64", nvr, nValues)) return fmi3Error;
    if (nvr == 0 || !vr || !values) return S3(glue_get(inst, "fmi3GetFloat64", vr, nvr, T_REAL, values));
    for (i = 0; i < nvr; i++) {
        fmi2Status s;
        if (vr[i] == VR_TIME) {
            if (!glue_allowed(inst, "fmi3GetFloat64", glue_masks.get)) return fmi3Error;
            values[i] = model_time(inst);
            continue;
        }
        s = glue_get(inst, "fmi3GetFloat64", &vr[i], 1, T_REAL, &values[i]);
        if (s > fmi2Warning) return S3(s);
    }
    return fmi3OK;
}

GET3(fmi3GetInt32, fmi3Int32, T_INTEGER)
GET3(fmi3GetBoolean, fmi3Boolean, T_BOOLEAN)
GET3(fmi3GetString, fmi3String, T_STRING)
SET3(fmi3SetFloat64, fmi3Float64, T_REAL)
SET3(fmi3SetInt32, fmi3Int32, T_INTEGER)
SET3(fmi3SetBoolean, fmi3Boolean, T_BOOLEAN)
SET3(fmi3SetString, fmi3String, T_STRING)

/* ---- co-simulation ----------------------------------------------------------------------- */

fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint,
                      fmi3Float64 communicationStepSize, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                      fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation, fmi3Boolean *earlyReturn,
                      fmi3Float64 *lastSuccessfulTime) {
    ModelInstance *inst = CAST(instance);
    fmi2Status s;
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!inst) return fmi3Error;
    if (!eventHandlingNeeded || !terminateSimulation || !earlyReturn || !lastSuccessfulTime) {
        logError(inst, "fmi3DoStep: eventHandlingNeeded, terminateSimulation, earlyReturn or lastSuccessfulTime "
                 "is NULL");
        return fmi3Error;
    }
    s = glue_do_step(inst, "fmi3DoStep", currentCommunicationPoint, communicationStepSize);
    *eventHandlingNeeded = fmi3False;
    /* the model asked to end the simulation: the importer must call fmi3Terminate (4.2.1) */
    *terminateSimulation = s <= fmi2Warning && inst->terminateRequested ? fmi3True : fmi3False;
    *earlyReturn = fmi3False;
    *lastSuccessfulTime = model_time(inst);
    return S3(s);
}

/* ---- FMU state ---------------------------------------------------------------------------- */

fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
    return S3(glue_get_state(CAST(instance), "fmi3GetFMUState", FMUState));
}

fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState FMUState) {
    return S3(glue_set_state(CAST(instance), "fmi3SetFMUState", FMUState));
}

fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
    return S3(glue_free_state(CAST(instance), "fmi3FreeFMUState", FMUState));
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState FMUState, size_t *size) {
    return S3(glue_state_size(CAST(instance), "fmi3SerializedFMUStateSize", FMUState, size));
}

fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState FMUState, fmi3Byte serializedState[],
                                 size_t size) {
    return S3(glue_serialize_state(CAST(instance), "fmi3SerializeFMUState", FMUState, serializedState, size));
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte serializedState[], size_t size,
                                   fmi3FMUState *FMUState) {
    return S3(glue_deserialize_state(CAST(instance), "fmi3DeserializeFMUState", serializedState, size, FMUState));
}

/* ---- not supported: interfaces and capabilities declared absent in modelDescription.xml -- */

#if defined(__GNUC__)
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wunused-parameter"
#endif

/* The instantiation functions of the other interfaces: no instance, one logged reason. */
static fmi3Instance co_simulation_only(fmi3InstanceEnvironment instanceEnvironment,
                                       fmi3LogMessageCallback logMessage, fmi3String message) {
    if (logMessage) logMessage(instanceEnvironment, fmi3Error, "logStatusError", message);
    return NULL;
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage) {
    return co_simulation_only(instanceEnvironment, logMessage,
                              "fmi3InstantiateModelExchange: " MODEL_IDENTIFIER " supports Co-Simulation only");
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String instanceName, fmi3String instantiationToken,
                                               fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                               fmi3InstanceEnvironment instanceEnvironment,
                                               fmi3LogMessageCallback logMessage, fmi3ClockUpdateCallback clockUpdate,
                                               fmi3LockPreemptionCallback lockPreemption,
                                               fmi3UnlockPreemptionCallback unlockPreemption) {
    return co_simulation_only(instanceEnvironment, logMessage,
                              "fmi3InstantiateScheduledExecution: " MODEL_IDENTIFIER " supports Co-Simulation only");
}

/* NO0: a function of the instance alone; NO: with more arguments (C99 needs at least one
   argument for a macro's "...") */
#define NO0(FN) \
    fmi3Status FN(fmi3Instance instance) { return S3(glue_unsupported(CAST(instance), #FN)); }
#define NO(FN, ...) \
    fmi3Status FN(fmi3Instance instance, __VA_ARGS__) { return S3(glue_unsupported(CAST(instance), #FN)); }
#define NO_ARRAY(FN, T) NO(FN, const fmi3ValueReference vr[], size_t nvr, T values[], size_t nValues)

NO0(fmi3EnterEventMode)
NO0(fmi3EnterConfigurationMode)
NO0(fmi3ExitConfigurationMode)
NO0(fmi3EnterStepMode)
NO0(fmi3EnterContinuousTimeMode)
NO0(fmi3EvaluateDiscreteStates)
NO_ARRAY(fmi3GetFloat32, fmi3Float32)
NO_ARRAY(fmi3GetInt8, fmi3Int8)
NO_ARRAY(fmi3GetUInt8, fmi3UInt8)
NO_ARRAY(fmi3GetInt16, fmi3Int16)
NO_ARRAY(fmi3GetUInt16, fmi3UInt16)
NO_ARRAY(fmi3GetUInt32, fmi3UInt32)
NO_ARRAY(fmi3GetInt64, fmi3Int64)
NO_ARRAY(fmi3GetUInt64, fmi3UInt64)
NO_ARRAY(fmi3SetFloat32, const fmi3Float32)
NO_ARRAY(fmi3SetInt8, const fmi3Int8)
NO_ARRAY(fmi3SetUInt8, const fmi3UInt8)
NO_ARRAY(fmi3SetInt16, const fmi3Int16)
NO_ARRAY(fmi3SetUInt16, const fmi3UInt16)
NO_ARRAY(fmi3SetUInt32, const fmi3UInt32)
NO_ARRAY(fmi3SetInt64, const fmi3Int64)
NO_ARRAY(fmi3SetUInt64, const fmi3UInt64)
NO(fmi3GetBinary, const fmi3ValueReference vr[], size_t nvr, size_t valueSizes[], fmi3Binary values[], size_t nValues)
NO(fmi3SetBinary, const fmi3ValueReference vr[], size_t nvr, const size_t valueSizes[], const fmi3Binary values[],
   size_t nValues)
NO(fmi3GetClock, const fmi3ValueReference vr[], size_t nvr, fmi3Clock values[])
NO(fmi3SetClock, const fmi3ValueReference vr[], size_t nvr, const fmi3Clock values[])
NO(fmi3GetNumberOfVariableDependencies, fmi3ValueReference valueReference, size_t *nDependencies)
NO(fmi3GetVariableDependencies, fmi3ValueReference dependent, size_t elementIndicesOfDependent[],
   fmi3ValueReference independents[], size_t elementIndicesOfIndependents[], fmi3DependencyKind dependencyKinds[],
   size_t nDependencies)
NO(fmi3GetDirectionalDerivative, const fmi3ValueReference unknowns[], size_t nUnknowns,
   const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[], size_t nSeed,
   fmi3Float64 sensitivity[], size_t nSensitivity)
NO(fmi3GetAdjointDerivative, const fmi3ValueReference unknowns[], size_t nUnknowns,
   const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[], size_t nSeed,
   fmi3Float64 sensitivity[], size_t nSensitivity)
NO(fmi3GetIntervalDecimal, const fmi3ValueReference vr[], size_t nvr, fmi3Float64 intervals[],
   fmi3IntervalQualifier qualifiers[])
NO(fmi3GetIntervalFraction, const fmi3ValueReference vr[], size_t nvr, fmi3UInt64 counters[],
   fmi3UInt64 resolutions[], fmi3IntervalQualifier qualifiers[])
NO(fmi3GetShiftDecimal, const fmi3ValueReference vr[], size_t nvr, fmi3Float64 shifts[])
NO(fmi3GetShiftFraction, const fmi3ValueReference vr[], size_t nvr, fmi3UInt64 counters[], fmi3UInt64 resolutions[])
NO(fmi3SetIntervalDecimal, const fmi3ValueReference vr[], size_t nvr, const fmi3Float64 intervals[])
NO(fmi3SetIntervalFraction, const fmi3ValueReference vr[], size_t nvr, const fmi3UInt64 counters[],
   const fmi3UInt64 resolutions[])
NO(fmi3SetShiftDecimal, const fmi3ValueReference vr[], size_t nvr, const fmi3Float64 shifts[])
NO(fmi3SetShiftFraction, const fmi3ValueReference vr[], size_t nvr, const fmi3UInt64 counters[],
   const fmi3UInt64 resolutions[])
NO(fmi3UpdateDiscreteStates, fmi3Boolean *discreteStatesNeedUpdate, fmi3Boolean *terminateSimulation,
   fmi3Boolean *nominalsOfContinuousStatesChanged, fmi3Boolean *valuesOfContinuousStatesChanged,
   fmi3Boolean *nextEventTimeDefined, fmi3Float64 *nextEventTime)
NO(fmi3CompletedIntegratorStep, fmi3Boolean noSetFMUStatePriorToCurrentPoint, fmi3Boolean *enterEventMode,
   fmi3Boolean *terminateSimulation)
NO(fmi3SetTime, fmi3Float64 time)
NO(fmi3SetContinuousStates, const fmi3Float64 continuousStates[], size_t nContinuousStates)
NO(fmi3GetContinuousStateDerivatives, fmi3Float64 derivatives[], size_t nContinuousStates)
NO(fmi3GetEventIndicators, fmi3Float64 eventIndicators[], size_t nEventIndicators)
NO(fmi3GetContinuousStates, fmi3Float64 continuousStates[], size_t nContinuousStates)
NO(fmi3GetNominalsOfContinuousStates, fmi3Float64 nominals[], size_t nContinuousStates)
NO(fmi3GetNumberOfEventIndicators, size_t *nEventIndicators)
NO(fmi3GetNumberOfContinuousStates, size_t *nContinuousStates)
NO(fmi3GetOutputDerivatives, const fmi3ValueReference vr[], size_t nvr, const fmi3Int32 orders[],
   fmi3Float64 values[], size_t nValues)
NO(fmi3ActivateModelPartition, fmi3ValueReference clockReference, fmi3Float64 activationTime)

#if defined(__GNUC__)
#pragma GCC diagnostic pop
#endif
