/* TrajectoryController (native): IK + NTSM of controllers/trajectory.py on CasADi-generated C.
 *
 * Ports: fmus/ports.py TRAJECTORY (slot macros in model_tables.h). The controller's robot is
 * an embedded catalog robot with masses and inertias times mass_scale (the p_dyn entries that
 * controllers.scenario.perturbed_dynamics scales: rcs_mass_scaled). The packed NTSM and IK
 * vectors are filled by the layouts found from the Python packers (rcs_pack_ntsm,
 * rcs_pack_ik). doStep: one call of trajectory_step_<ik_substeps> on the inputs sampled at t;
 * outputs tau [N.m], q_r [rad], e [rad] are published at t + h (no direct feedthrough).
 * Initial outputs: tau = NTSM command at rest in q0 (ntsm), q_r = q0, e = 0.
 * State x: p_dyn, p_ntsm, p_ik, the IK joint state q_ik [rad] and the sliding variable s.
 *
 * Input derivatives (canInterpolateInputs): the derivative of a_r, j_r [m/s^3], makes the step
 * trajectory_jstep_<ik_substeps>, whose IK integrates the reference of the extrapolated
 * acceleration a_r + j_r (t' - t) (controllers.ik); with j_r = 0 it is trajectory_step, bit
 * for bit as without derivatives. The derivatives of x_r and v_r are v_r and a_r, already in
 * the IK's reference polynomial; those of q, qd and f_ext do not enter: the command tau is the
 * law at the sample, held over the step by design.
 */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "model_data.h"
#include "model_tables.h"
#include "robots.h"

#define NJ RCS_JOINTS

#define X_PDYN 0
#define X_PNTSM (X_PDYN + RCS_N_DYN)
#define X_PIK (X_PNTSM + RCS_N_PNTSM)
#define X_QIK (X_PIK + RCS_N_PIK)
#define X_S (X_QIK + NJ)
#define N_STATE (X_S + NJ)

/* w: step results tau, q_r, e, s, q_ik_next; zeros; then CasADi work */
#define W_TAU 0
#define W_QR (W_TAU + NJ)
#define W_E (W_QR + NJ)
#define W_S (W_E + NJ)
#define W_QN (W_S + NJ)
#define W_ZERO (W_QN + NJ)
#define W_SCRATCH (W_ZERO + NJ)
#define W_JERK (W_SCRATCH + 3 * NJ + 6)
#define W_CASADI (W_JERK + 3)
#define MAX2(a, b) ((a) > (b) ? (a) : (b))
#define CASADI_W                                                                           \
    MAX2(MAX2(MAX2(trajectory_step_1_SZ_W, trajectory_step_2_SZ_W),                        \
              MAX2(trajectory_step_4_SZ_W, ntsm_SZ_W)),                                    \
         MAX2(MAX2(trajectory_jstep_1_SZ_W, trajectory_jstep_2_SZ_W), trajectory_jstep_4_SZ_W))
#define CASADI_ARG                                                                         \
    MAX2(MAX2(trajectory_jstep_1_SZ_ARG, trajectory_jstep_4_SZ_ARG), ntsm_SZ_ARG)
#define CASADI_RES MAX2(trajectory_step_1_SZ_RES, ntsm_SZ_RES)
#define N_WORK (W_CASADI + CASADI_W)

#if RCS_N_q != NJ || RCS_N_tau != NJ || RCS_N_q0 != NJ
#error "TrajectoryController ports and the embedded robots disagree on the joint count"
#endif

/* Every element of a real parameter finite and > 0 (or >= 0 when strict is 0). */
static int check_positive(rcs_instance *c, const char *name, int slot, int len, int strict) {
    int bad = 0;
    for (int i = 0; i < len; i++) {
        double v = c->reals[slot + i];
        if (!isfinite(v) || (strict ? !(v > 0) : !(v >= 0))) {
            if (len > 1) {
                rcs_log_error(c, "%s[%d] = %g, expected a finite number %s", name, i + 1, v,
                              strict ? "> 0" : ">= 0");
            } else {
                rcs_log_error(c, "%s = %g, expected a finite number %s", name, v,
                              strict ? "> 0" : ">= 0");
            }
            bad++;
        }
    }
    return bad;
}

static rcs_casadi_fn step_variant(int substeps) {
    for (int i = 0; i < RCS_N_TRAJECTORY_STEP_VARIANTS; i++) {
        if (rcs_trajectory_step_variants[i] == substeps) {
            return rcs_trajectory_step_fns[i];
        }
    }
    return NULL;
}

/* The step with the derivative of a_r as its last input (same substeps as step_variant). */
static rcs_casadi_fn jerk_variant(int substeps) {
    for (int i = 0; i < RCS_N_TRAJECTORY_JSTEP_VARIANTS; i++) {
        if (rcs_trajectory_jstep_variants[i] == substeps) {
            return rcs_trajectory_jstep_fns[i];
        }
    }
    return NULL;
}

