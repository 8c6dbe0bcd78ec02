/* A first-order lag as an FMI 2.0 co-simulation FMU that provides output derivatives and
 * interpolates its input (maxOutputDerivativeOrder = 1, canInterpolateInputs = true), for the
 * measured coupling order of the master (tests/cosim/test_input_derivatives.py).
 *
 *   x' = -a x + b u,   y = x   (no direct feedthrough), x(start) = x0, a > 0
 *
 * Over a step from t of length h the input is u(t + s) = u + du s, with du the derivative set
 * by fmi2SetRealInputDerivatives (0 when none was set since u was last set), and the step is
 * the exact solution for that input:
 *
 *   x(t + h) = E x + b (u p1 + du p2),  E = exp(-a h), p1 = (1 - E)/a, p2 = (h - p1)/a.
 *
 * The output derivative is y' = x' = -a x + b u_end with the input extrapolated to the end of
 * the step, u_end = u + du h (after initialisation: u). The only error of a co-simulation of
 * lags is therefore the coupling. Value references: Real vr k is reals[k] (model.h).
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "model.h"
#include "fmu_getset.h"

typedef struct {
    fmi2CallbackFunctions cb;
    char name[64];
    double time;
    double du;      /* input derivative [1/s] */
    double u_end;   /* the input at the end of the last step */
    double reals[NR];
} Instance;

static void say(Instance *c, const char *msg) {
    if (c->cb.logger) c->cb.logger(c->cb.componentEnvironment, c->name, fmi2Error,
                                   "logStatusError", msg);
}

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cats[]) {
    (void)c; (void)on; (void)n; (void)cats;
    return fmi2OK;
}

static void reset(Instance *c) {
    c->time = 0.0;
    c->du = 0.0;
    for (int k = 0; k < NR; k++) c->reals[k] = R_START[k];
    c->u_end = c->reals[R_u];
}

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String res,
                              const fmi2CallbackFunctions *cb, fmi2Boolean visible,
                              fmi2Boolean logging) {
    (void)res; (void)visible; (void)logging;
    if (type != fmi2CoSimulation || !cb || strcmp(guid, MODEL_GUID) != 0) return NULL;
    Instance *c = (Instance *)calloc(1, sizeof(Instance));
    if (!c) return NULL;
    c->cb = *cb;
    snprintf(c->name, sizeof c->name, "%s", name ? name : "");
    reset(c);
    return c;
}

void fmi2FreeInstance(fmi2Component c) { free(c); }

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tol_on, fmi2Real tol, fmi2Real start,
                               fmi2Boolean stop_on, fmi2Real stop) {
    (void)tol_on; (void)tol; (void)stop_on; (void)stop;
    ((Instance *)c)->time = start;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) { (void)c; return fmi2OK; }

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    Instance *s = (Instance *)c;
    if (!(s->reals[R_a] > 0.0)) {
        say(s, "a must be > 0");
        return fmi2Error;
    }
    s->reals[R_y] = s->reals[R_x0];
    s->u_end = s->reals[R_u];
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c) { (void)c; return fmi2OK; }
fmi2Status fmi2Reset(fmi2Component c) { reset((Instance *)c); return fmi2OK; }

/* fmi2Get/fmi2Set: the shared block (fmu_getset.h); a new u without a derivative is held. */
#define FMU_INSTANCE Instance
#define FMU_BAD_VR(s, r) say(s, "value reference out of range")
#define FMU_NONE(s, what) say(s, "only Real variables")
#define STORE_REAL                                                                            \
    s->reals[vr[k]] = v[k];                                                                   \
    if (vr[k] == R_u) {                                                                       \
        s->du = 0.0;                                                                          \
        s->u_end = v[k];                                                                      \
    }
