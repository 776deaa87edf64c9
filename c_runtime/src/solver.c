/* The public API: create (one allocation, one Ipopt problem), solve (warm start, statuses,
 * fallback), getters. Reads like the controller: check input, build p, start point, Ipopt, result. */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <IpReturnCodes.h>

#include "internal.h"
#include "kkt_ldl.h"

/* ---- one block: calculate the size, allocate once, carve it up -------------------------------- */

#define ALIGN 16

static size_t aligned(size_t bytes) { return (bytes + ALIGN - 1) / ALIGN * ALIGN; }

static size_t block_size(const qn_sizes *z)
{
    size_t n = aligned(sizeof(qn_solver));
    n += aligned(sizeof(double) * (size_t)z->n_p);                              /* p */
    n += aligned(sizeof(double) * (size_t)(3 * z->n_w + z->n_g));              /* w, z_L, z_U, lam_g */
    n += aligned(sizeof(double) * (size_t)(2 * z->n_w + z->n_g));              /* plan, sol_lam_x, sol_lam_g */
    n += aligned(sizeof(double) * (size_t)(2 * z->n_w));                       /* lbw, ubw */
    n += aligned(sizeof(int) * (size_t)(2 * z->nnz_jac + 2 * z->nnz_hess));    /* triplets */
    n += aligned(sizeof(double *) * (size_t)z->sz_arg);
    n += aligned(sizeof(double *) * (size_t)z->sz_res);
    n += aligned(sizeof(qn_casadi_int) * (size_t)z->sz_iw);
    n += aligned(sizeof(double) * (size_t)z->sz_w);
    return n;
}

static void *carve(char **cursor, size_t bytes)
{
    void *p = *cursor;
    *cursor += aligned(bytes);
    return p;
}

static qn_solver *assign(void *block, const qn_sizes *z)
{
    char *c = block;
    qn_solver *s = carve(&c, sizeof(qn_solver));
    double *d;
    memset(s, 0, sizeof *s);
    s->sz = *z;
    s->p = carve(&c, sizeof(double) * (size_t)z->n_p);
    d = carve(&c, sizeof(double) * (size_t)(3 * z->n_w + z->n_g));
    s->w = d;
    s->z_L = d + z->n_w;
    s->z_U = d + 2 * z->n_w;
    s->lam_g = d + 3 * z->n_w;
    d = carve(&c, sizeof(double) * (size_t)(2 * z->n_w + z->n_g));
    s->plan = d;
    s->sol_lam_x = d + z->n_w;
    s->sol_lam_g = d + 2 * z->n_w;
    d = carve(&c, sizeof(double) * (size_t)(2 * z->n_w));
    s->lbw = d;
    s->ubw = d + z->n_w;
    s->jac_row = carve(&c, sizeof(int) * (size_t)(2 * z->nnz_jac + 2 * z->nnz_hess));
    s->jac_col = s->jac_row + z->nnz_jac;
    s->hess_row = s->jac_col + z->nnz_jac;
    s->hess_col = s->hess_row + z->nnz_hess;
    s->cas_arg = carve(&c, sizeof(double *) * (size_t)z->sz_arg);
    s->cas_res = carve(&c, sizeof(double *) * (size_t)z->sz_res);
    s->cas_iw = carve(&c, sizeof(qn_casadi_int) * (size_t)z->sz_iw);
    s->cas_w = carve(&c, sizeof(double) * (size_t)z->sz_w);
    if ((size_t)(c - (char *)block) != block_size(z)) /* the carving must use exactly the block */
        return NULL;
    return s;
}

/* ---- options ----------------------------------------------------------------------------- */

qn_status qn_options_default(const qn_problem *problem, qn_options *options)
{
    if (!problem || !options)
        return QN_ERR_NULL;
    *options = problem->default_options;
    return QN_OK;
}

