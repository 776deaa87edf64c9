/* quadnmpc: terminal-cost-free NMPC for multi-rotors (Gomaa et al. 2022), the onboard runtime.
 * This header is the firmware's API; the contract with generated code is quadnmpc_problem.h.
 *
 * One solver drives one generated problem (a "variant", e.g. qn_problem_paper_proposed declared in
 * qn_problem_paper_proposed.h) with Ipopt:
 *
 *     qn_solver *s = qn_create(&qn_problem_paper_proposed, NULL);      // NULL options: the defaults
 *     double u[QN_NU]; qn_stats st;
 *     qn_status rc = qn_solve(s, x, x_ref, u, &st);                     // every control period
 *     if (qn_status_has_input(rc)) apply(u);
 *     qn_free(s);
 *
 * Errors are statuses: every function that can fail returns a qn_status. The library never prints
 * (Ipopt prints only at print_level > 0) and never exits. A NULL solver, problem or required
 * pointer is QN_ERR_NULL from every call that returns a qn_status (`stats` may be NULL); the
 * getters (qn_get_*, qn_options_default) and qn_reset_warm_start return only QN_ERR_NULL or QN_OK,
 * plus QN_ERR_SIZE for a short buffer where they take a size; the other statuses of each call are
 * named at its declaration.
 *
 * Memory: qn_create allocates one block for the solver (or takes the caller's, qn_create_in) (sized from the problem descriptor:
 * warm-start vectors, multipliers, sparsity indices, CasADi work vectors) and creates the solver's
 * Ipopt application, kept until qn_free; quadnmpc allocates nothing after that. Ipopt itself
 * allocates internally on every solve (its vectors, the KKT solver's arrays, MUMPS's own), which
 * quadnmpc cannot prevent.
 *
 * Threads: Ipopt 3.11 with Debian's sequential MUMPS is not reentrant (two solves at once crash:
 * MUMPS keeps global state). So every call that enters Ipopt (qn_create, qn_create_status,
 * qn_solve, qn_solve_until, qn_solve_tracking(_until), qn_set_options, qn_free) takes the runtime's Ipopt
 * lock: one process-wide lock by default (pthreads), or the firmware's own through qn_set_lock.
 * Solvers in several tasks are then safe; their solves queue (the default lock: first come, first
 * served). The default lock is timed on the
 * monotonic clock: a solve whose deadline passes while it waits returns QN_FALLBACK_DEADLINE at
 * its deadline, with its fallback input, without entering Ipopt (qn_stats.lock_wait_s says how
 * long it waited). The other calls touch one solver's own memory (or none) and take no lock: do
 * not call them on a solver another thread is using.
 *
 * Real time: a deadline is checked between Ipopt's iterations, on the wall clock; a preempted
 * iteration runs past it. Run the control thread at a real-time priority (SCHED_FIFO, e.g.
 * `chrt -f 50`) beside busy threads (docs/c_runtime.md, "Real-time priority": a 2 ms deadline
 * returned at 2.3 ms median against 11 ms at normal priority).
 *
 * Links with Ipopt >= 3.11 (its C++ application API and its linear-solver loader), SuiteSparse's
 * LDL and AMD, libstdc++ and pthreads (pkg-config --static --libs quadnmpc).
 */
#ifndef QUADNMPC_H
#define QUADNMPC_H

#include <stddef.h> /* size_t */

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
/* The layout of the public structs and of struct qn_problem (quadnmpc_problem.h); generated
 * descriptors carry the value they were written for, qn_abi_version() the library's. */
#define QN_ABI_VERSION 6

#define QN_NX 8   /* state: p (3), v (3), phi, theta (model (10)) */
#define QN_NU 3   /* input: thrust T, roll command, pitch command */
#define QN_MESSAGE_SIZE 128
/* The highest print_level qn_options accepts. Ipopt 3.11 goes to 12, but from 10 (J_MATRIX) on its
 * restoration phase prints the Hessian W without checking that one exists
 * (RestoIterationOutput::WriteOutput; the regular output checks IsValid(W)): the first restoration
 * iteration dereferences a null pointer and the process dies. Levels 10..12 are refused
 * (QN_ERR_OPTIONS) so that debug output cannot kill a flight controller. */
