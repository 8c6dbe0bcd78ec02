/* ImpedanceController (native): the model behind fmus/impedance_fmu.py
 * (controllers.components.ImpedanceComponent over controllers.ioic.IoicController), in C.
 *
 * Ports: fmus/ports.py IMPEDANCE (slot macros in model_tables.h). Per task axis a = 0..2 the
 * feedback state is X = [x_d - x, v_d - v, f] and the IOIC returns u_e [m/s^2]; a_r = a_d - u_e
 * is held and integrated exactly over the step into x_r, v_r; M_d, B_d, K_d are the impedance
 * of the gain in use, phase the IOIC phase, fallback 1 on an axis that kept K0.
 *
 * Input derivatives (canInterpolateInputs): with the inputs extrapolated over the step,
 * X(t') = X + X' (t' - t) and a_d(t') = a_d + a_d' (t' - t), the acceleration a_r is the ramp
 * a_r + j (t' - t) with j = a_d' - u_e'(X') (the gain and the exploration held, as the sample
 * is), integrated exactly: v_r gains j h^2 / 2, x_r j h^3 / 6, and a_r is published at t + h.
 * With no derivative set (all zero) every operation is the held one, bit for bit.
 * Output derivatives (maxOutputDerivativeOrder 1): dx_r/dt = v_r and dv_r/dt = a_r (exact: the
 * reference is the integral of its acceleration), da_r/dt = j of the inputs' derivatives, and 0
 * for M_d, B_d, K_d: the impedance of the gain in use, which is held over a step as the sample.
 *
 * What is CasADi in Python is CasADi-generated here: the soft blend (controllers.blend,
 * ioic_blend), the gain -> impedance map (controllers.ioic_model, ioic_impedance) and the
 * nominal outer loop A, B (ioic_outer_loop). What is numpy in Python is written here in the
 * same order of operations: the exploration signal (controllers.ioic_data; numpy's random
 * draws for seeds 0 .. RCS_IOIC_SEEDS - 1 are embedded, model_data.c), the "zoh" data rows with
 * the realised input (controllers.pi_data), the rank check and the data-driven policy
 * iteration (controllers.policy_iteration) with rcs_linalg.c (Householder QR least squares,
 * Jacobi singular values), its verdict and the fallback to K0 (logged at warning level).
 *
 * Differences from Python, by design: the least-squares solver (QR here, SVD in numpy) rounds
 * differently, so learned gains agree to ~1e-12 relative, not bit for bit; a stabilising gain is
 * decided by the Routh-Hurwitz test of the 3x3 closed loop (numpy: eigenvalues), which differs
 * only for an eigenvalue within rounding of the bound; an iteration matrix of rank < 9 is an
 * error here (numpy would return its minimum-norm solution); n_intervals, max_iter and n_tones
 * are bounded (RCS_IOIC_MAX_*, an error naming the parameter beyond).
 *
 * State (x): a small block that a step may change (scalars, last sample, gains, accumulators,
 * iteration counters; saved in w at the start of every step and restored when it fails), then
 * the exploration tones, the learning rows and the iteration history.
 */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "model_data.h"
#include "model_tables.h"
#include "rcs_linalg.h"

#define NA 3 /* task axes */
#define NX 3 /* X = [e, de/dt, f] */
#define NXX 9
#define NPS 6     /* distinct entries of a symmetric 3x3 P */
#define NU (NPS + NX) /* unknowns of one iteration */
#define MAX_INT RCS_IOIC_MAX_INTERVALS
#define MAX_IT RCS_IOIC_MAX_ITER
#define MAX_T RCS_IOIC_MAX_TONES

#define TWO_PI 6.283185307179586 /* 2 numpy.pi, the same double */

enum { LEARNING = 0, ITERATE = 1, BLENDING = 2, CONVERGED = 3 };

/* ---- state layout: the small block first */
#define S_PHASE 0
#define S_T_PREV 1
#define S_T_PREV_HOST 2
#define S_T_FIRST 3
#define S_H_FIXED 4
#define S_K 5
#define S_T_LEARNED 6
#define S_T_INT_START 7
#define S_T0 8
#define S_N_ROWS 9
#define S_N_PI 10
#define S_XPREV 11
#define S_UPREV (S_XPREV + NA * NX)
#define S_KOLD (S_UPREV + NA)
#define S_KNEW (S_KOLD + NA * NX)
#define S_GAIN (S_KNEW + NA * NX)
#define S_GAINRATE (S_GAIN + NA * NX)
#define S_FAILED (S_GAINRATE + NA * NX)
#define S_ACCXX (S_FAILED + NA)
#define S_ACCXU (S_ACCXX + NA * NXX)
#define S_XXSTART (S_ACCXU + NA * NX)
#define S_PI_N (S_XXSTART + NA * NXX)  /* iterations done per axis */
#define S_PI_STOP (S_PI_N + NA)        /* stop criterion met */
#define S_PI_COND (S_PI_STOP + NA)     /* data condition number */
#define S_PI_RANK (S_PI_COND + NA)
#define S_PI_MARGIN (S_PI_RANK + NA)
#define N_SMALL (S_PI_MARGIN + NA)
/* then the large block */
#define S_OMEGA N_SMALL
#define S_EPHASE (S_OMEGA + NA * MAX_T)
#define S_WEIGHT (S_EPHASE + NA * MAX_T)
#define S_DXX (S_WEIGHT + NA * MAX_T)            /* [axis][row][9] */
#define S_IXX (S_DXX + NA * MAX_INT * NXX)
#define S_IXU (S_IXX + NA * MAX_INT * NXX)       /* [axis][row][3] */
#define S_PI_P (S_IXU + NA * MAX_INT * NX)       /* [axis][iter][9] */
#define S_PI_KN (S_PI_P + NA * MAX_IT * NXX)     /* [axis][iter][3] */
#define S_PI_DP (S_PI_KN + NA * MAX_IT * NX)     /* [axis][iter] */
#define S_PI_RES (S_PI_DP + NA * MAX_IT)
#define N_STATE (S_PI_RES + NA * MAX_IT)

