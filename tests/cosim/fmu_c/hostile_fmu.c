/* A misbehaving FMI 2.0 co-simulation FMU for the master's failure tests: one model, one way to
 * misbehave per `mode`, from the doStep number `at_step` on (0-based: the doStep from
 * t = start + at_step * h).
 *
 * Behaving (mode 0): y' = 1 + u by explicit Euler in each doStep (y += h * (1 + u)), n = the
 * number of doSteps done (so n(t_k) = k), z = 2 y. The outputs depend on the state only.
 *
 *   mode  misbehaviour
 *    1    doStep dereferences NULL (SIGSEGV)          2   doStep calls abort() (SIGABRT)
 *    3    doStep calls exit(3)                        4   doStep never returns
 *    5    fmi2Terminate dereferences NULL             6   fmi2Terminate never returns
 *    7    fmi2FreeInstance dereferences NULL          8   y is NaN from at_step on
 *    9    y is +Inf from at_step on                   10  doStep calls chdir("/")
 *   11    doStep sets the rounding mode to upward     12  fmi2GetReal refuses z (always)
 *   13    doStep returns fmi2Warning (every step)     14  doStep prints 1 MiB to stdout and a
 *                                                          line to stderr (at at_step)
 *   15    fmi2EnterInitializationMode dereferences NULL
 *   16    the process aborts when it exits (an atexit handler registered at initialization),
 *          as libraries that crash in the interpreter's teardown do
 *
 * fmi2Instantiate returns NULL when the environment variable HOSTILE_NULL_INSTANCE names the
 * instance (it runs before any parameter is set). Value references index per type (Real vr k
 * is reals[k], Integer vr k integers[k]); the values are dimensionless.
 */
#define _GNU_SOURCE /* dladdr */
#include <dlfcn.h>
#include <fenv.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

#include "fmi2Functions.h"
#include "model.h"
#include "fmu_getset.h"

typedef struct {
    fmi2CallbackFunctions cb;
    char name[64];
    double time;
    int steps;
    double reals[NR > 0 ? NR : 1];
    int integers[NI > 0 ? NI : 1];
    int booleans[NB > 0 ? NB : 1];
} Instance;

static void say(Instance *c, fmi2Status st, const char *msg) {
    if (c->cb.logger) c->cb.logger(c->cb.componentEnvironment, c->name, st, "logStatusError", msg);
}

static void crash(void) {
    volatile int *nowhere = NULL;
    *nowhere = 1;
}

static void hang(void) {
    const struct timespec a_while = {0, 10000000};
    fputs("hostile: this call never returns\n", stderr);
    fflush(stderr);
    for (;;) nanosleep(&a_while, NULL);
}

static int mode(const Instance *c) { return c->integers[I_mode]; }
static int due(const Instance *c) { return c->steps >= c->integers[I_at_step]; }

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cats[]) {
    (void)c; (void)on; (void)n; (void)cats;
    return fmi2OK;
}

static void reset(Instance *c) {
    c->time = 0.0;
    c->steps = 0;
    for (int k = 0; k < NR; k++) c->reals[k] = R_START[k];
    for (int k = 0; k < NI; k++) c->integers[k] = I_START[k];
    for (int k = 0; k < NB; k++) c->booleans[k] = B_START[k];
}

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String res,
                              const fmi2CallbackFunctions *cb, fmi2Boolean visible,
                              fmi2Boolean logging) {
    (void)res; (void)visible; (void)logging;
    if (type != fmi2CoSimulation || !cb || strcmp(guid, MODEL_GUID) != 0) return NULL;
    const char *refuse = getenv("HOSTILE_NULL_INSTANCE");
    if (refuse && name && strcmp(refuse, name) == 0) return NULL;
    Instance *c = (Instance *)calloc(1, sizeof(Instance));
    if (!c) return NULL;
    c->cb = *cb;
    snprintf(c->name, sizeof c->name, "%s", name ? name : "");
    reset(c);
    return c;
}

void fmi2FreeInstance(fmi2Component c) {
    if (c && mode((Instance *)c) == 7) crash();
    free(c);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tol_on, fmi2Real tol, fmi2Real start,
                               fmi2Boolean stop_on, fmi2Real stop) {
    (void)tol_on; (void)tol; (void)stop_on; (void)stop;
    ((Instance *)c)->time = start;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    if (mode((Instance *)c) == 15) crash();
    return fmi2OK;
}

