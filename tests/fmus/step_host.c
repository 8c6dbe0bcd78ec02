/* A small FMI 2.0 co-simulation host that steps one FMU the way a given engine does, from START
 * to STOP with the step H, holding the inputs at their start values:
 *
 *   step_host DIR MODEL_ID GUID START STOP H MODE OUT_VR,...
 *
 * MODE
 *   count        fmpy: t_n = START + n H, each step h = t_{n+1} - t_n; the last point is the
 *                first t_n within 1e-9 H of STOP (or STOP itself);
 *   sum          the Ecos engine: t += H with H constant, while t < STOP - H / 2;
 *   omsimulator  OMSimulator's fixed-step master: a running sum t += h with h = t_next - t,
 *                t_next = min(t + H, STOP), so a last step of a rounding residue (2.1e-13 s
 *                after 1200 steps of 10 ms) reaches STOP exactly.
 *
 * Prints "ROW t v1 v2 ..." (%.17g) of OUT_VR at the start and after every step; every logged
 * message goes to stderr. Exits 0 when every call returned fmi2OK or fmi2Warning, 1 otherwise.
 * Build: gcc -I<fmi2 headers> -I fmus/native step_host.c -ldl
 */
#include <math.h>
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

static fmi2GetRealTYPE *get_real;

static int row(fmi2Component c, double t, const fmi2ValueReference *out, size_t n_out) {
    double y[MAX_OUT];
    if (!ok(get_real(c, out, n_out, y), "fmi2GetReal")) return 0;
    printf("ROW %.17g", t);
    for (size_t i = 0; i < n_out; i++) printf(" %.17g", y[i]);
    printf("\n");
    return 1;
}

int main(int argc, char **argv) {
    if (argc < 9) {
        fprintf(stderr, "usage: %s DIR MODEL_ID GUID START STOP H count|sum|omsimulator "
                "OUT_VR,...\n", argv[0]);
        return 2;
    }
    const char *dir = argv[1], *id = argv[2], *guid = argv[3], *mode = argv[7];
    double start = atof(argv[4]), stop = atof(argv[5]), H = atof(argv[6]);
    fmi2ValueReference out[MAX_OUT];
    size_t n_out = 0;
    for (char *tok = strtok(argv[8], ","); tok && n_out < MAX_OUT; tok = strtok(NULL, ",")) {
        out[n_out++] = (fmi2ValueReference)strtoul(tok, NULL, 10);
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
    fmi2TerminateTYPE *terminate = RCS_HOST_FN(lib, Terminate);
    get_real = RCS_HOST_FN(lib, GetReal);

    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    fmi2Component c = instantiate("host", fmi2CoSimulation, guid, uri, &cb, fmi2False, fmi2False);
    if (c == NULL) {
        fprintf(stderr, "fmi2Instantiate returned NULL\n");
        return 1;
    }
    int good = ok(setup(c, fmi2False, 0.0, start, fmi2True, stop), "fmi2SetupExperiment") &&
               ok(enter(c), "fmi2EnterInitializationMode") &&
               ok(leave(c), "fmi2ExitInitializationMode") && row(c, start, out, n_out);
    double t = start;
    long n = 0;
    while (good) {
        double next;
        if (strcmp(mode, "count") == 0) {
            if (fabs(t - stop) <= 1e-9 * H || t > stop) break;
            next = start + (double)(n + 1) * H;
            if (next > stop && fabs(next - stop) > 1e-9 * H) next = stop;
        } else if (strcmp(mode, "sum") == 0) {
            if (!(t < stop - H / 2)) break;
            next = t + H;
        } else {
            if (!(t < stop)) break;
            next = t + H < stop ? t + H : stop;
        }
        double h = strcmp(mode, "sum") == 0 ? H : next - t;
        good = ok(do_step(c, t, h, fmi2True), "fmi2DoStep");
        t = strcmp(mode, "count") == 0 ? next : t + h;
        n++;
        if (good) good = row(c, t, out, n_out);
    }
    if (good) good = ok(terminate(c), "fmi2Terminate");
    free_instance(c);
    fflush(stdout);
    return good ? 0 : 1;
}