#define QN_PRINT_LEVEL_MAX 9
/* qn_stats.ipopt_status when Ipopt was not called (bad input, NULL arguments). */
#define QN_IPOPT_NOT_CALLED 1000

/* Status of every call. After qn_solve, qn_status_has_input says whether u0 holds an input to
 * apply: the new plan's first input (QN_OK, QN_ACCEPTABLE) or the fallback (the QN_FALLBACK_*
 * statuses and QN_ERR_BAD_INPUT: the previous plan's next input, or u_init before any plan),
 * always within the input bounds. Other errors leave u0 as is. qn_status_string gives the names
 * that codegen/solution.py uses. */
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
    QN_ERR_PROBLEM = 11,           /* "bad_problem": descriptor inconsistent with this runtime */
    QN_ERR_WEIGHTS = 12,           /* "bad_weights": a weight not finite and > 0, or (16) violated */
    QN_ERR_SIZE = 13,              /* "bad_size": a buffer's node count does not fit the horizon */
    QN_ERR_BOUNDS = 14             /* "bad_bounds": input bounds not finite, lo >= hi, the hover
                                      input not strictly inside, or wider than the generated bounds */
} qn_status;

/* The sparse LDL^T that factorizes Ipopt's KKT matrix, once per iteration. */
typedef enum qn_linear_solver {
    QN_LINEAR_SOLVER_LDL = 0,   /* "ldl": SuiteSparse LDL in the OCP's stage order, behind Ipopt's MA27
                                   interface (no HSL code) */
    QN_LINEAR_SOLVER_MUMPS = 1, /* "mumps": Debian's sequential MUMPS 5.5, the general-purpose reference */
    QN_LINEAR_SOLVER_BLOCK = 2  /* "block": a block LDL^T over the OCP's stage blocks (dense fronts,
                                   Bunch-Kaufman pivots), behind the same MA27 interface */
} qn_linear_solver;

/* qn_stats.kkt_ordering: the elimination order of the KKT factorization. The stage order is LDL's
 * own for the OCP's matrix; AMD is its fall-back for a matrix of another shape (visible here, as it
 * costs zero pivots and time); MUMPS orders by itself. */
typedef enum qn_kkt_order {
    QN_KKT_ORDERING_NONE = 0,   /* Ipopt not called, or no factorization yet */
    QN_KKT_ORDERING_STAGE = 1,  /* LDL (or the block LDL^T) in the OCP's stage order (X_k U_k c_k ...) */
    QN_KKT_ORDERING_AMD = 2,    /* LDL with SuiteSparse's AMD: the matrix was not the KKT matrix of
                                   the descriptor's stages (the block solver falls back to it too) */
    QN_KKT_ORDERING_MUMPS = 3   /* the MUMPS linear solver (its own ordering) */
} qn_kkt_order;

/* Solver options, checked by qn_create. Start from qn_options_default, then change fields. */
typedef struct qn_options {
    double tol;            /* Ipopt tol, > 0 */
    int max_iter;          /* Ipopt max_iter, >= 0 */
    double max_cpu_time;   /* CPU time per solve, s, finite and > 0 (Ipopt has no unlimited one;
                              one out of reach, e.g. 1e6, is none): the calling thread's CPU clock
                              (where there is none, the process's, which counts every thread) */
    double deadline_s;     /* wall time per solve, s, >= 0 (0: none), from the entry of qn_solve on the
                              monotonic clock, the wait for the Ipopt lock included; checked while
                              waiting for the lock, before Ipopt's first iteration and after each
                              one, so a solve ends at most one iteration past it. With max_cpu_time,
                              the first budget to run out ends the solve. */
    int print_level;       /* Ipopt print_level, 0..QN_PRINT_LEVEL_MAX; 0 (silent) by default */
    int linear_solver;     /* a qn_linear_solver; fixed at qn_create (qn_set_options refuses a change) */
    double decrease_alpha; /* the bar of qn_stats.decrease_ok (decrease_ratio >= it), finite, <= 1.
                              Default: the numeric certificate's alpha_N where it is > 0, else 0
                              ("V_N decreases"); see qn_stats.decrease_ok for what it can tell */
    int disturbance_observer; /* 1: qn_solve estimates the disturbance d and the attitude bias b (a
                                 Kalman filter on [p, v, d] per axis and on [attitude, b] per attitude
                                 axis, tuned in the config's [observer] table) from the measured
                                 states and the inputs it returned; 0: d is what qn_set_disturbance
                                 gave (0 at first), b stays. Default: the config's [observer] enabled */
} qn_options;