static int options_valid(const qn_options *o)
{
    return isfinite(o->tol) && o->tol > 0 && o->max_iter >= 0 && isfinite(o->max_cpu_time)
        && o->max_cpu_time > 0 && isfinite(o->deadline_s) && o->deadline_s >= 0 && o->print_level >= 0
        && o->print_level <= QN_PRINT_LEVEL_MAX && isfinite(o->decrease_alpha) && o->decrease_alpha <= 1
        && (o->linear_solver == QN_LINEAR_SOLVER_LDL || o->linear_solver == QN_LINEAR_SOLVER_MUMPS
            || o->linear_solver == QN_LINEAR_SOLVER_BLOCK)
        && (o->disturbance_observer == 0 || o->disturbance_observer == 1);
}

/* The options of qn_options (applied at create and by qn_set_options). */
static int apply_solver_options(qn_solver *s)
{
    qn_ipopt *ip = s->ipopt;
    /* with a thread CPU clock the runtime enforces max_cpu_time (qn_iteration); Ipopt's own limit,
     * on the process's CPU time, stays as a backstop far beyond it */
    double ipopt_cpu = s->thread_clock ? 1e6 : s->options.max_cpu_time;
    return qn_ipopt_int_option(ip, "print_level", s->options.print_level)
        && qn_ipopt_num_option(ip, "tol", s->options.tol) && qn_ipopt_int_option(ip, "max_iter", s->options.max_iter)
        && qn_ipopt_num_option(ip, "max_cpu_time", ipopt_cpu);
}

/* The KKT solver, fixed for the solver's life (Ipopt builds it with the algorithm). LDL and the
 * block LDL^T go in through Ipopt's MA27 interface (kkt_ldl.c, kkt_block.c; ipopt_app.cpp picks
 * which); neither has a pivot threshold to raise, so asking for a higher pivot tolerance would only
 * repeat the same factorization: pivtolmax = pivtol says so to Ipopt. Their memory requests are
 * exact, so Ipopt's 5x safety factors are dropped. */
static int apply_linear_solver(qn_solver *s)
{
    qn_ipopt *ip = s->ipopt;
    if (s->options.linear_solver == QN_LINEAR_SOLVER_MUMPS)
        return qn_ipopt_str_option(ip, "linear_solver", "mumps");
    return qn_ipopt_str_option(ip, "linear_solver", "ma27") && qn_ipopt_num_option(ip, "ma27_pivtol", 1e-8)
        && qn_ipopt_num_option(ip, "ma27_pivtolmax", 1e-8) && qn_ipopt_num_option(ip, "ma27_liw_init_factor", 1.0)
        && qn_ipopt_num_option(ip, "ma27_la_init_factor", 1.0);
}

/* A table of the descriptor; 0 at the first option Ipopt refuses. */
static int apply_table(qn_ipopt *ip, const qn_ipopt_option *table, int n)
{
    int i, ok = 1;
    for (i = 0; ok && i < n; ++i) {
        const qn_ipopt_option *o = &table[i];
        if (!o->name)
            return 0;
        switch (o->kind) {
        case QN_IPOPT_STR: ok = o->str_value && qn_ipopt_str_option(ip, o->name, o->str_value); break;
        case QN_IPOPT_INT: ok = qn_ipopt_int_option(ip, o->name, o->int_value); break;
        case QN_IPOPT_NUM: ok = qn_ipopt_num_option(ip, o->name, o->num_value); break;
        default: ok = 0;
        }
    }
    return ok;
}

/* What a solve sets by how it starts (codegen/ocp.py START_OPTIONS). */
static int apply_start_options(qn_solver *s, int warm)
{
    const qn_problem *pr = s->problem;
    return warm ? apply_table(s->ipopt, pr->warm_ipopt_options, pr->n_warm_ipopt_options)
                : apply_table(s->ipopt, pr->cold_ipopt_options, pr->n_cold_ipopt_options);
}

/* Every option's return value is checked: any refusal is QN_ERR_OPTIONS. Both start tables are
 * tried here, so a solve never meets a refusal. */
static int apply_options(qn_solver *s)
{
    const qn_problem *pr = s->problem;
    qn_ipopt *ip = s->ipopt;
    /* no option file: a stray ipopt.opt in the working directory cannot change behaviour */
    return qn_ipopt_str_option(ip, "option_file_name", "")
        && qn_ipopt_str_option(ip, "sb", "yes") /* no banner: the library never prints at print_level 0 */
        && apply_table(ip, pr->ipopt_options, pr->n_ipopt_options) && apply_linear_solver(s)
        && apply_solver_options(s) && apply_start_options(s, 1) && apply_start_options(s, 0);
}

