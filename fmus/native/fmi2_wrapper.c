/* The FMI 2.0 co-simulation API of the robocosim native FMUs, shared by every model.
 *
 * One model per shared library: the generated tables file defines `rcs_this_model` (variables,
 * start values, the model's initialize/do_step). This file owns the instance life cycle, the
 * FMI state machine, value access by value reference, logging, FMU states and their
 * serialisation. Conventions (docs/fmus/native.md):
 *
 * - Calls in a state where FMI 2.0 forbids them, unknown value references, NULL arguments and
 *   setting a variable the current state does not allow return fmi2Error with a logged message
 *   and leave the instance unchanged.
 * - A failure of the model (invalid parameters at exitInitializationMode, a non-finite input or
 *   result in doStep) returns fmi2Error and puts the instance in the FMI error state: only
 *   getters, FMU-state functions, fmi2Reset and fmi2FreeInstance are allowed then; restoring a
 *   state (fmi2SetFMUstate) or fmi2Reset makes it usable again. doStep leaves the state as it
 *   was before the step.
 * - Memory comes from the host's allocateMemory/freeMemory; there is no global mutable state.
 * - The resource location may be NULL (these FMUs ship no resources) or a file URI in any of the
 *   forms file:/p, file://p (host-less, non-standard), file:///p, file:////p, file://localhost/p;
 *   a plain absolute path is accepted too.
 */
#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "rcs_fmu.h"

extern const rcs_model rcs_this_model;

enum rcs_phase {
    PHASE_INSTANTIATED,
    PHASE_INITIALIZATION,
    PHASE_STEP,
    PHASE_TERMINATED,
    PHASE_ERROR
};

static const char *const PHASE_NAMES[] = {"instantiated", "initialization mode", "step mode",
                                          "terminated", "error"};

#define LOG_ERROR 1u
#define LOG_ALL 2u
#define LOG_WARNING 4u
static const char *const LOG_CATEGORY_NAMES[] = {"logStatusError", "logAll", "logStatusWarning"};
#define N_LOG_CATEGORIES 3

#define MSG_LEN 1024
#define STATE_MAGIC "RCSFMUS2" /* 2: with the input derivatives */

/* ------------------------------------------------------------------------------ logging */

/* Format the message here and pass it as the logger's message with no arguments, every `%`
 * doubled: a host that formats the message (as FMI 2.0 allows) prints it as written, and a
 * host that cannot read C varargs (fmpy's Python callback, most non-C hosts) still shows the
 * full text instead of a bare format. */
static void vlog(rcs_instance *c, fmi2Status status, const char *category, const char *fmt,
                 va_list ap) {
    char msg[MSG_LEN];
    char escaped[2 * MSG_LEN];
    vsnprintf(msg, sizeof msg, fmt, ap);
    size_t j = 0;
    for (size_t i = 0; msg[i] != '\0' && j + 2 < sizeof escaped; i++) {
        if (msg[i] == '%') {
            escaped[j++] = '%';
        }
        escaped[j++] = msg[i];
    }
    escaped[j] = '\0';
    if (c->cb.logger != NULL) {
        c->cb.logger(c->cb.componentEnvironment, c->name, status, category, escaped);
    }
}

void rcs_log_error(rcs_instance *c, const char *fmt, ...) {
    va_list ap;
    va_start(ap, fmt);
    vlog(c, fmi2Error, "logStatusError", fmt, ap);
    va_end(ap);
}

void rcs_log_warning(rcs_instance *c, const char *fmt, ...) {
    va_list ap;
    va_start(ap, fmt);
    vlog(c, fmi2Warning, "logStatusWarning", fmt, ap);
    va_end(ap);
}

void rcs_log_info(rcs_instance *c, const char *fmt, ...) {
    if (!c->logging_on || !(c->log_mask & LOG_ALL)) {
        return;
    }
    va_list ap;
    va_start(ap, fmt);
    vlog(c, fmi2OK, "logAll", fmt, ap);
    va_end(ap);
}

int rcs_check_finite(rcs_instance *c, const char *what, int slot, int len, const char *when) {
    int bad = 0;
    for (int i = 0; i < len; i++) {
        double v = c->reals[slot + i];
        if (!isfinite(v)) {
            rcs_log_error(c, "%s[%d] = %g %s; expected a finite number", what, i + 1, v, when);
            bad++;
        }
    }
    return bad;
}

const rcs_robot *rcs_find_robot(rcs_instance *c, const char *param, const char *name) {
    for (size_t i = 0; i < rcs_n_robots; i++) {
        if (strcmp(rcs_robots[i].name, name) == 0) {
            return &rcs_robots[i];
        }
    }
    char names[MSG_LEN] = "";
    size_t used = 0;
    for (size_t i = 0; i < rcs_n_robots && used + 1 < sizeof names; i++) {
        int k = snprintf(names + used, sizeof names - used, "%s%s", i ? ", " : "",
                         rcs_robots[i].name);
        if (k < 0) {
            break;
        }
        used += (size_t)k;
    }
    rcs_log_error(c,
                  "%s = \"%s\": not a robot embedded in this native FMU; expected one of: %s "
                  "(a native FMU reads no robot file: build one for it with "
                  "`robocosim build-fmus --robot FILE --out DIR`)",
                  param, name, names);
    return NULL;
}

/* Check the instance pointer and that `fn` is allowed in the current phase (bit mask). */
#define ALLOW(p) (1u << (p))
static int allowed(rcs_instance *c, const char *fn, unsigned phases) {
    if (c == NULL) {
        return 0;
    }
    if (!(phases & ALLOW(c->phase))) {
        rcs_log_error(c, "%s is not allowed in %s (FMI 2.0 state machine)", fn,
                      PHASE_NAMES[c->phase]);
        return 0;
    }
    return 1;
}

#define ANY_LIVE                                                                           \
    (ALLOW(PHASE_INSTANTIATED) | ALLOW(PHASE_INITIALIZATION) | ALLOW(PHASE_STEP) |         \
     ALLOW(PHASE_TERMINATED) | ALLOW(PHASE_ERROR))