/* What one qn_solve did. */
typedef struct qn_stats {
    qn_status status;                /* what qn_solve returned */
    int ipopt_status;                /* Ipopt's ApplicationReturnStatus, or QN_IPOPT_NOT_CALLED */
    int iterations;                  /* Ipopt iterations of this solve */
    double solve_time_s;             /* wall time of the qn_solve call, s */
    double cost;                     /* V_N(x0) = J_N at the solution; NaN when not solved */
    int consecutive_fallbacks;       /* calls in a row that returned a fallback input, this one
                                        included; 0 after a solved step (a safe-mode trigger) */
    /* The relaxed Lyapunov inequality (9), online: (V_N(x_{k-1}) - V_N(x_k)) / l(x_{k-1}, u_{k-1})
     * over the previous call and this one, with l the running cost of the weights in effect and
     * u_{k-1} the input that call returned. NaN unless both calls solved, on consecutive steps with
     * the same weights (not across qn_reset_warm_start or qn_set_weights), and l > 0. */
    double decrease_ratio;
    int decrease_ok;                 /* 1 when decrease_ratio >= options.decrease_alpha, else 0 (also
                                        where the ratio is NaN). A health monitor: a run of 0s says
                                        the plans stopped decreasing V_N (a plant unlike the model,
                                        a delay, an unreachable reference); a 1 proves no stability,
                                        and near the reference, where l is tiny, V_N's tolerance can
                                        flip it (docs/c_runtime.md) */
    char message[QN_MESSAGE_SIZE];   /* a readable line: Ipopt's status name or what was wrong */
    double disturbance[3];           /* d, m/s^2, world frame: the estimated acceleration this call's
                                        prediction model carried (the observer's, or
                                        qn_set_disturbance's), bounded (qn_set_disturbance) */
    double lock_wait_s;              /* wall time from the entry of qn_solve until it held the Ipopt
                                        lock (or gave up waiting: QN_FALLBACK_DEADLINE), s; 0 when
                                        Ipopt was not to be called */
    /* Solution quality of the iterate Ipopt returned (the solution, or where a failed solve stopped;
     * a fallback applies the plan instead), as Ipopt's own summary prints them: unscaled, max norm.
     * NaN when Ipopt was not called. */
    double primal_infeasibility;     /* constraint violation: the dynamics (11) and x0 */
    double dual_infeasibility;       /* of the Lagrangian's gradient */
    int kkt_ordering;                /* a qn_kkt_order: how this solve's KKT matrices were ordered */
    int inertia_corrections;         /* iterations of this solve whose KKT matrix Ipopt regularized to
                                        correct its inertia (delta_w > 0, Ipopt's lg(rg) column) */
    double attitude_bias[2];         /* b, rad: the attitude (roll, pitch) the prediction model's
                                        attitude loop holds beyond K u, phi' = (K u + b - phi) / tau
                                        (the observer's estimate of a steady attitude mismatch; 0
                                        with the observer off since a reset), bounded */
} qn_stats;

/* A generated variant (its layout: quadnmpc_problem.h); firmware only takes its address. */
typedef struct qn_problem qn_problem;

/* What firmware may want to know about a variant. The strings live as long as the library. */
typedef struct qn_problem_info {
    const char *name;              /* e.g. "paper_proposed" */
    const char *controller_name;   /* "proposed" (no terminal ingredients) or "terminal" (baseline) */
    const char *config_digest;     /* SHA-256 (hex) of the config numbers that shape the OCP */
    int horizon;                   /* N: plans have N + 1 nodes and N inputs */
    double delta;                  /* sampling time of the model (11), s: the control period */
    const char *certificate_method; /* "paper" or "numeric": the config's, enforced by codegen */
    double alpha_N;                /* that certificate's performance index (8) at N */
    int stabilizing_horizon;       /* its smallest N with alpha_N > 0; 0 when none was found */
    int certified_stable;          /* 1 only when a certificate that holds (the numeric one; the
                                      paper's growth bound is refuted, docs/results.md) gives
                                      alpha_N > 0 at this horizon for the generated weights */
} qn_problem_info;

