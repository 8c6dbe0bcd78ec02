/* The FMI 2.0 entry points of a robocosim Python FMU: a thin layer over pythonfmu's library.
 *
 * pythonfmu's C++ wrapper cannot return fmi2Error from Python code (an exception becomes
 * fmi2Fatal, a doStep returning False fmi2Discard), and it logs nothing at all, errors included,
 * unless the host turned debug logging on. This library is the FMU's
 * binaries/linux64/<modelIdentifier>.so; pythonfmu's own library ships beside it as
 * <modelIdentifier>_pythonfmu.so and gets every call unchanged, with two differences:
 *
 * - pythonfmu's instance always logs; this layer hands the host every message of status
 *   fmi2Warning or worse, and the others when the host asked for debug logging (in the
 *   categories it chose with fmi2SetDebugLogging, or all);
 * - the resource location reaches pythonfmu as a plain path: pythonfmu only deletes "file://"
 *   and decodes "%20", and crashes the host on the other valid forms (file:/p,
 *   file://localhost/p, other percent-escapes); this layer decodes all of them;
 * - fmi2ExitInitializationMode and fmi2DoStep return fmi2Error when the instance logged an
 *   fmi2Error message during the call (the Python shells log each invalid parameter, a
 *   non-finite input or a rejected step that way, fmus/shell.py) and pythonfmu returned
 *   fmi2OK or fmi2Discard; fmi2Fatal stays fatal.
 *
 * - fmi2FreeInstance of an instance that was not terminated (a host may free one after an
 *   error) terminates it first: the Python shells release their CasADi objects there.
 *
 * - fmi2SetRealInputDerivatives and fmi2GetRealOutputDerivatives, which pythonfmu answers with
 *   "not supported", are fmi2SetReal / fmi2GetReal of the value references plus
 *   RCS_DERIVATIVE_VR (fmus/shell.py DERIVATIVE_VR), order 1 only; the shell logs an error
 *   (fmi2Error here) for a variable without one, or when the FMU declares neither capability.
 *
 * Memory comes from the host's callbacks. The only process-wide state is pythonfmu's library
 * handle and its function table, loaded once (pthread_once). Build: see fmus/build.py.
 */
#define _GNU_SOURCE
#include "rcs_glibc.h"

#include <dlfcn.h>
#include <pthread.h>
#include <stdarg.h>
#include <stdio.h>
#include <string.h>

#include "fmi2Functions.h"

#ifndef RCS_INNER_SUFFIX
#define RCS_INNER_SUFFIX "_pythonfmu.so"
#endif
#define MAX_CATEGORIES 16
#define MSG_LEN 4096

#define RCS_FMI_FUNCTIONS(X)                                                                    \
    X(GetTypesPlatform) X(GetVersion) X(SetDebugLogging) X(Instantiate) X(FreeInstance)        \
    X(SetupExperiment) X(EnterInitializationMode) X(ExitInitializationMode) X(Terminate)        \
    X(Reset) X(GetReal) X(GetInteger) X(GetBoolean) X(GetString) X(SetReal) X(SetInteger)       \
    X(SetBoolean) X(SetString) X(GetFMUstate) X(SetFMUstate) X(FreeFMUstate)                    \
    X(SerializedFMUstateSize) X(SerializeFMUstate) X(DeSerializeFMUstate)                       \
    X(GetDirectionalDerivative) X(SetRealInputDerivatives) X(GetRealOutputDerivatives)          \
    X(DoStep) X(CancelStep) X(GetStatus) X(GetRealStatus) X(GetIntegerStatus)                   \
    X(GetBooleanStatus) X(GetStringStatus)

typedef struct {
#define RCS_MEMBER(name) fmi2##name##TYPE *name;
    RCS_FMI_FUNCTIONS(RCS_MEMBER)
#undef RCS_MEMBER
} inner_api;

static inner_api inner;
static int inner_ok = 0;
static char inner_error[MSG_LEN] = "";
static pthread_once_t inner_once = PTHREAD_ONCE_INIT;