/* ---- create / free ----------------------------------------------------------------------- */

static void destroy(qn_solver *s)
{
    void *block;
    if (!s)
        return;
    if (s->ipopt)
        qn_ipopt_free(s->ipopt);
    block = s->own_block; /* NULL in the caller's memory (qn_create_in): theirs to keep */
    free(block);
}

static void reset_plan(qn_solver *s)
{
    static const double zero[QN_NX] = {0};
    s->warm = 0;
    s->have_previous = 0;
    qn_layout_initial_guess(&s->sz, zero, s->problem->u_init, s->lbw, s->ubw, s->plan);
}

/* The checks of every create: the problem against this runtime, the options (NULL: the problem's). */
static qn_status checked(const qn_problem *problem, const qn_options **options, qn_sizes *z)
{
    memset(z, 0, sizeof *z);
    if (!qn_check_problem(problem, z))
        return QN_ERR_PROBLEM;
    if (!*options)
        *options = &problem->default_options;
    return options_valid(*options) ? QN_OK : QN_ERR_OPTIONS;
}

/* A solver in `block` (block_size(z) bytes at an ALIGN boundary); own_block: the malloc'd block
 * that qn_free releases, or NULL for the caller's. On failure the block is left to the caller. */
static qn_status create_in(void *block, void *own_block, const qn_problem *problem, const qn_options *options,
                           const qn_sizes *z, qn_solver **solver)
{
    qn_solver *s = assign(block, z);
    qn_status rc;
    if (!s)
        return QN_ERR_ALLOC;
    s->own_block = own_block;
    s->problem = problem;
    s->options = *options;
    s->thread_clock = qn_thread_cpu_time() >= 0.0;
    /* the generated weights, T and model constants until qn_set_weights */
    memcpy(s->p + qn_layout_theta(z), problem->theta, QN_N_THETA * sizeof *s->p);
    memcpy(s->cold_start_gain, problem->cold_start_gain, sizeof s->cold_start_gain);
    memcpy(s->lbw, problem->lbw, sizeof(double) * (size_t)z->n_w);
    memcpy(s->ubw, problem->ubw, sizeof(double) * (size_t)z->n_w);
    qn_sparsity_triplets(problem->nlp_jac_g.sparsity_out(0), s->jac_row, s->jac_col);
    qn_sparsity_triplets(problem->nlp_hess_l.sparsity_out(0), s->hess_row, s->hess_col);
    reset_plan(s);
    rc = qn_ipopt_create(s, &s->ipopt);
    if (rc != QN_OK)
        return rc;
    if (!apply_options(s)) {
        qn_ipopt_free(s->ipopt);
        return QN_ERR_OPTIONS;
    }
    *solver = s;
    return QN_OK;
}

static qn_status create(const qn_problem *problem, const qn_options *options, qn_solver **solver)
{
    qn_sizes z;
    void *block;
    qn_status rc = checked(problem, &options, &z);
    if (rc != QN_OK)
        return rc;
    block = malloc(block_size(&z)); /* malloc's alignment is at least ALIGN on the targets we build for */
    if (!block)
        return QN_ERR_ALLOC;
    rc = create_in(block, block, problem, options, &z, solver);
    if (rc != QN_OK)
        free(block);
    return rc;
}

qn_status qn_create_status(const qn_problem *problem, const qn_options *options, qn_solver **solver)
{
    qn_status rc;
    if (!solver)
        return QN_ERR_NULL;
    *solver = NULL;
    if (!problem)
        return QN_ERR_NULL;
    qn_ipopt_lock();
    rc = create(problem, options, solver);
    qn_ipopt_unlock();
    return rc;
}

/* The caller's buffer may start anywhere: ALIGN - 1 bytes of slack let the block start aligned. */
qn_status qn_solver_size(const qn_problem *problem, const qn_options *options, size_t *bytes)
{
    qn_sizes z;
    qn_status rc;
    if (!problem || !bytes)
        return QN_ERR_NULL;
    rc = checked(problem, &options, &z);
    *bytes = rc == QN_OK ? block_size(&z) + ALIGN - 1 : 0;
    return rc;
}

