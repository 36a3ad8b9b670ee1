/*
 * "Feedthrough": an FMI 2.0 co-simulation FMU in C modelled on the Modelica Reference
 * FMUs' Feedthrough: every input of every base type, Enumeration included, passed straight
 * to an output of the same type (direct feedthrough: a get returns what was last set).
 * Used by the CLI's input tests and by the master benchmark's many-variable chain (the
 * modelDescription.xml is written by test-fmus/src/lib.rs).
 *
 *   Real     vr 1 Float64_fixed_parameter, vr 2 Float64_tunable_parameter
 *            vr 3 Float64_continuous_input -> vr 4 Float64_continuous_output
 *            vr 5 Float64_discrete_input   -> vr 6 Float64_discrete_output
 *   Integer  vr 1 Int32_input -> vr 2 Int32_output
 *            vr 3 Enumeration_input -> vr 4 Enumeration_output (type Option: 1, 2; any
 *            other value set is refused, as the Reference FMU does)
 *   Boolean  vr 1 Boolean_input -> vr 2 Boolean_output
 *   String   vr 1 String_parameter
 *   and, for k < FEED_EXTRA, of each type: vr 100+k <t>_in_k -> vr 200+k <t>_out_k
 *   (String inputs copied into the FMU's own buffers when set, as third-party FMUs do).
 *   Real vr 7 time: the time reached.
 *   Integer vr 5 instances: the instances alive in this loaded copy of the library (a
 *   host that loads one library for several instances shows more than 1).
 */
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2.h"
#ifndef FEED_EXTRA
#define FEED_EXTRA 24
#endif
#define IN0 100
#define OUT0 200
#define STRLEN 64

typedef struct {
    double fixed, tunable, cont, disc, time;
    int i32, enumeration, boolean;
    double r[FEED_EXTRA];
    int i[FEED_EXTRA], b[FEED_EXTRA];
    char s[FEED_EXTRA][STRLEN];
    char string_parameter[STRLEN];
    char name[64];
    const fmi2CallbackFunctions *cb;
} Feed;

/* Instances alive in this copy of the library. */
static int live = 0;

static fmi2Status bad(Feed *f, const char *function, fmi2ValueReference vr) {
    f->cb->logger(f->cb->componentEnvironment, f->name, fmi2Error, "logStatusError",
                  "%s: no variable with value reference %u", function, vr);
    return fmi2Error;
}

/* k for vr = base + k, k < FEED_EXTRA; else -1. */
static int extra(fmi2ValueReference vr, unsigned base) {
    return vr >= base && vr < base + FEED_EXTRA ? (int)(vr - base) : -1;
}

static void defaults(Feed *f) {
    f->enumeration = 1;
    snprintf(f->string_parameter, STRLEN, "Set me!");
}

EXPORT const char *fmi2GetTypesPlatform(void) { return "default"; }
EXPORT const char *fmi2GetVersion(void) { return "2.0"; }
EXPORT fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cats[]) {
    (void)c; (void)on; (void)n; (void)cats;
    return fmi2OK;
}

EXPORT fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String resources,
                                     const fmi2CallbackFunctions *cb, fmi2Boolean visible, fmi2Boolean logging) {
    (void)resources; (void)visible; (void)logging;
    if (type != fmi2CoSimulation || strcmp(guid, "{feedthrough-fixture-1}") != 0) return NULL;
    Feed *f = calloc(1, sizeof(Feed));
    if (!f) return NULL;
    snprintf(f->name, sizeof f->name, "%s", name);
    f->cb = cb;
    defaults(f);
    live += 1;
    return f;
}

EXPORT void fmi2FreeInstance(fmi2Component c) {
    if (c) live -= 1;
    free(c);
}
EXPORT fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tolDefined, fmi2Real tol, fmi2Real start,
                                      fmi2Boolean stopDefined, fmi2Real stop) {
    (void)tolDefined; (void)tol; (void)stopDefined; (void)stop;
    ((Feed *)c)->time = start;
    return fmi2OK;
}
EXPORT fmi2Status fmi2EnterInitializationMode(fmi2Component c) { (void)c; return fmi2OK; }
EXPORT fmi2Status fmi2ExitInitializationMode(fmi2Component c) { (void)c; return fmi2OK; }
EXPORT fmi2Status fmi2Terminate(fmi2Component c) { (void)c; return fmi2OK; }
EXPORT fmi2Status fmi2Reset(fmi2Component c) {
    Feed *f = c;
    const fmi2CallbackFunctions *cb = f->cb;
    char name[64];
    memcpy(name, f->name, sizeof name);
    memset(f, 0, sizeof *f);
    f->cb = cb;
    memcpy(f->name, name, sizeof name);
    defaults(f);
    return fmi2OK;
}