/* ---- work (w) */
#define MAX3(a, b, c) ((a) > (b) ? ((a) > (c) ? (a) : (c)) : ((b) > (c) ? (b) : (c)))
#define W_BACKUP 0
#define W_THETA (W_BACKUP + N_SMALL)        /* l x 9, column-major */
#define W_TS (W_THETA + MAX_INT * NU)        /* scaled copy, destroyed by the solver */
#define W_XI (W_TS + MAX_INT * NU)
#define W_B (W_XI + MAX_INT)
#define W_CASADI (W_B + MAX_INT)
#define N_WORK (W_CASADI + MAX3(ioic_blend_SZ_W, ioic_impedance_SZ_W, ioic_outer_loop_SZ_W) + 1)

#define P(name) (c->reals[RCS_R_##name])
#define PI_(name) (c->integers[RCS_I_##name])

/* ------------------------------------------------------------------------------ helpers */

/* numpy's pairwise summation of n <= 128 contiguous doubles (np.sum over the last axis). */
static double np_sum(const double *a, int n) {
    if (n < 8) {
        double res = 0.0;
        for (int i = 0; i < n; i++) {
            res += a[i];
        }
        return res;
    }
    double r[8];
    int i;
    for (int j = 0; j < 8; j++) {
        r[j] = a[j];
    }
    for (i = 8; i < n - (n % 8); i += 8) {
        for (int j = 0; j < 8; j++) {
            r[j] += a[i + j];
        }
    }
    double res = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]));
    for (; i < n; i++) {
        res += a[i];
    }
    return res;
}

/* -np.sum(K * X, axis=1) for one axis */
static double feedback_1(const double *K, const double *X) {
    double p[NX] = {K[0] * X[0], K[1] * X[1], K[2] * X[2]};
    return -np_sum(p, NX);
}

/* A (3x3 column-major) and B (3) of the nominal outer loop of axis a (human delay 0). */
static void outer_loop(rcs_instance *c, int a, double *A, double *B) {
    const double *arg[ioic_outer_loop_SZ_ARG];
    double *res[ioic_outer_loop_SZ_RES];
    double d = 0.0;
    arg[0] = c->reals + RCS_R_K_h + a;
    arg[1] = c->reals + RCS_R_K_f + a;
    arg[2] = c->reals + RCS_R_K_c + a;
    arg[3] = &d;
    res[0] = A;
    res[1] = B;
    ioic_outer_loop(arg, res, NULL, c->w + W_CASADI, 0);
}

/* 1 when every eigenvalue of A - B K of axis a has a real part < -margin (Routh-Hurwitz on
 * the characteristic polynomial shifted by margin). */
static int stabilises(rcs_instance *c, int a, const double *K, double margin) {
    double A[9], B[3], M[9];
    outer_loop(c, a, A, B);
    for (int j = 0; j < 3; j++) {
        for (int i = 0; i < 3; i++) {
            M[i + 3 * j] = A[i + 3 * j] - B[i] * K[j];
        }
    }
#define E(i, j) M[(i) + 3 * (j)]
    double c2 = -(E(0, 0) + E(1, 1) + E(2, 2));
    double c1 = E(0, 0) * E(1, 1) - E(0, 1) * E(1, 0) + E(0, 0) * E(2, 2) - E(0, 2) * E(2, 0) +
                E(1, 1) * E(2, 2) - E(1, 2) * E(2, 1);
    double det = E(0, 0) * (E(1, 1) * E(2, 2) - E(1, 2) * E(2, 1)) -
                 E(0, 1) * (E(1, 0) * E(2, 2) - E(1, 2) * E(2, 0)) +
                 E(0, 2) * (E(1, 0) * E(2, 1) - E(1, 1) * E(2, 0));
#undef E
    double c0 = -det, d = margin;
    /* p(s - d) = s^3 + q2 s^2 + q1 s + q0 */
    double q2 = c2 - 3 * d, q1 = 3 * d * d - 2 * c2 * d + c1, q0 = -d * d * d + c2 * d * d - c1 * d + c0;
    return q2 > 0 && q0 > 0 && q2 * q1 > q0;
}

static void impedance(rcs_instance *c, const double *K, double *mbk) {
    const double *arg[ioic_impedance_SZ_ARG];
    double *res[ioic_impedance_SZ_RES];
    arg[0] = K;
    res[0] = mbk;
    ioic_impedance(arg, res, NULL, c->w + W_CASADI, 0);
}

/* ------------------------------------------------------------------------------ parameters */

