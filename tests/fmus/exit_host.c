/* The smallest FMI 2.0 co-simulation host: load an extracted FMU with dlopen, instantiate it,
 * initialise it with its start values, take STEPS steps of H seconds (time t = k * H, or
 * accumulated t += H with the option "sum"), terminate, free and exit (the library stays
 * loaded, as in most hosts).
 *
 *   exit_host DIR MODEL_ID GUID STEPS H [count|sum] [OUT_VR,...]
 *
 * Debug logging is off (loggingOn = fmi2False): an FMU still logs its warnings and errors.
 * Prints every logged message on stderr and "RESULT v1 v2 ..." (%.17g) of OUT_VR after the
 * last step; exits 0 when every FMI call returned fmi2OK (or fmi2Warning), 1 otherwise. The
 * exit status of the process itself is what a test of a clean exit looks at: whatever the FMU
 * leaves behind (atexit handlers, static destructors of its libraries) runs after main returns.
 * Build: gcc -I<fmi2 headers> -I fmus/native exit_host.c -ldl
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "rcs_host.h"

#define MAX_OUT 64

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                   fmi2String category, fmi2String message, ...) {
    (void)env;
    char text[4096];
    RCS_HOST_FORMAT(text, message);
    fprintf(stderr, "[%s] %s (status %d): %s\n", category ? category : "", name ? name : "",
            (int)status, text);
}

static int ok(fmi2Status s, const char *what) {
    if (s > fmi2Warning) {
        fprintf(stderr, "%s returned status %d\n", what, (int)s);
        return 0;
    }
    return 1;
}

int main(int argc, char **argv) {
    if (argc < 6) {
        fprintf(stderr, "usage: %s DIR MODEL_ID GUID STEPS H [count|sum] [OUT_VR,...]\n", argv[0]);
        return 2;
    }
    const char *dir = argv[1], *id = argv[2], *guid = argv[3];
    int steps = atoi(argv[4]);
    double h = atof(argv[5]);
    int sum = argc > 6 && strcmp(argv[6], "sum") == 0;
    fmi2ValueReference out[MAX_OUT];
    size_t n_out = 0;
    if (argc > 7) {
        for (char *tok = strtok(argv[7], ","); tok && n_out < MAX_OUT; tok = strtok(NULL, ",")) {
            out[n_out++] = (fmi2ValueReference)strtoul(tok, NULL, 10);
        }
    }
    char uri[4200];
    snprintf(uri, sizeof uri, "file://%s/resources", dir);
    void *lib = rcs_host_open(dir, id);
    if (lib == NULL) return 1;
    fmi2InstantiateTYPE *instantiate = RCS_HOST_FN(lib, Instantiate);
    fmi2FreeInstanceTYPE *free_instance = RCS_HOST_FN(lib, FreeInstance);
    fmi2SetupExperimentTYPE *setup = RCS_HOST_FN(lib, SetupExperiment);
    fmi2EnterInitializationModeTYPE *enter = RCS_HOST_FN(lib, EnterInitializationMode);
    fmi2ExitInitializationModeTYPE *leave = RCS_HOST_FN(lib, ExitInitializationMode);
    fmi2DoStepTYPE *do_step = RCS_HOST_FN(lib, DoStep);
    fmi2GetRealTYPE *get_real = RCS_HOST_FN(lib, GetReal);
    fmi2TerminateTYPE *terminate = RCS_HOST_FN(lib, Terminate);

    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    fmi2Component c = instantiate("host", fmi2CoSimulation, guid, uri, &cb, fmi2False, fmi2False);
    if (c == NULL) {
        fprintf(stderr, "fmi2Instantiate returned NULL\n");
        return 1;
    }
    int good = ok(setup(c, fmi2False, 0.0, 0.0, fmi2False, 0.0), "fmi2SetupExperiment") &&
               ok(enter(c), "fmi2EnterInitializationMode") &&
               ok(leave(c), "fmi2ExitInitializationMode");
    double t = 0.0, y[MAX_OUT];
    for (int k = 0; good && k < steps; k++) {
        good = ok(do_step(c, t, h, fmi2True), "fmi2DoStep");
        t = sum ? t + h : (k + 1) * h;
    }
    if (good && n_out > 0 && ok(get_real(c, out, n_out, y), "fmi2GetReal")) {
        printf("RESULT");
        for (size_t i = 0; i < n_out; i++) printf(" %.17g", y[i]);
        printf("\n");
    }
    if (good) good = ok(terminate(c), "fmi2Terminate");
    free_instance(c);
    fflush(stdout);
    return good ? 0 : 1;
}
