/* RobotPlant (native): the model behind fmus/robot_plant_fmu.py, on CasADi-generated C.
 *
 * Ports: fmus/ports.py ROBOT_PLANT (slot macros in model_tables.h). Parameters robot (a robot
 * embedded from plant/robots), q0 [rad], qd0 [rad/s], substeps (>= 1). Inputs tau [N.m],
 * f_ext [N, N.m] (world wrench at the tool point), tau_d [N.m], held over the step. Outputs q,
 * qd, the tool position x [m], velocity v [m/s] and orientation R_ee (row-major), all at the end
 * of the step (no direct feedthrough).
 *
 * The step is plant_step_4 (plant.plant_model.plant_step_function(6, 4)) for substeps = 4 and
 * otherwise `substeps` calls of plant_step_1 with h / substeps (the same RK4 operations).
 * State: [q; qd] (the outputs q, qd) and p_dyn in x.
 *
 * Output derivatives (maxOutputDerivativeOrder 1), exact at the instance's time: dq/dt = qd,
 * dx/dt = v and dqd/dt = the forward-dynamics acceleration of plant_ode (the model's one
 * equation, plant.plant_model.plant_ode_function) at the current q, qd and inputs; it is
 * computed once for a given [q; qd; u] and kept in w.
 */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "model_tables.h"
#include "model_data.h"
#include "plant_orientation.h"
#include "plant_output.h"
#include "robots.h"

#define NJ RCS_JOINTS
#define NX (2 * NJ)
#define NU (2 * NJ + 6)

/* x: the robot's packed dynamic parameters */
#define X_PDYN 0
#define N_STATE RCS_N_DYN

/* w: [q; qd] now, u, [q; qd] next, tool outputs, the acceleration's [q; qd; u; p_dyn] (NaN:
 * none yet), its [qd; qdd], then CasADi work */
#define W_XS 0
#define W_U (W_XS + NX)
#define W_XN (W_U + NU)
#define W_X (W_XN + NX)
#define W_V (W_X + 3)
#define W_R (W_V + 3)
#define W_ACC_AT (W_R + 9)
#define N_ACC_AT (NX + NU + RCS_N_DYN)
#define W_XDOT (W_ACC_AT + N_ACC_AT)
#define W_TOOL_ACC (W_XDOT + NX) /* the tool acceleration at W_ACC_AT, then 1 when it is there */
#define W_CASADI (W_TOOL_ACC + 4)
#define MAX2(a, b) ((a) > (b) ? (a) : (b))
#define CASADI_W                                                                           \
    MAX2(MAX2(MAX2(plant_step_1_SZ_W, plant_step_4_SZ_W),                                  \
              MAX2(plant_output_SZ_W, plant_orientation_SZ_W)),                            \
         MAX2(plant_ode_SZ_W, plant_tool_acceleration_SZ_W))
#define N_WORK (W_CASADI + CASADI_W)

#if RCS_N_q != NJ || RCS_N_qd != NJ || RCS_N_tau != NJ || RCS_N_tau_d != NJ
#error "RobotPlant ports and the embedded robots disagree on the joint count"
#endif

/* Tool outputs for the state xs = [q; qd] into w (W_X, W_V, W_R). */
static void tool_outputs(rcs_instance *c, const double *xs) {
    double *w = c->w;
    const double *p_kin = c->x + X_PDYN; /* p_dyn starts with p_kin */
    const double *arg[MAX2(plant_output_SZ_ARG, plant_orientation_SZ_ARG)];
    double *res[MAX2(plant_output_SZ_RES, plant_orientation_SZ_RES)];
    arg[0] = xs;
    arg[1] = p_kin;
    res[0] = w + W_X;
    res[1] = w + W_V;
    plant_output(arg, res, NULL, w + W_CASADI, 0);
    arg[0] = xs; /* q = the first NJ entries */
    arg[1] = p_kin;
    res[0] = w + W_R;
    plant_orientation(arg, res, NULL, w + W_CASADI, 0);
}

static void commit(rcs_instance *c, const double *xs) {
    double *r = c->reals;
    memcpy(r + RCS_R_q, xs, NJ * sizeof(double));
    memcpy(r + RCS_R_qd, xs + NJ, NJ * sizeof(double));
    memcpy(r + RCS_R_x, c->w + W_X, 3 * sizeof(double));
    memcpy(r + RCS_R_v, c->w + W_V, 3 * sizeof(double));
    memcpy(r + RCS_R_R_ee, c->w + W_R, 9 * sizeof(double));
}