static int check_parameters(rcs_instance *c) {
    int bad = 0;
    const double *r = c->reals;
    for (int a = 0; a < NA; a++) {
        double kh = r[RCS_R_K_h + a], kf = r[RCS_R_K_f + a], kc = r[RCS_R_K_c + a];
        double R = r[RCS_R_R + a];
        if (!(isfinite(kh) && kh > 0)) {
            rcs_log_error(c, "K_h[%d] = %g: expected a finite time constant > 0 s", a + 1, kh);
            bad++;
        }
        if (!(isfinite(kf) && kf >= 0)) {
            rcs_log_error(c, "K_f[%d] = %g: expected a finite gain >= 0", a + 1, kf);
            bad++;
        }
        if (!(isfinite(kc) && kc > 0)) {
            rcs_log_error(c, "K_c[%d] = %g: expected a finite stiffness > 0 N/m", a + 1, kc);
            bad++;
        }
        double qmax = 1.0;
        for (int i = 0; i < NX; i++) {
            double q = r[RCS_R_Q + NX * a + i];
            if (isfinite(q) && fabs(q) > qmax) qmax = fabs(q);
        }
        for (int i = 0; i < NX; i++) {
            double q = r[RCS_R_Q + NX * a + i];
            if (!(isfinite(q) && q >= -1e-10 * qmax)) {
                rcs_log_error(c, "Q[%d] = %g: expected a finite weight >= 0 (Q positive "
                              "semidefinite)", NX * a + i + 1, q);
                bad++;
            }
        }
        if (!(isfinite(R) && R > 1e-10 * (fabs(R) > 1 ? fabs(R) : 1.0))) {
            rcs_log_error(c, "R[%d] = %g: expected a finite weight > 0 (R positive definite)",
                          a + 1, R);
            bad++;
        }
        const double *K0 = r + RCS_R_K0 + NX * a;
        int finite = 1;
        for (int i = 0; i < NX; i++) finite = finite && isfinite(K0[i]);
        if (!finite) {
            rcs_log_error(c, "K0[%d..%d] = [%g, %g, %g]: expected finite gains", NX * a + 1,
                          NX * a + NX, K0[0], K0[1], K0[2]);
            bad++;
        } else if (isfinite(kh) && kh > 0 && isfinite(kf) && isfinite(kc) &&
                   !stabilises(c, a, K0, 1e-9)) {
            rcs_log_error(c, "K0[%d..%d] = [%.17g, %.17g, %.17g] is not stabilising on axis %d: "
                          "choose K0 so that every eigenvalue of A - B K0 has a negative real "
                          "part (e.g. a stiffer, better damped initial impedance)", NX * a + 1,
                          NX * a + NX, K0[0], K0[1], K0[2], a);
            bad++;
        } else if (!(K0[2] > 0)) {
            rcs_log_error(c, "K0[%d] = %g: K0[3] = 1/M_d must be > 0 (a positive apparent mass)",
                          NX * a + 3, K0[2]);
            bad++;
        }
        double amp = r[RCS_R_exploration_amplitude + a];
        if (!(isfinite(amp) && amp > 0)) {
            rcs_log_error(c, "exploration_amplitude[%d] = %g: expected a finite peak > 0 m/s2",
                          a + 1, amp);
            bad++;
        }
    }
    struct { const char *name; double v; int ok; const char *expected; } reals[] = {
        {"interval", P(interval), P(interval) > 0 && isfinite(P(interval)),
         "a positive duration in s"},
        {"T_s", P(T_s), P(T_s) > 0 && isfinite(P(T_s)), "a positive blend duration in s"},
        {"tol", P(tol), P(tol) > 0, "a positive relative tolerance"},
        {"rank_rtol", P(rank_rtol), P(rank_rtol) > 0 && P(rank_rtol) < 1,
         "a relative tolerance in (0, 1)"},
        {"residual_tol", P(residual_tol), P(residual_tol) > 0, "a positive relative residual"},
        {"cond_warn", P(cond_warn), P(cond_warn) > 1, "a condition number > 1"},
    };
    for (size_t i = 0; i < sizeof reals / sizeof reals[0]; i++) {
        if (!reals[i].ok) {
            rcs_log_error(c, "%s = %g: expected %s", reals[i].name, reals[i].v,
                          reals[i].expected);
            bad++;
        }
    }
    double lo = P(band_min), hi = P(band_max);
    if (!(0 < lo && lo < hi && isfinite(hi))) {
        rcs_log_error(c, "band_min = %g, band_max = %g: expected 0 < band_min < band_max "
                      "(finite, rad/s)", lo, hi);
        bad++;
    }
    struct { const char *name; int v; int lo, hi; const char *why; } ints[] = {
        {"n_intervals", PI_(n_intervals), 9, MAX_INT,
         ">= 9 (p(p+1)/2 + p r, the rank condition)"},
        {"max_iter", PI_(max_iter), 2, MAX_IT, ">= 2"},
        {"iterations_per_step", PI_(iterations_per_step), 1, 1 << 30, ">= 1"},
        {"n_tones", PI_(n_tones), 1, MAX_T, ">= 1"},
        {"seed", PI_(seed), 0, RCS_IOIC_SEEDS - 1, ">= 0"},
    };
    for (size_t i = 0; i < sizeof ints / sizeof ints[0]; i++) {
        if (ints[i].v < ints[i].lo || ints[i].v > ints[i].hi) {
            rcs_log_error(c, "%s = %d: expected an integer %s; this native FMU supports %d .. %d "
                          "(the Python ImpedanceController has no upper bound)", ints[i].name,
                          ints[i].v, ints[i].why, ints[i].lo, ints[i].hi);
            bad++;
        }
    }
    bad += rcs_check_finite(c, "x0", RCS_R_x0, RCS_N_x0, "(parameter)");
    return bad;
}

