/*
 * FMI 3.0 co-simulation interface of a milltwin mill drive (converter + induction motor + drive train + load).
 * The same drive, stepping and numbers as the FMI 2.0 interface: both sit on drive_core.h. Value references
 * are unique across types (FMI 3.0): the Float64 variables first (MT_VR_*), then fidelity (Int32),
 * builtin_load (Boolean) and the independent variable time.
 *
 * Source: FMI 3.0.1 standard (Modelica Association), chapters 2 and 4 (co-simulation).
 */
#include <stdarg.h>

#include "fmi3Functions.h"
#include "drive_core.h"

#define VR3_FIDELITY (MT_N_REAL)
#define VR3_BUILTIN (MT_N_REAL + 1)
#define VR3_TIME (MT_N_REAL + 2)

enum { ST_INSTANTIATED, ST_INIT, ST_STEP, ST_TERMINATED, ST_ERROR };

typedef struct {
    fmi3InstanceEnvironment env;
    fmi3LogMessageCallback log;
    int logging;
    int phase;
    MtCore m;
} Inst;

static fmi3Status fail(fmi3Instance instance, const char *what) {
    Inst *c = (Inst *)instance;
    if (c && c->log) c->log(c->env, fmi3Error, "logStatusError", what);
    return fmi3Error;
}

static int tunable(const Inst *c) { return c->phase == ST_INSTANTIATED || c->phase == ST_INIT; }

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn, size_t n, const fmi3String cats[]) {
    (void)n; (void)cats;
    ((Inst *)instance)->logging = loggingOn;
    return fmi3OK;
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken,
                                         fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                         fmi3Boolean eventModeUsed, fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables,
                                         fmi3InstanceEnvironment instanceEnvironment,
                                         fmi3LogMessageCallback logMessage,
                                         fmi3IntermediateUpdateCallback intermediateUpdate) {
    Inst *c;
    (void)instanceName; (void)resourcePath; (void)visible; (void)earlyReturnAllowed;
    (void)requiredIntermediateVariables; (void)nRequiredIntermediateVariables; (void)intermediateUpdate;
    if (!instantiationToken || strcmp(instantiationToken, MT_GUID) != 0) {
        if (logMessage) logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                                   "the instantiation token does not match this binary's");
        return NULL;
    }
    if (eventModeUsed) {
        if (logMessage) logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                                   "event mode is not supported (the drive has no events)");
        return NULL;
    }
    c = (Inst *)calloc(1, sizeof(Inst));
    if (!c) return NULL;
    c->env = instanceEnvironment;
    c->log = logMessage;
    c->logging = loggingOn;
    if (mt_alloc(&c->m)) {
        mt_free(&c->m); free(c);
        return NULL;
    }
    c->phase = ST_INSTANTIATED;
    return c;
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage) {
    (void)instanceName; (void)instantiationToken; (void)resourcePath; (void)visible; (void)loggingOn;
    if (logMessage) logMessage(instanceEnvironment, fmi3Error, "logStatusError", "co-simulation only");
    return NULL;
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String instanceName, fmi3String instantiationToken,
                                               fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                               fmi3InstanceEnvironment instanceEnvironment,
                                               fmi3LogMessageCallback logMessage,
                                               fmi3ClockUpdateCallback clockUpdate,
                                               fmi3LockPreemptionCallback lockPreemption,
                                               fmi3UnlockPreemptionCallback unlockPreemption) {
    (void)instanceName; (void)instantiationToken; (void)resourcePath; (void)visible; (void)loggingOn;
    (void)clockUpdate; (void)lockPreemption; (void)unlockPreemption;
    if (logMessage) logMessage(instanceEnvironment, fmi3Error, "logStatusError", "co-simulation only");
    return NULL;
}

