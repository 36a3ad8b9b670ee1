/*
 * "Faulty": an FMI 2.0 co-simulation FMU written like embedded third-party code: its state
 * lives in static globals, so it declares canBeInstantiatedOnlyOncePerProcess (FMI 2.0
 * section 4.3.1) and refuses a second live instance in the same process. On request it
 * crashes the way third-party FMUs do, in fmi2DoStep, after logging what it is about to do.
 * Used by the process-isolation tests and benchmark (the modelDescription.xml is written by
 * test-fmus/src/lib.rs).
 *
 *   Real     vr 0 u (input)   vr 1 x (output, x' = u, explicit Euler per step)
 *            vr 2 t (output, time reached)   vr 3 fault_at (parameter, s)
 *   Integer  vr 0 n (output, steps taken)
 *   String   vr 0 fault (parameter): "none", "segfault", "abort", "hang" or "exit"; the
 *            first doStep from t >= fault_at does it
 *   FMU state: get/set and serialize (the whole model state, 'FLTY' magic first)
 */
#include <stddef.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "fmi2.h"

enum { FAULT_NONE, FAULT_SEGFAULT, FAULT_ABORT, FAULT_HANG, FAULT_EXIT };
static const char *FAULTS[] = {"none", "segfault", "abort", "hang", "exit"};

/* Everything a step changes: what an FMU state saves. */
typedef struct {
    char magic[4];
    double u, x, t, fault_at;
    int n, fault;
} Model;

/* The one instance this process may hold (embedded-code style). */
static Model model;
static int alive;
static char name[64];
static const fmi2CallbackFunctions *callbacks;
/* Read through a volatile pointer so the compiler keeps the faulting store. */
static int *volatile nowhere;

static void say(fmi2Status status, const char *category, const char *message, double t) {
    callbacks->logger(callbacks->componentEnvironment, name, status, category, message, t);
}

static void reset_model(void) {
    memset(&model, 0, sizeof model);
    memcpy(model.magic, "FLTY", 4);
    model.fault_at = 1e300;
}

EXPORT const char *fmi2GetTypesPlatform(void) { return "default"; }
EXPORT const char *fmi2GetVersion(void) { return "2.0"; }
EXPORT fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cats[]) {
    (void)c; (void)on; (void)n; (void)cats;
    return fmi2OK;
}

EXPORT fmi2Component fmi2Instantiate(fmi2String instance, fmi2Type type, fmi2String guid, fmi2String resources,
                                     const fmi2CallbackFunctions *cb, fmi2Boolean visible, fmi2Boolean logging) {
    (void)resources; (void)visible; (void)logging;
    if (type != fmi2CoSimulation || strcmp(guid, "{faulty-fixture-1}") != 0) return NULL;
    if (alive) {
        cb->logger(cb->componentEnvironment, instance, fmi2Error, "logStatusError",
                   "only one instance per process: '%s' is still alive", name);
        return NULL;
    }
    alive = 1;
    callbacks = cb;
    strncpy(name, instance, sizeof name - 1);
    reset_model();
    return &model;
}

EXPORT void fmi2FreeInstance(fmi2Component c) { (void)c; alive = 0; }
EXPORT fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tolDefined, fmi2Real tol, fmi2Real start,
                                      fmi2Boolean stopDefined, fmi2Real stop) {
    (void)c; (void)tolDefined; (void)tol; (void)stopDefined; (void)stop;
    model.t = start;
    return fmi2OK;
}
EXPORT fmi2Status fmi2EnterInitializationMode(fmi2Component c) { (void)c; return fmi2OK; }
EXPORT fmi2Status fmi2ExitInitializationMode(fmi2Component c) { (void)c; return fmi2OK; }
EXPORT fmi2Status fmi2Terminate(fmi2Component c) { (void)c; return fmi2OK; }
EXPORT fmi2Status fmi2Reset(fmi2Component c) { (void)c; reset_model(); return fmi2OK; }

static fmi2Status bad(const char *function, fmi2ValueReference vr) {
    callbacks->logger(callbacks->componentEnvironment, name, fmi2Error, "logStatusError",
                      "%s: no variable with value reference %u", function, vr);
    return fmi2Error;
}