#define GETTABLE                                                                           \
    (ALLOW(PHASE_INITIALIZATION) | ALLOW(PHASE_STEP) | ALLOW(PHASE_TERMINATED) |           \
     ALLOW(PHASE_ERROR))

/* ------------------------------------------------------------------------------ memory */

static void *rcs_alloc(rcs_instance *c, size_t n, size_t size) {
    if (n == 0) {
        n = 1;
    }
    return c->cb.allocateMemory(n, size);
}

static void rcs_free(rcs_instance *c, void *p) {
    if (p != NULL) {
        c->cb.freeMemory(p);
    }
}

static char *rcs_strdup(rcs_instance *c, const char *s) {
    size_t n = strlen(s) + 1;
    char *d = rcs_alloc(c, n, 1);
    if (d != NULL) {
        memcpy(d, s, n);
    }
    return d;
}

static void free_strings(rcs_instance *c, char **strings) {
    if (strings == NULL) {
        return;
    }
    for (size_t i = 0; i < c->model->n_string; i++) {
        rcs_free(c, strings[i]);
        strings[i] = NULL;
    }
}

/* Set every variable to its start value and clear the model state. 0 = ok. */
static int set_start_values(rcs_instance *c) {
    const rcs_model *m = c->model;
    memcpy(c->reals, m->real_start, m->n_real * sizeof(double));
    memcpy(c->integers, m->integer_start, m->n_integer * sizeof(int));
    free_strings(c, c->strings);
    for (size_t i = 0; i < m->n_string; i++) {
        c->strings[i] = rcs_strdup(c, m->string_start[i]);
        if (c->strings[i] == NULL) {
            return 1;
        }
    }
    memset(c->x, 0, m->n_state * sizeof(double));
    memset(c->din, 0, (m->n_real ? m->n_real : 1) * sizeof(double));
    c->time = 0.0;
    c->start_time = 0.0;
    c->grid_step = 0.0;
    c->outputs_stale = 1;
    return 0;
}

/* ------------------------------------------------------------------------------ resources */

static int hexval(char ch) {
    if (ch >= '0' && ch <= '9') return ch - '0';
    if (ch >= 'a' && ch <= 'f') return ch - 'a' + 10;
    if (ch >= 'A' && ch <= 'F') return ch - 'A' + 10;
    return -1;
}

/* Decode a resource location into a path (allocated). Returns 0 ok, 1 on a malformed one. */
static int parse_resource_location(rcs_instance *c, const char *uri, char **out) {
    *out = NULL;
    const char *path;
    if (strncmp(uri, "file:", 5) == 0) {
        path = uri + 5;
        if (strncmp(path, "//localhost/", 12) == 0) {
            path += 11; /* keep the slash */
        } else {
            while (path[0] == '/' && path[1] == '/') {
                path++; /* file:///p, file:////p and host-less file://p */
            }
        }
        if (path[0] != '/') {
            return 1; /* file:relative */
        }
    } else if (uri[0] == '/') {
        path = uri;
    } else {
        return 1;
    }
    size_t n = strlen(path);
    char *d = rcs_alloc(c, n + 1, 1);
    if (d == NULL) {
        return 1;
    }
    size_t j = 0;
    for (size_t i = 0; i < n; i++) {
        if (path[i] == '%' && i + 2 < n && hexval(path[i + 1]) >= 0 &&
            hexval(path[i + 2]) >= 0) {
            d[j++] = (char)(hexval(path[i + 1]) * 16 + hexval(path[i + 2]));
            i += 2;
        } else if (path[i] == '%') {
            rcs_free(c, d);
            return 1;
        } else {
            d[j++] = path[i];
        }
    }
    d[j] = '\0';
    *out = d;
    return 0;
}

/* ------------------------------------------------------------------------------ life cycle */

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }

const char *fmi2GetVersion(void) { return fmi2Version; }

static void free_instance(rcs_instance *c) {
    free_strings(c, c->strings);
    rcs_free(c, c->strings);
    rcs_free(c, c->reals);
    rcs_free(c, c->integers);
    rcs_free(c, c->x);
    rcs_free(c, c->w);
    rcs_free(c, c->din);
    rcs_free(c, c->resources);
    rcs_free(c, c->name);
    fmi2CallbackFreeMemory free_memory = c->cb.freeMemory;
    free_memory(c);
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible,
                              fmi2Boolean loggingOn) {
    (void)visible;
    const rcs_model *m = &rcs_this_model;
    const char *who = instanceName != NULL ? instanceName : "(null)";
    if (functions == NULL || functions->logger == NULL || functions->allocateMemory == NULL ||
        functions->freeMemory == NULL) {
        const char *what = functions == NULL           ? "functions"
                           : functions->logger == NULL ? "functions->logger"
                           : functions->allocateMemory == NULL
                               ? "functions->allocateMemory"
                               : "functions->freeMemory";
        if (functions != NULL && functions->logger != NULL) {
            functions->logger(functions->componentEnvironment, who, fmi2Error, "logStatusError",
                              "%s: fmi2Instantiate: %s is NULL; expected a callback", who, what);
        } else {
            fprintf(stderr, "%s %s: fmi2Instantiate: %s is NULL; expected a callback\n",
                    m->model_identifier, who, what);
        }
        return NULL;
    }
    rcs_instance *c = functions->allocateMemory(1, sizeof(rcs_instance));
    if (c == NULL) {
        return NULL;
    }
    memset(c, 0, sizeof *c);
    c->model = m;
    c->cb = *functions;
    c->name = rcs_strdup(c, who);
    c->logging_on = loggingOn;
    c->log_mask = LOG_ERROR | LOG_WARNING | LOG_ALL;
    c->phase = PHASE_INSTANTIATED;
    int failed = c->name == NULL;
    if (!failed && instanceName == NULL) {
        rcs_log_error(c, "fmi2Instantiate: instanceName is NULL; expected a name");
        failed = 1;
    }
    if (!failed && fmuType != fmi2CoSimulation) {
        rcs_log_error(c, "fmi2Instantiate: fmuType %d requested; %s supports co-simulation only",
                      (int)fmuType, m->model_identifier);
        failed = 1;
    }
    if (!failed && (fmuGUID == NULL || strcmp(fmuGUID, m->guid) != 0)) {
        rcs_log_error(c, "fmi2Instantiate: GUID \"%s\" does not match this binary's \"%s\"",
                      fmuGUID != NULL ? fmuGUID : "(null)", m->guid);
        failed = 1;
    }
    if (!failed && fmuResourceLocation != NULL &&
        parse_resource_location(c, fmuResourceLocation, &c->resources)) {
        rcs_log_error(c,
                      "fmi2Instantiate: resource location \"%s\" is not a file URI; expected "
                      "file:/path, file:///path, file://localhost/path or NULL",
                      fmuResourceLocation);
        failed = 1;
    }
    if (!failed) {
        c->reals = rcs_alloc(c, m->n_real, sizeof(double));
        c->integers = rcs_alloc(c, m->n_integer, sizeof(int));
        c->strings = rcs_alloc(c, m->n_string, sizeof(char *));
        c->x = rcs_alloc(c, m->n_state, sizeof(double));
        c->w = rcs_alloc(c, m->n_work, sizeof(double));
        c->din = rcs_alloc(c, m->n_real ? m->n_real : 1, sizeof(double));
        failed = c->reals == NULL || c->integers == NULL || c->strings == NULL ||
                 c->x == NULL || c->w == NULL || c->din == NULL;
        if (!failed) {
            memset(c->strings, 0, (m->n_string ? m->n_string : 1) * sizeof(char *));
            failed = set_start_values(c);
        }
        if (failed) {
            rcs_log_error(c, "fmi2Instantiate: out of memory");
        }
    }
    if (failed) {
        free_instance(c);
        return NULL;
    }
    rcs_log_info(c, "instantiated %s (resources: %s)", m->model_identifier,
                 c->resources != NULL ? c->resources : "none");
    return c;
}

