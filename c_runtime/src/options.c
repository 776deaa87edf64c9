/* The solver's options: their checks, the defaults of the descriptor, and what they set in Ipopt
 * (at create, by qn_set_options, and the start tables of every solve). */
#include <math.h>

#include "internal.h"

qn_status qn_options_default(const qn_problem *problem, qn_options *options)
{
    if (!problem || !options)
        return QN_ERR_NULL;
    *options = problem->default_options;
    return QN_OK;
}

int qn_options_valid(const qn_options *o)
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
    /* the runtime enforces max_cpu_time (qn_iteration, on its own clocks); Ipopt's own limit, on
     * Ipopt's CpuTime (the monotonic clock where ipopt_clock.cpp is built in), is off: 3.11 checks
     * only limits below 999999 s */
    return qn_ipopt_int_option(ip, "print_level", s->options.print_level)
        && qn_ipopt_num_option(ip, "tol", s->options.tol) && qn_ipopt_int_option(ip, "max_iter", s->options.max_iter)
        && qn_ipopt_num_option(ip, "max_cpu_time", 1e6);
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
int qn_apply_start_options(qn_solver *s, int warm)
{
    const qn_problem *pr = s->problem;
    return warm ? apply_table(s->ipopt, pr->warm_ipopt_options, pr->n_warm_ipopt_options)
                : apply_table(s->ipopt, pr->cold_ipopt_options, pr->n_cold_ipopt_options);
}

/* Every option's return value is checked: any refusal is QN_ERR_OPTIONS. Both start tables are
 * tried here, so a solve never meets a refusal. */
int qn_apply_options(qn_solver *s)
{
    const qn_problem *pr = s->problem;
    qn_ipopt *ip = s->ipopt;
    /* no option file: a stray ipopt.opt in the working directory cannot change behaviour */
    return qn_ipopt_str_option(ip, "option_file_name", "")
        && qn_ipopt_str_option(ip, "sb", "yes") /* no banner: the library never prints at print_level 0 */
        && apply_table(ip, pr->ipopt_options, pr->n_ipopt_options) && apply_linear_solver(s)
        && apply_solver_options(s) && qn_apply_start_options(s, 1) && qn_apply_start_options(s, 0);
}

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
    if (!qn_options_valid(options) || options->linear_solver != s->options.linear_solver)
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
