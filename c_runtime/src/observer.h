/* Private to c_runtime/: the disturbance observer a solver owns (observer.c). The arithmetic is
 * generated (codegen/observer.py: observer_step, disturbance_bound); this is its bookkeeping, the
 * same as the casadi backend's codegen/observer.py Observer. */
#ifndef QN_OBSERVER_H
#define QN_OBSERVER_H

#include "quadnmpc_problem.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef struct qn_solver qn_solver;

typedef struct qn_observer {
    double s[QN_OBSERVER_STATE];  /* [p^, v^, d^, b^, attitude^, P...]; d^, b^ are the estimate in
                                     effect, bounded */
    int pending;                  /* 1: x_prev, u_prev are the previous call's state and input, so the
                                     next measurement is filtered; 0: it restarts p^, v^ */
    double x_prev[QN_NX], u_prev[QN_NU];
} qn_observer;

/* d^ = b^ = 0, the next measurement restarts the filter (qn_create, qn_reset_warm_start). */
void qn_observer_reset(qn_observer *o);
/* Before a solve from the finite measured state x0: filter (observer on), bound d^, b^ and write
 * them into theta of s->p. Leaves the observer waiting for qn_observer_applied. */
void qn_observer_measure(qn_solver *s, const double x0[QN_NX]);
/* After a solve from x0 returned u0 (solved or fallen back): the next filter step predicts with it. */
void qn_observer_applied(qn_solver *s, const double x0[QN_NX], const double u0[QN_NU]);
/* A call without a usable measurement: d^, b^ stay, the next measurement restarts the filter. */
void qn_observer_skipped(qn_solver *s);
/* The estimate e = [d, b] bounded by the input bounds in force (disturbance_bound); 0 when the
 * generated function failed or gave a non-finite number. */
int qn_observer_bound(qn_solver *s, const double e[QN_OBSERVER_ESTIMATE], double out[QN_OBSERVER_ESTIMATE]);
/* qn_set_disturbance: d (finite), bounded with b^ as it is, into the estimate; 0 (nothing changed)
 * for a non-finite d or a failed bound. */
int qn_observer_set(qn_solver *s, const double d[3]);
/* The estimate in effect (qn_stats.disturbance, attitude_bias); zeros for s NULL. */
void qn_observer_estimate(const qn_solver *s, double d[3], double b[2]);
/* The estimate in effect bounded again (after qn_set_input_bounds); kept when that fails. */
void qn_observer_rebound(qn_solver *s);

#ifdef __cplusplus
}
#endif

#endif /* QN_OBSERVER_H */