qn_status qn_create_in(void *buf, size_t bytes, const qn_problem *problem, const qn_options *options,
                       qn_solver **solver)
{
    qn_sizes z;
    qn_status rc;
    char *block;
    if (!solver)
        return QN_ERR_NULL;
    *solver = NULL;
    if (!buf || !problem)
        return QN_ERR_NULL;
    rc = checked(problem, &options, &z);
    if (rc != QN_OK)
        return rc;
    if (bytes < block_size(&z) + ALIGN - 1)
        return QN_ERR_SIZE;
    block = (char *)buf + (ALIGN - (uintptr_t)buf % ALIGN) % ALIGN;
    qn_ipopt_lock();
    rc = create_in(block, NULL, problem, options, &z, solver);
    qn_ipopt_unlock();
    return rc;
}

qn_solver *qn_create(const qn_problem *problem, const qn_options *options)
{
    qn_solver *s = NULL;
    return qn_create_status(problem, options, &s) == QN_OK ? s : NULL;
}

void qn_free(qn_solver *s)
{
    if (!s)
        return;
    qn_ipopt_lock();
    destroy(s);
    qn_ipopt_unlock();
}

/* ---- solve ------------------------------------------------------------------------------- */

/* What a call that did not solve reports, until it knows more. */
static void clear_stats(qn_stats *st, const qn_solver *s)
{
    st->status = QN_OK;
    st->ipopt_status = QN_IPOPT_NOT_CALLED;
    st->iterations = 0;
    st->solve_time_s = 0.0;
    st->cost = NAN;
    st->consecutive_fallbacks = s ? s->consecutive_fallbacks : 0;
    st->decrease_ratio = NAN;
    st->decrease_ok = 0;
    st->message[0] = '\0';
    st->lock_wait_s = 0.0;
    st->primal_infeasibility = st->dual_infeasibility = NAN;
    st->kkt_ordering = QN_KKT_ORDERING_NONE;
    st->inertia_corrections = 0;
    if (s)
        memcpy(st->disturbance, s->observer.s + QN_OBSERVER_D, sizeof st->disturbance);
    else
        st->disturbance[0] = st->disturbance[1] = st->disturbance[2] = 0.0;
}

static void set_message(qn_stats *st, const char *a, const char *b)
{
    snprintf(st->message, sizeof st->message, "%s%s", a, b);
}

/* No new plan: advance the previous plan by one stage (so repeated failures walk along it; before
 * any plan it is the hover plan) and apply its first input, clipped to the input bounds. The
 * multipliers walk with the plan, and the next solve starts warm from where it has got to: a
 * budget below the cost of a cold start would otherwise never be met again once missed.
 * (codegen/reference.py CasadiController._fallback) */
static void fallback(qn_solver *s, double u0[QN_NU])
{
    ++s->consecutive_fallbacks;
    s->have_previous = 0;
    qn_layout_shift_primal(&s->sz, s->plan, s->plan);
    qn_layout_shift_primal(&s->sz, s->sol_lam_x, s->sol_lam_x);
    qn_layout_shift_constraints(&s->sz, s->sol_lam_g, s->sol_lam_g);
    qn_layout_first_input(&s->sz, s->plan, s->lbw, s->ubw, u0);
}

/* The starting point: the plan shifted by one stage with its multipliers (warm), or the model
 * rolled out from x0 (cold: no plan yet; cold_start.c). Bound multipliers are split from CasADi's
 * signed lam_x, as nlpsol does. */
