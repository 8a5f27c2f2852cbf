/*
 * FMI 2.0 co-simulation interface of a milltwin mill drive (converter + induction motor + drive train + load).
 * The drive's stepping and equilibrium are in drive_core.h (shared with the FMI 3.0 interface).
 *
 * Source: FMI 2.0.4 standard (Modelica Association), chapters 2 and 4 (co-simulation).
 */
#include <stdarg.h>

#include "fmi2Functions.h"
#include "drive_core.h"

enum { ST_INSTANTIATED, ST_INIT, ST_STEP, ST_TERMINATED, ST_ERROR };

typedef struct {
    char *name;
    const fmi2CallbackFunctions *cb;
    int logging;
    int phase;
    MtCore m;
} Comp;

static void logmsg(Comp *c, fmi2Status st, const char *cat, const char *fmt, ...) {
    char buf[512];
    va_list ap;
    if (!c || !c->cb || !c->cb->logger) return;
    if (st == fmi2OK && !c->logging) return;
    va_start(ap, fmt);
    vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    c->cb->logger(c->cb->componentEnvironment, c->name, st, cat, "%s", buf);
}

static fmi2Status fail(Comp *c, const char *fmt, const char *what) {
    logmsg(c, fmi2Error, "logStatusError", fmt, what);
    return fmi2Error;
}

static void set_start(Comp *c) {
    mt_set_start(&c->m);
    c->phase = ST_INSTANTIATED;
}

/* ------------------------------------------------------------------------------------------- FMI 2.0 */
const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component comp, fmi2Boolean loggingOn, size_t n, const fmi2String cats[]) {
    (void)n; (void)cats;
    ((Comp *)comp)->logging = loggingOn;
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String resourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn) {
    Comp *c;
    (void)resourceLocation; (void)visible;
    if (!functions || !functions->logger) return NULL;
    if (fmuType != fmi2CoSimulation) {
        functions->logger(functions->componentEnvironment, instanceName, fmi2Error, "logStatusError",
                          "this FMU supports co-simulation only");
        return NULL;
    }
    if (!fmuGUID || strcmp(fmuGUID, MT_GUID) != 0) {
        functions->logger(functions->componentEnvironment, instanceName, fmi2Error, "logStatusError",
                          "GUID %s does not match this binary's %s", fmuGUID ? fmuGUID : "(null)", MT_GUID);
        return NULL;
    }
    c = (Comp *)calloc(1, sizeof(Comp));
    if (!c) return NULL;
    c->name = (char *)malloc(strlen(instanceName ? instanceName : "") + 1);
    strcpy(c->name, instanceName ? instanceName : "");
    c->cb = functions;
    c->logging = loggingOn;
    if (mt_alloc(&c->m)) {
        mt_free(&c->m); free(c->name); free(c);
        return NULL;
    }
    set_start(c);
    return c;
}

void fmi2FreeInstance(fmi2Component comp) {
    Comp *c = (Comp *)comp;
    if (!c) return;
    mt_free(&c->m); free(c->name); free(c);
}

fmi2Status fmi2SetupExperiment(fmi2Component comp, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    (void)toleranceDefined; (void)tolerance; (void)stopTimeDefined; (void)stopTime;
    ((Comp *)comp)->m.t = startTime;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component comp) {
    Comp *c = (Comp *)comp;
    if (c->phase != ST_INSTANTIATED) return fail(c, "%s", "enterInitializationMode out of order");
    c->phase = ST_INIT;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component comp) {
    Comp *c = (Comp *)comp;
    char msg[256];
    if (c->phase != ST_INIT) return fail(c, "%s", "exitInitializationMode out of order");
    if (mt_initialise(&c->m, msg, sizeof msg)) {
        c->phase = ST_ERROR;
        return fail(c, "%s", msg);
    }
    c->phase = ST_STEP;
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component comp) { ((Comp *)comp)->phase = ST_TERMINATED; return fmi2OK; }

fmi2Status fmi2Reset(fmi2Component comp) { set_start((Comp *)comp); return fmi2OK; }

static int is_tunable_time(const Comp *c) { return c->phase == ST_INSTANTIATED || c->phase == ST_INIT; }

fmi2Status fmi2GetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    Comp *c = (Comp *)comp;
    size_t i;
    for (i = 0; i < nvr; i++) {
        if (vr[i] >= MT_N_REAL) return fail(c, "%s", "getReal: unknown value reference");
        value[i] = c->m.r[vr[i]];
    }
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]) {
    Comp *c = (Comp *)comp;
    size_t i;
    for (i = 0; i < nvr; i++) {
        if (vr[i] >= MT_VR_OUT0) return fail(c, "%s", "setReal: only parameters and inputs can be set");
        if (vr[i] < MT_VR_WSET && !is_tunable_time(c))
            return fail(c, "%s", "setReal: a fixed parameter can be set only before exitInitializationMode");
        c->m.r[vr[i]] = value[i];
    }
    return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[]) {
    Comp *c = (Comp *)comp;
    size_t i;
    for (i = 0; i < nvr; i++) {
        if (vr[i] != MT_VR_FIDELITY) return fail(c, "%s", "getInteger: unknown value reference");
        value[i] = c->m.fidelity;
    }
    return fmi2OK;
}