typedef struct qn_solver qn_solver; /* opaque */

QN_EXPORT const char *qn_version(void);                  /* QN_VERSION */
/* The library's QN_ABI_VERSION and QN_VERSION_MAJOR * 10000 + QN_VERSION_MINOR * 100 +
 * QN_VERSION_PATCH: firmware compares them with the header's at start-up (a library swapped under
 * it, or linked against other headers, is refused before the first solve). */
QN_EXPORT int qn_abi_version(void);
QN_EXPORT int qn_version_number(void);
QN_EXPORT const char *qn_ipopt_version(void);            /* the Ipopt the library was built against */
QN_EXPORT const char *qn_status_string(qn_status status); /* "ok", "fallback_max_iter", ...; "unknown" */
QN_EXPORT const char *qn_ipopt_status_string(int ipopt_status); /* "Solve_Succeeded", ...; "not_called" */
/* 1 when u0 holds an input to apply after qn_solve returned `status` (solved, a fallback, or bad
 * input), 0 otherwise. */
QN_EXPORT int qn_status_has_input(qn_status status);

/* The lock every call that enters Ipopt takes (see Threads above): lock(ctx) before, unlock(ctx)
 * after. NULL lock and unlock restore the default (a process-wide lock, timed on the monotonic
 * clock; no lock where there are no pthreads). A firmware lock has no timeout: lock(ctx) waits as
 * long as it waits, and a deadline that passes meanwhile is seen only before Ipopt's first
 * iteration (QN_FALLBACK_DEADLINE after Ipopt's initialisation); lock_wait_s still reports the wait.
 * Set it before creating solvers, while no call is inside Ipopt. QN_ERR_NULL when only one of lock
 * and unlock is NULL. */
QN_EXPORT qn_status qn_set_lock(void (*lock)(void *ctx), void (*unlock)(void *ctx), void *ctx);

/* What a descriptor says about itself: QN_OK, QN_ERR_NULL, or QN_ERR_PROBLEM (a descriptor written
 * for another QN_ABI_VERSION; info untouched). */
QN_EXPORT qn_status qn_get_problem_info(const qn_problem *problem, qn_problem_info *info);
/* The problem's default options (its config's [solver] table). */
QN_EXPORT qn_status qn_options_default(const qn_problem *problem, qn_options *options);

/* Create a solver for `problem` (NULL options: the defaults). NULL on any failure;
 * qn_create_status says why. */
QN_EXPORT qn_solver *qn_create(const qn_problem *problem, const qn_options *options);
/* The same, returning QN_OK, QN_ERR_NULL, QN_ERR_PROBLEM, QN_ERR_OPTIONS, QN_ERR_ALLOC or
 * QN_ERR_IPOPT; *solver is NULL unless QN_OK. */
QN_EXPORT qn_status qn_create_status(const qn_problem *problem, const qn_options *options, qn_solver **solver);
QN_EXPORT void qn_free(qn_solver *s);                     /* NULL is fine; cannot fail */

/* Caller-owned memory (acados' calculate_size/assign, OSQP's embedded mode): qn_solver_size writes
 * the bytes a solver of `problem` with `options` (NULL: the defaults) needs, any alignment of the
 * buffer allowed (QN_ERR_NULL, QN_ERR_PROBLEM or QN_ERR_OPTIONS, and 0 bytes, as qn_create would
 * refuse); qn_create_in creates the solver in `buf` instead of allocating its block: QN_ERR_SIZE
 * when bytes is less than that, else what qn_create_status returns. The solver behaves bit for bit
 * as one of qn_create. qn_free then releases its Ipopt application and leaves `buf` to the caller,
 * who must not reuse it before. Ipopt itself still allocates: its application at create, and
 * inside every solve (docs/c_runtime.md, "Memory", measured). */
QN_EXPORT qn_status qn_solver_size(const qn_problem *problem, const qn_options *options, size_t *bytes);
QN_EXPORT qn_status qn_create_in(void *buf, size_t bytes, const qn_problem *problem, const qn_options *options,
                                 qn_solver **solver);

