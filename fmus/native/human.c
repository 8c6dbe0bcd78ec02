/* Human (native): the model behind fmus/human_fmu.py (controllers.components.HumanComponent
 * following controllers.scenario.TaskTrajectory), on CasADi-generated C.
 *
 * Ports: fmus/ports.py HUMAN (slot macros in model_tables.h). Per task axis
 * K_h df/dt + K_f f = K_c (x_d - x) (plant.human), RK4 with `substeps` substeps
 * (human_step_4, else `substeps` calls of human_step_1 with h / substeps). Over a step the
 * human uses its own x_d(t) and the input x(t), both held; given the derivative of x, it
 * extrapolates both (x with dx/dt, x_d with v_d) to the middle of each substep. Outputs f [N] and the task trajectory
 * x_d [m], v_d [m/s], a_d [m/s2] (task_trajectory at t + h; at the start time initially).
 * The trajectory runs on the absolute time; omega = 2 pi / period. No state besides the outputs.
 */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "model_data.h"
#include "model_tables.h"

#define NA 3
#ifndef M_PI
#define M_PI 3.14159265358979323846 /* the double nearest pi, as numpy.pi */
#endif

/* w: f next, trajectory (x_d, v_d, a_d), human_step arguments, then CasADi work */
#define W_F 0
#define W_TRAJ (W_F + NA)
#define W_U (W_TRAJ + 3 * NA)
#define W_P (W_U + 2 * NA)
#define W_FS (W_P + 3 * NA)
#define W_DER_AT (W_FS + NA) /* t, h, x, x', f the derivatives below are for (NaN: none) */
#define N_DER_AT (2 + 3 * NA)
#define W_DER (W_DER_AT + N_DER_AT) /* a_d' (task jerk) and f' */
#define W_CASADI (W_DER + 2 * NA)
#define MAX2(a, b) ((a) > (b) ? (a) : (b))
#define CASADI_W                                                                           \
    MAX2(MAX2(MAX2(human_step_1_SZ_W, human_step_4_SZ_W), task_trajectory_SZ_W),           \
         MAX2(task_jerk_SZ_W, human_force_rate_SZ_W))
#define CASADI_ARG                                                                         \
    MAX2(MAX2(human_step_1_SZ_ARG, task_trajectory_SZ_ARG),                                \
         MAX2(task_jerk_SZ_ARG, human_force_rate_SZ_ARG))
#define CASADI_RES                                                                         \
    MAX2(MAX2(human_step_1_SZ_RES, task_trajectory_SZ_RES),                                \
         MAX2(task_jerk_SZ_RES, human_force_rate_SZ_RES))
/* x: the length of the last step [s] (the force derivative extrapolates x over it) */
#define X_H 0
#define N_STATE 1
#define N_WORK (W_CASADI + CASADI_W)

#if RCS_N_x != NA || RCS_N_f != NA || RCS_N_K_h != NA
#error "Human ports are not 3 task axes"
#endif

static int check_parameters(rcs_instance *c) {
    int bad = 0;
    const double *r = c->reals;
    for (int i = 0; i < NA; i++) {
        double kh = r[RCS_R_K_h + i], kf = r[RCS_R_K_f + i], kc = r[RCS_R_K_c + i];
        if (!isfinite(kh) || !(kh > 0)) {
            rcs_log_error(c, "K_h[%d] = %g, expected a finite number > 0", i + 1, kh);
            bad++;
        }
        if (!isfinite(kf) || !(kf > 0)) {
            rcs_log_error(c, "K_f[%d] = %g, expected a finite number > 0", i + 1, kf);
            bad++;
        }
        if (!isfinite(kc) || !(kc >= 0)) {
            rcs_log_error(c, "K_c[%d] = %g, expected a finite number >= 0", i + 1, kc);
            bad++;
        }
    }
    bad += rcs_check_finite(c, "f0", RCS_R_f0, NA, "at initialization");
    bad += rcs_check_finite(c, "center", RCS_R_center, 3, "at initialization");
    if (!isfinite(r[RCS_R_amplitude])) {
        rcs_log_error(c, "amplitude = %g, expected a finite number", r[RCS_R_amplitude]);
        bad++;
    }
    if (!(r[RCS_R_period] > 0) || !isfinite(r[RCS_R_period])) {
        rcs_log_error(c, "period = %g, expected a finite number > 0 s", r[RCS_R_period]);
        bad++;
    }
    if (!(r[RCS_R_ramp] > 0) || !isfinite(r[RCS_R_ramp])) {
        rcs_log_error(c, "ramp = %g, expected a finite number > 0 s", r[RCS_R_ramp]);
        bad++;
    }
    if (c->integers[RCS_I_substeps] < 1) {
        rcs_log_error(c, "substeps = %d, expected an integer >= 1", c->integers[RCS_I_substeps]);
        bad++;
    }
    return bad;
}

