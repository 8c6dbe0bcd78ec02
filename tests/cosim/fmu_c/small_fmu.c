/* Small FMI 2.0 co-simulation FMUs in C for the master's tests and benchmarks.
 *
 * One source, two models chosen at compile time (the build in tests/cosim/c_fmus.py also
 * generates "model.h": the slot macros R_<name>, I_<name>, B_<name>, the counts NR, NI, NB and
 * the start values, from the same variable table as the modelDescription.xml):
 *
 *  - VanDerPol (-DMODEL_VanDerPol): x1' = x2, x2' = mu (1 - x1^2) x2 - x1 + u, integrated by
 *    `substeps` classical RK4 steps per doStep. Outputs x1, x2 (state only: no direct
 *    feedthrough), positive = (x1 > 0) and crossings = the number of doSteps that changed the
 *    sign of x1.
 *  - Feedthrough (-DMODEL_Feedthrough): y = u, yi = ui, yb = ub (direct feedthrough of a Real,
 *    an Integer and a Boolean). Its doStep returns fmi2Error from t >= error_at, fmi2Discard
 *    with fmi2GetBooleanStatus(fmi2Terminated) = true from t >= terminate_at, and fmi2Warning
 *    (having stepped) from t >= warn_at (each off when < 0).
 *
 * Value references index per type: Real vr k is reals[k], Integer vr k integers[k], Boolean vr
 * k booleans[k]. Values are SI without units (the models are dimensionless).
 */
#include <stdarg.h>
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
    int terminated;
    double reals[NR > 0 ? NR : 1];
    int integers[NI > 0 ? NI : 1];
    int booleans[NB > 0 ? NB : 1];
} Instance;

static void say(Instance *c, fmi2Status st, const char *fmt, ...) {
    char msg[256];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(msg, sizeof msg, fmt, ap);
    va_end(ap);
    /* the message goes as the format itself (a host's logger may not format): no '%' in it */
    for (char *p = msg; *p; p++)
        if (*p == '%') *p = ' ';
    if (c->cb.logger) c->cb.logger(c->cb.componentEnvironment, c->name, st, "logStatusError", msg);
}

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cats[]) {
    (void)c; (void)on; (void)n; (void)cats;
    return fmi2OK;
}

static void reset(Instance *c) {
    c->time = 0.0;
    c->terminated = 0;
    for (int k = 0; k < NR; k++) c->reals[k] = R_START[k];
    for (int k = 0; k < NI; k++) c->integers[k] = I_START[k];
    for (int k = 0; k < NB; k++) c->booleans[k] = B_START[k];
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

#ifdef MODEL_VanDerPol
static void initial_state(Instance *c) {
    c->reals[R_x1] = c->reals[R_x1_0];
    c->reals[R_x2] = c->reals[R_x2_0];
    c->booleans[B_positive] = c->reals[R_x1] > 0.0;
}
#endif

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
#ifdef MODEL_VanDerPol
    Instance *s = (Instance *)c;
    initial_state(s);
    if (s->integers[I_substeps] < 1) {
        say(s, fmi2Error, "substeps must be >= 1 (got %d)", s->integers[I_substeps]);
        return fmi2Error;
    }
#else
    (void)c;
#endif
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c) { (void)c; return fmi2OK; }
fmi2Status fmi2Reset(fmi2Component c) { reset((Instance *)c); return fmi2OK; }

/* Direct feedthrough: the outputs follow the inputs at every get. */
static void outputs(Instance *c) {
#ifdef MODEL_Feedthrough
    c->reals[R_y] = c->reals[R_u];
    c->integers[I_yi] = c->integers[I_ui];
    c->booleans[B_yb] = c->booleans[B_ub];
#else
    (void)c;
#endif
}

