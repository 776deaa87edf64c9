/* quadnmpc: terminal-cost-free NMPC for multi-rotors (Gomaa et al. 2022), the onboard runtime.
 *
 * One solver drives one generated problem (a "variant", e.g. qn_problem_paper_proposed declared in
 * qn_problem_paper_proposed.h) with Ipopt:
 *
 *     qn_solver *s = qn_create(&qn_problem_paper_proposed, NULL);   // NULL options: the defaults
 *     double u[QN_NU]; qn_stats st;
 *     int status = qn_solve(s, x, x_ref, u, &st);                   // every control period
 *     qn_free(s);
 *
 * Errors are statuses: every function that can fail returns one of enum qn_status (as int). The
 * library never prints (Ipopt prints only at print_level > 0) and never exits.
 *
 * Memory: qn_create allocates one block for the solver (sized from the problem descriptor:
 * warm-start vectors, multipliers, sparsity indices, CasADi work vectors) and creates the solver's
 * Ipopt application, kept until qn_free; quadnmpc allocates nothing after that. Ipopt itself
 * allocates internally on every solve (its vectors, the KKT solver's arrays, MUMPS's own), which
 * quadnmpc cannot prevent.
 *
 * Threads: Ipopt with Debian's sequential MUMPS is not reentrant (two solves at once crash: MUMPS
 * keeps global state; with the LDL KKT solver it is untested), so the calls that enter Ipopt (qn_create, qn_solve,
 * qn_solve_tracking, qn_set_options, qn_free) must not run concurrently in a process, whatever the
 * solver: serialize them (the library holds no global lock of its own). qn_eval_dynamics, the
 * getters and the string functions are reentrant.
 * Links with Ipopt >= 3.11 (its C++ application API, IpIpoptApplication.hpp, and its linear-solver
 * loader, HSLLoader.h) and SuiteSparse's LDL and AMD, and libstdc++ (pkg-config --static --libs quadnmpc).
 */
#ifndef QUADNMPC_H
#define QUADNMPC_H