void fmi2FreeInstance(fmi2Component comp) {
    rcs_instance *c = comp;
    if (c == NULL) {
        return;
    }
    free_instance(c);
}

fmi2Status fmi2SetDebugLogging(fmi2Component comp, fmi2Boolean loggingOn, size_t n,
                               const fmi2String categories[]) {
    rcs_instance *c = comp;
    if (!allowed(c, "fmi2SetDebugLogging", ANY_LIVE)) {
        return fmi2Error;
    }
    if (n > 0 && categories == NULL) {
        rcs_log_error(c, "fmi2SetDebugLogging: %zu categories but the array is NULL", n);
        return fmi2Error;
    }
    unsigned mask = 0;
    for (size_t i = 0; i < n; i++) {
        int found = 0;
        for (int k = 0; k < N_LOG_CATEGORIES; k++) {
            if (categories[i] != NULL && strcmp(categories[i], LOG_CATEGORY_NAMES[k]) == 0) {
                mask |= 1u << k;
                found = 1;
            }
        }
        if (!found) {
            rcs_log_error(c, "fmi2SetDebugLogging: unknown log category \"%s\"; expected "
                          "logStatusError, logStatusWarning or logAll",
                          categories[i] != NULL ? categories[i] : "(null)");
            return fmi2Error;
        }
    }
    c->logging_on = loggingOn;
    c->log_mask = n == 0 ? (LOG_ERROR | LOG_WARNING | LOG_ALL) : (mask | LOG_ERROR | LOG_WARNING);
    return fmi2OK;
}

fmi2Status fmi2SetupExperiment(fmi2Component comp, fmi2Boolean toleranceDefined,
                               fmi2Real tolerance, fmi2Real startTime, fmi2Boolean stopTimeDefined,
                               fmi2Real stopTime) {
    rcs_instance *c = comp;
    (void)toleranceDefined;
    (void)tolerance;
    if (!allowed(c, "fmi2SetupExperiment", ALLOW(PHASE_INSTANTIATED))) {
        return fmi2Error;
    }
    if (!isfinite(startTime) || (stopTimeDefined && !(stopTime >= startTime))) {
        rcs_log_error(c, "fmi2SetupExperiment: startTime = %g, stopTime = %g; expected a finite "
                      "start and stop >= start", startTime, stopTime);
        return fmi2Error;
    }
    c->time = startTime;
    c->start_time = startTime;
    c->grid_step = 0.0;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component comp) {
    rcs_instance *c = comp;
    if (!allowed(c, "fmi2EnterInitializationMode", ALLOW(PHASE_INSTANTIATED))) {
        return fmi2Error;
    }
    c->phase = PHASE_INITIALIZATION;
    c->outputs_stale = 1;
    return fmi2OK;
}

/* Initialise the model from the parameters if they changed; 0 ok. */
static int refresh(rcs_instance *c) {
    if (!c->outputs_stale) {
        return 0;
    }
    if (c->model->initialize(c) != 0) {
        return 1;
    }
    c->outputs_stale = 0;
    return 0;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component comp) {
    rcs_instance *c = comp;
    if (!allowed(c, "fmi2ExitInitializationMode", ALLOW(PHASE_INITIALIZATION))) {
        return fmi2Error;
    }
    if (refresh(c) != 0) {
        rcs_log_error(c, "fmi2ExitInitializationMode: invalid parameters (see above)");
        c->phase = PHASE_ERROR;
        return fmi2Error;
    }
    c->phase = PHASE_STEP;
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component comp) {
    rcs_instance *c = comp;
    if (!allowed(c, "fmi2Terminate", ALLOW(PHASE_STEP))) {
        return fmi2Error;
    }
    c->phase = PHASE_TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component comp) {
    rcs_instance *c = comp;
    if (!allowed(c, "fmi2Reset", ANY_LIVE)) {
        return fmi2Error;
    }
    if (set_start_values(c) != 0) {
        rcs_log_error(c, "fmi2Reset: out of memory");
        c->phase = PHASE_ERROR;
        return fmi2Error;
    }
    c->phase = PHASE_INSTANTIATED;
    return fmi2OK;
}