static void load_inner(void) {
    Dl_info info;
    if (dladdr((void *)&load_inner, &info) == 0 || info.dli_fname == NULL) {
        snprintf(inner_error, sizeof inner_error, "cannot find the path of this library");
        return;
    }
    char path[MSG_LEN];
    snprintf(path, sizeof path, "%s", info.dli_fname);
    size_t n = strlen(path);
    if (n < 3 || strcmp(path + n - 3, ".so") != 0) {
        snprintf(inner_error, sizeof inner_error, "%.3000s: expected a .so path", path);
        return;
    }
    path[n - 3] = '\0';
    if (strlen(path) + strlen(RCS_INNER_SUFFIX) + 1 > sizeof path) {
        snprintf(inner_error, sizeof inner_error, "library path too long");
        return;
    }
    strcat(path, RCS_INNER_SUFFIX);
    void *lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (lib == NULL) {
        snprintf(inner_error, sizeof inner_error, "cannot load pythonfmu's library: %.3000s",
                 dlerror());
        return;
    }
#define RCS_LOAD(name)                                                                         \
    inner.name = (fmi2##name##TYPE *)dlsym(lib, "fmi2" #name);                                 \
    if (inner.name == NULL) {                                                                  \
        snprintf(inner_error, sizeof inner_error, "%.3000s has no fmi2" #name, path);               \
        return;                                                                                \
    }
    RCS_FMI_FUNCTIONS(RCS_LOAD)
#undef RCS_LOAD
    inner_ok = 1;
}

typedef struct {
    fmi2Component inner;
    fmi2CallbackFunctions host;  /* the host's (copied) */
    fmi2CallbackFunctions mine;  /* given to pythonfmu: our logger, this struct as environment */
    fmi2Boolean debug;           /* the host asked for debug logging */
    size_t n_categories;
    char categories[MAX_CATEGORIES][64];
    int errors;                  /* fmi2Error messages logged during the current call */
    int terminated;              /* fmi2Terminate was called since instantiation or reset */
} shim;

static int wanted(const shim *s, fmi2Status status, fmi2String category) {
    if (status >= fmi2Warning) return 1;
    if (!s->debug) return 0;
    if (s->n_categories == 0) return 1;
    for (size_t i = 0; i < s->n_categories; i++) {
        if (category != NULL && strcmp(category, s->categories[i]) == 0) return 1;
    }
    return 0;
}

static void shim_logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                        fmi2String category, fmi2String message, ...) {
    shim *s = env;
    if (s == NULL) return;
    if (status == fmi2Error) s->errors++;
    if (s->host.logger == NULL || !wanted(s, status, category)) return;
    char text[MSG_LEN];
    va_list ap;
    va_start(ap, message);
    vsnprintf(text, sizeof text, message != NULL ? message : "", ap);
    va_end(ap);
    s->host.logger(s->host.componentEnvironment, name, status, category, "%s", text);
}

static int hexval(char ch) {
    if (ch >= '0' && ch <= '9') return ch - '0';
    if (ch >= 'a' && ch <= 'f') return ch - 'a' + 10;
    if (ch >= 'A' && ch <= 'F') return ch - 'A' + 10;
    return -1;
}

/* `uri` (file:/p, file://p, file:///p, file:////p, file://localhost/p, or a plain path) as a
 * plain percent-decoded path in `out`; 0 ok, 1 when it is not a local file location. */
static int resource_path(const char *uri, char *out, size_t size) {
    const char *p = uri;
    if (strncmp(p, "file:", 5) == 0) {
        p += 5;
        if (strncmp(p, "//", 2) == 0) {
            const char *authority = p + 2;
            const char *slash = strchr(authority, '/');
            if (slash == NULL) return 1;
            size_t n = (size_t)(slash - authority);
            if (n == 0 || (n == 9 && strncmp(authority, "localhost", 9) == 0)) {
                p = slash; /* file:///p, file:////p, file://localhost/p */
            } else {
                p = authority - 1; /* file://p/q (non-standard, no host): "/p/q" */
            }
        }
    }
    size_t k = 0;
    for (; *p != '\0'; p++) {
        if (k + 1 >= size) return 1;
        int hi, lo;
        if (*p == '%' && (hi = hexval(p[1])) >= 0 && (lo = hexval(p[2])) >= 0) {
            out[k++] = (char)(hi * 16 + lo);
            p += 2;
        } else {
            out[k++] = *p;
        }
    }
    out[k] = '\0';
    return 0;
}

/* The inner instance of `c`, or NULL (an instance that failed to load never exists). */
#define INNER(c) (((shim *)(c))->inner)

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible,
                              fmi2Boolean loggingOn) {
    if (functions == NULL || functions->allocateMemory == NULL || functions->freeMemory == NULL) {
        return NULL;
    }
    pthread_once(&inner_once, load_inner);
    if (!inner_ok) {
        if (functions->logger != NULL) {
            functions->logger(functions->componentEnvironment, instanceName, fmi2Fatal,
                              "logStatusFatal", "%s", inner_error);
        }
        return NULL;
    }
    shim *s = functions->allocateMemory(1, sizeof(shim));
    if (s == NULL) return NULL;
    memset(s, 0, sizeof *s);
    s->host = *functions;
    s->mine = *functions;
    s->mine.logger = shim_logger;
    s->mine.componentEnvironment = s;
    s->debug = loggingOn;
    char path[MSG_LEN];
    if (fmuResourceLocation == NULL ||
        resource_path(fmuResourceLocation, path, sizeof path) != 0) {
        if (functions->logger != NULL) {
            functions->logger(functions->componentEnvironment, instanceName, fmi2Fatal,
                              "logStatusFatal", "fmuResourceLocation %s is not a local file "
                              "location; expected file:///path/to/resources",
                              fmuResourceLocation ? fmuResourceLocation : "(NULL)");
        }
        functions->freeMemory(s);
        return NULL;
    }
    s->inner = inner.Instantiate(instanceName, fmuType, fmuGUID, path, &s->mine, visible,
                                 fmi2True);
    if (s->inner == NULL) {
        functions->freeMemory(s);
        return NULL;
    }
    return s;
}