#ifdef __cplusplus
extern "C" {
#endif

#ifndef QN_EXPORT
#  if defined(_WIN32)
#    define QN_EXPORT __declspec(dllexport)
#  elif defined(__GNUC__)
#    define QN_EXPORT __attribute__((visibility("default")))
#  else
#    define QN_EXPORT
#  endif
#endif

#define QN_VERSION_MAJOR 0
#define QN_VERSION_MINOR 1
#define QN_VERSION_PATCH 0
#define QN_VERSION "0.1.0"
/* Layout of struct qn_problem; generated descriptors carry the value they were written for. */
#define QN_ABI_VERSION 2

#define QN_NX 8   /* state: p (3), v (3), phi, theta (model (10)) */
#define QN_NU 3   /* input: thrust T, roll command, pitch command */
#define QN_MESSAGE_SIZE 128
/* qn_stats.ipopt_status when Ipopt was not called (bad input, NULL arguments). */
#define QN_IPOPT_NOT_CALLED 1000

/* Status of every call. QN_OK and QN_ACCEPTABLE mean u0 is the new plan's first input; the
 * QN_FALLBACK_* statuses and QN_ERR_BAD_INPUT mean u0 is the fallback (the previous plan's next
 * input, or u_init before any plan), always within the input bounds. Other errors leave u0 as is.
 * qn_status_string gives the names that codegen/solution.py uses. */
typedef enum qn_status {
    QN_OK = 0,                     /* "ok": Ipopt solved to tolerance */
    QN_ACCEPTABLE = 1,             /* "acceptable": Ipopt stopped at its acceptable level */
    QN_FALLBACK_MAX_ITER = 2,      /* "fallback_max_iter": out of iterations */
    QN_FALLBACK_CPU_TIME = 3,      /* "fallback_cpu_time": out of CPU time */
    QN_FALLBACK_SOLVER_FAILED = 4, /* "fallback_solver_failed": any other Ipopt failure */
    QN_FALLBACK_DEADLINE = 5,      /* "fallback_deadline": the wall-clock deadline passed */
    QN_ERR_BAD_INPUT = 6,          /* "bad_input": NaN or Inf in x0 or x_ref; Ipopt not called */
    QN_ERR_NULL = 7,               /* "null_argument": a required pointer is NULL */
    QN_ERR_OPTIONS = 8,            /* "bad_options": an option out of range, or Ipopt refused one */
    QN_ERR_IPOPT = 9,              /* "ipopt_error": Ipopt could not create the problem */
    QN_ERR_ALLOC = 10,             /* "out_of_memory": the one allocation of qn_create failed */
    QN_ERR_PROBLEM = 11            /* "bad_problem": descriptor inconsistent with this runtime */
} qn_status;

/* 1 when u0 holds an input to apply after qn_solve returned `status` (solved, a fallback, or bad input). */
#define QN_STATUS_HAS_INPUT(status) ((status) >= QN_OK && (status) <= QN_ERR_BAD_INPUT)

/* The sparse LDL^T that factorizes Ipopt's KKT matrix, once per iteration. */
typedef enum qn_linear_solver {
    QN_LINEAR_SOLVER_LDL = 0,  /* "ldl": SuiteSparse LDL in the OCP's stage order, behind Ipopt's MA27
                                  interface (no HSL code); the default */
    QN_LINEAR_SOLVER_MUMPS = 1 /* "mumps": Debian's sequential MUMPS 5.5, the general-purpose reference */
} qn_linear_solver;

/* Solver options, checked by qn_create. Start from qn_options_default, then change fields. */
typedef struct qn_options {
    double tol;            /* Ipopt tol, > 0 */
    int max_iter;          /* Ipopt max_iter, >= 0 */
    double max_cpu_time;   /* CPU time per solve, s, > 0: the calling thread's CPU clock (Ipopt's own
                              max_cpu_time, the fallback without that clock, counts every thread) */
    double deadline_s;     /* wall time per solve, s, >= 0 (0: none), from the start of qn_solve on the
                              monotonic clock; checked before Ipopt's first iteration and after each
                              one, so a solve ends at most one iteration past it. With max_cpu_time,
                              the first budget to run out ends the solve. */
    int print_level;       /* Ipopt print_level, 0..12; 0 (silent) by default */
    int linear_solver;     /* a qn_linear_solver; fixed at qn_create (qn_set_options refuses a change) */
} qn_options;

/* What one qn_solve did. */
typedef struct qn_stats {
    int status;                      /* the qn_status qn_solve returned */
    int ipopt_status;                /* Ipopt's ApplicationReturnStatus, or QN_IPOPT_NOT_CALLED */
    int iterations;                  /* Ipopt iterations of this solve */
    double solve_time_s;             /* wall time of the qn_solve call, s */
    double cost;                     /* V_N(x0) = J_N at the solution; NaN when not solved */
    int consecutive_fallbacks;       /* calls in a row that returned a fallback input, this one
                                        included; 0 after a solved step (a safe-mode trigger) */
    char message[QN_MESSAGE_SIZE];   /* a readable line: Ipopt's status name or what was wrong */
} qn_stats;

/* ---- the problem descriptor: the contract with generated code (codegen/emit.py) -------------- */

typedef int qn_casadi_int; /* casadi_int of the generated code (emit.py CASADI_INT) */

/* One CasADi-generated function: its entry points (see CasADi's generated C). */
typedef struct qn_function {
    const char *name;
    int (*eval)(const double **arg, double **res, qn_casadi_int *iw, double *w, int mem);
    int (*work)(qn_casadi_int *sz_arg, qn_casadi_int *sz_res, qn_casadi_int *sz_iw, qn_casadi_int *sz_w);
    qn_casadi_int (*n_in)(void);
    qn_casadi_int (*n_out)(void);
    const qn_casadi_int *(*sparsity_in)(qn_casadi_int i);
    const qn_casadi_int *(*sparsity_out)(qn_casadi_int i);
} qn_function;

typedef enum qn_ipopt_option_kind { QN_IPOPT_STR = 0, QN_IPOPT_INT = 1, QN_IPOPT_NUM = 2 } qn_ipopt_option_kind;

/* One Ipopt option the runtime sets on every solver of the variant. */
typedef struct qn_ipopt_option {
    const char *name;
    qn_ipopt_option_kind kind;
    const char *str_value;
    int int_value;
    double num_value;
} qn_ipopt_option;

typedef enum qn_controller {
    QN_CONTROLLER_PROPOSED = 0,  /* running cost (14), no terminal ingredients */
    QN_CONTROLLER_TERMINAL = 1   /* baseline: constant u_r and a Riccati terminal weight */
} qn_controller;

/* A generated variant: the NLP (2)-(3) by multiple shooting with
 *   w = [X_0, U_0, X_1, U_1, ..., U_{N-1}, X_N]            (n_w = N (nx + nu) + nx)
 *   g = [X_0 - x0, X_{k+1} - f_delta(X_k, U_k)], all = 0    (n_g = (N + 1) nx)
 *   p = [x0, x_ref_0, ..., x_ref_N]                          (n_p = (N + 2) nx)
 * Ipopt evaluates nlp_f(w,p), nlp_grad_f(w,p), nlp_g(w,p), nlp_jac_g(w,p) and the lower
 * triangle nlp_hess_l(w,p,obj_factor,lam_g). dyn_disc(x,u) is the Euler model (11). */
typedef struct qn_problem {
    int abi_version;               /* QN_ABI_VERSION the descriptor was written for */
    const char *name;              /* variant, e.g. "paper_proposed" */
    qn_controller controller;
    const char *controller_name;   /* "proposed" or "terminal" */
    const char *config_digest;     /* SHA-256 (hex) of the config numbers that shape the OCP */
    const char *casadi_version;
    int horizon;                   /* N */
    double delta;                  /* sampling time of (11), s */
    int nx, nu;                    /* QN_NX, QN_NU */
    int n_w, n_g, n_p;
    const double *lbw, *ubw;       /* n_w each; +-INFINITY where unbounded */
    const double *lbg, *ubg;       /* n_g each */
    const double *u_init;          /* nu: the hover input of the first fallback (no plan yet) */
    const double *cold_start_gain; /* nu x nx, row-major: K of the cold start's rollout
                                      u = u_init - K (x - x_ref), the LQR gain of (11) at hover */
    qn_options default_options;    /* from the config's [solver] table */
    const qn_ipopt_option *ipopt_options;       /* set once, at qn_create */
    int n_ipopt_options;
    const qn_ipopt_option *cold_ipopt_options;  /* set before every cold solve (no plan to start from) */
    int n_cold_ipopt_options;
    const qn_ipopt_option *warm_ipopt_options;  /* set before every warm solve (the plan, shifted) */
    int n_warm_ipopt_options;
    double alpha_N;                /* performance index (8) at this horizon */
    int stabilizing_horizon;       /* smallest N with alpha_N > 0; 0 when none was found */
    int certified_stable;          /* 1 when Theorem 1 applies (weights (16) hold, alpha_N > 0) */
    qn_function nlp_f, nlp_grad_f, nlp_g, nlp_jac_g, nlp_hess_l, dyn_disc;
} qn_problem;

/* ---- the solver -------------------------------------------------------------------------------- */

typedef struct qn_solver qn_solver; /* opaque */

QN_EXPORT const char *qn_version(void);                  /* QN_VERSION */
QN_EXPORT const char *qn_ipopt_version(void);            /* the Ipopt the library was built against */
QN_EXPORT const char *qn_status_string(int status);      /* "ok", "fallback_max_iter", ...; "unknown" */
QN_EXPORT const char *qn_ipopt_status_string(int ipopt_status); /* "Solve_Succeeded", ...; "not_called" */

/* The problem's default options (its config's [solver] table). QN_ERR_NULL on NULL. */
QN_EXPORT int qn_options_default(const qn_problem *problem, qn_options *options);

/* Create a solver for `problem` (NULL options: the defaults). NULL on any failure;
 * qn_create_status says why. */
QN_EXPORT qn_solver *qn_create(const qn_problem *problem, const qn_options *options);
/* The same, returning QN_OK, QN_ERR_NULL, QN_ERR_PROBLEM, QN_ERR_OPTIONS, QN_ERR_ALLOC or
 * QN_ERR_IPOPT; *solver is NULL unless QN_OK. */
QN_EXPORT int qn_create_status(const qn_problem *problem, const qn_options *options, qn_solver **solver);
QN_EXPORT void qn_free(qn_solver *s);                     /* NULL is fine */

/* mu_N(x0): solve the OCP from the measured state x0 towards the constant reference x_ref and
 * write the input to apply in u0. Returns a qn_status; `stats` may be NULL. The solve warm-starts
 * from the plan (the last primal-dual solution, advanced by one stage per failed step since) shifted
 * by one stage; it starts cold only before the first solved step and after qn_reset_warm_start. */
QN_EXPORT int qn_solve(qn_solver *s, const double x0[QN_NX], const double x_ref[QN_NX],
                       double u0[QN_NU], qn_stats *stats);
/* Tracking: one reference per node, x_ref_traj[(N + 1) * QN_NX] (node k at k * QN_NX). */
QN_EXPORT int qn_solve_tracking(qn_solver *s, const double x0[QN_NX], const double *x_ref_traj,
                                double u0[QN_NU], qn_stats *stats);

/* Forget the previous plan: the next solve starts cold and a fallback before it gives u_init. */
QN_EXPORT int qn_reset_warm_start(qn_solver *s);

/* The current plan (after a fallback: the previous plan advanced by the steps that failed; before
 * any plan: x = 0, u = u_init). x_traj[(N + 1) * QN_NX], u_traj[N * QN_NU], node-major. */
QN_EXPORT int qn_get_predicted_states(const qn_solver *s, double *x_traj);
QN_EXPORT int qn_get_predicted_inputs(const qn_solver *s, double *u_traj);

QN_EXPORT int qn_horizon(const qn_solver *s);                          /* N, or -1 for NULL */
QN_EXPORT const qn_problem *qn_get_problem(const qn_solver *s);        /* NULL for NULL */
QN_EXPORT int qn_get_options(const qn_solver *s, qn_options *options);
/* Change the options between solves (e.g. a smaller time budget); checked as in qn_create.
 * QN_ERR_OPTIONS leaves the previous options in effect. */
QN_EXPORT int qn_set_options(qn_solver *s, const qn_options *options);

/* x_next = f_delta(x, u), the Euler model (11) of the problem (for plants and examples).
 * QN_ERR_NULL, QN_ERR_BAD_INPUT (NaN or Inf in x or u) or QN_ERR_PROBLEM; allocates nothing. */
QN_EXPORT int qn_eval_dynamics(const qn_problem *problem, const double x[QN_NX], const double u[QN_NU],
                               double x_next[QN_NX]);

#ifdef __cplusplus
}
#endif

#endif /* QUADNMPC_H */