static void abort_at_exit(void) { abort(); }

/* Keep this library loaded to the end of the process (a host's dlclose would run the handler
 * early), then abort in the process's exit handlers. */
static void abort_when_the_process_exits(void) {
    Dl_info self;
    if (dladdr((void *)abort_at_exit, &self) && self.dli_fname)
        dlopen(self.dli_fname, RTLD_NOW | RTLD_NODELETE);
    atexit(abort_at_exit);
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    Instance *s = (Instance *)c;
    if (mode(s) == 16) abort_when_the_process_exits();
    s->reals[R_z] = 2.0 * s->reals[R_y];
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c) {
    if (mode((Instance *)c) == 5) crash();
    if (mode((Instance *)c) == 6) hang();
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c) { reset((Instance *)c); return fmi2OK; }

/* fmi2Get/fmi2Set: the shared block (fmu_getset.h); mode 12 refuses to give z. */
#define FMU_INSTANCE Instance
#define FMU_BAD_VR(s, r) say(s, fmi2Error, "value reference out of range")
#define FMU_NONE(s, what) (void)(what) /* no message */
#define REFUSE_Z                                                                              \
    for (size_t k = 0; k < n; k++)                                                            \
        if (vr[k] == R_z && mode(s) == 12) {                                                  \
            say(s, fmi2Error, "z cannot be read");                                            \
            return fmi2Error;                                                                 \
        }
FMU_GETTER(fmi2GetReal, fmi2Real, NR, REFUSE_Z, v[k] = s->reals[vr[k]])
FMU_GETTER(fmi2GetInteger, fmi2Integer, NI, ;, v[k] = s->integers[vr[k]])
FMU_NO_VALUES(fmi2GetBoolean, fmi2Boolean, "Boolean")
FMU_NO_VALUES(fmi2GetString, fmi2String, "String")
FMU_SETTER(fmi2SetReal, fmi2Real, NR, s->reals[vr[k]] = v[k], ;)
FMU_SETTER(fmi2SetInteger, fmi2Integer, NI, s->integers[vr[k]] = v[k], ;)
FMU_NO_VALUES(fmi2SetBoolean, const fmi2Boolean, "Boolean")
FMU_NO_VALUES(fmi2SetString, const fmi2String, "String")

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *st) { (void)c; (void)st; return fmi2Error; }
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate st) { (void)c; (void)st; return fmi2Error; }
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *st) { (void)c; (void)st; return fmi2Error; }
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

static void flood(void) {
    static char line[1024];
    memset(line, 'x', sizeof line - 1);
    line[sizeof line - 2] = '\n';
    for (int k = 0; k < 1024; k++) fputs(line, stdout);
    fputs("hostile: the last line on stdout\n", stdout);
    fflush(stdout);
    fputs("hostile: a line on stderr\n", stderr);
    fflush(stderr);
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean no_set_prior) {
    Instance *s = (Instance *)c;
    const int misbehave = due(s);
    (void)no_set_prior;
    if (misbehave) {
        switch (mode(s)) {
        case 1: crash(); break;
        case 2: abort();
        case 3: exit(3);
        case 4: hang(); break;
        case 10:
            if (chdir("/") != 0) return fmi2Error;
            break;
        case 11: fesetround(FE_UPWARD); break;
        case 14:
            if (s->steps == s->integers[I_at_step]) flood();
            break;
        default: break;
        }
    }
    s->reals[R_y] += h * (1.0 + s->reals[R_u]);
    if (misbehave && mode(s) == 8) s->reals[R_y] = NAN;
    if (misbehave && mode(s) == 9) s->reals[R_y] = INFINITY;
    s->reals[R_z] = 2.0 * s->reals[R_y];
    s->steps += 1;
    s->integers[I_n] = s->steps;
    s->time = t + h;
    if (misbehave && mode(s) == 13) {
        say(s, fmi2Warning, "doStep: a warning");
        return fmi2Warning;
    }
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
    (void)c; (void)k;
    *v = fmi2False;
    return fmi2OK;
}
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind k, fmi2String *v) {
    (void)c; (void)k; (void)v;
    return fmi2Discard;
}
