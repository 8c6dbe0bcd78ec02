/* The master's macro steps in C: an interpreter of a flat schedule (see cosim/engine/kernel.py).
 *
 * A plan is a list of operations, executed in order once per macro step k = k0 .. k1-1 at
 * t = start + k*h (the same double arithmetic as the Python loop: compiled with
 * -ffp-contract=off, so no fused multiply-add changes a rounding). Each operation has a
 * condition on k:
 *
 *   ALWAYS        every macro step
 *   START         k % period == 0             (an instance with decimation `period` steps)
 *   END           (k+1) % period == 0         (the end of its step)
 *   END_OR_LAST   (k+1) % period == 0 or k+1 == N
 *   SAMPLE        (k+1) % every == 0 or k+1 == N   (an output point after the step)
 *
 * Operations (every buffer is given by its address: the kernel knows no layout):
 *   STEP   fmi2DoStep(c, t, hk, fmi2True). Decimation 1: hk = h, or h_last in the last macro
 *          step. Decimation d > 1: hk = d*h, and a step that would pass N ends at stop:
 *          (N-k)*h when h divides the span exactly (`exact`), else stop - t;
 *   SET    n values gathered into `dst` (element j from gathers[first + j]: a source address,
 *          its type and a conversion; conversion 6, a Real shifted back along its slope
 *          (cosim/engine/derivatives.py): value = *src - hk * *slope, hk as in SETDER), then
 *          fmi2Set<Type>(c, vr, n, dst);
 *   GET    fmi2Get<Type>(c, vr, n, dst);
 *   TABLE  copy `n` bytes from row k+1 of a table (row stride `stride` bytes) to `dst`;
 *   ROW    one result row: times[row] = t_{k+1} (stop for the last step), then every run
 *          (dst_base + row * stride <- src, bytes); RK_FULL when the result rows are used up;
 *   GETDER fmi2GetRealOutputDerivatives(c, vr, n, order, dst) with order = vr + n (n ints);
 *   SETDER input derivatives (cosim/engine/derivatives.py): the n slopes gathered into `dst`
 *          (slope j = *gathers[first + j].src), then fmi2SetRealInputDerivatives (`fn`) with
 *          order = vr + n. hk (of SET's shifted values) is h, or h_last in the last macro
 *          step.
 *
 * Types: 0 Real (double), 1 Integer, 2 Boolean (both int in FMI 2.0), 3 Int64 (int64_t),
 * 4 UInt64 (uint64_t). Conversions of a gathered value: 0 none (same type), 1 to Real (the
 * nearest double), 2 to Integer (a double to the nearest, halves away from zero; wrapped to 32
 * bits as a ctypes int is), 3 to Boolean (value != 0), 4 to Int64 and 5 to UInt64 (a double to
 * the nearest, halves away from zero, an integer exactly; wrapped to 64 bits).
 *
 * FMI 3.0 operations have FMI3 (8) added to their type: STEP calls fmi3DoStep(c, t, hk, true,
 * &event, &terminate, &early, &last) with the flags at `dst` (rk_flags) and reports a
 * termination request as status 2 (as fmi2Discard with fmi2Terminated), an early return as 3;
 * SET and GET call fmi3Set/Get<Type>(c, vr, nvr, values, n), nvr (the array variables' value
 * references) in `stride`.
 *
 * rk_run stops at the first status other than fmi2OK and reports where (macro step, operation,
 * status); the caller handles it (a warning is logged and the run resumes at the next operation
 * with a0 = op + 1). With `check_finite`, a GET of Real values that returns a NaN or an infinity
 * stops it too (RK_NONFINITE, `status` = the index of the first such value).
 *
 * Around the FMU: before every FMI call the site of the call (`sites[op]`) and k are stored in
 * `progress` when given (shared with a supervising process: cosim/engine/progress.py); after every call
 * the floating-point environment is put back as it was when rk_run was entered, so an FMU that
 * changes the rounding mode or leaves exception flags changes neither the master's arithmetic
 * nor the other FMUs' (on x86 the SSE control/status register is compared, one instruction; the
 * whole environment is restored when its control bits differ).
 * No global state; nothing is allocated.
 */
#include <fenv.h>
#include <math.h>
#include <stdarg.h>
#include <stdbool.h>
#include <stddef.h>
#include <stdio.h>
#include <stdint.h>
#include <string.h>
#if defined(__x86_64__) || defined(__i386__)
#include <xmmintrin.h>
#define RK_SSE 1
#endif