void fmi3FreeInstance(fmi3Instance instance) {
    Inst *c = (Inst *)instance;
    if (!c) return;
    mt_free(&c->m);
    free(c);
}

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined, fmi3Float64 tolerance,
                                       fmi3Float64 startTime, fmi3Boolean stopTimeDefined, fmi3Float64 stopTime) {
    Inst *c = (Inst *)instance;
    (void)toleranceDefined; (void)tolerance; (void)stopTimeDefined; (void)stopTime;
    if (c->phase != ST_INSTANTIATED) return fail(instance, "enterInitializationMode out of order");
    c->m.t = startTime;
    c->phase = ST_INIT;
    return fmi3OK;
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance) {
    Inst *c = (Inst *)instance;
    char msg[256];
    if (c->phase != ST_INIT) return fail(instance, "exitInitializationMode out of order");
    if (mt_initialise(&c->m, msg, sizeof msg)) {
        c->phase = ST_ERROR;
        return fail(instance, msg);
    }
    c->phase = ST_STEP;
    return fmi3OK;
}

fmi3Status fmi3EnterStepMode(fmi3Instance instance) { (void)instance; return fmi3OK; }

fmi3Status fmi3Terminate(fmi3Instance instance) { ((Inst *)instance)->phase = ST_TERMINATED; return fmi3OK; }

fmi3Status fmi3Reset(fmi3Instance instance) {
    Inst *c = (Inst *)instance;
    mt_set_start(&c->m);
    c->phase = ST_INSTANTIATED;
    return fmi3OK;
}

fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint, fmi3Float64 communicationStepSize,
                      fmi3Boolean noSetFMUStatePriorToCurrentPoint, fmi3Boolean *eventHandlingNeeded,
                      fmi3Boolean *terminateSimulation, fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime) {
    Inst *c = (Inst *)instance;
    char msg[256];
    int rc;
    (void)noSetFMUStatePriorToCurrentPoint;
    if (eventHandlingNeeded) *eventHandlingNeeded = fmi3False;
    if (terminateSimulation) *terminateSimulation = fmi3False;
    if (earlyReturn) *earlyReturn = fmi3False;
    if (c->phase != ST_STEP) return fail(instance, "doStep outside step mode");
    rc = mt_step(&c->m, currentCommunicationPoint, communicationStepSize, msg, sizeof msg);
    if (lastSuccessfulTime) *lastSuccessfulTime = c->m.t;
    if (rc == 2) c->phase = ST_ERROR;
    return rc ? fail(instance, msg) : fmi3OK;
}

/* ---------------------------------------------------------------------------- the drive's variables */
fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3Float64 values[],
                          size_t nValues) {
    Inst *c = (Inst *)instance;
    size_t i;
    if (nValues < nvr) return fail(instance, "getFloat64: fewer values than value references");
    for (i = 0; i < nvr; i++) {
        if (vr[i] == VR3_TIME) { values[i] = c->m.t; continue; }
        if (vr[i] >= MT_N_REAL) return fail(instance, "getFloat64: not a Float64 variable");
        values[i] = c->m.r[vr[i]];
    }
    return fmi3OK;
}

fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, const fmi3Float64 values[],
                          size_t nValues) {
    Inst *c = (Inst *)instance;
    size_t i;
    if (nValues < nvr) return fail(instance, "setFloat64: fewer values than value references");
    for (i = 0; i < nvr; i++) {
        if (vr[i] >= MT_VR_OUT0) return fail(instance, "setFloat64: only parameters and inputs can be set");
        if (vr[i] < MT_VR_WSET && !tunable(c))
            return fail(instance, "setFloat64: a fixed parameter can be set only before exitInitializationMode");
        c->m.r[vr[i]] = values[i];
    }
    return fmi3OK;
}

fmi3Status fmi3GetInt32(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3Int32 values[],
                        size_t nValues) {
    Inst *c = (Inst *)instance;
    size_t i;
    if (nValues < nvr) return fail(instance, "getInt32: fewer values than value references");
    for (i = 0; i < nvr; i++) {
        if (vr[i] != VR3_FIDELITY) return fail(instance, "getInt32: not an Int32 variable");
        values[i] = c->m.fidelity;
    }
    return fmi3OK;
}