EXPORT fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real v[]) {
    (void)c;
    for (size_t i = 0; i < n; i++) {
        switch (vr[i]) {
        case 0: v[i] = model.u; break;
        case 1: v[i] = model.x; break;
        case 2: v[i] = model.t; break;
        case 3: v[i] = model.fault_at; break;
        default: return bad("fmi2GetReal", vr[i]);
        }
    }
    return fmi2OK;
}
EXPORT fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real v[]) {
    (void)c;
    for (size_t i = 0; i < n; i++) {
        switch (vr[i]) {
        case 0: model.u = v[i]; break;
        case 3: model.fault_at = v[i]; break;
        default: return bad("fmi2SetReal", vr[i]);
        }
    }
    return fmi2OK;
}
EXPORT fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer v[]) {
    (void)c;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] != 0) return bad("fmi2GetInteger", vr[i]);
        v[i] = model.n;
    }
    return fmi2OK;
}
EXPORT fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer v[]) {
    (void)c; (void)v;
    return n == 0 ? fmi2OK : bad("fmi2SetInteger", vr[0]);
}
EXPORT fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[]) {
    (void)c; (void)v;
    return n == 0 ? fmi2OK : bad("fmi2GetBoolean", vr[0]);
}
EXPORT fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean v[]) {
    (void)c; (void)v;
    return n == 0 ? fmi2OK : bad("fmi2SetBoolean", vr[0]);
}
EXPORT fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String v[]) {
    (void)c;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] != 0) return bad("fmi2GetString", vr[i]);
        v[i] = FAULTS[model.fault];
    }
    return fmi2OK;
}
EXPORT fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String v[]) {
    (void)c;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] != 0) return bad("fmi2SetString", vr[i]);
        int found = -1;
        for (int k = 0; k < (int)(sizeof FAULTS / sizeof FAULTS[0]); k++)
            if (strcmp(v[i], FAULTS[k]) == 0) found = k;
        if (found < 0) {
            callbacks->logger(callbacks->componentEnvironment, name, fmi2Error, "logStatusError",
                              "fault: unknown fault '%s' (none, segfault, abort, hang, exit)", v[i]);
            return fmi2Error;
        }
        model.fault = found;
    }
    return fmi2OK;
}

EXPORT fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *s) {
    (void)c;
    Model *copy = *s ? *s : malloc(sizeof(Model));
    if (!copy) return fmi2Error;
    *copy = model;
    *s = copy;
    return fmi2OK;
}
EXPORT fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate s) {
    (void)c;
    if (!s) return fmi2Error;
    model = *(Model *)s;
    return fmi2OK;
}
EXPORT fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *s) {
    (void)c;
    free(*s);
    *s = NULL;
    return fmi2OK;
}
EXPORT fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate s, size_t *n) {
    (void)c; (void)s;
    *n = sizeof(Model);
    return fmi2OK;
}
EXPORT fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate s, fmi2Byte b[], size_t n) {
    (void)c;
    if (n < sizeof(Model)) return fmi2Error;
    memcpy(b, s, sizeof(Model));
    return fmi2OK;
}
EXPORT fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte b[], size_t n, fmi2FMUstate *s) {
    (void)c;
    if (n != sizeof(Model) || memcmp(b, "FLTY", 4) != 0) {
        callbacks->logger(callbacks->componentEnvironment, name, fmi2Error, "logStatusError",
                          "fmi2DeSerializeFMUstate: not a Faulty state (%u bytes)", (unsigned)n);
        return fmi2Error;
    }
    Model *copy = malloc(sizeof(Model));
    if (!copy) return fmi2Error;
    memcpy(copy, b, sizeof(Model));
    *s = copy;
    return fmi2OK;
}
EXPORT fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu,
                                               const fmi2ValueReference z[], size_t nz, const fmi2Real du[],
                                               fmi2Real dz[]) {
    (void)c; (void)u; (void)nu; (void)z; (void)nz; (void)du; (void)dz; return fmi2Error;
}
EXPORT fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                              const fmi2Integer order[], const fmi2Real v[]) {
    (void)c; (void)vr; (void)n; (void)order; (void)v; return fmi2Error;
}
EXPORT fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                               const fmi2Integer order[], fmi2Real v[]) {
    (void)c; (void)vr; (void)n; (void)order; (void)v; return fmi2Error;
}

EXPORT fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSetPrior) {
    (void)c; (void)noSetPrior;
    if (model.fault != FAULT_NONE && t >= model.fault_at - 1e-9 * h) {
        switch (model.fault) {
        case FAULT_SEGFAULT:
            say(fmi2OK, "logEvents", "doStep at t = %g: dereferencing a null pointer", t);
            *nowhere = 1;
            break;
        case FAULT_ABORT:
            say(fmi2OK, "logEvents", "doStep at t = %g: assertion failed, calling abort()", t);
            abort();
        case FAULT_HANG:
            say(fmi2OK, "logEvents", "doStep at t = %g: waiting for a lock that never comes", t);
            for (;;) sleep(1);
        case FAULT_EXIT:
            say(fmi2OK, "logEvents", "doStep at t = %g: licence check failed, calling exit(3)", t);
            exit(3);
        }
    }
    model.x += h * model.u;
    model.t = t + h;
    model.n += 1;
    return fmi2OK;
}
EXPORT fmi2Status fmi2CancelStep(fmi2Component c) { (void)c; return fmi2Error; }
EXPORT fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *v) {
    (void)c; (void)s; (void)v; return fmi2Discard;
}
EXPORT fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *v) {
    (void)c;
    if (s != fmi2LastSuccessfulTime) return fmi2Discard;
    *v = model.t;
    return fmi2OK;
}
EXPORT fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *v) {
    (void)c; (void)s; (void)v; return fmi2Discard;
}
EXPORT fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *v) {
    (void)c;
    if (s != fmi2Terminated) return fmi2Discard;
    *v = 0;
    return fmi2OK;
}
EXPORT fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *v) {
    (void)c; (void)s; (void)v; return fmi2Discard;
}