/* Fill a packed vector from its layout table (kinds as fmus/native/codegen.py). */
static void pack(rcs_instance *c, const int (*table)[2], int n, double *out,
                 const rcs_robot *robot, double switching) {
    for (int k = 0; k < n; k++) {
        int kind = table[k][0], i = table[k][1];
        out[k] = kind == 0   ? c->reals[i]
                 : kind == 1 ? robot->joint_min[i]
                 : kind == 2 ? robot->joint_max[i]
                             : switching;
    }
}

static int check_parameters(rcs_instance *c, const rcs_robot *robot, double *switching) {
    int bad = 0;
    double scale = c->reals[RCS_R_mass_scale];
    if (!isfinite(scale) || !(scale > 0)) {
        rcs_log_error(c, "mass_scale = %g, expected a finite number > 0", scale);
        bad++;
    }
    bad += check_positive(c, "lambda1", RCS_R_lambda1, NJ, 1);
    bad += check_positive(c, "lambda2", RCS_R_lambda2, NJ, 1);
    bad += check_positive(c, "eta", RCS_R_eta, NJ, 1);
    bad += check_positive(c, "beta", RCS_R_beta, NJ, 1);
    bad += check_positive(c, "delta", RCS_R_delta, NJ, 1);
    double ratio = c->reals[RCS_R_ratio];
    if (!(ratio > 0.5 && ratio < 1)) {
        rcs_log_error(c, "ratio = %g, expected 1/2 < b/a < 1", ratio);
        bad++;
    }
    bad += check_positive(c, "mu", RCS_R_mu, 1, 1);
    const char *sw = c->strings[RCS_S_switching];
    int found = 0;
    for (int i = 0; i < RCS_N_SWITCHING; i++) {
        if (strcmp(sw, rcs_switching_names[i]) == 0) {
            *switching = rcs_switching_values[i];
            found = 1;
        }
    }
    if (!found) {
        rcs_log_error(c, "switching = \"%s\", expected 'sign' or 'sat'", sw);
        bad++;
    }
    bad += check_positive(c, "ik_damping", RCS_R_ik_damping, 1, 1);
    bad += check_positive(c, "ik_gain", RCS_R_ik_gain, 1, 1);
    bad += check_positive(c, "ik_k_null", RCS_R_ik_k_null, 1, 0);
    bad += check_positive(c, "ik_k_limit", RCS_R_ik_k_limit, 1, 0);
    bad += check_positive(c, "ik_margin", RCS_R_ik_margin, 1, 0);
    bad += rcs_check_finite(c, "ik_q_rest", RCS_R_ik_q_rest, NJ, "at initialization");
    bad += rcs_check_finite(c, "q0", RCS_R_q0, NJ, "at initialization");
    int substeps = c->integers[RCS_I_ik_substeps];
    if (step_variant(substeps) == NULL) {
        char list[64] = "";
        size_t used = 0;
        for (int i = 0; i < RCS_N_TRAJECTORY_STEP_VARIANTS && used < sizeof list; i++) {
            int k = snprintf(list + used, sizeof list - used, "%s%d", i ? ", " : "",
                             rcs_trajectory_step_variants[i]);
            used += k > 0 ? (size_t)k : 0;
        }
        rcs_log_error(c, "ik_substeps = %d; this native FMU is generated for %s", substeps, list);
        bad++;
    }
    if (robot == NULL || bad) {
        return 1;
    }
    double margin = c->reals[RCS_R_ik_margin];
    for (int j = 0; j < NJ; j++) {
        if (robot->joint_max[j] - robot->joint_min[j] <= 2 * margin) {
            rcs_log_error(c, "ik_margin = %g rad leaves no free range between the joint limits "
                          "of robot %s (joint %d)", margin, robot->name, j + 1);
            bad++;
        }
        double q = c->reals[RCS_R_q0 + j];
        if (q < robot->joint_min[j] || q > robot->joint_max[j]) {
            rcs_log_error(c, "q0[%d] = %g rad is outside the joint limits [%g, %g] of robot %s",
                          j + 1, q, robot->joint_min[j], robot->joint_max[j], robot->name);
            bad++;
        }
    }
    return bad;
}