static int starting_point(qn_solver *s, const double *x0)
{
    int i;
    if (s->warm) {
        qn_layout_shift_primal(&s->sz, s->plan, s->w);
        qn_layout_shift_primal(&s->sz, s->sol_lam_x, s->z_U);
        qn_layout_shift_constraints(&s->sz, s->sol_lam_g, s->lam_g);
        for (i = 0; i < s->sz.n_w; ++i) {
            double lam = s->z_U[i];
            s->z_L[i] = lam < 0 ? -lam : 0.0;
            s->z_U[i] = lam > 0 ? lam : 0.0;
        }
    } else {
        if (!qn_cold_start(s->problem, &s->sz, s->lbw, s->ubw, s->p, s->cold_start_gain, s->w)) /* overflowed */
            qn_layout_initial_guess(&s->sz, x0, s->problem->u_init, s->lbw, s->ubw, s->w);
        memset(s->z_L, 0, sizeof(double) * (size_t)s->sz.n_w);
        memset(s->z_U, 0, sizeof(double) * (size_t)s->sz.n_w);
        memset(s->lam_g, 0, sizeof(double) * (size_t)s->sz.n_g);
    }
    return apply_start_options(s, s->warm);
}

static void accept(qn_solver *s)
{
    int i;
    memcpy(s->plan, s->w, sizeof(double) * (size_t)s->sz.n_w);
    memcpy(s->sol_lam_g, s->lam_g, sizeof(double) * (size_t)s->sz.n_g);
    for (i = 0; i < s->sz.n_w; ++i)
        s->sol_lam_x[i] = s->z_U[i] - s->z_L[i];
    s->warm = 1;
    s->consecutive_fallbacks = 0;
}

/* (9) online: the decrease of V_N since the previous solved call against its running cost; then
 * this call's V_N and l(x0, u0) become the previous (node 0 of p holds this call's reference). */
static void monitor_decrease(qn_solver *s, const double *x0, const double *u0, qn_stats *st)
{
    double l;
    if (s->have_previous && s->previous_stage_cost > 0) {
        st->decrease_ratio = (s->previous_cost - s->obj) / s->previous_stage_cost;
        st->decrease_ok = st->decrease_ratio >= s->options.decrease_alpha;
    }
    s->have_previous = qn_eval_stage_cost(s, x0, u0, s->p + QN_NX, &l) && isfinite(l);
    s->previous_cost = s->obj;
    s->previous_stage_cost = l;
}

/* One solve inside the Ipopt lock, from checked input (p and the observer's d already set), until
 * `deadline` (monotonic clock). */
static void solve(qn_solver *s, const double *x0, double deadline, double *u0, qn_stats *st)
{
    int ipopt_status;
    if (!starting_point(s, x0)) {
        st->status = QN_ERR_OPTIONS;
        set_message(st, "Ipopt refused a start option", "");
        return;
    }
    s->iterations = s->inertia_corrections = 0;
    s->primal_infeasibility = s->dual_infeasibility = NAN;
    qn_kkt_set_last_ordering(-1);
    s->cpu_exceeded = s->deadline_passed = 0;
    s->cpu_start = qn_thread_cpu_time();
    s->deadline = deadline;
    ipopt_status = qn_ipopt_solve(s->ipopt);
    st->ipopt_status = ipopt_status;
    st->iterations = s->iterations;
    if (s->options.linear_solver == QN_LINEAR_SOLVER_MUMPS)
        s->kkt_ordering = QN_KKT_ORDERING_MUMPS;
    else if (qn_kkt_last_ordering() >= 0) /* else Ipopt kept this solver's last analysis */
        s->kkt_ordering = qn_kkt_last_ordering() ? QN_KKT_ORDERING_STAGE : QN_KKT_ORDERING_AMD;
    st->kkt_ordering = s->kkt_ordering;
    st->inertia_corrections = s->inertia_corrections;
    st->primal_infeasibility = s->primal_infeasibility;
    st->dual_infeasibility = s->dual_infeasibility;
    st->status = qn_status_from_ipopt(ipopt_status);
    set_message(st, qn_ipopt_status_string(ipopt_status), "");
    if (s->deadline_passed && ipopt_status == User_Requested_Stop) {
        st->status = QN_FALLBACK_DEADLINE;
        set_message(st, "User_Requested_Stop: the deadline passed (deadline_s or qn_solve_until; wall clock)", "");
    } else if (s->cpu_exceeded && ipopt_status == User_Requested_Stop) {
        st->status = QN_FALLBACK_CPU_TIME;
        set_message(st, "User_Requested_Stop: max_cpu_time exceeded on this thread", "");
    }
    if (st->status == QN_OK || st->status == QN_ACCEPTABLE) {
        accept(s);
        qn_layout_first_input(&s->sz, s->w, s->lbw, s->ubw, u0);
        st->cost = s->obj;
        monitor_decrease(s, x0, u0, st);
    } else {
        fallback(s, u0);
    }
    qn_observer_applied(s, x0, u0);
}