fmi3Status fmi3SetInt32(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, const fmi3Int32 values[],
                        size_t nValues) {
    Inst *c = (Inst *)instance;
    size_t i;
    if (nValues < nvr) return fail(instance, "setInt32: fewer values than value references");
    for (i = 0; i < nvr; i++) {
        if (vr[i] != VR3_FIDELITY) return fail(instance, "setInt32: not an Int32 variable");
        if (!tunable(c)) return fail(instance, "fidelity can be set only before exitInitializationMode");
        c->m.fidelity = values[i];
    }
    return fmi3OK;
}

fmi3Status fmi3GetBoolean(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3Boolean values[],
                          size_t nValues) {
    Inst *c = (Inst *)instance;
    size_t i;
    if (nValues < nvr) return fail(instance, "getBoolean: fewer values than value references");
    for (i = 0; i < nvr; i++) {
        if (vr[i] != VR3_BUILTIN) return fail(instance, "getBoolean: not a Boolean variable");
        values[i] = c->m.builtin ? fmi3True : fmi3False;
    }
    return fmi3OK;
}

fmi3Status fmi3SetBoolean(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, const fmi3Boolean values[],
                          size_t nValues) {
    Inst *c = (Inst *)instance;
    size_t i;
    if (nValues < nvr) return fail(instance, "setBoolean: fewer values than value references");
    for (i = 0; i < nvr; i++) {
        if (vr[i] != VR3_BUILTIN) return fail(instance, "setBoolean: not a Boolean variable");
        if (!tunable(c)) return fail(instance, "builtin_load can be set only before exitInitializationMode");
        c->m.builtin = values[i] ? 1 : 0;
    }
    return fmi3OK;
}