EXPORT fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real v[]) {
    Feed *f = c;
    for (size_t i = 0; i < n; i++) {
        int k;
        switch (vr[i]) {
        case 1: v[i] = f->fixed; break;
        case 2: v[i] = f->tunable; break;
        case 3: case 4: v[i] = f->cont; break;
        case 5: case 6: v[i] = f->disc; break;
        case 7: v[i] = f->time; break;
        default:
            if ((k = extra(vr[i], IN0)) < 0 && (k = extra(vr[i], OUT0)) < 0) return bad(f, "fmi2GetReal", vr[i]);
            v[i] = f->r[k];
        }
    }
    return fmi2OK;
}
EXPORT fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real v[]) {
    Feed *f = c;
    for (size_t i = 0; i < n; i++) {
        int k;
        switch (vr[i]) {
        case 1: f->fixed = v[i]; break;
        case 2: f->tunable = v[i]; break;
        case 3: f->cont = v[i]; break;
        case 5: f->disc = v[i]; break;
        default:
            if ((k = extra(vr[i], IN0)) < 0) return bad(f, "fmi2SetReal", vr[i]);
            f->r[k] = v[i];
        }
    }
    return fmi2OK;
}
EXPORT fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer v[]) {
    Feed *f = c;
    for (size_t i = 0; i < n; i++) {
        int k;
        switch (vr[i]) {
        case 1: case 2: v[i] = f->i32; break;
        case 3: case 4: v[i] = f->enumeration; break;
        case 5: v[i] = live; break;
        default:
            if ((k = extra(vr[i], IN0)) < 0 && (k = extra(vr[i], OUT0)) < 0) return bad(f, "fmi2GetInteger", vr[i]);
            v[i] = f->i[k];
        }
    }
    return fmi2OK;
}
EXPORT fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer v[]) {
    Feed *f = c;
    for (size_t i = 0; i < n; i++) {
        int k;
        switch (vr[i]) {
        case 1: f->i32 = v[i]; break;
        case 3:
            if (v[i] < 1 || v[i] > 2) {
                f->cb->logger(f->cb->componentEnvironment, f->name, fmi2Error, "logStatusError",
                              "%d is not a legal value for Enumeration_input.", v[i]);
                return fmi2Error;
            }
            f->enumeration = v[i];
            break;
        default:
            if ((k = extra(vr[i], IN0)) < 0) return bad(f, "fmi2SetInteger", vr[i]);
            f->i[k] = v[i];
        }
    }
    return fmi2OK;
}
EXPORT fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[]) {
    Feed *f = c;
    for (size_t i = 0; i < n; i++) {
        int k;
        if (vr[i] == 1 || vr[i] == 2) v[i] = f->boolean;
        else if ((k = extra(vr[i], IN0)) >= 0 || (k = extra(vr[i], OUT0)) >= 0) v[i] = f->b[k];
        else return bad(f, "fmi2GetBoolean", vr[i]);
    }
    return fmi2OK;
}
EXPORT fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean v[]) {
    Feed *f = c;
    for (size_t i = 0; i < n; i++) {
        int k;
        if (vr[i] == 1) f->boolean = v[i] != 0;
        else if ((k = extra(vr[i], IN0)) >= 0) f->b[k] = v[i] != 0;
        else return bad(f, "fmi2SetBoolean", vr[i]);
    }
    return fmi2OK;
}
EXPORT fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String v[]) {
    Feed *f = c;
    for (size_t i = 0; i < n; i++) {
        int k;
        if (vr[i] == 1) v[i] = f->string_parameter;
        else if ((k = extra(vr[i], IN0)) >= 0 || (k = extra(vr[i], OUT0)) >= 0) v[i] = f->s[k];
        else return bad(f, "fmi2GetString", vr[i]);
    }
    return fmi2OK;
}
EXPORT fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String v[]) {
    Feed *f = c;
    for (size_t i = 0; i < n; i++) {
        int k;
        if (vr[i] == 1) snprintf(f->string_parameter, STRLEN, "%s", v[i] ? v[i] : "");
        else if ((k = extra(vr[i], IN0)) >= 0) snprintf(f->s[k], STRLEN, "%s", v[i] ? v[i] : "");
        else return bad(f, "fmi2SetString", vr[i]);
    }
    return fmi2OK;
}

#include "unsupported.h"

EXPORT fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSetPrior) {
    (void)noSetPrior;
    ((Feed *)c)->time = t + h;
    return fmi2OK;
}
EXPORT fmi2Status fmi2CancelStep(fmi2Component c) { (void)c; return fmi2Error; }
EXPORT fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *v) {
    (void)c; (void)s; (void)v; return fmi2Discard;
}
EXPORT fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *v) {
    (void)c; (void)s; (void)v; return fmi2Discard;
}
EXPORT fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *v) {
    (void)c; (void)s; (void)v; return fmi2Discard;
}
EXPORT fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *v) {
    (void)c; (void)s; (void)v; return fmi2Discard;
}
EXPORT fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *v) {
    (void)c; (void)s; (void)v; return fmi2Discard;
}
