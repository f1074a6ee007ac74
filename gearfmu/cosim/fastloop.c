/* The compiled co-simulation loop of gearfmu.cosim.fastloop: a run of macro steps of a
 * System whose FMUs' fmi2 functions are plain C, with the same calls, in the same order,
 * with the same values as the Python master (gearfmu/cosim/master.py _exchange_step,
 * gearfmu/cosim/component.py Component.read / write / do_step):
 *
 *   Gauss-Seidel, per component in the System's order: set the inputs whose values differ
 *   from those sent last (or all, if what was sent is not known), fmi2DoStep, get the
 *   outputs (all of them at a step a recorder samples, else the coupling outputs only);
 *   Jacobi: set all, step all, get all, in the components' order.
 *
 * After each step that a recorder samples the signal vectors are copied into row j of the
 * caller's record buffers. The loop stops at the first call whose status is worse than
 * fmi2Warning (the Python master treats fmi2Warning as success) and says which step,
 * component, call and batch: the Python master takes over from exactly that state.
 *
 * Built with -ffp-contract=off: the only arithmetic, h = t[j+1] - t[j], is one IEEE
 * subtraction, as in Python. */
#include <stddef.h>
#include <stdint.h>
#include <string.h>
#include <time.h>

typedef int (*gf_xfer)(void *c, const unsigned int *vr, size_t n, void *values);
typedef int (*gf_step)(void *c, double t, double h, int no_set_prior);

typedef struct {            /* one fmi2Get<T>: values land in a slice of a signal vector */
    gf_xfer fn;
    const unsigned int *vr;
    size_t n;
    void *values;
} gf_read;

typedef struct {            /* one fmi2Set<T> from picked slots of a signal vector */
    gf_xfer fn;
    const unsigned int *vr;
    size_t n;
    void *values;           /* the values sent last (the Python master's buffer) */
    const int64_t *src;     /* slot of each input in vec */
    const void *vec;
    int64_t is_real;        /* 1: fmi2Real (double), 0: fmi2Integer / fmi2Boolean (int) */
} gf_write;

typedef struct {
    void *instance;
    gf_step do_step;
    const gf_read *reads_full;
    int64_t n_reads_full;
    const gf_read *reads_min;
    int64_t n_reads_min;
    const gf_write *writes;
    int64_t n_writes;
    int64_t sent;               /* in/out: whether the values sent last are known */
    const int64_t *n_log;       /* the component's log message counter (Python logger) */
    int64_t mark;               /* out: n_log before the last doStep */
    int64_t do_step_calls;      /* out: added */
    double do_step_s;           /* out: added */
    double exchange_s;          /* out: added */
} gf_comp;

typedef struct {
    const void *vec;            /* a signal vector */
    void *rows;                 /* (m, bytes / elem) record buffer for it */
    int64_t bytes;
} gf_snap;

enum { GF_NONE = 0, GF_SET = 1, GF_DOSTEP = 2, GF_GET = 3 };

typedef struct {
    int64_t steps;              /* macro steps completed */
    int64_t comp;               /* failing component (index), or -1 */
    int64_t call;               /* GF_SET, GF_DOSTEP, GF_GET */
    int64_t status;
    int64_t batch;              /* which get / set batch */
} gf_result;

