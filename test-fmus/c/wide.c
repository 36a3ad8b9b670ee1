/*
 * "Wide": an FMI 2.0 co-simulation FMU written in C the way third-party FMUs are, with
 * inputs and many outputs of every base type. Used by the master's and the CLI's tests
 * and by the chain benchmark (the modelDescription.xml is written by test-fmus/src/lib.rs).
 *
 *   Real     vr 0 u (input, continuous)  vr 1 ud (input, discrete)
 *            vr 2 y = u, vr 3 yd = ud, vr 4 t (time reached)      outputs, set by doStep
 *            vr 5 stop_at (parameter): the FMU ends the simulation there (fmi2Discard from
 *            fmi2DoStep, then fmi2Terminated true, fmi2LastSuccessfulTime = stop_at)
 *            vr 100+k r_k = u + k                                  outputs, k < WIDE_EXTRA
 *   Integer  vr 0 ui (input)  vr 1 yi = ui  vr 2 n (steps taken)   vr 100+k i_k = n + k
 *   Boolean  vr 0 ub (input)  vr 1 yb = ub                         vr 100+k b_k = (n + k) odd
 *   String   vr 100+k s_k: "output k after n steps", formatted and copied out when asked
 *            for (fmi2GetString), as third-party FMUs do; doStep does not touch them
 */
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2.h"
#ifndef WIDE_EXTRA
#define WIDE_EXTRA 16
#endif
#define FIRST_EXTRA 100

typedef struct {
    double u, ud, y, yd, t, stop_at;
    int ui, yi, n, ub, yb, terminated;
    char strings[WIDE_EXTRA][48];
    char name[64];
    const fmi2CallbackFunctions *cb;
} Wide;

static fmi2Status bad(Wide *w, const char *function, fmi2ValueReference vr) {
    w->cb->logger(w->cb->componentEnvironment, w->name, fmi2Error, "logStatusError",
                  "%s: no variable with value reference %u", function, vr);
    return fmi2Error;
}

static int extra(fmi2ValueReference vr) {
    return vr >= FIRST_EXTRA && vr < FIRST_EXTRA + WIDE_EXTRA ? (int)(vr - FIRST_EXTRA) : -1;
}

static const char *string_output(Wide *w, int k) {
    snprintf(w->strings[k], sizeof w->strings[k], "output %d after %d steps", k, w->n);
    return w->strings[k];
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
    if (type != fmi2CoSimulation || strcmp(guid, "{wide-fixture-1}") != 0) return NULL;
    Wide *w = calloc(1, sizeof(Wide));
    if (!w) return NULL;
    snprintf(w->name, sizeof w->name, "%s", name);
    w->cb = cb;
    w->stop_at = 1e300;
    return w;
}

EXPORT void fmi2FreeInstance(fmi2Component c) { free(c); }
EXPORT fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tolDefined, fmi2Real tol, fmi2Real start,
                                      fmi2Boolean stopDefined, fmi2Real stop) {
    (void)tolDefined; (void)tol; (void)stopDefined; (void)stop;
    ((Wide *)c)->t = start;
    return fmi2OK;
}
EXPORT fmi2Status fmi2EnterInitializationMode(fmi2Component c) { (void)c; return fmi2OK; }
EXPORT fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    Wide *w = c;
    w->y = w->u; w->yd = w->ud; w->yi = w->ui; w->yb = w->ub;
    return fmi2OK;
}
EXPORT fmi2Status fmi2Terminate(fmi2Component c) { (void)c; return fmi2OK; }
EXPORT fmi2Status fmi2Reset(fmi2Component c) {
    Wide *w = c;
    const fmi2CallbackFunctions *cb = w->cb;
    char name[64];
    memcpy(name, w->name, sizeof name);
    memset(w, 0, sizeof *w);
    w->cb = cb;
    memcpy(w->name, name, sizeof name);
    w->stop_at = 1e300;
    return fmi2OK;
}

