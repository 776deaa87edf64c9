/* Private to c_runtime/: the solver's memory and the helpers each file offers the others. */
#ifndef QN_INTERNAL_H
#define QN_INTERNAL_H

#include "observer.h"
#include "quadnmpc_problem.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef struct qn_ipopt qn_ipopt; /* ipopt_app.cpp: the solver's long-lived Ipopt application */
struct qn_kkt_work;               /* kkt_ldl.h: the solver's KKT workspace */

/* Sizes of the one block qn_create allocates (calculate, allocate once, carve up). */
typedef struct qn_sizes {
    int n_w, n_g, n_p, horizon;
    qn_layout lay;                     /* the descriptor's, checked by qn_check_problem */
    int nnz_jac, nnz_hess;
    int sz_arg, sz_res, sz_iw, sz_w;   /* the largest CasADi work vectors over all functions */
} qn_sizes;

/* Solver memory. Lifetimes: `problem` (const, generated), `options` (checked at create), the
 * Ipopt application, warm start and plan (across solves), Ipopt in/out vectors (one solve). */
struct qn_solver {
    void *own_block;    /* the block qn_create allocated (this struct opens it), or NULL: the caller's */
    const qn_problem *problem;
    qn_options options;
    qn_sizes sz;
    qn_ipopt *ipopt;

    /* Ipopt in/out vectors of one solve */
    double *p;          /* n_p: [x0, x_ref_0..x_ref_N, theta]; theta is the weights in effect
                           (qn_set_weights), the rest is written by every solve */
    double *w;          /* n_w: starting point in, solution out */
    double *lam_g;      /* n_g: constraint multipliers in/out */
    double obj;         /* J_N at Ipopt's last iterate */
    double *z_L, *z_U;  /* n_w: bound multipliers in/out */
    /* the plan: the last solution, shifted once per failed step (the fallback walks along it), and
     * its multipliers (CasADi's signed bound multiplier lam_x = z_U - z_L); warm = 1 once a solve
     * succeeded, the start of every solve until qn_reset_warm_start */
    int warm;
    double *plan, *sol_lam_x, *sol_lam_g;
    /* n_w each: the bounds on w in effect, the descriptor's with the input bounds of
     * qn_set_input_bounds on every stage (Ipopt, the cold start and the fallback read these) */
    double *lbw, *ubw;
    unsigned bounds_version; /* counts qn_set_input_bounds: Ipopt rebuilds its spaces after one */
    /* Ipopt's triplet sparsity of the Jacobian and the Hessian's lower triangle */
    int *jac_row, *jac_col, *hess_row, *hess_col;
    /* CasADi work vectors, shared by all generated functions (one call at a time) */
    const double **cas_arg;
    double **cas_res;
    qn_casadi_int *cas_iw;
    double *cas_w;
    int consecutive_fallbacks; /* calls in a row that returned a fallback (qn_stats) */
    double cold_start_gain[QN_NU * QN_NX]; /* K of the cold start for the weights in effect */
    /* the last call's V_N and l(x0, u0), when it solved (have_previous), for qn_stats.decrease_ratio */
    int have_previous;
    double previous_cost, previous_stage_cost;
    /* filled once per Ipopt iteration (qn_iteration) */
    int iterations;
    int inertia_corrections;   /* iterations of this solve with a regularized KKT matrix */
    /* of Ipopt's returned iterate (finalize_solution): unscaled, max norm; NaN until then */
    double primal_infeasibility, dual_infeasibility;
    int kkt_ordering;          /* a qn_kkt_order: this solver's last analysis (qn_stats) */
    struct qn_kkt_work *kkt_work; /* what LDL keeps of the KKT matrix's structure (kkt_cache.c) */
    /* the CPU-time budget of one solve, enforced by the runtime (qn_iteration, qn_solve_cpu_time) */
    int thread_clock;      /* 1: on this thread's CPU clock; 0: there is none, on the process's */
    double cpu_start;
    double cpu_start_wall; /* the monotonic clock just before cpu_start was read */
    int cpu_exceeded;
    /* the wall-clock deadline of one solve: absolute, on the monotonic clock (INFINITY: none) */
    double deadline;
    int deadline_passed;
    qn_observer observer; /* the disturbance estimate (observer.c) */
};

/* memory.c: the plan of a solver that has none (the hover plan; warm start off) */
void qn_reset_plan(qn_solver *s);

/* options.c: 1 when every option is in its range; the options of create (all of them, both start
 * tables tried) and of one start (warm or cold) into Ipopt: 1 when Ipopt accepted every one */
int qn_options_valid(const qn_options *o);
int qn_apply_options(qn_solver *s);
int qn_apply_start_options(qn_solver *s, int warm);

/* layout.c: w, g and p as the descriptor's qn_layout says (w = [X_0, U_0, ..., U_{N-1}, X_N],
 * p = [x0, x_ref_0..x_ref_N, theta] for every variant codegen writes today) */
int qn_layout_valid(const qn_problem *pr);            /* the layout tiles n_w, n_g and n_p */
int qn_layout_x(const qn_sizes *sz, int k);  /* offset of X_k in w */
int qn_layout_u(const qn_sizes *sz, int k);  /* offset of U_k in w */
int qn_layout_theta(const qn_sizes *sz);  /* offset of theta in p */
void qn_layout_kkt(const qn_sizes *sz, struct qn_kkt_work *work); /* stages, workspace: to the KKT solver */
size_t qn_layout_kkt_bytes(const qn_sizes *sz);                    /* the solver's KKT workspace */
struct qn_kkt_work *qn_layout_kkt_work(const qn_sizes *sz, void *mem);
void qn_layout_parameters(const qn_sizes *sz, const double *x0, const double *refs, int n_refs, double *p);
void qn_layout_initial_guess(const qn_sizes *sz, const double *x0, const double *u_init,
                             const double *lbw, const double *ubw, double *w);