/* ------------------------------------------------------------------------------ get / set */

static const char *TYPE_NAMES[] = {"Real", "Integer", "Boolean", "String"};

/* The variable of `vr` if it has type `type`, else NULL after logging. */
static const rcs_variable *lookup(rcs_instance *c, const char *fn, fmi2ValueReference vr,
                                  rcs_type type) {
    if (vr >= c->model->n_vars) {
        rcs_log_error(c, "%s: unknown value reference %u; expected 0..%zu", fn, (unsigned)vr,
                      c->model->n_vars - 1);
        return NULL;
    }
    const rcs_variable *v = &c->model->vars[vr];
    if (v->type != type) {
        rcs_log_error(c, "%s: value reference %u is %s, a %s variable", fn, (unsigned)vr,
                      v->name, TYPE_NAMES[v->type]);
        return NULL;
    }
    return v;
}

/* Common checks of a getter; refreshes the initial outputs in initialization mode. */
static int begin_get(rcs_instance *c, const char *fn, const fmi2ValueReference vr[], size_t nvr,
                     const void *value) {
    if (!allowed(c, fn, GETTABLE)) {
        return 0;
    }
    if (nvr > 0 && (vr == NULL || value == NULL)) {
        rcs_log_error(c, "%s: vr or value is NULL with nvr = %zu", fn, nvr);
        return 0;
    }
    if (c->phase == PHASE_INITIALIZATION && refresh(c) != 0) {
        rcs_log_error(c, "%s: the initial outputs cannot be computed from these parameters", fn);
        return 0;
    }
    return 1;
}

/* May the variable be set now? (FMI 2.0: parameters with initial="exact" before and during
 * initialization; inputs always before termination; outputs never.) */
static int settable(rcs_instance *c, const char *fn, const rcs_variable *v) {
    if (v->causality == RCS_OUTPUT) {
        rcs_log_error(c, "%s: %s is an output; outputs cannot be set", fn, v->name);
        return 0;
    }
    if (v->causality == RCS_PARAMETER &&
        !(c->phase == PHASE_INSTANTIATED || c->phase == PHASE_INITIALIZATION)) {
        rcs_log_error(c, "%s: %s is a fixed parameter; it can only be set before "
                      "fmi2ExitInitializationMode (now in %s)", fn, v->name,
                      PHASE_NAMES[c->phase]);
        return 0;
    }
    if (v->causality == RCS_PARAMETER) {
        c->outputs_stale = 1;
    }
    return 1;
}

#define SETTABLE_PHASES (ALLOW(PHASE_INSTANTIATED) | ALLOW(PHASE_INITIALIZATION) | ALLOW(PHASE_STEP))

static int begin_set(rcs_instance *c, const char *fn, const fmi2ValueReference vr[], size_t nvr,
                     const void *value) {
    if (!allowed(c, fn, SETTABLE_PHASES)) {
        return 0;
    }
    if (nvr > 0 && (vr == NULL || value == NULL)) {
        rcs_log_error(c, "%s: vr or value is NULL with nvr = %zu", fn, nvr);
        return 0;
    }
    return 1;
}

fmi2Status fmi2GetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                       fmi2Real value[]) {
    rcs_instance *c = comp;
    if (!begin_get(c, "fmi2GetReal", vr, nvr, value)) return fmi2Error;
    for (size_t i = 0; i < nvr; i++) {
        const rcs_variable *v = lookup(c, "fmi2GetReal", vr[i], RCS_REAL);
        if (v == NULL) return fmi2Error;
        value[i] = c->reals[v->slot];
    }
    return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Integer value[]) {
    rcs_instance *c = comp;
    if (!begin_get(c, "fmi2GetInteger", vr, nvr, value)) return fmi2Error;
    for (size_t i = 0; i < nvr; i++) {
        const rcs_variable *v = lookup(c, "fmi2GetInteger", vr[i], RCS_INTEGER);
        if (v == NULL) return fmi2Error;
        value[i] = c->integers[v->slot];
    }
    return fmi2OK;
}

fmi2Status fmi2GetBoolean(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Boolean value[]) {
    rcs_instance *c = comp;
    if (!begin_get(c, "fmi2GetBoolean", vr, nvr, value)) return fmi2Error;
    for (size_t i = 0; i < nvr; i++) {
        const rcs_variable *v = lookup(c, "fmi2GetBoolean", vr[i], RCS_BOOLEAN);
        if (v == NULL) return fmi2Error;
        value[i] = c->integers[v->slot] ? fmi2True : fmi2False;
    }
    return fmi2OK;
}

fmi2Status fmi2GetString(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                         fmi2String value[]) {
    rcs_instance *c = comp;
    if (!begin_get(c, "fmi2GetString", vr, nvr, value)) return fmi2Error;
    for (size_t i = 0; i < nvr; i++) {
        const rcs_variable *v = lookup(c, "fmi2GetString", vr[i], RCS_STRING);
        if (v == NULL) return fmi2Error;
        value[i] = c->strings[v->slot];
    }
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                       const fmi2Real value[]) {
    rcs_instance *c = comp;
    if (!begin_set(c, "fmi2SetReal", vr, nvr, value)) return fmi2Error;
    for (size_t i = 0; i < nvr; i++) {
        const rcs_variable *v = lookup(c, "fmi2SetReal", vr[i], RCS_REAL);
        if (v == NULL || !settable(c, "fmi2SetReal", v)) return fmi2Error;
        c->reals[v->slot] = value[i];
        c->din[v->slot] = 0.0; /* a value without a derivative is held */
    }
    return fmi2OK;
}

fmi2Status fmi2SetInteger(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Integer value[]) {
    rcs_instance *c = comp;
    if (!begin_set(c, "fmi2SetInteger", vr, nvr, value)) return fmi2Error;
    for (size_t i = 0; i < nvr; i++) {
        const rcs_variable *v = lookup(c, "fmi2SetInteger", vr[i], RCS_INTEGER);
        if (v == NULL || !settable(c, "fmi2SetInteger", v)) return fmi2Error;
        c->integers[v->slot] = value[i];
    }
    return fmi2OK;
}