static int trajectory_initialize(rcs_instance *c) {
    const rcs_robot *robot = rcs_find_robot(c, "robot", c->strings[RCS_S_robot]);
    double switching = 0;
    if (check_parameters(c, robot, &switching) != 0) {
        return 1;
    }
    double *x = c->x, *w = c->w, *r = c->reals;
    memcpy(x + X_PDYN, robot->p_dyn, RCS_N_DYN * sizeof(double));
    double scale = r[RCS_R_mass_scale];
    if (scale != 1.0) {
        for (int k = 0; k < RCS_N_MASS_SCALED; k++) {
            x[X_PDYN + rcs_mass_scaled[k]] *= scale;
        }
    }
    pack(c, rcs_pack_ntsm, RCS_N_PNTSM, x + X_PNTSM, robot, switching);
    pack(c, rcs_pack_ik, RCS_N_PIK, x + X_PIK, robot, switching);
    memcpy(x + X_QIK, r + RCS_R_q0, NJ * sizeof(double));
    memset(x + X_S, 0, NJ * sizeof(double));

    /* tau at rest in q0: ntsm(q0, 0, q0, 0, 0, 0, p_dyn, gains...) */
    const double *arg[CASADI_ARG];
    double *res[CASADI_RES];
    double *zero = w + W_ZERO, *scratch = w + W_SCRATCH;
    memset(zero, 0, NJ * sizeof(double));
    memset(scratch, 0, (3 * NJ + 6) * sizeof(double));
    arg[0] = r + RCS_R_q0;
    arg[1] = zero;
    arg[2] = r + RCS_R_q0;
    arg[3] = zero;
    arg[4] = zero;
    arg[5] = scratch; /* f_ext = 0 (6 entries) */
    arg[6] = x + X_PDYN;
    for (int g = 0; g < RCS_N_NTSM_GAINS; g++) {
        arg[7 + g] = x + X_PNTSM + rcs_ntsm_gain_offsets[g];
    }
    res[0] = w + W_TAU;
    res[1] = w + W_S;  /* s, e, phi, phi_dot: discarded */
    res[2] = w + W_E;
    res[3] = scratch + 6;
    res[4] = scratch + 6 + NJ;
    ntsm(arg, res, NULL, w + W_CASADI, 0);
    for (int i = 0; i < NJ; i++) {
        if (!isfinite(w[W_TAU + i])) {
            rcs_log_error(c, "initial tau[%d] is not finite", i + 1);
            return 1;
        }
    }
    memcpy(r + RCS_R_tau, w + W_TAU, NJ * sizeof(double));
    memcpy(r + RCS_R_q_r, r + RCS_R_q0, NJ * sizeof(double));
    memset(r + RCS_R_e, 0, NJ * sizeof(double));
    rcs_log_info(c, "robot %s, mass_scale %g, %d IK substeps", robot->name, scale,
                 c->integers[RCS_I_ik_substeps]);
    return 0;
}

static int trajectory_do_step(rcs_instance *c, double t, double h) {
    char when[64];
    snprintf(when, sizeof when, "at t = %.9g s", t);
    int bad = rcs_check_finite(c, "q", RCS_R_q, NJ, when);
    bad += rcs_check_finite(c, "qd", RCS_R_qd, NJ, when);
    bad += rcs_check_finite(c, "x_r", RCS_R_x_r, 3, when);
    bad += rcs_check_finite(c, "v_r", RCS_R_v_r, 3, when);
    bad += rcs_check_finite(c, "a_r", RCS_R_a_r, 3, when);
    bad += rcs_check_finite(c, "f_ext", RCS_R_f_ext, 6, when);
    if (bad) {
        return 1;
    }
    double *x = c->x, *w = c->w, *r = c->reals;
    const double *arg[CASADI_ARG];
    double *res[CASADI_RES];
    arg[0] = r + RCS_R_q;
    arg[1] = r + RCS_R_qd;
    arg[2] = r + RCS_R_x_r;
    arg[3] = r + RCS_R_v_r;
    arg[4] = r + RCS_R_a_r;
    arg[5] = r + RCS_R_f_ext;
    arg[6] = x + X_QIK;
    arg[7] = x + X_PDYN;
    arg[8] = x + X_PNTSM;
    arg[9] = x + X_PIK;
    arg[10] = &h;
    res[0] = w + W_TAU;
    res[1] = w + W_QR;
    res[2] = w + W_E;
    res[3] = w + W_S;
    res[4] = w + W_QN;
    int jerk = 0;
    for (int i = 0; i < 3; i++) {
        w[W_JERK + i] = c->din[RCS_R_a_r + i];
        jerk |= w[W_JERK + i] != 0.0;
    }
    int substeps = c->integers[RCS_I_ik_substeps];
    if (jerk) {
        arg[11] = w + W_JERK;
        jerk_variant(substeps)(arg, res, NULL, w + W_CASADI, 0);
    } else {
        step_variant(substeps)(arg, res, NULL, w + W_CASADI, 0);
    }
    static const char *const names[] = {"tau", "q_r", "e", "s", "q_ik"};
    for (int i = 0; i < 5 * NJ; i++) {
        if (!isfinite(w[W_TAU + i])) {
            rcs_log_error(c, "%s[%d] is not finite after the step from t = %.9g s (h = %.9g s)",
                          names[i / NJ], i % NJ + 1, t, h);
            return 1;
        }
    }
    memcpy(r + RCS_R_tau, w + W_TAU, NJ * sizeof(double));
    memcpy(r + RCS_R_q_r, w + W_QR, NJ * sizeof(double));
    memcpy(r + RCS_R_e, w + W_E, NJ * sizeof(double));
    memcpy(x + X_S, w + W_S, NJ * sizeof(double));
    memcpy(x + X_QIK, w + W_QN, NJ * sizeof(double));
    return 0;
}

const rcs_model rcs_this_model = {
    RCS_MODEL_NAME, RCS_MODEL_IDENTIFIER, RCS_GUID, RCS_N_VARS, rcs_vars,
    RCS_N_REAL, RCS_N_INTEGER, RCS_N_STRING, rcs_real_start, rcs_integer_start, rcs_string_start,
    N_STATE, N_WORK, trajectory_initialize, trajectory_do_step, NULL, 1,
};