/* x_d, v_d, a_d at time t into w + W_TRAJ. */
static void trajectory(rcs_instance *c, double t) {
    const double *r = c->reals;
    double omega = 2 * M_PI / r[RCS_R_period];
    const double *arg[CASADI_ARG];
    double *res[CASADI_RES];
    arg[0] = &t;
    arg[1] = r + RCS_R_center;
    arg[2] = r + RCS_R_amplitude;
    arg[3] = &omega;
    arg[4] = r + RCS_R_ramp;
    res[0] = c->w + W_TRAJ;
    res[1] = c->w + W_TRAJ + NA;
    res[2] = c->w + W_TRAJ + 2 * NA;
    task_trajectory(arg, res, NULL, c->w + W_CASADI, 0);
}

static void commit_trajectory(rcs_instance *c) {
    memcpy(c->reals + RCS_R_x_d, c->w + W_TRAJ, NA * sizeof(double));
    memcpy(c->reals + RCS_R_v_d, c->w + W_TRAJ + NA, NA * sizeof(double));
    memcpy(c->reals + RCS_R_a_d, c->w + W_TRAJ + 2 * NA, NA * sizeof(double));
}

static int human_initialize(rcs_instance *c) {
    if (check_parameters(c) != 0) {
        return 1;
    }
    memcpy(c->reals + RCS_R_f, c->reals + RCS_R_f0, NA * sizeof(double));
    c->x[X_H] = 0.0;
    c->w[W_DER_AT] = NAN; /* no derivatives computed yet */
    trajectory(c, c->time); /* the start time of the experiment */
    commit_trajectory(c);
    return 0;
}

static rcs_casadi_fn step_variant(int substeps) {
    for (int i = 0; i < RCS_N_HUMAN_STEP_VARIANTS; i++) {
        if (rcs_human_step_variants[i] == substeps) {
            return rcs_human_step_fns[i];
        }
    }
    return NULL;
}

static int human_do_step(rcs_instance *c, double t, double h) {
    char when[64];
    snprintf(when, sizeof when, "at t = %.9g s", t);
    if (rcs_check_finite(c, "x", RCS_R_x, NA, when)) {
        return 1;
    }
    double *w = c->w, *r = c->reals;
    memcpy(w + W_U, r + RCS_R_x_d, NA * sizeof(double)); /* u = [x_d(t); x(t)] */
    memcpy(w + W_U + NA, r + RCS_R_x, NA * sizeof(double));
    memcpy(w + W_P, r + RCS_R_K_h, NA * sizeof(double)); /* p = [K_h; K_f; K_c] */
    memcpy(w + W_P + NA, r + RCS_R_K_f, NA * sizeof(double));
    memcpy(w + W_P + 2 * NA, r + RCS_R_K_c, NA * sizeof(double));
    memcpy(w + W_FS, r + RCS_R_f, NA * sizeof(double));
    int substeps = c->integers[RCS_I_substeps];
    rcs_casadi_fn direct = step_variant(substeps);
    int calls = direct != NULL ? 1 : substeps;
    rcs_casadi_fn fn = direct != NULL ? direct : step_variant(1);
    double dt = direct != NULL ? h : h / substeps;
    const double *arg[CASADI_ARG];
    double *res[CASADI_RES];
    arg[1] = w + W_U;
    arg[2] = w + W_P;
    arg[3] = &dt;
    for (int k = 0; k < calls; k++) {
        /* x extrapolated with its input derivative, held at the middle of each substep: the
         * input's integral over it to O(dt^3), so the coupling error is of second order. The
         * human's own x_d is then extrapolated alike with its v_d: the error it perceives,
         * x_d - x, is that of the middle of the substep, not a held x_d against a moving x
         * (which would add -v_d (t - t_k), a force the outer-loop model does not have) */
        for (int i = 0; i < NA; i++) {
            const double dx = c->din[RCS_R_x + i];
            if (dx != 0.0) {
                const double tau = (k + 0.5) * dt;
                w[W_U + NA + i] = r[RCS_R_x + i] + dx * tau;
                w[W_U + i] = r[RCS_R_x_d + i] + r[RCS_R_v_d + i] * tau;
            }
        }
        arg[0] = w + W_FS;
        res[0] = w + W_F;
        fn(arg, res, NULL, w + W_CASADI, 0);
        if (k + 1 < calls) {
            memcpy(w + W_FS, w + W_F, NA * sizeof(double));
        }
    }
    trajectory(c, t + h);
    for (int i = 0; i < 4 * NA; i++) {
        if (!isfinite(w[W_F + i])) {
            rcs_log_error(c, "output %d of 12 (f, x_d, v_d, a_d) is not finite after the step "
                          "from t = %.9g s (h = %.9g s)", i + 1, t, h);
            return 1;
        }
    }
    memcpy(r + RCS_R_f, w + W_F, NA * sizeof(double));
    commit_trajectory(c);
    c->x[X_H] = h;
    return 0;
}