static int plant_initialize(rcs_instance *c) {
    const rcs_robot *robot = rcs_find_robot(c, "robot", c->strings[RCS_S_robot]);
    int bad = robot == NULL;
    bad += rcs_check_finite(c, "q0", RCS_R_q0, NJ, "at initialization");
    bad += rcs_check_finite(c, "qd0", RCS_R_qd0, NJ, "at initialization");
    int substeps = c->integers[RCS_I_substeps];
    if (substeps < 1) {
        rcs_log_error(c, "substeps = %d, expected an integer >= 1", substeps);
        bad++;
    }
    if (bad) {
        return 1;
    }
    memcpy(c->x + X_PDYN, robot->p_dyn, RCS_N_DYN * sizeof(double));
    for (int j = 0; j < NJ; j++) {
        double q = c->reals[RCS_R_q0 + j];
        if (q < robot->joint_min[j] || q > robot->joint_max[j]) {
            rcs_log_info(c, "q0[%d] = %g rad is outside the joint limits of %s", j + 1, q,
                         robot->name);
        }
    }
    double *xs = c->w + W_XS;
    memcpy(xs, c->reals + RCS_R_q0, NJ * sizeof(double));
    memcpy(xs + NJ, c->reals + RCS_R_qd0, NJ * sizeof(double));
    tool_outputs(c, xs);
    commit(c, xs);
    c->w[W_ACC_AT] = NAN; /* another robot: no acceleration computed yet */
    rcs_log_info(c, "robot %s, %d RK4 substeps", robot->name, substeps);
    return 0;
}

static rcs_casadi_fn step_variant(int substeps) {
    for (int i = 0; i < RCS_N_PLANT_STEP_VARIANTS; i++) {
        if (rcs_plant_step_variants[i] == substeps) {
            return rcs_plant_step_fns[i];
        }
    }
    return NULL;
}

static int plant_do_step(rcs_instance *c, double t, double h) {
    char when[64];
    snprintf(when, sizeof when, "at t = %.9g s", t);
    int bad = rcs_check_finite(c, "tau", RCS_R_tau, NJ, when);
    bad += rcs_check_finite(c, "f_ext", RCS_R_f_ext, 6, when);
    bad += rcs_check_finite(c, "tau_d", RCS_R_tau_d, NJ, when);
    if (bad) {
        return 1;
    }
    double *w = c->w, *r = c->reals;
    double *xs = w + W_XS, *u = w + W_U, *xn = w + W_XN;
    memcpy(xs, r + RCS_R_q, NJ * sizeof(double));
    memcpy(xs + NJ, r + RCS_R_qd, NJ * sizeof(double));
    memcpy(u, r + RCS_R_tau, NJ * sizeof(double));
    memcpy(u + NJ, r + RCS_R_f_ext, 6 * sizeof(double));
    memcpy(u + NJ + 6, r + RCS_R_tau_d, NJ * sizeof(double));
    const double *arg[MAX2(plant_step_1_SZ_ARG, plant_step_4_SZ_ARG)];
    double *res[MAX2(plant_step_1_SZ_RES, plant_step_4_SZ_RES)];
    int substeps = c->integers[RCS_I_substeps];
    rcs_casadi_fn direct = step_variant(substeps);
    int calls = direct != NULL ? 1 : substeps;
    rcs_casadi_fn fn = direct != NULL ? direct : step_variant(1);
    double dt = direct != NULL ? h : h / substeps;
    arg[1] = u;
    arg[2] = c->x + X_PDYN;
    arg[3] = &dt;
    for (int k = 0; k < calls; k++) {
        arg[0] = xs;
        res[0] = xn;
        fn(arg, res, NULL, w + W_CASADI, 0);
        if (k + 1 < calls) {
            memcpy(xs, xn, NX * sizeof(double));
        }
    }
    tool_outputs(c, xn);
    for (int i = 0; i < NX; i++) {
        if (!isfinite(xn[i])) {
            rcs_log_error(c, "state [q; qd][%d] = %g after the step from t = %.9g s (h = %.9g s); "
                          "expected a finite number", i + 1, xn[i], t, h);
            return 1;
        }
    }
    for (int i = 0; i < 15; i++) {
        if (!isfinite(w[W_X + i])) {
            rcs_log_error(c, "tool output %d of 15 (x, v, R_ee) is not finite after the step "
                          "from t = %.9g s", i + 1, t);
            return 1;
        }
    }
    commit(c, xn);
    return 0;
}

