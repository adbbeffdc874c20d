/*
 * The master's step kernel in C (cosim/kernel.py loads it; cosim/master.py calls it), the one
 * executor of the master's FMI calls: n fixed communication steps of a prebuilt call list without
 * returning to Python in between, and the one-off lists too (the initial exchange, the recording
 * getters, a step's remaining calls after an FMU ended the run, publishing after a tunable
 * parameter) as one "step" of a short list.
 *
 * The calls: fmi2GetReal/SetReal/GetInteger/GetBoolean(c, vr, n, buf), their FMI 3.0
 * counterparts (c, vr, n, buf, n), fmi2DoStep(c, t, h, noSetPrior) and fmi3DoStep(c, t, h,
 * noSetPrior, &event, &terminate, &early, &lastTime) (out-arguments never read but
 * terminateSimulation), with t = t0 + k h (never an accumulated sum). Status codes (the same
 * values in FMI 2.0 and 3.0: OK 0, Warning 1, Discard 2, ...) are OR-ed per stage, an FMI 3.0
 * step that succeeded with terminateSimulation adds TERMINATE_BIT, and a stage worse than Warning
 * stops the run: the return value is its index and *k_fail the step.
 *
 * The profiler (cosim.master.Master.profile_steps) passes ns: then every call is timed with
 * CLOCK_MONOTONIC and its nanoseconds added to ns[call index], so the per-call timings cost no
 * Python in between (robust_timer_overhead_ns measures what one timed interval adds).
 */
#define _POSIX_C_SOURCE 199309L
#include <stdbool.h>
#include <stddef.h>
#include <time.h>

typedef int (*values2_fn)(void *c, const unsigned int *vr, size_t n, void *buf);
typedef int (*values3_fn)(void *c, const unsigned int *vr, size_t n, void *buf, size_t n_values);
typedef int (*step2_fn)(void *c, double t, double h, int no_set_prior);
typedef int (*step3_fn)(void *c, double t, double h, bool no_set_prior, bool *event, bool *terminate,
                        bool *early_return, double *last_time);

/* fmi3DoStep returned OK or Warning with terminateSimulation = true (cosim/master.py: _TERMINATE) */
#define TERMINATE_BIT 8

enum { KIND_VALUES2 = 0, KIND_VALUES3 = 1, KIND_STEP2 = 2, KIND_STEP3 = 3 };

typedef struct {
    void *f;                 /* the FMI function */
    void *c;                 /* the instance */
    const unsigned int *vr;  /* value references (get/set) */
    size_t n;                /* their count */
    void *buf;               /* values (get/set) */
    int kind;                /* KIND_* */
    int no_set_prior;        /* doStep's noSetFMUStatePriorToCurrentPoint */
} KernelCall;

static long long now_ns(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (long long)ts.tv_sec * 1000000000LL + ts.tv_nsec;
}

static int one_call(const KernelCall *x, double t, double h) {
    switch (x->kind) {
    case KIND_VALUES2: return ((values2_fn)x->f)(x->c, x->vr, x->n, x->buf);
    case KIND_VALUES3: return ((values3_fn)x->f)(x->c, x->vr, x->n, x->buf, x->n);
    case KIND_STEP2: return ((step2_fn)x->f)(x->c, t, h, x->no_set_prior);
    default: {
        bool event, terminate = false, early;
        double last;
        int r = ((step3_fn)x->f)(x->c, t, h, x->no_set_prior != 0, &event, &terminate, &early, &last);
        return r <= 1 && terminate ? r | TERMINATE_BIT : r;
    }
    }
}

/* Steps k0 .. k0 + n - 1; stage_end[s] is one past stage s's last call; ns: NULL, or one counter
   per call (nanoseconds inside it, added to). Returns -1 when all steps succeeded, else the
   failing stage (and its step in *k_fail), or n_stages + that stage when it failed only by an
   FMI 3.0 step's terminateSimulation. */
int robust_run_steps(const KernelCall *calls, const int *stage_end, int n_stages, double t0, double h,
                     long long k0, long long n, long long *k_fail, long long *ns) {
    long long k;
    int s, i;
    for (k = k0; k < k0 + n; k++) {
        double t = t0 + (double)k * h;
        i = 0;
        for (s = 0; s < n_stages; s++) {
            int st = 0;
            for (; i < stage_end[s]; i++) {
                if (ns == NULL) {
                    st |= one_call(&calls[i], t, h);
                } else {
                    long long a = now_ns();
                    st |= one_call(&calls[i], t, h);
                    ns[i] += now_ns() - a;
                }
            }
            if (st > 1) {
                *k_fail = k;
                return (st & ~TERMINATE_BIT) <= 1 ? n_stages + s : s;
            }
        }
    }
    return -1;
}

/* Nanoseconds that reps empty timed intervals measure together (what the profiler's timing adds
   to each call's counter, on average: divide by reps). */
long long robust_timer_overhead_ns(long long reps) {
    long long r, total = 0;
    for (r = 0; r < reps; r++) {
        long long a = now_ns();
        total += now_ns() - a;
    }
    return total;
}