/* Every solve: the clock starts at entry, so the deadline (options.deadline_s after it, or the
 * caller's absolute `until`, whichever comes first) counts the wait for the Ipopt lock too; a solve
 * whose deadline passes while it waits falls back without entering Ipopt. */
static qn_status solve_call(qn_solver *s, const double *x0, const double *refs, int n_refs, double until,
                            double *u0, qn_stats *stats)
{
    qn_stats local;
    qn_stats *st = stats ? stats : &local;
    double t0 = qn_monotonic_time(), deadline;
    clear_stats(st, s);
    if (!s || !x0 || !refs || !u0) {
        st->status = QN_ERR_NULL;
        set_message(st, "NULL argument to qn_solve", "");
    } else if (!qn_layout_all_finite(x0, QN_NX) || !qn_layout_all_finite(refs, n_refs * QN_NX) || isnan(until)) {
        qn_observer_skipped(s);
        fallback(s, u0);
        st->status = QN_ERR_BAD_INPUT;
        set_message(st, "NaN or Inf in x0 or x_ref, or a NaN deadline; Ipopt not called", "");
    } else {
        qn_layout_parameters(&s->sz, x0, refs, n_refs, s->p);
        qn_observer_measure(s, x0); /* d of this solve, into theta */
        memcpy(st->disturbance, s->observer.s + QN_OBSERVER_D, sizeof st->disturbance);
        deadline = s->options.deadline_s > 0 ? t0 + s->options.deadline_s : INFINITY;
        if (until < deadline)
            deadline = until;
        if (!qn_ipopt_lock_until(deadline)) {
            st->lock_wait_s = qn_monotonic_time() - t0;
            fallback(s, u0);
            qn_observer_applied(s, x0, u0);
            st->status = QN_FALLBACK_DEADLINE;
            set_message(st, "the deadline passed while waiting for the Ipopt lock; Ipopt not called", "");
        } else {
            st->lock_wait_s = qn_monotonic_time() - t0;
            solve(s, x0, deadline, u0, st);
            qn_ipopt_unlock();
        }
    }
    st->consecutive_fallbacks = s ? s->consecutive_fallbacks : 0;
    st->solve_time_s = qn_monotonic_time() - t0;
    return st->status;
}

qn_status qn_solve(qn_solver *s, const double x0[QN_NX], const double x_ref[QN_NX], double u0[QN_NU],
                   qn_stats *stats)
{
    return solve_call(s, x0, x_ref, 1, INFINITY, u0, stats);
}

qn_status qn_solve_until(qn_solver *s, const double x0[QN_NX], const double x_ref[QN_NX], double deadline_monotonic_s,
                         double u0[QN_NU], qn_stats *stats)
{
    return solve_call(s, x0, x_ref, 1, deadline_monotonic_s, u0, stats);
}

qn_status qn_solve_tracking(qn_solver *s, const double x0[QN_NX], const double *x_ref_traj, int n_nodes,
                            double u0[QN_NU], qn_stats *stats)
{
    if (s && n_nodes != s->sz.horizon + 1) {
        if (stats) {
            clear_stats(stats, s);
            stats->status = QN_ERR_SIZE;
            snprintf(stats->message, sizeof stats->message, "x_ref_traj has %d nodes, the horizon needs %d",
                     n_nodes, s->sz.horizon + 1);
        }
        return QN_ERR_SIZE;
    }
    return solve_call(s, x0, x_ref_traj, s ? s->sz.horizon + 1 : 1, INFINITY, u0, stats);
}

/* ---- state and getters ------------------------------------------------------------------- */

qn_status qn_reset_warm_start(qn_solver *s)
{
    if (!s)
        return QN_ERR_NULL;
    reset_plan(s);
    qn_observer_reset(&s->observer);
    return QN_OK;
}

