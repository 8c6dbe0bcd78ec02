/* JointDisturbance (native): the model behind fmus/disturbance_fmu.py
 * (controllers.components.DisturbanceComponent over controllers.scenario.Disturbance), on
 * CasADi-generated C.
 *
 * Ports: fmus/ports.py DISTURBANCE (slot macros in model_tables.h). No inputs; the output
 * tau_d [N m] = disturbance(t, amplitude, omega, phases(seed)) at the end of the step (at the
 * start time after initialisation), on the absolute time. The phases numpy draws for each
 * seed 0 .. RCS_N_SEEDS - 1 are embedded (model_data.c); other seeds are an error naming the
 * parameter. No state besides the outputs.
 */
#include <math.h>
#include <string.h>

#include "model_data.h"
#include "model_tables.h"

#define N_OUT RCS_N_tau_d
#define MAX2(a, b) ((a) > (b) ? (a) : (b))
/* w: tau_d next, then CasADi work */
#define W_TAU 0
#define W_CASADI (W_TAU + N_OUT)
#define N_WORK (W_CASADI + MAX2(disturbance_SZ_W, 1))

#if RCS_N_amplitude * RCS_N_omega != RCS_N_PHASES
#error "phase table does not match the ports"
#endif

static int check_parameters(rcs_instance *c) {
    int bad = 0;
    const double *r = c->reals;
    for (int i = 0; i < RCS_N_amplitude; i++) {
        double a = r[RCS_R_amplitude + i];
        if (!isfinite(a) || !(a >= 0)) {
            rcs_log_error(c, "amplitude[%d] = %g, expected a finite number >= 0", i + 1, a);
            bad++;
        }
    }
    for (int j = 0; j < RCS_N_omega; j++) {
        double w = r[RCS_R_omega + j];
        if (!isfinite(w) || !(w >= 0)) {
            rcs_log_error(c, "omega[%d] = %g, expected a finite number >= 0", j + 1, w);
            bad++;
        }
    }
    int seed = c->integers[RCS_I_seed];
    if (seed < 0 || seed >= RCS_N_SEEDS) {
        rcs_log_error(c, "seed = %d: this native FMU embeds the phases of seeds 0 .. %d only "
                      "(the Python JointDisturbance takes any seed)", seed, RCS_N_SEEDS - 1);
        bad++;
    }
    return bad;
}

/* tau_d(t) into w + W_TAU. */
static void evaluate(rcs_instance *c, double t) {
    const double *arg[disturbance_SZ_ARG];
    double *res[disturbance_SZ_RES];
    arg[0] = &t;
    arg[1] = c->reals + RCS_R_amplitude;
    arg[2] = c->reals + RCS_R_omega;
    arg[3] = rcs_phases[c->integers[RCS_I_seed]];
    res[0] = c->w + W_TAU;
    disturbance(arg, res, NULL, c->w + W_CASADI, 0);
}

static int disturbance_initialize(rcs_instance *c) {
    if (check_parameters(c) != 0) {
        return 1;
    }
    evaluate(c, c->time); /* the start time of the experiment */
    memcpy(c->reals + RCS_R_tau_d, c->w + W_TAU, N_OUT * sizeof(double));
    return 0;
}

static int disturbance_do_step(rcs_instance *c, double t, double h) {
    evaluate(c, t + h);
    for (int i = 0; i < N_OUT; i++) {
        if (!isfinite(c->w[W_TAU + i])) {
            rcs_log_error(c, "tau_d[%d] is not finite at t = %.9g s", i + 1, t + h);
            return 1;
        }
    }
    memcpy(c->reals + RCS_R_tau_d, c->w + W_TAU, N_OUT * sizeof(double));
    return 0;
}

const rcs_model rcs_this_model = {
    RCS_MODEL_NAME, RCS_MODEL_IDENTIFIER, RCS_GUID, RCS_N_VARS, rcs_vars,
    RCS_N_REAL, RCS_N_INTEGER, RCS_N_STRING, rcs_real_start, rcs_integer_start, rcs_string_start,
    0, N_WORK, disturbance_initialize, disturbance_do_step, NULL, 0,
};