/* mu_N(x0): solve the OCP from the measured state x0 towards the constant reference x_ref and
 * write the input to apply in u0; `stats` may be NULL. The solve warm-starts from the plan (the
 * last primal-dual solution, advanced by one stage per failed step since) shifted by one stage; it
 * starts cold only before the first solved step and after qn_reset_warm_start. */
QN_EXPORT qn_status qn_solve(qn_solver *s, const double x0[QN_NX], const double x_ref[QN_NX],
                             double u0[QN_NU], qn_stats *stats);
/* qn_solve with an absolute deadline on CLOCK_MONOTONIC, s (firmware knows when the next period
 * starts): the solve ends by the earlier of deadline_monotonic_s and options.deadline_s after entry,
 * the wait for the Ipopt lock included. INFINITY: none; a past deadline gives QN_FALLBACK_DEADLINE
 * with the fallback input; NaN is QN_ERR_BAD_INPUT (fallback input, Ipopt not called). */
QN_EXPORT qn_status qn_solve_until(qn_solver *s, const double x0[QN_NX], const double x_ref[QN_NX],
                                   double deadline_monotonic_s, double u0[QN_NU], qn_stats *stats);
/* Tracking: one reference per node, x_ref_traj[n_nodes * QN_NX] (node k at k * QN_NX), where
 * n_nodes must be N + 1 (QN_ERR_SIZE otherwise, and the solver is untouched). */
QN_EXPORT qn_status qn_solve_tracking(qn_solver *s, const double x0[QN_NX], const double *x_ref_traj,
                                      int n_nodes, double u0[QN_NU], qn_stats *stats);
/* qn_solve_tracking with an absolute deadline on CLOCK_MONOTONIC, as qn_solve_until. */
QN_EXPORT qn_status qn_solve_tracking_until(qn_solver *s, const double x0[QN_NX], const double *x_ref_traj,
                                            int n_nodes, double deadline_monotonic_s, double u0[QN_NU],
                                            qn_stats *stats);

/* Forget the previous plan: the next solve starts cold and a fallback before it gives u_init.
 * It also resets the disturbance estimate to 0 (the observer restarts at the next solve). */
QN_EXPORT qn_status qn_reset_warm_start(qn_solver *s);

/* Offset-free control under a disturbance (docs/observer.md). The prediction model of both
 * controllers carries an estimated world-frame acceleration d, v' = R e3 T - g e3 + d, and its
 * targets are the equilibrium under d (the thrust and attitude that hold a position against it), so
 * a constant d leaves no steady offset. The model's attitude loop also carries an attitude bias b,
 * phi' = (K_phi u2 + b_phi - phi) / tau_phi, so that a steady mismatch of the vehicle's attitude loop
 * (its gain or trim unlike the config's) leaves none either. With qn_options.disturbance_observer = 1
 * every qn_solve (and qn_solve_tracking) first runs a Kalman filter on [p, v, d] per axis and on
 * [attitude, b] per attitude axis from the measured state and the input it returned the call before;
 * with 0, d is what firmware with its own estimate (an autopilot's EKF) sets here and b stays. The
 * estimate is bounded by the input bounds in force (qn_set_input_bounds): b so that the level hover's
 * commands -b / K lie inside the command bounds, and when the equilibrium under d would need a thrust
 * or an attitude beyond them (the thrust bound, K_phi times the roll command bound plus b_phi and the
 * roll bound of the states, the same for pitch), d is replaced by the d whose equilibrium has each
 * of them clipped to its bound; the estimate in effect is qn_stats.disturbance and attitude_bias. A measured state with
 * NaN or Inf (QN_ERR_BAD_INPUT from qn_solve) leaves the estimate as it was; the next finite one
 * restarts the filter's p and v from itself. qn_set_disturbance: QN_ERR_NULL, QN_ERR_BAD_INPUT (NaN or
 * Inf in d; the estimate stays) or QN_OK (d, bounded, is the estimate; with the observer on, the
 * filter continues from it). The paper's stability certificate is for d = 0. */
QN_EXPORT qn_status qn_set_disturbance(qn_solver *s, const double d[3]);

/* The current plan (after a fallback: the previous plan advanced by the steps that failed; before
 * any plan: x = 0, u = u_init), node-major. x_traj holds n_nodes >= N + 1 states, u_traj
 * n_stages >= N inputs; the first N + 1 (N) are written. QN_ERR_SIZE for a smaller buffer. */