EXPORT fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real v[]) {
    Wide *w = c;
    for (size_t i = 0; i < n; i++) {
        int k = extra(vr[i]);
        switch (vr[i]) {
        case 0: v[i] = w->u; break;
        case 1: v[i] = w->ud; break;
        case 2: v[i] = w->y; break;
        case 3: v[i] = w->yd; break;
        case 4: v[i] = w->t; break;
        case 5: v[i] = w->stop_at; break;
        default:
            if (k < 0) return bad(w, "fmi2GetReal", vr[i]);
            v[i] = w->y + k;
        }
    }
    return fmi2OK;
}
EXPORT fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real v[]) {
    Wide *w = c;
    for (size_t i = 0; i < n; i++) {
        switch (vr[i]) {
        case 0: w->u = v[i]; break;
        case 1: w->ud = v[i]; break;
        case 5: w->stop_at = v[i]; break;
        default: return bad(w, "fmi2SetReal", vr[i]);
        }
    }
    return fmi2OK;
}
EXPORT fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer v[]) {
    Wide *w = c;
    for (size_t i = 0; i < n; i++) {
        int k = extra(vr[i]);
        switch (vr[i]) {
        case 0: v[i] = w->ui; break;
        case 1: v[i] = w->yi; break;
        case 2: v[i] = w->n; break;
        default:
            if (k < 0) return bad(w, "fmi2GetInteger", vr[i]);
            v[i] = w->n + k;
        }
    }
    return fmi2OK;
}
EXPORT fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer v[]) {
    Wide *w = c;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] != 0) return bad(w, "fmi2SetInteger", vr[i]);
        w->ui = v[i];
    }
    return fmi2OK;
}
EXPORT fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[]) {
    Wide *w = c;
    for (size_t i = 0; i < n; i++) {
        int k = extra(vr[i]);
        if (vr[i] == 0) v[i] = w->ub;
        else if (vr[i] == 1) v[i] = w->yb;
        else if (k >= 0) v[i] = (w->n + k) % 2;
        else return bad(w, "fmi2GetBoolean", vr[i]);
    }
    return fmi2OK;
}
EXPORT fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean v[]) {
    Wide *w = c;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] != 0) return bad(w, "fmi2SetBoolean", vr[i]);
        w->ub = v[i] != 0;
    }
    return fmi2OK;
}
EXPORT fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String v[]) {
    Wide *w = c;
    for (size_t i = 0; i < n; i++) {
        int k = extra(vr[i]);
        if (k < 0) return bad(w, "fmi2GetString", vr[i]);
        v[i] = string_output(w, k);
    }
    return fmi2OK;
}
EXPORT fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String v[]) {
    (void)v;
    return n == 0 ? fmi2OK : bad(c, "fmi2SetString", vr[0]);
}

#include "unsupported.h"

EXPORT fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSetPrior) {
    Wide *w = c;
    (void)noSetPrior;
    if (w->terminated) return fmi2Error;
    w->y = w->u; w->yd = w->ud; w->yi = w->ui; w->yb = w->ub;
    if (t + h > w->stop_at + 1e-9 * h) {
        /* Ends the simulation: goes only as far as stop_at (FMI 2.0 section 4.2.3). */
        w->t = t > w->stop_at ? t : w->stop_at;
        w->terminated = 1;
        w->cb->logger(w->cb->componentEnvironment, w->name, fmi2OK, "logEvents",
                      "reached stop_at = %g: the simulation ends", w->stop_at);
        return fmi2Discard;
    }
    w->t = t + h;
    w->n += 1;
    return fmi2OK;
}
EXPORT fmi2Status fmi2CancelStep(fmi2Component c) { (void)c; return fmi2Error; }
EXPORT fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *v) {
    (void)c; (void)s; (void)v; return fmi2Discard;
}
EXPORT fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *v) {
    if (s != fmi2LastSuccessfulTime) return fmi2Discard;
    *v = ((Wide *)c)->t;
    return fmi2OK;
}
EXPORT fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *v) {
    (void)c; (void)s; (void)v; return fmi2Discard;
}
EXPORT fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *v) {
    if (s != fmi2Terminated) return fmi2Discard;
    *v = ((Wide *)c)->terminated;
    return fmi2OK;
}
EXPORT fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *v) {
    (void)c; (void)s; (void)v; return fmi2Discard;
}