/* ------------------------------------------------------------------ types the drive has no variable of */
#define NO_VARIABLES_GET(T, NAME)                                                                          \
    fmi3Status fmi3Get##NAME(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, T values[],   \
                             size_t nValues) {                                                             \
        (void)vr; (void)values; (void)nValues;                                                             \
        return nvr ? fail(instance, "this FMU has no " #NAME " variables") : fmi3OK;                       \
    }
#define NO_VARIABLES_SET(T, NAME)                                                                          \
    fmi3Status fmi3Set##NAME(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,              \
                             const T values[], size_t nValues) {                                           \
        (void)vr; (void)values; (void)nValues;                                                             \
        return nvr ? fail(instance, "this FMU has no " #NAME " variables") : fmi3OK;                       \
    }
#define NO_VARIABLES(T, NAME) NO_VARIABLES_GET(T, NAME) NO_VARIABLES_SET(T, NAME)

NO_VARIABLES(fmi3Float32, Float32)
NO_VARIABLES(fmi3Int8, Int8)
NO_VARIABLES(fmi3UInt8, UInt8)
NO_VARIABLES(fmi3Int16, Int16)
NO_VARIABLES(fmi3UInt16, UInt16)
NO_VARIABLES(fmi3UInt32, UInt32)
NO_VARIABLES(fmi3Int64, Int64)
NO_VARIABLES(fmi3UInt64, UInt64)
NO_VARIABLES(fmi3String, String)

fmi3Status fmi3GetBinary(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, size_t valueSizes[],
                         fmi3Binary values[], size_t nValues) {
    (void)vr; (void)valueSizes; (void)values; (void)nValues;
    return nvr ? fail(instance, "this FMU has no Binary variables") : fmi3OK;
}
fmi3Status fmi3SetBinary(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, const size_t valueSizes[],
                         const fmi3Binary values[], size_t nValues) {
    (void)vr; (void)valueSizes; (void)values; (void)nValues;
    return nvr ? fail(instance, "this FMU has no Binary variables") : fmi3OK;
}
fmi3Status fmi3GetClock(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3Clock values[]) {
    (void)vr; (void)values;
    return nvr ? fail(instance, "this FMU has no clocks") : fmi3OK;
}
fmi3Status fmi3SetClock(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, const fmi3Clock values[]) {
    (void)vr; (void)values;
    return nvr ? fail(instance, "this FMU has no clocks") : fmi3OK;
}

/* ---------------------------------------------------------- not supported (the model description says so) */
fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance instance, fmi3ValueReference vr, size_t *n) {
    (void)vr; (void)n; return fail(instance, "variable dependencies are not provided");
}
fmi3Status fmi3GetVariableDependencies(fmi3Instance instance, fmi3ValueReference dependent,
                                       size_t elementIndicesOfDependent[], fmi3ValueReference independents[],
                                       size_t elementIndicesOfIndependents[], fmi3DependencyKind dependencyKinds[],
                                       size_t nDependencies) {
    (void)dependent; (void)elementIndicesOfDependent; (void)independents; (void)elementIndicesOfIndependents;
    (void)dependencyKinds; (void)nDependencies;
    return fail(instance, "variable dependencies are not provided");
}
fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *s) { (void)s; return fail(instance, "FMU state not supported"); }
fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState s) { (void)s; return fail(instance, "FMU state not supported"); }
fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *s) { (void)s; return fail(instance, "FMU state not supported"); }
fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState s, size_t *size) {
    (void)s; (void)size; return fail(instance, "FMU state not supported");
}
fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState s, fmi3Byte serializedState[], size_t size) {
    (void)s; (void)serializedState; (void)size; return fail(instance, "FMU state not supported");
}
fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte serializedState[], size_t size,
                                   fmi3FMUState *s) {
    (void)s; (void)serializedState; (void)size; return fail(instance, "FMU state not supported");
}
fmi3Status fmi3GetDirectionalDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                        const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
                                        size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity) {
    (void)unknowns; (void)nUnknowns; (void)knowns; (void)nKnowns; (void)seed; (void)nSeed; (void)sensitivity;
    (void)nSensitivity;
    return fail(instance, "directional derivatives not provided");
}
fmi3Status fmi3GetAdjointDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                    const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
                                    size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity) {
    (void)unknowns; (void)nUnknowns; (void)knowns; (void)nKnowns; (void)seed; (void)nSeed; (void)sensitivity;
    (void)nSensitivity;
    return fail(instance, "adjoint derivatives not provided");
}
fmi3Status fmi3EnterConfigurationMode(fmi3Instance instance) { return fail(instance, "no structural parameters"); }
fmi3Status fmi3ExitConfigurationMode(fmi3Instance instance) { return fail(instance, "no structural parameters"); }
fmi3Status fmi3GetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                  fmi3Float64 intervals[], fmi3IntervalQualifier qualifiers[]) {
    (void)vr; (void)nvr; (void)intervals; (void)qualifiers; return fail(instance, "this FMU has no clocks");
}
fmi3Status fmi3GetIntervalFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                   fmi3UInt64 counters[], fmi3UInt64 resolutions[], fmi3IntervalQualifier qualifiers[]) {
    (void)vr; (void)nvr; (void)counters; (void)resolutions; (void)qualifiers; return fail(instance, "this FMU has no clocks");
}
fmi3Status fmi3GetShiftDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3Float64 shifts[]) {
    (void)vr; (void)nvr; (void)shifts; return fail(instance, "this FMU has no clocks");
}
fmi3Status fmi3GetShiftFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3UInt64 counters[],
                                fmi3UInt64 resolutions[]) {
    (void)vr; (void)nvr; (void)counters; (void)resolutions; return fail(instance, "this FMU has no clocks");
}
fmi3Status fmi3SetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                  const fmi3Float64 intervals[]) {
    (void)vr; (void)nvr; (void)intervals; return fail(instance, "this FMU has no clocks");
}
fmi3Status fmi3SetIntervalFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                   const fmi3UInt64 counters[], const fmi3UInt64 resolutions[]) {
    (void)vr; (void)nvr; (void)counters; (void)resolutions; return fail(instance, "this FMU has no clocks");
}
fmi3Status fmi3SetShiftDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                               const fmi3Float64 shifts[]) {
    (void)vr; (void)nvr; (void)shifts; return fail(instance, "this FMU has no clocks");
}
fmi3Status fmi3SetShiftFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                const fmi3UInt64 counters[], const fmi3UInt64 resolutions[]) {
    (void)vr; (void)nvr; (void)counters; (void)resolutions; return fail(instance, "this FMU has no clocks");
}
fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance instance) { (void)instance; return fmi3OK; }
fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance, fmi3Boolean *discreteStatesNeedUpdate,
                                    fmi3Boolean *terminateSimulation, fmi3Boolean *nominalsOfContinuousStatesChanged,
                                    fmi3Boolean *valuesOfContinuousStatesChanged, fmi3Boolean *nextEventTimeDefined,
                                    fmi3Float64 *nextEventTime) {
    (void)instance; (void)nextEventTime;
    if (discreteStatesNeedUpdate) *discreteStatesNeedUpdate = fmi3False;
    if (terminateSimulation) *terminateSimulation = fmi3False;
    if (nominalsOfContinuousStatesChanged) *nominalsOfContinuousStatesChanged = fmi3False;
    if (valuesOfContinuousStatesChanged) *valuesOfContinuousStatesChanged = fmi3False;
    if (nextEventTimeDefined) *nextEventTimeDefined = fmi3False;
    return fmi3OK;
}
fmi3Status fmi3EnterEventMode(fmi3Instance instance) { return fail(instance, "the drive has no events"); }
fmi3Status fmi3GetOutputDerivatives(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                    const fmi3Int32 orders[], fmi3Float64 values[], size_t nValues) {
    (void)vr; (void)nvr; (void)orders; (void)values; (void)nValues;
    return fail(instance, "output derivatives not provided (maxOutputDerivativeOrder 0)");
}
fmi3Status fmi3ActivateModelPartition(fmi3Instance instance, fmi3ValueReference clockReference,
                                      fmi3Float64 activationTime) {
    (void)clockReference; (void)activationTime; return fail(instance, "co-simulation only");
}