QN_EXPORT qn_status qn_get_predicted_states(const qn_solver *s, double *x_traj, int n_nodes);
QN_EXPORT qn_status qn_get_predicted_inputs(const qn_solver *s, double *u_traj, int n_stages);

QN_EXPORT int qn_horizon(const qn_solver *s);                          /* N, or -1 for NULL */
QN_EXPORT const qn_problem *qn_get_problem(const qn_solver *s);        /* NULL for NULL */
QN_EXPORT qn_status qn_get_options(const qn_solver *s, qn_options *options);
/* Change the options between solves (e.g. a smaller time budget); checked as in qn_create.
 * QN_ERR_OPTIONS leaves the previous options in effect. */
QN_EXPORT qn_status qn_set_options(qn_solver *s, const qn_options *options);

/* Retune the running cost between solves: Q = diag(q), R = diag(r) of (13). Every weight must be
 * finite and > 0, and for the proposed controller the weight condition (16) must hold, so the
 * certificate keeps applying; otherwise QN_ERR_WEIGHTS and the weights in effect stay. The
 * terminal controller's T (and every solver's cold-start gain) is recomputed from the hover
 * linearisation by the discrete Riccati equation; QN_ERR_WEIGHTS when that does not converge.
 * The plan is kept: the next solve warm-starts from it with the new weights. */
QN_EXPORT qn_status qn_set_weights(qn_solver *s, const double q[QN_NX], const double r[QN_NU]);
/* What qn_set_weights would say of q, r for `problem`, changing nothing: QN_OK, or QN_ERR_WEIGHTS
 * with one line in `message` (QN_MESSAGE_SIZE chars; may be NULL) naming the first refused weight,
 * its value and its limit, e.g. "q1 = 0 must be finite and > 0" or "r2 = 5 exceeds its limit
 * 1.7063 of the weight condition (16) (0.17063 q7)". QN_ERR_NULL for NULL problem, q, r. */
QN_EXPORT qn_status qn_check_weights(const qn_problem *problem, const double q[QN_NX], const double r[QN_NU],
                                     char *message);
QN_EXPORT qn_status qn_get_weights(const qn_solver *s, double q[QN_NX], double r[QN_NU]);
/* T of the terminal cost ||x_N - x_r||^2_T in effect, row-major; all zero for the proposed
 * controller, which has none. */
QN_EXPORT qn_status qn_get_terminal_weight(const qn_solver *s, double T[QN_NX * QN_NX]);

/* Narrow the input bounds between solves (e.g. a flight mode with gentler tilt): lo and hi hold
 * T, roll command, pitch command, as the generated bounds (configs' [bounds] thrust, roll_cmd_deg,
 * pitch_cmd_deg, in N/kg and rad); they apply to every stage from the next solve on, the fallback
 * input and the plan (clipped into them at once) included. Refused as a whole with QN_ERR_BOUNDS,
 * the bounds in effect kept, unless every bound is finite, within the generated bounds (the
 * airframe's: no wider), and the hover input u_init lies strictly between lo and hi.
 * The certificate: the numeric one (the LQR of (11) at hover, valid where no bound is active) keeps
 * its premise, the hover input inside the bounds; the paper's growth bound (25) assumes the
 * maneuver (18) within the generated bounds and is not re-checked (docs/c_runtime.md). */
QN_EXPORT qn_status qn_set_input_bounds(qn_solver *s, const double lo[QN_NU], const double hi[QN_NU]);
QN_EXPORT qn_status qn_get_input_bounds(const qn_solver *s, double lo[QN_NU], double hi[QN_NU]);

/* x_next = f_delta(x, u), the Euler model (11) of the problem (for plants and examples).
 * QN_ERR_NULL, QN_ERR_BAD_INPUT (NaN or Inf in x or u) or QN_ERR_PROBLEM (among others, a
 * descriptor written for another QN_ABI_VERSION); allocates nothing. */
QN_EXPORT qn_status qn_eval_dynamics(const qn_problem *problem, const double x[QN_NX], const double u[QN_NU],
                                     double x_next[QN_NX]);

#ifdef __cplusplus
}
#endif

#endif /* QUADNMPC_H */