void fmi2FreeInstance(fmi2Component c) {
    if (c == NULL) return;
    shim *s = c;
    if (!s->terminated) {
        /* the Python shell releases its CasADi objects at terminate (fmus/lifetime.py): a host
         * that frees an instance without terminating it (after an error) must not skip that */
        inner.Terminate(s->inner);
    }
    inner.FreeInstance(s->inner);
    fmi2CallbackFreeMemory release = s->host.freeMemory;
    release(s);
}

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
    if (c == NULL) return fmi2Error;
    shim *s = c;
    if (nCategories > MAX_CATEGORIES || (nCategories > 0 && categories == NULL)) {
        shim_logger(s, "", fmi2Error, "logStatusError",
                    "fmi2SetDebugLogging: %zu categories; expected at most %d", nCategories,
                    MAX_CATEGORIES);
        return fmi2Error;
    }
    s->debug = loggingOn;
    s->n_categories = nCategories;
    for (size_t i = 0; i < nCategories; i++) {
        snprintf(s->categories[i], sizeof s->categories[i], "%s",
                 categories[i] != NULL ? categories[i] : "");
    }
    return fmi2OK;
}

/* A call whose fmi2Error messages make it return fmi2Error. */
#define RCS_CHECKED(call)                                                                      \
    do {                                                                                       \
        if (c == NULL) return fmi2Error;                                                       \
        shim *s = c;                                                                           \
        s->errors = 0;                                                                         \
        fmi2Status status = (call);                                                            \
        if (s->errors > 0 && (status == fmi2OK || status == fmi2Warning ||                     \
                              status == fmi2Discard)) {                                         \
            status = fmi2Error;                                                                \
        }                                                                                      \
        return status;                                                                         \
    } while (0)

#define RCS_PLAIN(call)                                                                        \
    do {                                                                                       \
        if (c == NULL) return fmi2Error;                                                       \
        return (call);                                                                         \
    } while (0)

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined,
                               fmi2Real stopTime) {
    RCS_PLAIN(inner.SetupExperiment(INNER(c), toleranceDefined, tolerance, startTime,
                                    stopTimeDefined, stopTime));
}
fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    RCS_PLAIN(inner.EnterInitializationMode(INNER(c)));
}
fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    RCS_CHECKED(inner.ExitInitializationMode(INNER(c)));
}
fmi2Status fmi2Terminate(fmi2Component c) {
    if (c == NULL) return fmi2Error;
    ((shim *)c)->terminated = 1;
    return inner.Terminate(INNER(c));
}
fmi2Status fmi2Reset(fmi2Component c) {
    if (c == NULL) return fmi2Error;
    ((shim *)c)->terminated = 0;
    return inner.Reset(INNER(c));
}

/* fmi2Get<Type> and fmi2Set<Type>: the inner FMU's, as they are. */
#define RCS_VALUES(name, type)                                                                 \
    fmi2Status fmi2##name(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,          \
                          type value[]) {                                                      \
        RCS_PLAIN(inner.name(INNER(c), vr, nvr, value));                                       \
    }
RCS_VALUES(GetReal, fmi2Real)
RCS_VALUES(GetInteger, fmi2Integer)
RCS_VALUES(GetBoolean, fmi2Boolean)
RCS_VALUES(GetString, fmi2String)
RCS_VALUES(SetReal, const fmi2Real)
RCS_VALUES(SetInteger, const fmi2Integer)
RCS_VALUES(SetBoolean, const fmi2Boolean)
RCS_VALUES(SetString, const fmi2String)

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state) {
    RCS_PLAIN(inner.GetFMUstate(INNER(c), state));
}
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state) {
    RCS_PLAIN(inner.SetFMUstate(INNER(c), state));
}
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state) {
    RCS_PLAIN(inner.FreeFMUstate(INNER(c), state));
}
fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t *size) {
    RCS_PLAIN(inner.SerializedFMUstateSize(INNER(c), state, size));
}
fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte bytes[],
                                 size_t size) {
    RCS_PLAIN(inner.SerializeFMUstate(INNER(c), state, bytes, size));
}
fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte bytes[], size_t size,
                                   fmi2FMUstate *state) {
    RCS_PLAIN(inner.DeSerializeFMUstate(INNER(c), bytes, size, state));
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown[],
                                        size_t nUnknown, const fmi2ValueReference vKnown[],
                                        size_t nKnown, const fmi2Real dvKnown[],
                                        fmi2Real dvUnknown[]) {
    RCS_PLAIN(inner.GetDirectionalDerivative(INNER(c), vUnknown, nUnknown, vKnown, nKnown,
                                             dvKnown, dvUnknown));
}
/* The shell's derivative channel: value reference + RCS_DERIVATIVE_VR (fmus/shell.py). */
#define RCS_DERIVATIVE_VR (1u << 30)

