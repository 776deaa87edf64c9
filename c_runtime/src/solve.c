/* The solve: check the input, build p, the starting point (warm or cold), Ipopt, the result;
 * the fallback when it did not solve, and the online check of (9). Reads like the controller. */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include <IpReturnCodes.h>

#include "internal.h"
#include "kkt_ldl.h"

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
    qn_observer_estimate(s, st->disturbance, st->attitude_bias);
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
    return qn_apply_start_options(s, s->warm);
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
    qn_layout_kkt(&s->sz, s->kkt_work);
    s->cpu_exceeded = s->deadline_passed = 0;
    s->cpu_start_wall = qn_monotonic_time();
    s->cpu_start = qn_solve_cpu_time(s);
    s->deadline = deadline;
    ipopt_status = qn_ipopt_solve(s->ipopt);
    qn_kkt_use_stages(NULL);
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
        set_message(st, s->thread_clock ? "User_Requested_Stop: max_cpu_time exceeded on this thread"
                                        : "User_Requested_Stop: max_cpu_time exceeded (process CPU time: no thread clock)", "");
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
        qn_observer_measure(s, x0); /* d and b of this solve, into theta */
        qn_observer_estimate(s, st->disturbance, st->attitude_bias);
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

qn_status qn_solve_tracking_until(qn_solver *s, const double x0[QN_NX], const double *x_ref_traj, int n_nodes,
                                  double deadline_monotonic_s, double u0[QN_NU], qn_stats *stats)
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
    return solve_call(s, x0, x_ref_traj, s ? s->sz.horizon + 1 : 1, deadline_monotonic_s, u0, stats);
}

qn_status qn_solve_tracking(qn_solver *s, const double x0[QN_NX], const double *x_ref_traj, int n_nodes,
                            double u0[QN_NU], qn_stats *stats)
{
    return qn_solve_tracking_until(s, x0, x_ref_traj, n_nodes, INFINITY, u0, stats);
}