static double now(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

/* Stage the signals of the write batch w (elements of type T) into its value buffer; same
 * (in: the batch was sent before) stays true when they equal the values sent last, and the
 * buffer is then left as it is. One body for the Real and the Integer/Boolean batches. */
#define GF_STAGE(T, w, same)                                    \
    do {                                                        \
        const T *vec_ = (const T *)(w)->vec;                    \
        T *buf_ = (T *)(w)->values;                             \
        for (size_t i = 0; (same) && i < (w)->n; i++)           \
            (same) = vec_[(w)->src[i]] == buf_[i];              \
        if (!(same))                                            \
            for (size_t i = 0; i < (w)->n; i++)                 \
                buf_[i] = vec_[(w)->src[i]];                    \
    } while (0)

/* The time since clock added to *acc; returns now (the next lap's start). */
static double lap(double *acc, double clock)
{
    double t1 = now();
    *acc += t1 - clock;
    return t1;
}

static int write_inputs(gf_comp *c, int64_t *batch)
{
    int sent = c->sent != 0;
    for (int64_t b = 0; b < c->n_writes; b++) {
        const gf_write *w = &c->writes[b];
        int same = sent;
        if (w->is_real)
            GF_STAGE(double, w, same);
        else
            GF_STAGE(int32_t, w, same);
        if (same)
            continue;
        int st = w->fn(c->instance, w->vr, w->n, w->values);
        if (st > 1) {
            c->sent = 0;
            *batch = b;
            return st;
        }
    }
    c->sent = 1;
    return 0;
}

static int read_outputs(gf_comp *c, int full, int64_t *batch)
{
    const gf_read *r = full ? c->reads_full : c->reads_min;
    int64_t n = full ? c->n_reads_full : c->n_reads_min;
    for (int64_t b = 0; b < n; b++) {
        int st = r[b].fn(c->instance, r[b].vr, r[b].n, r[b].values);
        if (st > 1) {
            *batch = b;
            return st;
        }
    }
    return 0;
}

static int do_step(gf_comp *c, double a, double h, int nsp, double *clock)
{
    c->mark = *c->n_log;
    int st = c->do_step(c->instance, a, h, nsp);
    *clock = lap(&c->do_step_s, *clock);
    c->do_step_calls += 1;
    return st;
}

typedef struct {            /* the arguments of a run (one pointer: a cheap call) */
    gf_comp *comps;
    int64_t n_comps;
    const int64_t *order;
    int64_t jacobi;
    int64_t nsp;
    const double *t;
    int64_t m;
    const uint8_t *due;
    const gf_snap *snaps;
    int64_t n_snaps;
    gf_result *res;
} gf_args;

#define FAIL(ci, kind, st) do { res->comp = (ci); res->call = (kind); res->status = (st); \
                                res->batch = batch; return; } while (0)

/* m macro steps [t[j], t[j+1]], j = 0 .. m-1. order: the components' indices in stepping
 * order (Gauss-Seidel) or as listed (Jacobi). due[j]: whether a recorder samples t[j+1]. */
void gf_run(const gf_args *args)
{
    gf_comp *comps = args->comps;
    const int64_t n_comps = args->n_comps, jacobi = args->jacobi, nsp = args->nsp;
    const int64_t m = args->m, n_snaps = args->n_snaps, *order = args->order;
    const double *t = args->t;
    const uint8_t *due = args->due;
    const gf_snap *snaps = args->snaps;
    gf_result *res = args->res;
    int64_t batch = 0;
    res->steps = 0;
    res->comp = -1;
    res->call = GF_NONE;
    res->status = 0;
    res->batch = 0;
    for (int64_t j = 0; j < m; j++) {
        const double a = t[j];
        const double h = t[j + 1] - a;
        const int full = due[j] != 0;
        double clock = now();
        int st;
        if (!jacobi) {
            for (int64_t q = 0; q < n_comps; q++) {
                gf_comp *c = &comps[order[q]];
                st = write_inputs(c, &batch);
                clock = lap(&c->exchange_s, clock);
                if (st) FAIL(order[q], GF_SET, st);
                st = do_step(c, a, h, (int)nsp, &clock);
                if (st > 1) FAIL(order[q], GF_DOSTEP, st);
                st = read_outputs(c, full, &batch);
                clock = lap(&c->exchange_s, clock);
                if (st) FAIL(order[q], GF_GET, st);
            }
        } else {
            for (int64_t q = 0; q < n_comps; q++) {
                gf_comp *c = &comps[order[q]];
                st = write_inputs(c, &batch);
                clock = lap(&c->exchange_s, clock);
                if (st) FAIL(order[q], GF_SET, st);
            }
            for (int64_t q = 0; q < n_comps; q++) {
                gf_comp *c = &comps[order[q]];
                st = do_step(c, a, h, (int)nsp, &clock);
                if (st > 1) FAIL(order[q], GF_DOSTEP, st);
            }
            for (int64_t q = 0; q < n_comps; q++) {
                gf_comp *c = &comps[order[q]];
                st = read_outputs(c, full, &batch);
                clock = lap(&c->exchange_s, clock);
                if (st) FAIL(order[q], GF_GET, st);
            }
        }
        if (full)
            for (int64_t s = 0; s < n_snaps; s++)
                memcpy((char *)snaps[s].rows + j * snaps[s].bytes, snaps[s].vec,
                       (size_t)snaps[s].bytes);
        res->steps = j + 1;
    }
}