/* model exchange: not provided (the model description declares co-simulation only) */
fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance instance) { return fail(instance, "co-simulation only"); }
fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean *enterEventMode, fmi3Boolean *terminateSimulation) {
    (void)noSetFMUStatePriorToCurrentPoint; (void)enterEventMode; (void)terminateSimulation;
    return fail(instance, "co-simulation only");
}
fmi3Status fmi3SetTime(fmi3Instance instance, fmi3Float64 time) { (void)time; return fail(instance, "co-simulation only"); }
fmi3Status fmi3SetContinuousStates(fmi3Instance instance, const fmi3Float64 x[], size_t n) {
    (void)x; (void)n; return fail(instance, "co-simulation only");
}
fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance instance, fmi3Float64 d[], size_t n) {
    (void)d; (void)n; return fail(instance, "co-simulation only");
}
fmi3Status fmi3GetEventIndicators(fmi3Instance instance, fmi3Float64 e[], size_t n) {
    (void)e; (void)n; return fail(instance, "co-simulation only");
}
fmi3Status fmi3GetContinuousStates(fmi3Instance instance, fmi3Float64 x[], size_t n) {
    (void)x; (void)n; return fail(instance, "co-simulation only");
}
fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance instance, fmi3Float64 nominals[], size_t n) {
    (void)nominals; (void)n; return fail(instance, "co-simulation only");
}
fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance, size_t *n) {
    (void)n; return fail(instance, "co-simulation only");
}
fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance, size_t *n) {
    (void)n; return fail(instance, "co-simulation only");
}