/* ------------------------------------------------------------------------------ exploration */

/* controllers.ioic_data.Exploration: tones drawn from numpy's default_rng(seed) stream. */
static void init_exploration(rcs_instance *c) {
    int T = PI_(n_tones);
    const double *st = rcs_ioic_stream[PI_(seed)];
    double lo = P(band_min), hi = P(band_max);
    double step = (hi - lo) / T; /* numpy.linspace(lo, hi, T + 1) */
    double edges[MAX_T + 1];
    for (int i = 0; i < T; i++) {
        edges[i] = i * step + lo;
    }
    edges[T] = hi;
    double *x = c->x;
    for (int a = 0; a < NA; a++) {
        double weight = c->reals[RCS_R_exploration_amplitude + a] / T;
        for (int i = 0; i < T; i++) {
            double u = st[a * T + i];
            x[S_OMEGA + a * MAX_T + i] = edges[i] + u * (edges[i + 1] - edges[i]);
            x[S_EPHASE + a * MAX_T + i] = 0.0 + TWO_PI * st[NA * T + a * T + i];
            x[S_WEIGHT + a * MAX_T + i] = weight;
        }
    }
}

static double exploration(rcs_instance *c, int a, double t) {
    int T = PI_(n_tones);
    double terms[MAX_T];
    const double *x = c->x;
    for (int i = 0; i < T; i++) {
        terms[i] = x[S_WEIGHT + a * MAX_T + i] *
                   sin(x[S_OMEGA + a * MAX_T + i] * t + x[S_EPHASE + a * MAX_T + i]);
    }
    return np_sum(terms, T);
}

/* ------------------------------------------------------------------------------ data rows */

static void kron3(const double *a, const double *b, double *out) {
    for (int i = 0; i < NX; i++) {
        for (int k = 0; k < NX; k++) {
            out[i * NX + k] = a[i] * b[k];
        }
    }
}

static void collector_start(rcs_instance *c, const double *X) {
    double *x = c->x;
    for (int a = 0; a < NA; a++) {
        kron3(X + NX * a, X + NX * a, x + S_XXSTART + NXX * a);
    }
    memset(x + S_ACCXX, 0, NA * NXX * sizeof(double));
    memset(x + S_ACCXU, 0, NA * NX * sizeof(double));
}

/* rule "zoh" with the realised input u = (de_{i+1} - de_i) / h */
static void collector_add_step(rcs_instance *c, const double *X0, const double *X1, double h) {
    double *x = c->x;
    for (int a = 0; a < NA; a++) {
        const double *x0 = X0 + NX * a, *x1 = X1 + NX * a;
        double u = (x1[1] - x0[1]) / h;
        double k0[NXX], k1[NXX];
        kron3(x0, x0, k0);
        kron3(x1, x1, k1);
        for (int i = 0; i < NXX; i++) {
            x[S_ACCXX + NXX * a + i] += 0.5 * h * (k0[i] + k1[i]);
        }
        for (int i = 0; i < NX; i++) {
            x[S_ACCXU + NX * a + i] += (0.5 * h * (x0[i] + x1[i])) * u;
        }
    }
}

static void collector_close(rcs_instance *c, const double *X) {
    double *x = c->x;
    int j = (int)x[S_N_ROWS];
    for (int a = 0; a < NA; a++) {
        double xx[NXX];
        kron3(X + NX * a, X + NX * a, xx);
        for (int i = 0; i < NXX; i++) {
            x[S_DXX + (a * MAX_INT + j) * NXX + i] = xx[i] - x[S_XXSTART + NXX * a + i];
            x[S_IXX + (a * MAX_INT + j) * NXX + i] = x[S_ACCXX + NXX * a + i];
            x[S_XXSTART + NXX * a + i] = xx[i];
        }
        for (int i = 0; i < NX; i++) {
            x[S_IXU + (a * MAX_INT + j) * NX + i] = x[S_ACCXU + NX * a + i];
        }
    }
    x[S_N_ROWS] = j + 1;
    memset(x + S_ACCXX, 0, NA * NXX * sizeof(double));
    memset(x + S_ACCXU, 0, NA * NX * sizeof(double));
}

/* Symmetric pair (i, j), i <= j, of the c-th entry of vec_s (upper triangle row by row). */
static const int PAIRS[NPS][2] = {{0, 0}, {0, 1}, {0, 2}, {1, 1}, {1, 2}, {2, 2}};

/* ------------------------------------------------------------------------------ iteration */