/* `vr` shifted onto the derivative channel, in memory from the host (NULL after logging). */
static fmi2ValueReference *derivative_vrs(shim *s, const char *fn, const fmi2ValueReference vr[],
                                          size_t nvr, const fmi2Integer order[]) {
    if (nvr > 0 && (vr == NULL || order == NULL)) {
        shim_logger(s, "", fmi2Error, "logStatusError", "%s: vr or order is NULL with nvr = %zu",
                    fn, nvr);
        return NULL;
    }
    for (size_t i = 0; i < nvr; i++) {
        if (order[i] != 1 || vr[i] >= RCS_DERIVATIVE_VR) {
            shim_logger(s, "", fmi2Error, "logStatusError",
                        "%s: value reference %u, order %d: expected order 1 (the largest this "
                        "FMU gives or takes)", fn, (unsigned)vr[i], (int)order[i]);
            return NULL;
        }
    }
    fmi2ValueReference *shifted = s->host.allocateMemory(nvr > 0 ? nvr : 1, sizeof *shifted);
    if (shifted == NULL) {
        shim_logger(s, "", fmi2Error, "logStatusError", "%s: out of memory", fn);
        return NULL;
    }
    for (size_t i = 0; i < nvr; i++) shifted[i] = vr[i] + RCS_DERIVATIVE_VR;
    return shifted;
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                       size_t nvr, const fmi2Integer order[],
                                       const fmi2Real value[]) {
    if (c == NULL) return fmi2Error;
    shim *s = c;
    s->errors = 0;
    if (nvr > 0 && value == NULL) {
        shim_logger(s, "", fmi2Error, "logStatusError",
                    "fmi2SetRealInputDerivatives: value is NULL with nvr = %zu", nvr);
        return fmi2Error;
    }
    fmi2ValueReference *shifted = derivative_vrs(s, "fmi2SetRealInputDerivatives", vr, nvr, order);
    if (shifted == NULL) return fmi2Error;
    fmi2Status status = inner.SetReal(s->inner, shifted, nvr, value);
    s->host.freeMemory(shifted);
    return s->errors > 0 && status < fmi2Error ? fmi2Error : status;
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                        size_t nvr, const fmi2Integer order[], fmi2Real value[]) {
    if (c == NULL) return fmi2Error;
    shim *s = c;
    s->errors = 0;
    if (nvr > 0 && value == NULL) {
        shim_logger(s, "", fmi2Error, "logStatusError",
                    "fmi2GetRealOutputDerivatives: value is NULL with nvr = %zu", nvr);
        return fmi2Error;
    }
    fmi2ValueReference *shifted =
        derivative_vrs(s, "fmi2GetRealOutputDerivatives", vr, nvr, order);
    if (shifted == NULL) return fmi2Error;
    fmi2Status status = inner.GetReal(s->inner, shifted, nvr, value);
    s->host.freeMemory(shifted);
    return s->errors > 0 && status < fmi2Error ? fmi2Error : status;
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint,
                      fmi2Real communicationStepSize, fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    RCS_CHECKED(inner.DoStep(INNER(c), currentCommunicationPoint, communicationStepSize,
                             noSetFMUStatePriorToCurrentPoint));
}
fmi2Status fmi2CancelStep(fmi2Component c) { RCS_PLAIN(inner.CancelStep(INNER(c))); }

/* fmi2Get<Type>Status: the inner FMU's, as they are. */
#define RCS_STATUS(name, type)                                                                 \
    fmi2Status fmi2##name(fmi2Component c, const fmi2StatusKind s, type *value) {              \
        RCS_PLAIN(inner.name(INNER(c), s, value));                                             \
    }
RCS_STATUS(GetStatus, fmi2Status)
RCS_STATUS(GetRealStatus, fmi2Real)
RCS_STATUS(GetIntegerStatus, fmi2Integer)
RCS_STATUS(GetBooleanStatus, fmi2Boolean)
RCS_STATUS(GetStringStatus, fmi2String)