typedef int (*rk_do_step)(void *c, double t, double h, int no_set_prior);
typedef int (*rk_values)(void *c, const unsigned *vr, size_t n, void *v);
typedef int (*rk_do_step3)(void *c, double t, double h, bool no_set_prior, bool *event,
                           bool *terminate, bool *early, double *last);
typedef int (*rk_values3)(void *c, const unsigned *vr, size_t nvr, void *v, size_t n);

enum { FMI3 = 8 };

typedef struct {
    bool event, terminate, early;
    double last;
} rk_flags;
typedef int (*rk_derivatives)(void *c, const unsigned *vr, size_t n, const int *order, void *v);

enum { OP_STEP = 0, OP_SET = 1, OP_GET = 2, OP_TABLE = 3, OP_ROW = 4, OP_GETDER = 5, OP_SETDER = 6 };
enum { W_ALWAYS = 0, W_START = 1, W_END = 2, W_END_OR_LAST = 3, W_SAMPLE = 4 };
enum { RK_DONE = 0, RK_STATUS = 1, RK_FULL = 2, RK_NONFINITE = 3 };

typedef struct {
    int32_t op, when;
    int32_t period, type;
    int64_t n;          /* values (SET, GET), bytes (TABLE), runs (ROW) */
    int64_t first;      /* SET: first gather; ROW: first run */
    void *component;
    void *fn;           /* fmi2DoStep / fmi2Set<Type> / fmi2Get<Type> */
    const unsigned *vr;
    void *dst;
    const char *table;  /* TABLE: row 0 of the table */
    int64_t stride;     /* TABLE: bytes per row */
} rk_op;

typedef struct {
    const void *src;
    int32_t type, conv;
    const double *slope; /* conversion 6: the slope the value is shifted back along */
} rk_gather;

typedef struct {
    char *dst;          /* row 0 */
    int64_t stride;     /* bytes per row */
    const void *src;
    int64_t bytes;
} rk_run_t;

typedef struct {
    const rk_op *ops;
    int64_t n_ops;
    const rk_gather *gathers;
    const rk_run_t *runs;
    int64_t N, every, exact;
    double start, stop, h, h_last;
    double *times;
    int64_t capacity;
    volatile int64_t *progress; /* NULL, or {site, k}: stored before every FMI call */
    const int64_t *sites;       /* per operation: the site code of its FMI call */
    int64_t check_finite;       /* 1: a Real GET with a NaN or infinity stops the run */
} rk_plan;

typedef struct {
    int64_t row;     /* next free result row (in/out) */
    int64_t k;       /* out: the macro step where it stopped */
    int64_t op;      /* out: the operation that returned `status` */
    int64_t status;  /* out: FMI status */
} rk_state;

static int due(const rk_op *o, int64_t k, int64_t N, int64_t every) {
    switch (o->when) {
    case W_START: return k % o->period == 0;
    case W_END: return (k + 1) % o->period == 0;
    case W_END_OR_LAST: return (k + 1) % o->period == 0 || k + 1 == N;
    case W_SAMPLE: return (k + 1) % every == 0 || k + 1 == N;
    default: return 1;
    }
}

static double as_double(const rk_gather *g) {
    switch (g->type) {
    case 0: return *(const double *)g->src;
    case 3: return (double)*(const int64_t *)g->src;
    case 4: return (double)*(const uint64_t *)g->src;
    default: return (double)*(const int *)g->src;
    }
}

/* the source as a 64-bit pattern: an integer exactly (wrapped), a double rounded to the
 * nearest integer, halves away from zero, wrapped modulo 2^64 (fmod is exact); NaN and
 * infinities give 0 */
static uint64_t as_bits64(const rk_gather *g) {
    switch (g->type) {
    case 0: {
        const double x = *(const double *)g->src;
        if (!isfinite(x)) return 0;
        double m = fmod(copysign(floor(fabs(x) + 0.5), x), 18446744073709551616.0);
        if (m < 0) m += 18446744073709551616.0;
        return m >= 9223372036854775808.0
                   ? (uint64_t)(m - 9223372036854775808.0) + 9223372036854775808ULL
                   : (uint64_t)m;
    }
    case 3: return (uint64_t)*(const int64_t *)g->src;
    case 4: return *(const uint64_t *)g->src;
    default: return (uint64_t)(int64_t)*(const int *)g->src;
    }
}