/* controllers.policy_iteration.data_quality + check_rank on axis a. 0 = ok. */
static int check_rank(rcs_instance *c, int a, double t) {
    double *x = c->x;
    int l = (int)x[S_N_ROWS];
    double *M = c->w + W_THETA, s[NU], sv[NU];
    const double *Ixx = x + S_IXX + a * MAX_INT * NXX, *Ixu = x + S_IXU + a * MAX_INT * NX;
    for (int r = 0; r < l; r++) {
        for (int k = 0; k < NPS; k++) {
            int i = PAIRS[k][0], j = PAIRS[k][1];
            M[r + k * l] = i == j ? Ixx[r * NXX + i * NX + i]
                                  : Ixx[r * NXX + i + j * NX] + Ixx[r * NXX + j + i * NX];
        }
        for (int k = 0; k < NX; k++) {
            M[r + (NPS + k) * l] = Ixu[r * NX + k];
        }
    }
    rcs_column_norms(M, l, NU, s);
    for (int k = 0; k < NU; k++) {
        for (int r = 0; r < l; r++) {
            M[r + k * l] /= s[k];
        }
    }
    rcs_singular_values(M, l, NU, sv);
    double rtol = P(rank_rtol);
    int rank = 0;
    for (int k = 0; k < NU; k++) {
        rank += sv[0] > 0 && sv[k] > rtol * sv[0];
    }
    double smin = sv[NU - 1];
    x[S_PI_RANK + a] = rank;
    x[S_PI_COND + a] = smin > 0 ? sv[0] / smin : INFINITY;
    x[S_PI_MARGIN + a] = sv[0] > 0 ? smin / (rtol * sv[0]) : 0.0;
    if (rank < NU) {
        rcs_log_error(c, "learning data fail the rank condition (IOIC axis %d, learning window "
                      "ending t = %.17g s): rank [I_xx, I_xu] = %d < n(n+1)/2 + n m = %d (rank "
                      "tolerance %g relative, margin %.2e); excite more: lengthen the learning "
                      "window, add exploration tones, widen the band or raise the amplitude",
                      a, t, rank, NU, rtol, x[S_PI_MARGIN + a]);
        return 1;
    }
    return 0;
}

static const double *current_gain(rcs_instance *c, int a) {
    int n = (int)c->x[S_PI_N + a];
    return n > 0 ? c->x + S_PI_KN + (a * MAX_IT + n - 1) * NX : c->reals + RCS_R_K0 + NX * a;
}

static double frob(const double *a, int n) {
    double s = 0.0;
    for (int i = 0; i < n; i++) s += a[i] * a[i];
    return sqrt(s);
}

/* One data-driven iteration on axis a (controllers.policy_iteration.PolicyIteration.step). */
static int pi_step(rcs_instance *c, int a) {
    double *x = c->x, *w = c->w;
    int l = (int)x[S_N_ROWS], n = (int)x[S_PI_N + a];
    const double *dxx = x + S_DXX + a * MAX_INT * NXX, *Ixx = x + S_IXX + a * MAX_INT * NXX;
    const double *Ixu = x + S_IXU + a * MAX_INT * NX;
    const double *K = current_gain(c, a);
    double R = c->reals[RCS_R_R + a];
    const double *q = c->reals + RCS_R_Q + NX * a;
    double Qk[NXX]; /* Q + K^T R K, column-major (= row-major: symmetric) */
    for (int i = 0; i < NX; i++) {
        for (int j = 0; j < NX; j++) {
            Qk[i + NX * j] = (i == j ? q[i] : 0.0) + (K[i] * R) * K[j];
        }
    }
    double *Th = w + W_THETA, *Ts = w + W_TS, *Xi = w + W_XI, *b = w + W_B;
    for (int r = 0; r < l; r++) {
        const double *d = dxx + r * NXX, *ixx = Ixx + r * NXX, *ixu = Ixu + r * NX;
        for (int k = 0; k < NPS; k++) {
            int i = PAIRS[k][0], j = PAIRS[k][1];
            Th[r + k * l] = i == j ? d[i * NX + i] : d[i + j * NX] + d[j + i * NX];
        }
        for (int k = 0; k < NX; k++) { /* -2 I_xx (I kron K^T R) - 2 I_xu (I kron R) */
            double s = 0.0;
            for (int j = 0; j < NX; j++) s += ixx[NX * k + j] * (K[j] * R);
            Th[r + (NPS + k) * l] = -2 * s - 2 * (ixu[k] * R);
        }
        double s = 0.0;
        for (int k = 0; k < NXX; k++) s += ixx[k] * Qk[k];
        Xi[r] = -s;
    }
    double sc[NU], y[NU], sol[NU];
    rcs_column_norms(Th, l, NU, sc);
    for (int k = 0; k < NU; k++) {
        for (int r = 0; r < l; r++) Ts[r + k * l] = Th[r + k * l] / sc[k];
    }
    memcpy(b, Xi, l * sizeof(double));
    int rank = rcs_lstsq(Ts, l, NU, b, y, 0.0);
    if (rank < NU) {
        rcs_log_error(c, "policy iteration %d on IOIC axis %d: the scaled least-squares matrix "
                      "has rank %d < %d; the learning data do not determine P and K", n, a, rank,
                      NU);
        return 1;
    }
    for (int k = 0; k < NU; k++) {
        sol[k] = y[k] / sc[k];
        if (!isfinite(sol[k])) {
            rcs_log_error(c, "policy iteration %d on IOIC axis %d produced NaN/inf", n, a);
            return 1;
        }
    }
    double Pm[NXX];
    for (int k = 0; k < NPS; k++) {
        int i = PAIRS[k][0], j = PAIRS[k][1];
        Pm[i + NX * j] = Pm[j + NX * i] = sol[k];
    }
    double rr = 0.0, xn = frob(Xi, l);
    for (int r = 0; r < l; r++) {
        double s = 0.0;
        for (int k = 0; k < NU; k++) s += Th[r + k * l] * sol[k];
        rr += (s - Xi[r]) * (s - Xi[r]);
    }
    double residual = xn > 0 ? sqrt(rr) / xn : 0.0;
    double dP = INFINITY;
    if (n > 0) {
        const double *Pp = x + S_PI_P + (a * MAX_IT + n - 1) * NXX;
        double diff[NXX];
        for (int k = 0; k < NXX; k++) diff[k] = Pm[k] - Pp[k];
        dP = frob(diff, NXX) / frob(Pm, NXX);
    }
    memcpy(x + S_PI_P + (a * MAX_IT + n) * NXX, Pm, sizeof Pm);
    memcpy(x + S_PI_KN + (a * MAX_IT + n) * NX, sol + NPS, NX * sizeof(double));
    x[S_PI_DP + a * MAX_IT + n] = dP;
    x[S_PI_RES + a * MAX_IT + n] = residual;
    x[S_PI_N + a] = n + 1;
    if (dP <= P(tol)) {
        x[S_PI_STOP + a] = 1;
    }
    return 0;
}