FMU_GETTER(fmi2GetReal, fmi2Real, NR, ;, v[k] = s->reals[vr[k]])
FMU_SETTER(fmi2SetReal, fmi2Real, NR, STORE_REAL, ;)

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                       const fmi2Integer order[], const fmi2Real v[]) {
    Instance *s = (Instance *)c;
    for (size_t k = 0; k < n; k++) {
        if (vr[k] != R_u || order[k] != 1) {
            say(s, "only the first derivative of u can be set");
            return fmi2Error;
        }
        s->du = v[k];
    }
    return fmi2OK;
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                        const fmi2Integer order[], fmi2Real v[]) {
    Instance *s = (Instance *)c;
    for (size_t k = 0; k < n; k++) {
        if (vr[k] != R_y || order[k] != 1) {
            say(s, "only the first derivative of y is provided");
            return fmi2Error;
        }
        v[k] = -s->reals[R_a] * s->reals[R_y] + s->reals[R_b] * s->u_end;
    }
    return fmi2OK;
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean no_set_prior) {
    Instance *s = (Instance *)c;
    (void)no_set_prior;
    const double a = s->reals[R_a], b = s->reals[R_b], u = s->reals[R_u];
    const double E = exp(-a * h), p1 = (1.0 - E) / a, p2 = (h - p1) / a;
    s->reals[R_y] = E * s->reals[R_y] + b * (u * p1 + s->du * p2);
    s->u_end = u + s->du * h;
    s->time = t + h;
    return fmi2OK;
}

/* ---- the rest of the API: nothing to do, or not supported */
FMU_NO_VALUES(fmi2GetInteger, fmi2Integer, "Integer")
FMU_NO_VALUES(fmi2GetBoolean, fmi2Boolean, "Boolean")
FMU_NO_VALUES(fmi2GetString, fmi2String, "String")
FMU_NO_VALUES(fmi2SetInteger, const fmi2Integer, "Integer")
FMU_NO_VALUES(fmi2SetBoolean, const fmi2Boolean, "Boolean")
FMU_NO_VALUES(fmi2SetString, const fmi2String, "String")

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state) {
    Instance *copy = *state ? (Instance *)*state : (Instance *)malloc(sizeof(Instance));
    if (!copy) return fmi2Error;
    *copy = *(Instance *)c;
    *state = copy;
    return fmi2OK;
}
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state) {
    Instance *s = (Instance *)c;
    fmi2CallbackFunctions cb = s->cb;
    *s = *(Instance *)state;
    s->cb = cb;
    return fmi2OK;
}
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state) {
    (void)c;
    free(*state);
    *state = NULL;
    return fmi2OK;
}
fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate st, size_t *size) {
    (void)c; (void)st; (void)size;
    return fmi2Error;
}
fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate st, fmi2Byte b[], size_t n) {
    (void)c; (void)st; (void)b; (void)n;
    return fmi2Error;
}
fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte b[], size_t n, fmi2FMUstate *st) {
    (void)c; (void)b; (void)n; (void)st;
    return fmi2Error;
}
fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu,
                                        const fmi2ValueReference k[], size_t nk,
                                        const fmi2Real dk[], fmi2Real du[]) {
    (void)c; (void)u; (void)nu; (void)k; (void)nk; (void)dk; (void)du;
    return fmi2Error;
}
fmi2Status fmi2CancelStep(fmi2Component c) { (void)c; return fmi2Error; }
fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind k, fmi2Status *v) {
    (void)c; (void)k; (void)v;
    return fmi2Discard;
}
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind k, fmi2Real *v) {
    if (k != fmi2LastSuccessfulTime) return fmi2Discard;
    *v = ((Instance *)c)->time;
    return fmi2OK;
}
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind k, fmi2Integer *v) {
    (void)c; (void)k; (void)v;
    return fmi2Discard;
}
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind k, fmi2Boolean *v) {
    (void)c;
    if (k != fmi2Terminated) return fmi2Discard;
    *v = fmi2False;
    return fmi2OK;
}
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind k, fmi2String *v) {
    (void)c; (void)k; (void)v;
    return fmi2Discard;
}