/* [qd; qdd] = plant_ode([q; qd], u, p_dyn) at the current q, qd and inputs into w + W_XDOT,
 * unless it is there for these values already (a restored FMU state may bring another p_dyn). */
static void acceleration(const rcs_instance *c) {
    double *w = c->w;
    const double *r = c->reals;
    double at[N_ACC_AT];
    memcpy(at, r + RCS_R_q, NJ * sizeof(double));
    memcpy(at + NJ, r + RCS_R_qd, NJ * sizeof(double));
    memcpy(at + NX, r + RCS_R_tau, NJ * sizeof(double));
    memcpy(at + NX + NJ, r + RCS_R_f_ext, 6 * sizeof(double));
    memcpy(at + NX + NJ + 6, r + RCS_R_tau_d, NJ * sizeof(double));
    memcpy(at + NX + NU, c->x + X_PDYN, RCS_N_DYN * sizeof(double));
    if (memcmp(at, w + W_ACC_AT, sizeof at) == 0) {
        return;
    }
    memcpy(w + W_ACC_AT, at, sizeof at);
    w[W_TOOL_ACC + 3] = 0.0; /* the tool acceleration is for other values */
    const double *arg[plant_ode_SZ_ARG];
    double *res[plant_ode_SZ_RES];
    arg[0] = w + W_ACC_AT;
    arg[1] = w + W_ACC_AT + NX;
    arg[2] = w + W_ACC_AT + NX + NU;
    res[0] = w + W_XDOT;
    plant_ode(arg, res, NULL, w + W_CASADI, 0);
}

/* Output derivatives: dx/dt = v (the tool velocity J(q) qd, an output itself), dq/dt = qd,
 * dqd/dt = qdd (acceleration) and dv/dt = plant_tool_acceleration([q; qd], [qd; qdd]), the
 * derivative of v's own function. R_ee has none. */
static int plant_output_derivative(const rcs_instance *c, int slot, double *value) {
    const double *r = c->reals;
    if (slot >= RCS_R_qd && slot < RCS_R_qd + NJ) {
        acceleration(c);
        *value = c->w[W_XDOT + NJ + (slot - RCS_R_qd)];
        return 0;
    }
    if (slot >= RCS_R_v && slot < RCS_R_v + 3) {
        acceleration(c);
        double *w = c->w;
        if (w[W_TOOL_ACC + 3] == 0.0) { /* once for the three components */
            const double *arg[plant_tool_acceleration_SZ_ARG];
            double *res[plant_tool_acceleration_SZ_RES];
            arg[0] = w + W_ACC_AT; /* [q; qd] */
            arg[1] = w + W_XDOT;   /* [qd; qdd] */
            arg[2] = c->x + X_PDYN; /* p_dyn starts with p_kin */
            res[0] = w + W_TOOL_ACC;
            plant_tool_acceleration(arg, res, NULL, w + W_CASADI, 0);
            w[W_TOOL_ACC + 3] = 1.0;
        }
        *value = w[W_TOOL_ACC + slot - RCS_R_v];
        return 0;
    }
    if (slot >= RCS_R_x && slot < RCS_R_x + 3) {
        *value = r[RCS_R_v + (slot - RCS_R_x)];
        return 0;
    }
    if (slot >= RCS_R_q && slot < RCS_R_q + NJ) {
        *value = r[RCS_R_qd + (slot - RCS_R_q)];
        return 0;
    }
    return 1;
}

const rcs_model rcs_this_model = {
    RCS_MODEL_NAME, RCS_MODEL_IDENTIFIER, RCS_GUID, RCS_N_VARS, rcs_vars,
    RCS_N_REAL, RCS_N_INTEGER, RCS_N_STRING, rcs_real_start, rcs_integer_start, rcs_string_start,
    N_STATE, N_WORK, plant_initialize, plant_do_step, plant_output_derivative, 0,
};