static int pi_done(rcs_instance *c, int a) {
    return c->x[S_PI_STOP + a] != 0 || (int)c->x[S_PI_N + a] >= PI_(max_iter);
}

/* The learned gain of axis a, or K0 when learning failed (reason logged at warning level). */
static void accepted_gain(rcs_instance *c, int a, double t, double *out) {
    double *x = c->x;
    int n = (int)x[S_PI_N + a];
    const double *K = current_gain(c, a), *K0 = c->reals + RCS_R_K0 + NX * a;
    double res = x[S_PI_RES + a * MAX_IT + n - 1], dP = x[S_PI_DP + a * MAX_IT + n - 1];
    int stopped = x[S_PI_STOP + a] != 0;
    if (x[S_PI_COND + a] > P(cond_warn)) {
        rcs_log_warning(c, "IOIC axis %d at t = %.17g s: badly conditioned learning data (IOIC "
                        "axis %d, learning window ending t = %.17g s): condition number %.2e > "
                        "%.0e; the relative gain error can reach this times the relative error "
                        "of the data: lengthen the window, excite more", a, t, a,
                        x[S_T_LEARNED], x[S_PI_COND + a], P(cond_warn));
    }
    char reason[256];
    if (stopped && res <= P(residual_tol)) {
        if (stabilises(c, a, K, 0.0)) {
            memcpy(out, K, NX * sizeof(double));
            return;
        }
        snprintf(reason, sizeof reason, "the learned gain [%.17g, %.17g, %.17g] does not "
                 "stabilise the nominal model", K[0], K[1], K[2]);
    } else if (!stopped) {
        snprintf(reason, sizeof reason, "no convergence to |dP|/|P| <= %g in %d iterations "
                 "(last %.3g)", P(tol), PI_(max_iter), dP);
    } else {
        snprintf(reason, sizeof reason, "the learned P does not satisfy the data's Bellman "
                 "equations: residual %.3g > %g", res, P(residual_tol));
    }
    x[S_FAILED + a] = 1;
    rcs_log_warning(c, "IOIC axis %d at t = %.17g s: learning FAILED, %s (%s in %d iterations: "
                    "|dP|/|P| = %.2e, Bellman residual %.2e, data condition number %.2e, rank "
                    "%d/%d (margin %.2e)); keeping K0 = [%.17g, %.17g, %.17g] (lengthen the "
                    "learning window, excite more or improve inner-loop tracking)", a, t, reason,
                    "NOT converged", n, dP, res, x[S_PI_COND + a], (int)x[S_PI_RANK + a], NU,
                    x[S_PI_MARGIN + a], K0[0], K0[1], K0[2]);
    memcpy(out, K0, NX * sizeof(double));
}

static int iterate(rcs_instance *c, double t) {
    double *x = c->x;
    for (int round = 0; round < PI_(iterations_per_step); round++) {
        int pending = 0;
        for (int a = 0; a < NA; a++) {
            if (!pi_done(c, a)) {
                pending = 1;
                if (pi_step(c, a) != 0) return 1;
            }
        }
        if (!pending) break;
    }
    for (int a = 0; a < NA; a++) {
        if (!pi_done(c, a)) return 0;
    }
    for (int a = 0; a < NA; a++) {
        accepted_gain(c, a, t, x + S_KNEW + NX * a);
    }
    x[S_T0] = t;
    x[S_PHASE] = BLENDING;
    return 0;
}

/* ------------------------------------------------------------------------------ stepping */

static double half_step(const double *x, double t) {
    return isnan(x[S_T_PREV]) ? 0.0 : 0.5 * (t - x[S_T_PREV]);
}

static void feedback(rcs_instance *c, double t, const double *X, double *u) {
    double *x = c->x;
    if ((int)x[S_PHASE] == ITERATE) {
        memcpy(x + S_GAIN, x + S_KOLD, NA * NX * sizeof(double));
        memset(x + S_GAINRATE, 0, NA * NX * sizeof(double));
    } else {
        const double *arg[ioic_blend_SZ_ARG];
        double *res[ioic_blend_SZ_RES];
        double Ts = P(T_s);
        arg[0] = x + S_KOLD;
        arg[1] = x + S_KNEW;
        arg[2] = &t;
        arg[3] = x + S_T0;
        arg[4] = &Ts;
        res[0] = x + S_GAIN;
        res[1] = x + S_GAINRATE;
        ioic_blend(arg, res, NULL, c->w + W_CASADI, 0);
        if ((int)x[S_PHASE] == BLENDING && t >= x[S_T0] + Ts - half_step(x, t)) {
            x[S_PHASE] = CONVERGED;
        }
    }
    for (int a = 0; a < NA; a++) {
        u[a] = feedback_1(x + S_GAIN + NX * a, X + NX * a);
    }
}