fmi2Status fmi2SetInteger(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[]) {
    Comp *c = (Comp *)comp;
    size_t i;
    for (i = 0; i < nvr; i++) {
        if (vr[i] != MT_VR_FIDELITY) return fail(c, "%s", "setInteger: unknown value reference");
        if (!is_tunable_time(c)) return fail(c, "%s", "fidelity can be set only before exitInitializationMode");
        c->m.fidelity = value[i];
    }
    return fmi2OK;
}

fmi2Status fmi2GetBoolean(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[]) {
    Comp *c = (Comp *)comp;
    size_t i;
    for (i = 0; i < nvr; i++) {
        if (vr[i] != MT_VR_BUILTIN) return fail(c, "%s", "getBoolean: unknown value reference");
        value[i] = c->m.builtin ? fmi2True : fmi2False;
    }
    return fmi2OK;
}

fmi2Status fmi2SetBoolean(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[]) {
    Comp *c = (Comp *)comp;
    size_t i;
    for (i = 0; i < nvr; i++) {
        if (vr[i] != MT_VR_BUILTIN) return fail(c, "%s", "setBoolean: unknown value reference");
        if (!is_tunable_time(c)) return fail(c, "%s", "builtin_load can be set only before exitInitializationMode");
        c->m.builtin = value[i] ? 1 : 0;
    }
    return fmi2OK;
}

fmi2Status fmi2GetString(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, fmi2String value[]) {
    (void)vr; (void)value;
    return nvr ? fail((Comp *)comp, "%s", "this FMU has no String variables") : fmi2OK;
}

fmi2Status fmi2SetString(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[]) {
    (void)vr; (void)value;
    return nvr ? fail((Comp *)comp, "%s", "this FMU has no String variables") : fmi2OK;
}

fmi2Status fmi2DoStep(fmi2Component comp, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    Comp *c = (Comp *)comp;
    char msg[256];
    int rc;
    (void)noSetFMUStatePriorToCurrentPoint;
    if (c->phase != ST_STEP) return fail(c, "%s", "doStep outside step mode");
    rc = mt_step(&c->m, currentCommunicationPoint, communicationStepSize, msg, sizeof msg);
    if (rc == 2) c->phase = ST_ERROR;
    return rc ? fail(c, "%s", msg) : fmi2OK;
}

fmi2Status fmi2CancelStep(fmi2Component comp) { (void)comp; return fmi2Error; }

fmi2Status fmi2GetStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Status *value) {
    (void)comp; (void)s; *value = fmi2OK; return fmi2Discard;
}
fmi2Status fmi2GetRealStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Real *value) {
    Comp *c = (Comp *)comp;
    if (s == fmi2LastSuccessfulTime) { *value = c->m.t; return fmi2OK; }
    return fmi2Discard;
}
fmi2Status fmi2GetIntegerStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Integer *value) {
    (void)comp; (void)s; (void)value; return fmi2Discard;
}
fmi2Status fmi2GetBooleanStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Boolean *value) {
    (void)comp; (void)s; *value = fmi2False; return fmi2Discard;
}
fmi2Status fmi2GetStringStatus(fmi2Component comp, const fmi2StatusKind s, fmi2String *value) {
    (void)comp; (void)s; (void)value; return fmi2Discard;
}

/* not supported (canGetAndSetFMUstate, canSerializeFMUstate, providesDirectionalDerivative are false) */
fmi2Status fmi2GetFMUstate(fmi2Component comp, fmi2FMUstate *s) { (void)s; return fail((Comp *)comp, "%s", "FMU state not supported"); }
fmi2Status fmi2SetFMUstate(fmi2Component comp, fmi2FMUstate s) { (void)s; return fail((Comp *)comp, "%s", "FMU state not supported"); }
fmi2Status fmi2FreeFMUstate(fmi2Component comp, fmi2FMUstate *s) { (void)s; return fail((Comp *)comp, "%s", "FMU state not supported"); }
fmi2Status fmi2SerializedFMUstateSize(fmi2Component comp, fmi2FMUstate s, size_t *n) {
    (void)s; (void)n; return fail((Comp *)comp, "%s", "FMU state not supported");
}
fmi2Status fmi2SerializeFMUstate(fmi2Component comp, fmi2FMUstate s, fmi2Byte b[], size_t n) {
    (void)s; (void)b; (void)n; return fail((Comp *)comp, "%s", "FMU state not supported");
}
fmi2Status fmi2DeSerializeFMUstate(fmi2Component comp, const fmi2Byte b[], size_t n, fmi2FMUstate *s) {
    (void)s; (void)b; (void)n; return fail((Comp *)comp, "%s", "FMU state not supported");
}
fmi2Status fmi2GetDirectionalDerivative(fmi2Component comp, const fmi2ValueReference u[], size_t nu,
                                        const fmi2ValueReference z[], size_t nz, const fmi2Real dv[], fmi2Real dz[]) {
    (void)u; (void)nu; (void)z; (void)nz; (void)dv; (void)dz;
    return fail((Comp *)comp, "%s", "directional derivatives not provided");
}
fmi2Status fmi2SetRealInputDerivatives(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    (void)vr; (void)nvr; (void)order; (void)value;
    return fail((Comp *)comp, "%s", "input derivatives not supported (maxOutputDerivativeOrder 0)");
}
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[]) {
    (void)vr; (void)nvr; (void)order; (void)value;
    return fail((Comp *)comp, "%s", "output derivatives not supported");
}