/* [a_d'; f'] (below) into w + W_DER, unless they are there for this t, h, x, x' and f already
 * (a restored FMU state brings its own). */
static const double *derivatives(const rcs_instance *c) {
    const double *r = c->reals;
    double *w = c->w;
    double at[N_DER_AT];
    at[0] = c->time;
    at[1] = c->x[X_H];
    memcpy(at + 2, r + RCS_R_x, NA * sizeof(double));
    memcpy(at + 2 + NA, c->din + RCS_R_x, NA * sizeof(double));
    memcpy(at + 2 + 2 * NA, r + RCS_R_f, NA * sizeof(double));
    if (memcmp(at, w + W_DER_AT, sizeof at) == 0) {
        return w + W_DER;
    }
    memcpy(w + W_DER_AT, at, sizeof at);
    const double *arg[CASADI_ARG];
    double *res[CASADI_RES];
    double t = c->time, omega = 2 * M_PI / r[RCS_R_period], x_e[NA];
    arg[0] = &t;
    arg[1] = r + RCS_R_center;
    arg[2] = r + RCS_R_amplitude;
    arg[3] = &omega;
    arg[4] = r + RCS_R_ramp;
    res[0] = w + W_DER;
    task_jerk(arg, res, NULL, w + W_CASADI, 0);
    for (int i = 0; i < NA; i++) x_e[i] = r[RCS_R_x + i] + c->din[RCS_R_x + i] * c->x[X_H];
    arg[0] = r + RCS_R_f;
    arg[1] = r + RCS_R_x_d;
    arg[2] = x_e;
    arg[3] = r + RCS_R_K_h;
    arg[4] = r + RCS_R_K_f;
    arg[5] = r + RCS_R_K_c;
    res[0] = w + W_DER + NA;
    human_force_rate(arg, res, NULL, w + W_CASADI, 0);
    return w + W_DER;
}

/* Output derivatives at the communication point t: x_d' = v_d, v_d' = a_d, a_d' = the task's
 * jerk (task_jerk), f' = human_force_rate(f, x_d, x_e) (the model's own rate) with the input
 * position extrapolated to t over the last step h, x_e = x + x' h (x as it was set, x' its
 * derivative: 0 when held, so x_e = x). */
static int human_output_derivative(const rcs_instance *c, int slot, double *value) {
    const double *r = c->reals;
    if (slot >= RCS_R_x_d && slot < RCS_R_x_d + NA) {
        *value = r[RCS_R_v_d + (slot - RCS_R_x_d)];
        return 0;
    }
    if (slot >= RCS_R_v_d && slot < RCS_R_v_d + NA) {
        *value = r[RCS_R_a_d + (slot - RCS_R_v_d)];
        return 0;
    }
    if (slot >= RCS_R_a_d && slot < RCS_R_a_d + NA) {
        *value = derivatives(c)[slot - RCS_R_a_d];
        return 0;
    }
    if (slot >= RCS_R_f && slot < RCS_R_f + NA) {
        *value = derivatives(c)[NA + slot - RCS_R_f];
        return 0;
    }
    return 1;
}

const rcs_model rcs_this_model = {
    RCS_MODEL_NAME, RCS_MODEL_IDENTIFIER, RCS_GUID, RCS_N_VARS, rcs_vars,
    RCS_N_REAL, RCS_N_INTEGER, RCS_N_STRING, rcs_real_start, rcs_integer_start, rcs_string_start,
    N_STATE, N_WORK, human_initialize, human_do_step, human_output_derivative, 1,
};