static int learning_step(rcs_instance *c, double t, const double *X, int first, double *u) {
    double *x = c->x;
    memcpy(x + S_GAIN, c->reals + RCS_R_K0, NA * NX * sizeof(double));
    memset(x + S_GAINRATE, 0, NA * NX * sizeof(double));
    for (int a = 0; a < NA; a++) {
        u[a] = feedback_1(c->reals + RCS_R_K0 + NX * a, X + NX * a) + exploration(c, a, t);
    }
    if (first) {
        collector_start(c, X);
        x[S_T_INT_START] = t;
        return 0;
    }
    double h = t - x[S_T_PREV];
    collector_add_step(c, x + S_XPREV, X, h);
    if (t - x[S_T_INT_START] >= P(interval) - 0.5 * h) {
        collector_close(c, X);
        x[S_T_INT_START] = t;
        if ((int)x[S_N_ROWS] >= PI_(n_intervals)) {
            for (int a = 0; a < NA; a++) {
                x[S_PI_N + a] = 0;
                x[S_PI_STOP + a] = 0;
                if (check_rank(c, a, t) != 0) return 1;
            }
            x[S_N_PI] = NA;
            x[S_T_LEARNED] = t;
            x[S_PHASE] = ITERATE;
        }
    }
    return 0;
}

/* controllers.ioic.IoicController._sample_time */
static double sample_time(double *x, double t) {
    if (isnan(x[S_T_FIRST])) return t;
    if (isnan(x[S_H_FIXED]) && x[S_K] == 0) {
        x[S_H_FIXED] = t - x[S_T_FIRST];
        return t;
    }
    if (!isnan(x[S_H_FIXED])) {
        double tk = x[S_T_FIRST] + (x[S_K] + 1) * x[S_H_FIXED];
        if (fabs(t - tk) <= 1e-6 * x[S_H_FIXED]) return tk;
        x[S_H_FIXED] = NAN;
    }
    return t;
}

/* controllers.ioic.IoicController.step: u (3) for the sample X (3 x 3) at host time t_host. */
static int ioic_step(rcs_instance *c, double t_host, const double *X, double *u) {
    double *x = c->x;
    int first = isnan(x[S_T_PREV]);
    if (!first) {
        if (t_host == x[S_T_PREV_HOST]) {
            if (memcmp(X, x + S_XPREV, NA * NX * sizeof(double)) != 0) {
                rcs_log_error(c, "IOIC: time must increase between samples; got a new sample "
                              "at the same t = %.17g s", t_host);
                return 1;
            }
            memcpy(u, x + S_UPREV, NA * sizeof(double));
            return 0;
        }
        if (t_host < x[S_T_PREV_HOST]) {
            rcs_log_error(c, "IOIC: time must increase between samples; got t = %.17g s after "
                          "t = %.17g s", t_host, x[S_T_PREV_HOST]);
            return 1;
        }
    }
    double t = sample_time(x, t_host);
    if (first) {
        x[S_T_FIRST] = t;
    } else {
        x[S_K] += 1;
    }
    int have_u = 0;
    if ((int)x[S_PHASE] == LEARNING) {
        if (learning_step(c, t, X, first, u) != 0) return 1;
        have_u = 1;
    }
    if ((int)x[S_PHASE] == ITERATE && iterate(c, t) != 0) return 1;
    if (!have_u || (int)x[S_PHASE] != LEARNING) feedback(c, t, X, u);
    x[S_T_PREV] = t;
    x[S_T_PREV_HOST] = t_host;
    memcpy(x + S_XPREV, X, NA * NX * sizeof(double));
    memcpy(x + S_UPREV, u, NA * sizeof(double));
    return 0;
}

/* M_d, B_d, K_d, phase and fallback from the state; 0 = ok. */
static int write_impedance(rcs_instance *c) {
    double mbk[NA][3];
    const double *gain = c->x + S_GAIN;
    for (int a = 0; a < NA; a++) {
        const double *K = gain + NX * a;
        if (!(isfinite(K[0]) && isfinite(K[1]) && isfinite(K[2]) && K[2] > 0)) {
            rcs_log_error(c, "K[2] = 1/M_d must be positive (a positive apparent mass), got K = "
                          "[%.17g, %.17g, %.17g] on axis %d", K[0], K[1], K[2], a);
            return 1;
        }
        impedance(c, K, mbk[a]);
    }
    for (int a = 0; a < NA; a++) {
        c->reals[RCS_R_M_d + a] = mbk[a][0];
        c->reals[RCS_R_B_d + a] = mbk[a][1];
        c->reals[RCS_R_K_d + a] = mbk[a][2];
        c->reals[RCS_R_fallback + a] = c->x[S_FAILED + a];
    }
    c->reals[RCS_R_phase] = c->x[S_PHASE];
    return 0;
}