/* fmi2Get/fmi2Set: the shared block (fmu_getset.h); a get first updates the outputs. */
#define FMU_INSTANCE Instance
#define FMU_BAD_VR(s, r) say(s, fmi2Error, "value reference %u out of range", (unsigned)(r))
#define FMU_NONE(s, what) say(s, fmi2Error, "no " what " variables")
FMU_GETTER(fmi2GetReal, fmi2Real, NR, outputs(s), v[k] = s->reals[vr[k]])
FMU_GETTER(fmi2GetInteger, fmi2Integer, NI, outputs(s), v[k] = s->integers[vr[k]])
FMU_GETTER(fmi2GetBoolean, fmi2Boolean, NB, outputs(s), v[k] = s->booleans[vr[k]])
FMU_NO_VALUES(fmi2GetString, fmi2String, "String")
FMU_SETTER(fmi2SetReal, fmi2Real, NR, s->reals[vr[k]] = v[k], ;)
FMU_SETTER(fmi2SetInteger, fmi2Integer, NI, s->integers[vr[k]] = v[k], ;)
FMU_SETTER(fmi2SetBoolean, fmi2Boolean, NB, s->booleans[vr[k]] = v[k] != fmi2False, ;)
FMU_NO_VALUES(fmi2SetString, const fmi2String, "String")

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state) {
    Instance *s = (Instance *)c;
    Instance *copy = *state ? (Instance *)*state : (Instance *)malloc(sizeof(Instance));
    if (!copy) return fmi2Error;
    *copy = *s;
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
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                       const fmi2Integer order[], const fmi2Real v[]) {
    (void)c; (void)vr; (void)n; (void)order; (void)v;
    return fmi2Error;
}
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                        const fmi2Integer order[], fmi2Real v[]) {
    (void)c; (void)vr; (void)n; (void)order; (void)v;
    return fmi2Error;
}
fmi2Status fmi2CancelStep(fmi2Component c) { (void)c; return fmi2Error; }

#ifdef MODEL_VanDerPol
static void rhs(double mu, double u, double x1, double x2, double *d1, double *d2) {
    *d1 = x2;
    *d2 = mu * (1.0 - x1 * x1) * x2 - x1 + u;
}
#endif

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean no_set_prior) {
    Instance *s = (Instance *)c;
    (void)no_set_prior;
#ifdef MODEL_VanDerPol
    const double mu = s->reals[R_mu], u = s->reals[R_u];
    const int n = s->integers[I_substeps];
    const double dt = h / n;
    double x1 = s->reals[R_x1], x2 = s->reals[R_x2];
    const int was_positive = x1 > 0.0;
    for (int k = 0; k < n; k++) {
        double a1, a2, b1, b2, c1, c2, e1, e2;
        rhs(mu, u, x1, x2, &a1, &a2);
        rhs(mu, u, x1 + 0.5 * dt * a1, x2 + 0.5 * dt * a2, &b1, &b2);
        rhs(mu, u, x1 + 0.5 * dt * b1, x2 + 0.5 * dt * b2, &c1, &c2);
        rhs(mu, u, x1 + dt * c1, x2 + dt * c2, &e1, &e2);
        x1 += dt / 6.0 * (a1 + 2.0 * b1 + 2.0 * c1 + e1);
        x2 += dt / 6.0 * (a2 + 2.0 * b2 + 2.0 * c2 + e2);
    }
    s->reals[R_x1] = x1;
    s->reals[R_x2] = x2;
    s->booleans[B_positive] = x1 > 0.0;
    if (s->booleans[B_positive] != was_positive) s->integers[I_crossings] += 1;
#else
    if (s->reals[R_error_at] >= 0.0 && t >= s->reals[R_error_at]) {
        say(s, fmi2Error, "doStep at t = %.17g: error_at = %g reached", t, s->reals[R_error_at]);
        return fmi2Error;
    }
    if (s->reals[R_terminate_at] >= 0.0 && t >= s->reals[R_terminate_at]) {
        s->terminated = 1;
        return fmi2Discard;
    }
    if (s->reals[R_warn_at] >= 0.0 && t >= s->reals[R_warn_at]) {
        s->time = t + h;
        say(s, fmi2Warning, "doStep at t = %.17g: warn_at = %g reached", t, s->reals[R_warn_at]);
        return fmi2Warning;
    }
#endif
    s->time = t + h;
    return fmi2OK;
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind k, fmi2Status *v) {
    (void)c; (void)k; (void)v;
    return fmi2Discard;
}
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind k, fmi2Real *v) {
    Instance *s = (Instance *)c;
    if (k != fmi2LastSuccessfulTime) return fmi2Discard;
    *v = s->time;
    return fmi2OK;
}
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind k, fmi2Integer *v) {
    (void)c; (void)k; (void)v;
    return fmi2Discard;
}
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind k, fmi2Boolean *v) {
    Instance *s = (Instance *)c;
    if (k != fmi2Terminated) return fmi2Discard;
    *v = s->terminated ? fmi2True : fmi2False;
    return fmi2OK;
}
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind k, fmi2String *v) {
    (void)c; (void)k; (void)v;
    return fmi2Discard;
}
