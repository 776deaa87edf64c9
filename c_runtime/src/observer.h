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
    double s[QN_OBSERVER_STATE];  /* [p^, v^, d^, P]; d^ is the estimate in effect, bounded */
    int pending;                  /* 1: x_prev, u_prev are the previous call's state and input, so the
                                     next measurement is filtered; 0: it restarts p^, v^ */
    double x_prev[QN_NX], u_prev[QN_NU];
} qn_observer;

/* d^ = 0, the next measurement restarts the filter (qn_create, qn_reset_warm_start). */
void qn_observer_reset(qn_observer *o);
/* Before a solve from the finite measured state x0: filter (observer on), bound d^ and write it into
 * theta of s->p. Leaves the observer waiting for qn_observer_applied. */
void qn_observer_measure(qn_solver *s, const double x0[QN_NX]);
/* After a solve from x0 returned u0 (solved or fallen back): the next filter step predicts with it. */
void qn_observer_applied(qn_solver *s, const double x0[QN_NX], const double u0[QN_NU]);
/* A call without a usable measurement: d^ stays, the next measurement restarts p^, v^. */
void qn_observer_skipped(qn_solver *s);
/* d bounded by the input bounds (disturbance_bound); 0 when the generated function failed. */
int qn_observer_bound(qn_solver *s, const double d[3], double out[3]);

#ifdef __cplusplus
}
#endif

#endif /* QN_OBSERVER_H */