fmi2Status fmi2SetBoolean(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Boolean value[]) {
    rcs_instance *c = comp;
    if (!begin_set(c, "fmi2SetBoolean", vr, nvr, value)) return fmi2Error;
    for (size_t i = 0; i < nvr; i++) {
        const rcs_variable *v = lookup(c, "fmi2SetBoolean", vr[i], RCS_BOOLEAN);
        if (v == NULL || !settable(c, "fmi2SetBoolean", v)) return fmi2Error;
        c->integers[v->slot] = value[i] ? 1 : 0;
    }
    return fmi2OK;
}

fmi2Status fmi2SetString(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                         const fmi2String value[]) {
    rcs_instance *c = comp;
    if (!begin_set(c, "fmi2SetString", vr, nvr, value)) return fmi2Error;
    for (size_t i = 0; i < nvr; i++) {
        const rcs_variable *v = lookup(c, "fmi2SetString", vr[i], RCS_STRING);
        if (v == NULL) return fmi2Error;
        if (value[i] == NULL) {
            rcs_log_error(c, "fmi2SetString: value for %s is NULL; expected a string", v->name);
            return fmi2Error;
        }
        if (!settable(c, "fmi2SetString", v)) return fmi2Error;
        char *copy = rcs_strdup(c, value[i]);
        if (copy == NULL) {
            rcs_log_error(c, "fmi2SetString: out of memory");
            return fmi2Error;
        }
        rcs_free(c, c->strings[v->slot]);
        c->strings[v->slot] = copy;
    }
    return fmi2OK;
}

/* ------------------------------------------------------------------------------ stepping */

double rcs_time_tolerance(double grid, double t) {
    return RCS_TIME_TOLERANCE * grid + RCS_TIME_RESOLUTION * fabs(t);
}

double rcs_grid_step(double h) {
    char digits[32];
    snprintf(digits, sizeof digits, "%.12g", h);
    double rounded = strtod(digits, NULL);
    return fabs(rounded - h) <= RCS_TIME_TOLERANCE * h ? rounded : h;
}

/* `t` rounded to the grid start + n grid when within the tolerance; *n = that n, or NAN. */
static double on_grid(double start, double grid, double t, double *n) {
    *n = nearbyint((t - start) / grid);
    double counted = start + *n * grid;
    if (fabs(counted - t) <= rcs_time_tolerance(grid, t)) return counted;
    *n = NAN;
    return t;
}

void rcs_model_step(double start, double grid, double t, double h, double *model_t,
                    double *model_h) {
    double n0, n1;
    *model_t = on_grid(start, grid, t, &n0);
    double end = on_grid(start, grid, t + h, &n1);
    if (h <= rcs_time_tolerance(grid, t) || !(end > *model_t)) {
        *model_h = 0.0;
    } else {
        /* off the grid at the end: the host's step, from the rounded start */
        *model_h = n1 == n0 + 1 ? grid : isnan(n1) ? h + (t - *model_t) : end - *model_t;
    }
}

fmi2Status fmi2DoStep(fmi2Component comp, fmi2Real currentCommunicationPoint,
                      fmi2Real communicationStepSize, fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    rcs_instance *c = comp;
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!allowed(c, "fmi2DoStep", ALLOW(PHASE_STEP))) {
        return fmi2Error;
    }
    double t = currentCommunicationPoint, h = communicationStepSize;
    if (!isfinite(t) || !isfinite(h) || !(h > 0)) {
        rcs_log_error(c, "fmi2DoStep: currentCommunicationPoint = %g, communicationStepSize = "
                      "%g; expected finite values and a step > 0", t, h);
        return fmi2Error;
    }
    double grid = c->grid_step > 0 ? c->grid_step : rcs_grid_step(h);
    double tol = rcs_time_tolerance(grid, t);
    if (fabs(t - c->time) > tol) {
        rcs_log_error(c, "fmi2DoStep: currentCommunicationPoint = %.16g s, but the instance is "
                      "at t = %.16g s (tolerance %.3g s); nothing was done", t, c->time, tol);
        return fmi2Error;
    }
    double model_t, model_h;
    rcs_model_step(c->start_time, grid, t, h, &model_t, &model_h);
    if (model_h == 0.0) {
        rcs_log_info(c, "fmi2DoStep: the step of %.3g s from t = %.16g s is within the time "
                     "tolerance (%.3g s); the clock moves, the model stays", h, t, tol);
        c->time = t + h;
        return fmi2OK;
    }
    if (c->model->do_step(c, model_t, model_h) != 0) {
        rcs_log_error(c, "fmi2DoStep: the step from t = %.9g s (h = %.9g s) was rejected; the "
                      "state is that before the step", model_t, model_h);
        c->phase = PHASE_ERROR;
        return fmi2Error;
    }
    if (c->grid_step == 0.0) c->grid_step = grid;
    c->time = t + h;
    return fmi2OK;
}

fmi2Status fmi2CancelStep(fmi2Component comp) {
    rcs_instance *c = comp;
    if (c != NULL) {
        rcs_log_error(c, "fmi2CancelStep: no asynchronous step is in progress");
    }
    return fmi2Error;
}

/* The status inquiries. fmi2DoStep never returns fmi2Pending or fmi2Discard, so only the two
 * answers that make sense after any doStep are given: fmi2LastSuccessfulTime (the instance's
 * time) and fmi2Terminated (false). Every other inquiry is an error, logged as one. */
static fmi2Status no_status(fmi2Component comp, const char *fn, int kind) {
    rcs_instance *c = comp;
    if (c != NULL) {
        rcs_log_error(c, "%s: status kind %d is not available (fmi2DoStep never returns "
                      "fmi2Pending or fmi2Discard)", fn, kind);
    }
    return fmi2Error;
}

