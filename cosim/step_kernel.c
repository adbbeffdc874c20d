/*
 * The master's step kernel in C (cosim/kernel.py loads it; cosim/master.py calls it): run n
 * fixed communication steps of a prebuilt call list without returning to Python in between.
 *
 * The calls are exactly those cosim.master's Python kernel makes (_run_stages), in the same
 * order with the same arguments: fmi2GetReal/SetReal/GetInteger/GetBoolean(c, vr, n, buf),
 * their FMI 3.0 counterparts (c, vr, n, buf, n), fmi2DoStep(c, t, h, noSetPrior) and
 * fmi3DoStep(c, t, h, noSetPrior, &event, &terminate, &early, &lastTime) (out-arguments never
 * read but terminateSimulation, as in the Python kernel), with t = t0 + k h computed as Python
 * does, so a run gives the same numbers through either kernel. Status codes (the same values in
 * FMI 2.0 and 3.0: OK 0, Warning 1, Discard 2, ...) are OR-ed per stage, an FMI 3.0 step that
 * succeeded with terminateSimulation adds TERMINATE_BIT, and a stage worse than Warning stops
 * the run: the return value is its index and *k_fail the step.
 */
#include <stdbool.h>
#include <stddef.h>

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

/* Steps k0 .. k0 + n - 1; stage_end[s] is one past stage s's last call. Returns -1 when all
   steps succeeded, else the failing stage (and its step in *k_fail), or n_stages + that stage
   when it failed only by an FMI 3.0 step's terminateSimulation. */
int robust_run_steps(const KernelCall *calls, const int *stage_end, int n_stages, double t0, double h,
                     long long k0, long long n, long long *k_fail) {
    long long k;
    int s, i;
    for (k = k0; k < k0 + n; k++) {
        double t = t0 + (double)k * h;
        i = 0;
        for (s = 0; s < n_stages; s++) {
            int st = 0;
            for (; i < stage_end[s]; i++) {
                const KernelCall *x = &calls[i];
                switch (x->kind) {
                case KIND_VALUES2: st |= ((values2_fn)x->f)(x->c, x->vr, x->n, x->buf); break;
                case KIND_VALUES3: st |= ((values3_fn)x->f)(x->c, x->vr, x->n, x->buf, x->n); break;
                case KIND_STEP2: st |= ((step2_fn)x->f)(x->c, t, h, x->no_set_prior); break;
                default: {
                    bool event, terminate = false, early;
                    double last;
                    int r = ((step3_fn)x->f)(x->c, t, h, x->no_set_prior != 0, &event, &terminate, &early, &last);
                    st |= r <= 1 && terminate ? r | TERMINATE_BIT : r;
                }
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