static int to_int(double x) {
    const double r = copysign(floor(fabs(x) + 0.5), x);
    if (!(fabs(r) < 9.2e18)) return 0; /* NaN, inf or beyond 64 bits: no integer value */
    return (int)(uint32_t)(uint64_t)(int64_t)r;
}

static void gather(const rk_op *o, const rk_gather *g, double hk) {
    const int type = o->type & 7;
    if (type == 0) {
        double *dst = (double *)o->dst;
        for (int64_t j = 0; j < o->n; j++)
            dst[j] = g[j].conv == 6 ? *(const double *)g[j].src - hk * *g[j].slope
                                    : as_double(&g[j]);
        return;
    }
    if (type >= 3) { /* Int64, UInt64: 8-byte patterns */
        uint64_t *dst = (uint64_t *)o->dst;
        for (int64_t j = 0; j < o->n; j++) {
            const rk_gather *e = &g[j];
            dst[j] = e->conv == 3 ? (uint64_t)(as_double(e) != 0.0) : as_bits64(e);
        }
        return;
    }
    int *dst = (int *)o->dst;
    for (int64_t j = 0; j < o->n; j++) {
        const rk_gather *e = &g[j];
        if (e->conv == 0 && e->type < 3) dst[j] = *(const int *)e->src;
        else if (e->conv == 3) dst[j] = as_double(e) != 0.0;
        else if (e->type >= 3) dst[j] = (int)(uint32_t)as_bits64(e);
        else dst[j] = to_int(as_double(e));
    }
}

/* The floating-point environment as the master had it, and putting it back after an FMU. */
typedef struct {
    fenv_t env;
    unsigned csr;
} rk_fenv;

static void fenv_save(rk_fenv *e) {
    fegetenv(&e->env);
#ifdef RK_SSE
    e->csr = _mm_getcsr();
#else
    e->csr = 0;
#endif
}

static void fenv_keep(const rk_fenv *e) {
#ifdef RK_SSE
    const unsigned now = _mm_getcsr();
    if (now == e->csr) return;
    if ((now ^ e->csr) & ~0x3Fu) fesetenv(&e->env); /* rounding, masks, FTZ/DAZ changed */
    else _mm_setcsr(e->csr);                        /* only exception flags */
#else
    fesetenv(&e->env);
#endif
}

/* The index of the first value of v[0..n-1] that is NaN or infinite, or -1. */
static int64_t first_nonfinite(const double *v, int64_t n) {
    for (int64_t j = 0; j < n; j++)
        if (!isfinite(v[j])) return j;
    return -1;
}