static int status_args(fmi2Component comp, const char *fn, const void *value) {
    rcs_instance *c = comp;
    if (!allowed(c, fn, ANY_LIVE)) return 0;
    if (value == NULL) {
        rcs_log_error(c, "%s: value pointer is NULL", fn);
        return 0;
    }
    return 1;
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    (void)value;
    return no_status(c, "fmi2GetStatus", (int)s);
}
fmi2Status fmi2GetRealStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Real *value) {
    if (!status_args(comp, "fmi2GetRealStatus", value)) return fmi2Error;
    if (s != fmi2LastSuccessfulTime) return no_status(comp, "fmi2GetRealStatus", (int)s);
    *value = ((rcs_instance *)comp)->time;
    return fmi2OK;
}
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    (void)value;
    return no_status(c, "fmi2GetIntegerStatus", (int)s);
}
fmi2Status fmi2GetBooleanStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Boolean *value) {
    if (!status_args(comp, "fmi2GetBooleanStatus", value)) return fmi2Error;
    if (s != fmi2Terminated) return no_status(comp, "fmi2GetBooleanStatus", (int)s);
    *value = fmi2False;
    return fmi2OK;
}
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    (void)value;
    return no_status(c, "fmi2GetStringStatus", (int)s);
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component comp, const fmi2ValueReference vr[],
                                       size_t nvr, const fmi2Integer order[],
                                       const fmi2Real value[]) {
    rcs_instance *c = comp;
    const char *fn = "fmi2SetRealInputDerivatives";
    if (!allowed(c, fn, ALLOW(PHASE_INITIALIZATION) | ALLOW(PHASE_STEP))) return fmi2Error;
    if (!c->model->interpolates_inputs) {
        rcs_log_error(c, "%s: canInterpolateInputs is false", fn);
        return fmi2Error;
    }
    if (nvr > 0 && (vr == NULL || order == NULL || value == NULL)) {
        rcs_log_error(c, "%s: a NULL array for %zu values", fn, nvr);
        return fmi2Error;
    }
    for (size_t i = 0; i < nvr; i++) {
        const rcs_variable *v = lookup(c, fn, vr[i], RCS_REAL);
        if (v == NULL) return fmi2Error;
        if (v->causality != RCS_INPUT || order[i] != 1 || !isfinite(value[i])) {
            rcs_log_error(c, "%s: %s, order %d, value %g: expected a Real input, order 1 and a "
                          "finite value", fn, v->name, (int)order[i], value[i]);
            return fmi2Error;
        }
    }
    for (size_t i = 0; i < nvr; i++) c->din[c->model->vars[vr[i]].slot] = value[i];
    return fmi2OK;
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component comp, const fmi2ValueReference vr[],
                                        size_t nvr, const fmi2Integer order[], fmi2Real value[]) {
    rcs_instance *c = comp;
    const char *fn = "fmi2GetRealOutputDerivatives";
    if (!allowed(c, fn, ALLOW(PHASE_STEP))) return fmi2Error;
    if (c->model->output_derivative == NULL) {
        rcs_log_error(c, "%s: maxOutputDerivativeOrder is 0", fn);
        return fmi2Error;
    }
    if (nvr > 0 && (vr == NULL || order == NULL || value == NULL)) {
        rcs_log_error(c, "%s: a NULL array for %zu values", fn, nvr);
        return fmi2Error;
    }
    for (size_t i = 0; i < nvr; i++) {
        const rcs_variable *v = lookup(c, fn, vr[i], RCS_REAL);
        if (v == NULL) return fmi2Error;
        if (v->causality != RCS_OUTPUT || order[i] != 1 ||
            c->model->output_derivative(c, v->slot, &value[i]) != 0) {
            rcs_log_error(c, "%s: %s, order %d: this output has no derivative of that order",
                          fn, v->name, (int)order[i]);
            return fmi2Error;
        }
    }
    return fmi2OK;
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component comp, const fmi2ValueReference vUnknown[],
                                        size_t nUnknown, const fmi2ValueReference vKnown[],
                                        size_t nKnown, const fmi2Real dvKnown[],
                                        fmi2Real dvUnknown[]) {
    rcs_instance *c = comp;
    (void)vUnknown, (void)nUnknown, (void)vKnown, (void)nKnown, (void)dvKnown, (void)dvUnknown;
    if (c != NULL) {
        rcs_log_error(c, "fmi2GetDirectionalDerivative: providesDirectionalDerivative is false");
    }
    return fmi2Error;
}

/* ------------------------------------------------------------------------------ FMU state */

typedef struct {
    char magic[8];
    const rcs_model *model;
    int phase;
    int outputs_stale;
    double time;
    double start_time;
    double grid_step;
    double *reals;
    int *integers;
    char **strings;
    double *x;
    double *din; /* the input derivatives (n_real), part of the inputs' state */
} rcs_state;

static void free_state(rcs_instance *c, rcs_state *s) {
    if (s == NULL) return;
    free_strings(c, s->strings);
    rcs_free(c, s->strings);
    rcs_free(c, s->reals);
    rcs_free(c, s->integers);
    rcs_free(c, s->x);
    rcs_free(c, s->din);
    rcs_free(c, s);
}

static rcs_state *new_state(rcs_instance *c) {
    const rcs_model *m = c->model;
    rcs_state *s = rcs_alloc(c, 1, sizeof(rcs_state));
    if (s == NULL) return NULL;
    memset(s, 0, sizeof *s);
    memcpy(s->magic, STATE_MAGIC, 8);
    s->model = m;
    s->reals = rcs_alloc(c, m->n_real, sizeof(double));
    s->integers = rcs_alloc(c, m->n_integer, sizeof(int));
    s->strings = rcs_alloc(c, m->n_string, sizeof(char *));
    s->x = rcs_alloc(c, m->n_state, sizeof(double));
    s->din = rcs_alloc(c, m->n_real, sizeof(double));
    if (s->reals == NULL || s->integers == NULL || s->strings == NULL || s->x == NULL ||
        s->din == NULL) {
        free_state(c, s);
        return NULL;
    }
    memset(s->strings, 0, (m->n_string ? m->n_string : 1) * sizeof(char *));
    return s;
}