qn_status qn_set_disturbance(qn_solver *s, const double d[3])
{
    double bounded[3];
    if (!s || !d)
        return QN_ERR_NULL;
    if (!qn_layout_all_finite(d, 3) || !qn_observer_bound(s, d, bounded) || !qn_layout_all_finite(bounded, 3))
        return QN_ERR_BAD_INPUT;
    memcpy(s->observer.s + QN_OBSERVER_D, bounded, sizeof bounded);
    return QN_OK;
}

qn_status qn_get_predicted_states(const qn_solver *s, double *x_traj, int n_nodes)
{
    int k;
    if (!s || !x_traj)
        return QN_ERR_NULL;
    if (n_nodes < s->sz.horizon + 1)
        return QN_ERR_SIZE;
    for (k = 0; k <= s->sz.horizon; ++k)
        memcpy(x_traj + k * QN_NX, s->plan + qn_layout_x(&s->sz, k), QN_NX * sizeof *x_traj);
    return QN_OK;
}

qn_status qn_get_predicted_inputs(const qn_solver *s, double *u_traj, int n_stages)
{
    int k;
    if (!s || !u_traj)
        return QN_ERR_NULL;
    if (n_stages < s->sz.horizon)
        return QN_ERR_SIZE;
    for (k = 0; k < s->sz.horizon; ++k)
        memcpy(u_traj + k * QN_NU, s->plan + qn_layout_u(&s->sz, k), QN_NU * sizeof *u_traj);
    return QN_OK;
}

int qn_horizon(const qn_solver *s) { return s ? s->sz.horizon : -1; }

const qn_problem *qn_get_problem(const qn_solver *s) { return s ? s->problem : NULL; }

qn_status qn_get_options(const qn_solver *s, qn_options *options)
{
    if (!s || !options)
        return QN_ERR_NULL;
    *options = s->options;
    return QN_OK;
}

qn_status qn_set_options(qn_solver *s, const qn_options *options)
{
    qn_options previous;
    qn_status rc = QN_OK;
    if (!s || !options)
        return QN_ERR_NULL;
    if (!options_valid(options) || options->linear_solver != s->options.linear_solver)
        return QN_ERR_OPTIONS;
    qn_ipopt_lock();
    previous = s->options;
    s->options = *options;
    if (!apply_solver_options(s)) {
        s->options = previous;
        apply_solver_options(s);
        rc = QN_ERR_OPTIONS;
    }
    qn_ipopt_unlock();
    return rc;
}

/* ---- weights ------------------------------------------------------------------------------ */

static double *theta(const qn_solver *s) { return s->p + qn_layout_theta(&s->sz); }

qn_status qn_set_weights(qn_solver *s, const double q[QN_NX], const double r[QN_NU])
{
    double P[QN_NX * QN_NX], K[QN_NU * QN_NX], *th;
    if (!s || !q || !r)
        return QN_ERR_NULL;
    if (qn_weights_refused(s->problem, q, r, P, K, NULL))
        return QN_ERR_WEIGHTS;
    th = theta(s);
    memcpy(th + QN_THETA_Q, q, QN_NX * sizeof *th);
    memcpy(th + QN_THETA_R, r, QN_NU * sizeof *th);
    if (s->problem->controller == QN_CONTROLLER_TERMINAL)
        memcpy(th + QN_THETA_T, P, sizeof P);
    memcpy(s->cold_start_gain, K, sizeof K);
    s->have_previous = 0; /* V_N of the old weights is another OCP's */
    return QN_OK;
}

qn_status qn_get_weights(const qn_solver *s, double q[QN_NX], double r[QN_NU])
{
    if (!s || !q || !r)
        return QN_ERR_NULL;
    memcpy(q, theta(s) + QN_THETA_Q, QN_NX * sizeof *q);
    memcpy(r, theta(s) + QN_THETA_R, QN_NU * sizeof *r);
    return QN_OK;
}

qn_status qn_get_terminal_weight(const qn_solver *s, double T[QN_NX * QN_NX])
{
    if (!s || !T)
        return QN_ERR_NULL;
    memcpy(T, theta(s) + QN_THETA_T, QN_NX * QN_NX * sizeof *T);
    return QN_OK;
}
