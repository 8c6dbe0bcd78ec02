/* A minimal FMI 2.0 co-simulation host in C (no Python anywhere): loads a native FMU's shared
 * library with dlopen, instantiates two instances, steps them and frees them.
 *
 *   harness DIR MODEL_ID GUID STEPS H OUT_VR[,OUT_VR...] [IN_VR=VALUE ...]
 *
 * DIR is the extracted FMU. Both instances get the same inputs and must give bit-identical
 * outputs (no shared state). Along the way it checks: the FMU rejects a wrong GUID and NULL
 * callbacks (NULL instance, no crash), a doStep before initialisation (fmi2Error), and that an
 * FMU state taken half way, serialised, deserialised and restored replays the second half bit
 * for bit; fmi2Reset followed by a new run gives the same result again. Prints
 * "RESULT v1 v2 ..." (instance 1, %.17g) and "US_PER_STEP x" (wall time of instance b's second
 * half of doSteps, inputs set every step) and exits 0 when every check passed, 1 otherwise.
 * Build: gcc -I<fmi2 headers> harness.c -ldl (tests add -fsanitize=address,undefined).
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "fmi2Functions.h"
#include "rcs_host.h"

#define MAX_VARS 64

typedef struct {
    fmi2InstantiateTYPE *instantiate;
    fmi2FreeInstanceTYPE *free_instance;
    fmi2SetupExperimentTYPE *setup;
    fmi2EnterInitializationModeTYPE *enter_init;
    fmi2ExitInitializationModeTYPE *exit_init;
    fmi2TerminateTYPE *terminate;
    fmi2ResetTYPE *reset;
    fmi2SetRealTYPE *set_real;
    fmi2GetRealTYPE *get_real;
    fmi2DoStepTYPE *do_step;
    fmi2GetFMUstateTYPE *get_state;
    fmi2SetFMUstateTYPE *set_state;
    fmi2FreeFMUstateTYPE *free_state;
    fmi2SerializedFMUstateSizeTYPE *state_size;
    fmi2SerializeFMUstateTYPE *serialize;
    fmi2DeSerializeFMUstateTYPE *deserialize;
} api;

static int n_log_errors = 0;

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                   fmi2String category, fmi2String message, ...) {
    (void)env;
    char text[4096];
    RCS_HOST_FORMAT(text, message);
    if (status >= fmi2Error) {
        n_log_errors++;
    }
    fprintf(stderr, "[%s] %s (%s): %s\n", category, name, status >= fmi2Error ? "error" : "ok",
            text);
}

static int failures = 0;
static void check(int ok, const char *what) {
    if (!ok) {
        fprintf(stderr, "CHECK FAILED: %s\n", what);
        failures++;
    }
}

typedef struct {
    int steps;
    double h;
    size_t n_out, n_in;
    fmi2ValueReference out[MAX_VARS], in[MAX_VARS];
    double in_value[MAX_VARS];
} run_spec;

static int init(const api *f, fmi2Component c, const run_spec *r) {
    if (f->setup(c, fmi2False, 0.0, 0.0, fmi2False, 0.0) != fmi2OK) return 1;
    if (f->enter_init(c) != fmi2OK) return 1;
    if (r->n_in && f->set_real(c, r->in, r->n_in, r->in_value) != fmi2OK) return 1;
    return f->exit_init(c) != fmi2OK;
}

static int steps(const api *f, fmi2Component c, const run_spec *r, int from, int to) {
    for (int k = from; k < to; k++) {
        if (r->n_in && f->set_real(c, r->in, r->n_in, r->in_value) != fmi2OK) return 1;
        if (f->do_step(c, k * r->h, r->h, fmi2True) != fmi2OK) return 1;
    }
    return 0;
}

int main(int argc, char **argv) {
    if (argc < 7) {
        fprintf(stderr, "usage: %s DIR MODEL_ID GUID STEPS H OUT_VR,... [IN_VR=VALUE ...]\n",
                argv[0]);
        return 2;
    }
    const char *dir = argv[1], *id = argv[2], *guid = argv[3];
    run_spec r = {0};
    r.steps = atoi(argv[4]);
    r.h = atof(argv[5]);
    for (char *tok = strtok(argv[6], ","); tok && r.n_out < MAX_VARS; tok = strtok(NULL, ",")) {
        r.out[r.n_out++] = (fmi2ValueReference)strtoul(tok, NULL, 10);
    }
    for (int i = 7; i < argc && r.n_in < MAX_VARS; i++) {
        char *eq = strchr(argv[i], '=');
        if (eq == NULL) return 2;
        *eq = '\0';
        r.in[r.n_in] = (fmi2ValueReference)strtoul(argv[i], NULL, 10);
        r.in_value[r.n_in++] = atof(eq + 1);
    }

    void *lib = rcs_host_open(dir, id);
    if (lib == NULL) return 1;
    api f;
    f.instantiate = RCS_HOST_FN(lib, Instantiate);
    f.free_instance = RCS_HOST_FN(lib, FreeInstance);
    f.setup = RCS_HOST_FN(lib, SetupExperiment);
    f.enter_init = RCS_HOST_FN(lib, EnterInitializationMode);
    f.exit_init = RCS_HOST_FN(lib, ExitInitializationMode);
    f.terminate = RCS_HOST_FN(lib, Terminate);
    f.reset = RCS_HOST_FN(lib, Reset);
    f.set_real = RCS_HOST_FN(lib, SetReal);
    f.get_real = RCS_HOST_FN(lib, GetReal);
    f.do_step = RCS_HOST_FN(lib, DoStep);
    f.get_state = RCS_HOST_FN(lib, GetFMUstate);
    f.set_state = RCS_HOST_FN(lib, SetFMUstate);
    f.free_state = RCS_HOST_FN(lib, FreeFMUstate);
    f.state_size = RCS_HOST_FN(lib, SerializedFMUstateSize);
    f.serialize = RCS_HOST_FN(lib, SerializeFMUstate);
    f.deserialize = RCS_HOST_FN(lib, DeSerializeFMUstate);

    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    char uri[4200];
    snprintf(uri, sizeof uri, "file://%s/resources", dir);

    /* misuse must fail cleanly */
    int before = n_log_errors;
    check(f.instantiate("bad", fmi2CoSimulation, "{wrong}", uri, &cb, fmi2False, fmi2False) ==
              NULL, "wrong GUID gives NULL");
    check(n_log_errors > before, "wrong GUID is logged");
    fmi2CallbackFunctions no_alloc = {logger, NULL, free, NULL, NULL};
    check(f.instantiate("bad", fmi2CoSimulation, guid, uri, &no_alloc, fmi2False, fmi2False) ==
              NULL, "NULL allocateMemory gives NULL");
    check(f.instantiate("bad", fmi2CoSimulation, guid, uri, NULL, fmi2False, fmi2False) == NULL,
          "NULL callbacks give NULL");

    fmi2Component a = f.instantiate("a", fmi2CoSimulation, guid, uri, &cb, fmi2False, fmi2False);
    fmi2Component b = f.instantiate("b", fmi2CoSimulation, guid, NULL, &cb, fmi2False, fmi2False);
    check(a != NULL && b != NULL, "two instances");
    if (a == NULL || b == NULL) return 1;
    before = n_log_errors;
    check(f.do_step(a, 0.0, r.h, fmi2True) == fmi2Error, "doStep before init is fmi2Error");
    check(n_log_errors > before, "doStep before init is logged");
    check(f.do_step(NULL, 0.0, r.h, fmi2True) == fmi2Error, "NULL instance is fmi2Error");

    check(init(&f, a, &r) == 0 && init(&f, b, &r) == 0, "initialisation");
    int half = r.steps / 2;
    /* interleave the two instances */
    check(steps(&f, a, &r, 0, half) == 0 && steps(&f, b, &r, 0, half) == 0, "first half");
    fmi2FMUstate saved = NULL, restored = NULL;
    size_t size = 0;
    check(f.get_state(a, &saved) == fmi2OK, "getFMUstate");
    check(f.state_size(a, saved, &size) == fmi2OK && size > 0, "serialized size");
    fmi2Byte *bytes = malloc(size);
    check(bytes != NULL && f.serialize(a, saved, bytes, size) == fmi2OK, "serialize");
    check(f.deserialize(a, bytes, size, &restored) == fmi2OK, "deserialize");
    check(f.deserialize(a, bytes, size / 2, &restored) == fmi2Error, "truncated state rejected");
    check(steps(&f, a, &r, half, r.steps) == 0, "second half (a)");
    struct timespec t0, t1;
    clock_gettime(CLOCK_MONOTONIC, &t0);
    check(steps(&f, b, &r, half, r.steps) == 0, "second half (b)");
    clock_gettime(CLOCK_MONOTONIC, &t1);
    double us = ((double)(t1.tv_sec - t0.tv_sec) * 1e9 + (double)(t1.tv_nsec - t0.tv_nsec)) /
                1e3 / (r.steps - half > 0 ? r.steps - half : 1);

    double ya[MAX_VARS], yb[MAX_VARS], yc[MAX_VARS], yd[MAX_VARS];
    check(f.get_real(a, r.out, r.n_out, ya) == fmi2OK, "get a");
    check(f.get_real(b, r.out, r.n_out, yb) == fmi2OK, "get b");
    check(memcmp(ya, yb, r.n_out * sizeof(double)) == 0, "instances a and b agree bit for bit");

    check(f.set_state(a, restored) == fmi2OK, "setFMUstate (deserialized)");
    check(steps(&f, a, &r, half, r.steps) == 0, "replay");
    check(f.get_real(a, r.out, r.n_out, yc) == fmi2OK, "get replay");
    check(memcmp(ya, yc, r.n_out * sizeof(double)) == 0, "state round trip replays bit for bit");

    check(f.terminate(a) == fmi2OK, "terminate");
    check(f.reset(a) == fmi2OK, "reset");
    check(init(&f, a, &r) == 0 && steps(&f, a, &r, 0, r.steps) == 0, "run after reset");
    check(f.get_real(a, r.out, r.n_out, yd) == fmi2OK, "get after reset");
    check(memcmp(ya, yd, r.n_out * sizeof(double)) == 0, "reset run agrees bit for bit");

    f.free_state(a, &saved);
    f.free_state(a, &restored);
    free(bytes);
    f.free_instance(a);
    f.free_instance(b);
    dlclose(lib);

    printf("RESULT");
    for (size_t i = 0; i < r.n_out; i++) printf(" %.17g", ya[i]);
    printf("\nUS_PER_STEP %.3f\n", us);
    if (failures) {
        fprintf(stderr, "%d checks failed\n", failures);
        return 1;
    }
    return 0;
}