/* Run macro steps k0 .. k1-1, the first one from operation a0. */
int rk_run(const rk_plan *p, rk_state *s, int64_t k0, int64_t k1, int64_t a0) {
    const int64_t N = p->N;
    volatile int64_t *progress = p->progress;
    rk_fenv fe;
    fenv_save(&fe);
    for (int64_t k = k0; k < k1; k++) {
        const double t = p->start + (double)k * p->h;
        if (progress) progress[1] = k;
        for (int64_t a = (k == k0 ? a0 : 0); a < p->n_ops; a++) {
            const rk_op *o = &p->ops[a];
            if (!due(o, k, N, p->every)) continue;
            int st = 0;
            if (progress && (o->op <= OP_GET || o->op >= OP_GETDER)) progress[0] = p->sites[a];
            switch (o->op) {
            case OP_STEP: {
                const int64_t d = o->period;
                double hk;
                if (d == 1) hk = k + 1 < N ? p->h : p->h_last;
                else if (p->exact) hk = k + d <= N ? (double)d * p->h : (double)(N - k) * p->h;
                else hk = k + d < N ? (double)d * p->h : p->stop - t;
                if (o->type & FMI3) {
                    rk_flags *f = (rk_flags *)o->dst;
                    st = ((rk_do_step3)o->fn)(o->component, t, hk, true, &f->event,
                                              &f->terminate, &f->early, &f->last);
                    fenv_keep(&fe);
                    if (st <= 2 && f->terminate) st = 2;
                    else if (st <= 1 && f->early) st = 3;
                } else {
                    st = ((rk_do_step)o->fn)(o->component, t, hk, 1);
                    fenv_keep(&fe);
                }
                break;
            }
            case OP_SET:
                gather(o, p->gathers + o->first, k + 1 < N ? p->h : p->h_last);
                if (o->type & FMI3)
                    st = ((rk_values3)o->fn)(o->component, o->vr, (size_t)o->stride, o->dst,
                                             (size_t)o->n);
                else
                    st = ((rk_values)o->fn)(o->component, o->vr, (size_t)o->n, o->dst);
                fenv_keep(&fe);
                break;
            case OP_GET:
                if (o->type & FMI3)
                    st = ((rk_values3)o->fn)(o->component, o->vr, (size_t)o->stride, o->dst,
                                             (size_t)o->n);
                else
                    st = ((rk_values)o->fn)(o->component, o->vr, (size_t)o->n, o->dst);
                fenv_keep(&fe);
                if (st <= 1 && (o->type & 7) == 0 && p->check_finite) {
                    const int64_t j = first_nonfinite((const double *)o->dst, o->n);
                    if (j >= 0) {
                        s->k = k;
                        s->op = a;
                        s->status = j;
                        return RK_NONFINITE;
                    }
                }
                break;
            case OP_GETDER:
                st = ((rk_derivatives)o->fn)(o->component, o->vr, (size_t)o->n,
                                             (const int *)(o->vr + o->n), o->dst);
                fenv_keep(&fe);
                break;
            case OP_SETDER: {
                const rk_gather *g = p->gathers + o->first;
                double *slope = (double *)o->dst;
                for (int64_t j = 0; j < o->n; j++) slope[j] = *(const double *)g[j].src;
                st = ((rk_derivatives)o->fn)(o->component, o->vr, (size_t)o->n,
                                             (const int *)(o->vr + o->n), slope);
                fenv_keep(&fe);
                break;
            }
            case OP_TABLE:
                memcpy(o->dst, o->table + (k + 1) * o->stride, (size_t)o->n);
                break;
            default: {
                if (s->row >= p->capacity) {
                    s->k = k;
                    s->op = a;
                    s->status = 0;
                    return RK_FULL;
                }
                const int64_t row = s->row;
                p->times[row] = k + 1 < N ? p->start + (double)(k + 1) * p->h : p->stop;
                for (int64_t r = o->first; r < o->first + o->n; r++) {
                    const rk_run_t *run = &p->runs[r];
                    memcpy(run->dst + row * run->stride, run->src, (size_t)run->bytes);
                }
                s->row = row + 1;
            }
            }
            if (st != 0) {
                s->k = k;
                s->op = a;
                s->status = st;
                return RK_STATUS;
            }
        }
    }
    s->k = k1;
    s->op = 0;
    s->status = 0;
    return RK_DONE;
}

/* The FMI logger is variadic (a printf format and its arguments), which a ctypes callback
 * cannot receive: rk_logger formats the message and hands it to `sink` (the host's callback),
 * with `env` pointing to {sink, the host's own environment}. Messages are cut at 4 KiB. */
typedef void (*rk_log_sink)(void *env, const char *instance, int status, const char *category,
                            const char *message);
typedef struct {
    rk_log_sink sink;
    void *env;
} rk_log_env;

void rk_logger(void *env, const char *instance, int status, const char *category,
               const char *fmt, ...) {
    char msg[4096];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(msg, sizeof msg, fmt ? fmt : "", ap);
    va_end(ap);
    const rk_log_env *e = (const rk_log_env *)env;
    if (e && e->sink) e->sink(e->env, instance, status, category, msg);
}

/* The struct sizes, which the Python side checks before it trusts its mirror of them. */
int64_t rk_layout(int which) {
    switch (which) {
    case 0: return (int64_t)sizeof(rk_op);
    case 1: return (int64_t)sizeof(rk_gather);
    case 2: return (int64_t)sizeof(rk_run_t);
    case 3: return (int64_t)sizeof(rk_plan);
    case 4: return (int64_t)sizeof(rk_state);
    case 5: return (int64_t)sizeof(rk_fenv);
    default: return -1;
    }
}

/* For the Python loop: save the master's floating-point environment into `e` (a buffer of
 * rk_layout(5) bytes), and put it back after an FMU call. */
void rk_fenv_save(void *e) { fenv_save((rk_fenv *)e); }
void rk_fenv_keep(const void *e) { fenv_keep((const rk_fenv *)e); }