static int ioic_initialize(rcs_instance *c) {
    if (check_parameters(c) != 0) {
        return 1;
    }
    double *x = c->x;
    memset(x, 0, N_STATE * sizeof(double));
    x[S_T_PREV] = x[S_T_PREV_HOST] = x[S_T_FIRST] = x[S_H_FIXED] = NAN;
    x[S_T_LEARNED] = x[S_T_INT_START] = x[S_T0] = NAN;
    for (int s = S_KOLD; s < S_KOLD + 3 * NA * NX; s += NA * NX) { /* K_old, K_new, gain */
        memcpy(x + s, c->reals + RCS_R_K0, NA * NX * sizeof(double));
    }
    init_exploration(c);
    for (int i = 0; i < NA; i++) {
        c->reals[RCS_R_x_r + i] = c->reals[RCS_R_x0 + i];
        c->reals[RCS_R_v_r + i] = 0.0;
        c->reals[RCS_R_a_r + i] = 0.0;
    }
    return write_impedance(c);
}

/* da_r/dt [m/s^3] on axis a from the input derivatives (0 when none is set): a_d' - u_e' with
 * u_e' the feedback of the gain in use on X' = [x_d' - x', v_d' - v', f']. */
static double input_jerk(const rcs_instance *c, int a) {
    const double *d = c->din;
    double dX[NX] = {d[RCS_R_x_d + a] - d[RCS_R_x + a], d[RCS_R_v_d + a] - d[RCS_R_v + a],
                     d[RCS_R_f + a]};
    if (dX[0] == 0.0 && dX[1] == 0.0 && dX[2] == 0.0) {
        return d[RCS_R_a_d + a];
    }
    return d[RCS_R_a_d + a] - feedback_1(c->x + S_GAIN + NX * a, dX);
}

static int ioic_do_step(rcs_instance *c, double t, double h) {
    static const struct { const char *name; int slot; } inputs[] = {
        {"x", RCS_R_x}, {"v", RCS_R_v}, {"f", RCS_R_f},
        {"x_d", RCS_R_x_d}, {"v_d", RCS_R_v_d}, {"a_d", RCS_R_a_d},
    };
    char when[64];
    snprintf(when, sizeof when, "at t = %.9g s", t);
    int bad = 0;
    for (int i = 0; i < 6; i++) {
        bad += rcs_check_finite(c, inputs[i].name, inputs[i].slot, 3, when);
    }
    if (bad) return 1;
    double *r = c->reals;
    double X[NA * NX], u[NA];
    for (int a = 0; a < NA; a++) {
        X[NX * a + 0] = r[RCS_R_x_d + a] - r[RCS_R_x + a];
        X[NX * a + 1] = r[RCS_R_v_d + a] - r[RCS_R_v + a];
        X[NX * a + 2] = r[RCS_R_f + a];
    }
    memcpy(c->w + W_BACKUP, c->x, N_SMALL * sizeof(double));
    if (ioic_step(c, t, X, u) != 0 || write_impedance(c) != 0) {
        memcpy(c->x, c->w + W_BACKUP, N_SMALL * sizeof(double));
        return 1;
    }
    for (int a = 0; a < NA; a++) {
        double a_r = r[RCS_R_a_d + a] - u[a];
        double jerk = input_jerk(c, a);
        if (jerk == 0.0) {
            r[RCS_R_x_r + a] = r[RCS_R_x_r + a] + r[RCS_R_v_r + a] * h + a_r * (h * h / 2);
            r[RCS_R_v_r + a] = r[RCS_R_v_r + a] + a_r * h;
            r[RCS_R_a_r + a] = a_r;
        } else {
            r[RCS_R_x_r + a] = r[RCS_R_x_r + a] + r[RCS_R_v_r + a] * h + a_r * (h * h / 2) +
                               jerk * (h * h * h / 6);
            r[RCS_R_v_r + a] = r[RCS_R_v_r + a] + a_r * h + jerk * (h * h / 2);
            r[RCS_R_a_r + a] = a_r + jerk * h;
        }
    }
    return 0;
}

/* dx_r/dt = v_r, dv_r/dt = a_r, da_r/dt = the jerk of the current input derivatives. */
static int ioic_output_derivative(const rcs_instance *c, int slot, double *value) {
    const double *r = c->reals;
    if (slot >= RCS_R_x_r && slot < RCS_R_x_r + NA) {
        *value = r[RCS_R_v_r + (slot - RCS_R_x_r)];
    } else if (slot >= RCS_R_v_r && slot < RCS_R_v_r + NA) {
        *value = r[RCS_R_a_r + (slot - RCS_R_v_r)];
    } else if (slot >= RCS_R_a_r && slot < RCS_R_a_r + NA) {
        *value = input_jerk(c, slot - RCS_R_a_r);
    } else if ((slot >= RCS_R_M_d && slot < RCS_R_M_d + NA) ||
               (slot >= RCS_R_B_d && slot < RCS_R_B_d + NA) ||
               (slot >= RCS_R_K_d && slot < RCS_R_K_d + NA)) {
        *value = 0.0;
    } else {
        return 1;
    }
    return 0;
}

const rcs_model rcs_this_model = {
    RCS_MODEL_NAME, RCS_MODEL_IDENTIFIER, RCS_GUID, RCS_N_VARS, rcs_vars,
    RCS_N_REAL, RCS_N_INTEGER, RCS_N_STRING, rcs_real_start, rcs_integer_start, rcs_string_start,
    N_STATE, N_WORK, ioic_initialize, ioic_do_step, ioic_output_derivative, 1,
};