/* Copy the instance into `s` (strings duplicated). 0 ok. */
static int capture(rcs_instance *c, rcs_state *s) {
    const rcs_model *m = c->model;
    s->phase = c->phase;
    s->outputs_stale = c->outputs_stale;
    s->time = c->time;
    s->start_time = c->start_time;
    s->grid_step = c->grid_step;
    memcpy(s->reals, c->reals, m->n_real * sizeof(double));
    memcpy(s->integers, c->integers, m->n_integer * sizeof(int));
    memcpy(s->x, c->x, m->n_state * sizeof(double));
    memcpy(s->din, c->din, m->n_real * sizeof(double));
    free_strings(c, s->strings);
    for (size_t i = 0; i < m->n_string; i++) {
        s->strings[i] = rcs_strdup(c, c->strings[i]);
        if (s->strings[i] == NULL) return 1;
    }
    return 0;
}

static int valid_state(rcs_instance *c, const char *fn, const rcs_state *s) {
    if (s == NULL || memcmp(s->magic, STATE_MAGIC, 8) != 0 || s->model != c->model) {
        rcs_log_error(c, "%s: the FMU state is NULL or not a state of %s", fn,
                      c->model->model_identifier);
        return 0;
    }
    return 1;
}

fmi2Status fmi2GetFMUstate(fmi2Component comp, fmi2FMUstate *FMUstate) {
    rcs_instance *c = comp;
    if (!allowed(c, "fmi2GetFMUstate", ANY_LIVE)) return fmi2Error;
    if (FMUstate == NULL) {
        rcs_log_error(c, "fmi2GetFMUstate: FMUstate pointer is NULL");
        return fmi2Error;
    }
    rcs_state *s = *FMUstate;
    if (s == NULL) {
        s = new_state(c);
    } else if (!valid_state(c, "fmi2GetFMUstate", s)) {
        return fmi2Error;
    }
    if (s == NULL || capture(c, s) != 0) {
        rcs_log_error(c, "fmi2GetFMUstate: out of memory");
        if (*FMUstate == NULL) free_state(c, s);
        return fmi2Error;
    }
    *FMUstate = s;
    return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component comp, fmi2FMUstate FMUstate) {
    rcs_instance *c = comp;
    if (!allowed(c, "fmi2SetFMUstate", ANY_LIVE)) return fmi2Error;
    const rcs_state *s = FMUstate;
    if (!valid_state(c, "fmi2SetFMUstate", s)) return fmi2Error;
    const rcs_model *m = c->model;
    char **copies = rcs_alloc(c, m->n_string, sizeof(char *));
    if (copies == NULL) {
        rcs_log_error(c, "fmi2SetFMUstate: out of memory");
        return fmi2Error;
    }
    memset(copies, 0, (m->n_string ? m->n_string : 1) * sizeof(char *));
    for (size_t i = 0; i < m->n_string; i++) {
        copies[i] = rcs_strdup(c, s->strings[i]);
        if (copies[i] == NULL) {
            free_strings(c, copies);
            rcs_free(c, copies);
            rcs_log_error(c, "fmi2SetFMUstate: out of memory");
            return fmi2Error;
        }
    }
    free_strings(c, c->strings);
    rcs_free(c, c->strings);
    c->strings = copies;
    memcpy(c->reals, s->reals, m->n_real * sizeof(double));
    memcpy(c->integers, s->integers, m->n_integer * sizeof(int));
    memcpy(c->x, s->x, m->n_state * sizeof(double));
    memcpy(c->din, s->din, m->n_real * sizeof(double));
    c->phase = s->phase;
    c->outputs_stale = s->outputs_stale;
    c->time = s->time;
    c->start_time = s->start_time;
    c->grid_step = s->grid_step;
    return fmi2OK;
}

fmi2Status fmi2FreeFMUstate(fmi2Component comp, fmi2FMUstate *FMUstate) {
    rcs_instance *c = comp;
    if (!allowed(c, "fmi2FreeFMUstate", ANY_LIVE)) return fmi2Error;
    if (FMUstate == NULL || *FMUstate == NULL) return fmi2OK;
    if (!valid_state(c, "fmi2FreeFMUstate", *FMUstate)) return fmi2Error;
    free_state(c, *FMUstate);
    *FMUstate = NULL;
    return fmi2OK;
}

/* Serialised layout (native byte order, this build only): magic[8], guid length (u64) + bytes,
 * counts n_real, n_integer, n_string, n_state (u64), phase, outputs_stale (i32), time,
 * start time, grid step,
 * reals, integers (i32), each string as length (u64) + bytes, x, then the input derivatives
 * din (n_real doubles: a step after a restore integrates with the derivatives set before the
 * state was taken, so they are state; 8 n_real bytes more than without them). */
static size_t serialized_size(const rcs_instance *c, const rcs_state *s) {
    const rcs_model *m = c->model;
    size_t n = 8 + 8 + strlen(m->guid) + 4 * 8 + 2 * 4 + 3 * 8;
    n += m->n_real * 8 + m->n_integer * 4 + m->n_state * 8 + m->n_real * 8;
    for (size_t i = 0; i < m->n_string; i++) n += 8 + strlen(s->strings[i]);
    return n;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component comp, fmi2FMUstate FMUstate, size_t *size) {
    rcs_instance *c = comp;
    if (!allowed(c, "fmi2SerializedFMUstateSize", ANY_LIVE)) return fmi2Error;
    if (!valid_state(c, "fmi2SerializedFMUstateSize", FMUstate)) return fmi2Error;
    if (size == NULL) {
        rcs_log_error(c, "fmi2SerializedFMUstateSize: size pointer is NULL");
        return fmi2Error;
    }
    *size = serialized_size(c, FMUstate);
    return fmi2OK;
}

static void put(fmi2Byte **p, const void *src, size_t n) {
    memcpy(*p, src, n);
    *p += n;
}

