/* The disturbance observer's bookkeeping around the generated Kalman step and bound
 * (codegen/observer.py; docs/observer.md): when the filter restarts, what a bad measurement or a
 * reset does, where the estimate goes. Memory: the solver's own struct and CasADi work vectors. */
#include <string.h>

#include "internal.h"

void qn_observer_reset(qn_observer *o)
{
    memset(o, 0, sizeof *o);
}

/* The bound's limits: stage 0's input bounds and node 1's attitude bounds in force (observer.py
 * bounds_of), so the estimate follows qn_set_input_bounds. */
static void limits(const qn_solver *s, double lo[QN_OBSERVER_BOUNDS], double hi[QN_OBSERVER_BOUNDS])
{
    int i, u0 = qn_layout_u(&s->sz, 0), x1 = qn_layout_x(&s->sz, 1);
    for (i = 0; i < QN_NU; ++i) {
        lo[i] = s->lbw[u0 + i];
        hi[i] = s->ubw[u0 + i];
    }
    for (i = 0; i < 2; ++i) {
        lo[QN_NU + i] = s->lbw[x1 + 6 + i];
        hi[QN_NU + i] = s->ubw[x1 + 6 + i];
    }
}

static const double *theta(const qn_solver *s) { return s->p + qn_layout_theta(&s->sz); }

int qn_observer_bound(qn_solver *s, const double e[QN_OBSERVER_ESTIMATE], double out[QN_OBSERVER_ESTIMATE])
{
    double lo[QN_OBSERVER_BOUNDS], hi[QN_OBSERVER_BOUNDS];
    limits(s, lo, hi);
    s->cas_arg[0] = e;
    s->cas_arg[1] = lo;
    s->cas_arg[2] = hi;
    s->cas_arg[3] = theta(s);
    s->cas_res[0] = out;
    return s->problem->disturbance_bound.eval(s->cas_arg, s->cas_res, s->cas_iw, s->cas_w, 0) == 0
        && qn_layout_all_finite(out, QN_OBSERVER_ESTIMATE);
}

int qn_observer_set(qn_solver *s, const double d[3])
{
    double e[QN_OBSERVER_ESTIMATE], out[QN_OBSERVER_ESTIMATE];
    if (!qn_layout_all_finite(d, 3))
        return 0;
    memcpy(e, d, 3 * sizeof *e);
    memcpy(e + 3, s->observer.s + QN_OBSERVER_B, 2 * sizeof *e); /* b^ stays */
    if (!qn_observer_bound(s, e, out))
        return 0;
    memcpy(s->observer.s + QN_OBSERVER_D, out, sizeof out);
    return 1;
}

void qn_observer_estimate(const qn_solver *s, double d[3], double b[2])
{
    int i;
    for (i = 0; i < 3; ++i)
        d[i] = s ? s->observer.s[QN_OBSERVER_D + i] : 0.0;
    for (i = 0; i < 2; ++i)
        b[i] = s ? s->observer.s[QN_OBSERVER_B + i] : 0.0;
}

void qn_observer_rebound(qn_solver *s)
{
    double *e = s->observer.s + QN_OBSERVER_D, out[QN_OBSERVER_ESTIMATE];
    if (qn_observer_bound(s, e, out))
        memcpy(e, out, sizeof out);
}

/* One generated filter step into `next`; 0 when it failed (then the state is kept). */
static int filter(qn_solver *s, const double *x0, double next[QN_OBSERVER_STATE])
{
    qn_observer *o = &s->observer;
    double anchor = o->pending ? 0.0 : 1.0;
    s->cas_arg[0] = o->s;
    s->cas_arg[1] = x0;
    s->cas_arg[2] = o->x_prev;
    s->cas_arg[3] = o->u_prev;
    s->cas_arg[4] = theta(s);
    s->cas_arg[5] = s->problem->observer_noise;
    s->cas_arg[6] = &anchor;
    s->cas_res[0] = next;
    return s->problem->observer_step.eval(s->cas_arg, s->cas_res, s->cas_iw, s->cas_w, 0) == 0
        && qn_layout_all_finite(next, QN_OBSERVER_STATE);
}

void qn_observer_measure(qn_solver *s, const double x0[QN_NX])
{
    qn_observer *o = &s->observer;
    double next[QN_OBSERVER_STATE], e[QN_OBSERVER_ESTIMATE];
    if (s->options.disturbance_observer && filter(s, x0, next) && qn_observer_bound(s, next + QN_OBSERVER_D, e)) {
        memcpy(o->s, next, sizeof next);
        memcpy(o->s + QN_OBSERVER_D, e, sizeof e); /* the filter continues from the bounded d^, b^ */
    }
    o->pending = 0;
    /* theta's d and b follow each other as the estimate does in s (quadnmpc_problem.h) */
    memcpy(s->p + qn_layout_theta(&s->sz) + QN_THETA_D, o->s + QN_OBSERVER_D, QN_OBSERVER_ESTIMATE * sizeof(double));
}

void qn_observer_applied(qn_solver *s, const double x0[QN_NX], const double u0[QN_NU])
{
    qn_observer *o = &s->observer;
    if (!s->options.disturbance_observer)
        return; /* switched on later, the filter restarts from a measurement */
    memcpy(o->x_prev, x0, sizeof o->x_prev);
    memcpy(o->u_prev, u0, sizeof o->u_prev);
    o->pending = 1;
}

void qn_observer_skipped(qn_solver *s)
{
    s->observer.pending = 0;
}