void qn_layout_shift_primal(const qn_sizes *sz, const double *src, double *dst);   /* may alias */
void qn_layout_shift_constraints(const qn_sizes *sz, const double *src, double *dst);
void qn_layout_first_input(const qn_sizes *sz, const double *w, const double *lbw, const double *ubw,
                           double u0[QN_NU]);
int qn_layout_all_finite(const double *v, int n);
double qn_clip(double v, double lo, double hi);
void qn_layout_clip(const qn_sizes *sz, const double *lbw, const double *ubw, double *w); /* into the bounds */

/* cold_start.c: w of a cold solve, the model rolled out from x0 = p[0..nx) under the feedback K
 * towards the references of p, within the bounds lbw, ubw; 0 when the rollout left the finite
 * numbers (then w is not a starting point) */
int qn_cold_start(const qn_problem *pr, const qn_sizes *sz, const double *lbw, const double *ubw, const double *p,
                  const double *K, double *w);

/* riccati.c: P of the discrete algebraic Riccati equation of (A, B, diag q, diag r) (A nx x nx,
 * B nx x nu, row-major) and the LQR gain K = (R + B'PB)^-1 B'PA (nu x nx); 0 when it did not
 * converge or met a singular matrix (then P and K are not written) */
int qn_riccati(const double *A, const double *B, const double q[QN_NX], const double r[QN_NU],
               double P[QN_NX * QN_NX], double K[QN_NU * QN_NX]);

/* weights.c: 1 when q, r are refused for the problem (message, if not NULL: QN_MESSAGE_SIZE chars
 * saying why), else 0 with P and K of qn_riccati written */
int qn_weights_refused(const qn_problem *pr, const double q[QN_NX], const double r[QN_NU],
                       double P[QN_NX * QN_NX], double K[QN_NU * QN_NX], char *message);

/* lock.c: the runtime's Ipopt lock (quadnmpc.h qn_set_lock), around every call into Ipopt.
 * qn_ipopt_lock_until gives up when the monotonic clock passes `deadline` (INFINITY: never) while
 * the default lock is held by another call: 0 then, 1 when taken (a firmware lock always waits). */
int qn_ipopt_lock_until(double deadline);
void qn_ipopt_lock(void);
void qn_ipopt_unlock(void);

/* callbacks.c: the NLP's functions for Ipopt, over the generated code; 1 on success */
int qn_eval_f(qn_solver *s, const double *w, double *f);
int qn_eval_grad_f(qn_solver *s, const double *w, double *grad_f);
int qn_eval_g(qn_solver *s, const double *w, double *g);
int qn_eval_jac_g(qn_solver *s, const double *w, double *values);      /* at jac_row, jac_col */
int qn_eval_hess_l(qn_solver *s, const double *w, double obj_factor, const double *lam_g,
                   double *values);                                     /* at hess_row, hess_col */
/* l(x, u) towards x_ref with the weights in effect: the generated stage cost */
int qn_eval_stage_cost(qn_solver *s, const double *x, const double *u, const double *x_ref, double *l);
/* Once per Ipopt iteration, and once before the first: counts it and whether its KKT matrix was
 * regularized (regularization > 0: an inertia correction); 0 asks Ipopt to stop (the solve's
 * deadline passed or its CPU time is spent). */
int qn_iteration(qn_solver *s, int iter_count, double regularization);

/* callbacks.c: the calling thread's CPU time in s, or a negative value when there is no such clock */
double qn_thread_cpu_time(void);
/* callbacks.c: the clock of the solve's CPU-time budget in s (thread_clock: qn_thread_cpu_time) */
double qn_solve_cpu_time(const qn_solver *s);
/* callbacks.c: CLOCK_MONOTONIC in s */
double qn_monotonic_time(void);

/* callbacks.c: checks of the generated functions against the descriptor, and their sparsity */
int qn_check_problem(const qn_problem *pr, qn_sizes *sz);
void qn_sparsity_triplets(const qn_casadi_int *sp, int *row, int *col);

/* ipopt_app.cpp: one IpoptApplication and TNLP per solver, solved again and again. Options are
 * Ipopt's own (name, value); each returns 1 when Ipopt accepted it. */
int qn_ipopt_create(qn_solver *s, qn_ipopt **out);  /* QN_OK, QN_ERR_ALLOC or QN_ERR_IPOPT */
int qn_ipopt_str_option(qn_ipopt *ip, const char *name, const char *value);
int qn_ipopt_int_option(qn_ipopt *ip, const char *name, int value);
int qn_ipopt_num_option(qn_ipopt *ip, const char *name, double value);
/* One solve from s->w, s->z_L, s->z_U, s->lam_g, which receive Ipopt's last iterate (and s->obj);
 * returns Ipopt's ApplicationReturnStatus. */
int qn_ipopt_solve(qn_ipopt *ip);
void qn_ipopt_free(qn_ipopt *ip);

/* status.c */
qn_status qn_status_from_ipopt(int ipopt_status);

#ifdef __cplusplus
}
#endif

#endif /* QN_INTERNAL_H */