static void put_u64(fmi2Byte **p, uint64_t v) { put(p, &v, 8); }

fmi2Status fmi2SerializeFMUstate(fmi2Component comp, fmi2FMUstate FMUstate,
                                 fmi2Byte serializedState[], size_t size) {
    rcs_instance *c = comp;
    if (!allowed(c, "fmi2SerializeFMUstate", ANY_LIVE)) return fmi2Error;
    const rcs_state *s = FMUstate;
    if (!valid_state(c, "fmi2SerializeFMUstate", s)) return fmi2Error;
    const rcs_model *m = c->model;
    size_t need = serialized_size(c, s);
    if (serializedState == NULL || size < need) {
        rcs_log_error(c, "fmi2SerializeFMUstate: buffer of %zu bytes; expected %zu", size, need);
        return fmi2Error;
    }
    fmi2Byte *p = serializedState;
    int32_t phase = s->phase, stale = s->outputs_stale;
    put(&p, STATE_MAGIC, 8);
    put_u64(&p, strlen(m->guid));
    put(&p, m->guid, strlen(m->guid));
    put_u64(&p, m->n_real);
    put_u64(&p, m->n_integer);
    put_u64(&p, m->n_string);
    put_u64(&p, m->n_state);
    put(&p, &phase, 4);
    put(&p, &stale, 4);
    put(&p, &s->time, 8);
    put(&p, &s->start_time, 8);
    put(&p, &s->grid_step, 8);
    for (size_t i = 0; i < m->n_real; i++) put(&p, &s->reals[i], 8);
    for (size_t i = 0; i < m->n_integer; i++) {
        int32_t v = s->integers[i];
        put(&p, &v, 4);
    }
    for (size_t i = 0; i < m->n_string; i++) {
        put_u64(&p, strlen(s->strings[i]));
        put(&p, s->strings[i], strlen(s->strings[i]));
    }
    for (size_t i = 0; i < m->n_state; i++) put(&p, &s->x[i], 8);
    for (size_t i = 0; i < m->n_real; i++) put(&p, &s->din[i], 8);
    return fmi2OK;
}

typedef struct {
    const fmi2Byte *p, *end;
} reader;

static int take(reader *r, void *dst, size_t n) {
    if ((size_t)(r->end - r->p) < n) return 1;
    memcpy(dst, r->p, n);
    r->p += n;
    return 0;
}

static int take_u64(reader *r, uint64_t *v) { return take(r, v, 8); }

fmi2Status fmi2DeSerializeFMUstate(fmi2Component comp, const fmi2Byte serializedState[],
                                   size_t size, fmi2FMUstate *FMUstate) {
    rcs_instance *c = comp;
    const char *fn = "fmi2DeSerializeFMUstate";
    if (!allowed(c, fn, ANY_LIVE)) return fmi2Error;
    if (serializedState == NULL || FMUstate == NULL) {
        rcs_log_error(c, "%s: serializedState or FMUstate is NULL", fn);
        return fmi2Error;
    }
    const rcs_model *m = c->model;
    reader r = {serializedState, serializedState + size};
    char magic[8];
    uint64_t glen, nr, ni, ns, nx;
    const char *why = NULL;
    if (take(&r, magic, 8) || memcmp(magic, STATE_MAGIC, 8) != 0) {
        why = "it does not start with the robocosim state marker";
    } else if (take_u64(&r, &glen) || glen != strlen(m->guid) ||
               (size_t)(r.end - r.p) < glen || memcmp(r.p, m->guid, glen) != 0) {
        why = "it was saved by an FMU with another GUID";
    } else if ((r.p += glen, take_u64(&r, &nr)) || take_u64(&r, &ni) || take_u64(&r, &ns) ||
               take_u64(&r, &nx) || nr != m->n_real || ni != m->n_integer ||
               ns != m->n_string || nx != m->n_state) {
        why = "its variable counts differ from this FMU's";
    }
    if (why != NULL) {
        rcs_log_error(c, "%s: %zu bytes are not a state of %s: %s", fn, size,
                      m->model_identifier, why);
        return fmi2Error;
    }
    rcs_state *s = new_state(c);
    if (s == NULL) {
        rcs_log_error(c, "%s: out of memory", fn);
        return fmi2Error;
    }
    int32_t phase = 0, stale = 0;
    int bad = take(&r, &phase, 4) || take(&r, &stale, 4) || take(&r, &s->time, 8) ||
              take(&r, &s->start_time, 8) || take(&r, &s->grid_step, 8);
    for (size_t i = 0; !bad && i < m->n_real; i++) bad = take(&r, &s->reals[i], 8);
    for (size_t i = 0; !bad && i < m->n_integer; i++) {
        int32_t v = 0;
        bad = take(&r, &v, 4);
        s->integers[i] = v;
    }
    for (size_t i = 0; !bad && i < m->n_string; i++) {
        uint64_t len;
        bad = take_u64(&r, &len) || (uint64_t)(r.end - r.p) < len;
        if (!bad) {
            s->strings[i] = rcs_alloc(c, (size_t)len + 1, 1);
            bad = s->strings[i] == NULL || take(&r, s->strings[i], (size_t)len);
            if (!bad) s->strings[i][len] = '\0';
        }
    }
    for (size_t i = 0; !bad && i < m->n_state; i++) bad = take(&r, &s->x[i], 8);
    for (size_t i = 0; !bad && i < m->n_real; i++) bad = take(&r, &s->din[i], 8);
    if (!bad && (phase < PHASE_INSTANTIATED || phase > PHASE_ERROR || r.p != r.end)) bad = 1;
    if (bad) {
        free_state(c, s);
        rcs_log_error(c, "%s: %zu bytes are truncated or malformed (not a state of %s)", fn,
                      size, m->model_identifier);
        return fmi2Error;
    }
    s->phase = phase;
    s->outputs_stale = stale;
    if (*FMUstate != NULL) {
        fmi2FreeFMUstate(c, FMUstate);
    }
    *FMUstate = s;
    return fmi2OK;
}
