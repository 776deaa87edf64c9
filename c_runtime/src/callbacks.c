/* The NLP's functions for Ipopt (ipopt_app.cpp) over the generated CasADi functions, and the checks
 * that the generated functions have the shapes the descriptor announces. */
#define _POSIX_C_SOURCE 199309L
#include <stddef.h>
#include <time.h>

#include "internal.h"

/* ---- CasADi's compressed column storage: [nrow, ncol, colind[ncol+1], row[nnz]], or
 *      [nrow, ncol, 1] for a dense matrix ------------------------------------------------------ */

static int sp_dense(const qn_casadi_int *sp) { return sp[2] == 1; }

static int sp_nnz(const qn_casadi_int *sp)
{
    return sp_dense(sp) ? (int)(sp[0] * sp[1]) : (int)sp[2 + sp[1]];
}

static int is_dense_vector(const qn_casadi_int *sp, int n)
{
    return sp != NULL && sp[0] == n && sp[1] == 1 && sp_nnz(sp) == n;
}

/* Triplets (0-based) of the nonzeros in CasADi's order, which is the order of the values. */
void qn_sparsity_triplets(const qn_casadi_int *sp, int *row, int *col)
{
    qn_casadi_int j, el, nrow = sp[0], ncol = sp[1];
    if (sp_dense(sp)) {
        for (j = 0; j < ncol; ++j)
            for (el = 0; el < nrow; ++el) {
                row[j * nrow + el] = (int)el;
                col[j * nrow + el] = (int)j;
            }
        return;
    }
    for (j = 0; j < ncol; ++j)
        for (el = sp[2 + j]; el < sp[2 + j + 1]; ++el) {
            row[el] = (int)sp[2 + ncol + 1 + el];
            col[el] = (int)j;
        }
}

static int lower_triangular(const qn_casadi_int *sp)
{
    qn_casadi_int j, el, ncol = sp[1];
    if (sp_dense(sp))
        return sp[0] == 1 && ncol == 1;
    for (j = 0; j < ncol; ++j)
        for (el = sp[2 + j]; el < sp[2 + j + 1]; ++el)
            if (sp[2 + ncol + 1 + el] < j)
                return 0;
    return 1;
}

static void grow(int *acc, qn_casadi_int v)
{
    if ((int)v > *acc)
        *acc = (int)v;
}

/* Arity and input shapes of one generated function; grows the shared work sizes. */
static int check_function(const qn_function *f, int n_in, const int *in_sizes, qn_sizes *sz)
{
    qn_casadi_int a = 0, r = 0, iw = 0, w = 0;
    int i;
    if (!f->eval || !f->work || !f->n_in || !f->n_out || !f->sparsity_in || !f->sparsity_out)
        return 0;
    if (f->n_in() != n_in || f->n_out() != 1 || f->work(&a, &r, &iw, &w) != 0)
        return 0;
    for (i = 0; i < n_in; ++i)
        if (!is_dense_vector(f->sparsity_in(i), in_sizes[i]))
            return 0;
    grow(&sz->sz_arg, a);
    grow(&sz->sz_res, r);
    grow(&sz->sz_iw, iw);
    grow(&sz->sz_w, w);
    return 1;
}

int qn_check_problem(const qn_problem *pr, qn_sizes *sz)
{
    const qn_casadi_int *jac, *hess;
    int wp[2], wpol[4], xut[3], xurt[4], obs[7], bound[4];
    if (pr->abi_version != QN_ABI_VERSION || pr->nx != QN_NX || pr->nu != QN_NU || pr->horizon < 1)
        return 0;
    if (pr->n_theta != QN_N_THETA || !qn_layout_valid(pr))
        return 0;
    if (!pr->lbw || !pr->ubw || !pr->lbg || !pr->ubg || !pr->u_init || !pr->cold_start_gain || !pr->theta
        || !pr->hover_a || !pr->hover_b || !pr->weight_limit_gain || !pr->certificate_method || !pr->observer_noise
        || (pr->n_ipopt_options > 0 && !pr->ipopt_options)
        || (pr->n_cold_ipopt_options > 0 && !pr->cold_ipopt_options)
        || (pr->n_warm_ipopt_options > 0 && !pr->warm_ipopt_options))
        return 0;
    sz->n_w = pr->n_w;
    sz->n_g = pr->n_g;
    sz->n_p = pr->n_p;
    sz->horizon = pr->horizon;
    sz->lay = pr->layout;
    sz->sz_arg = sz->sz_res = sz->sz_iw = sz->sz_w = 0;
    wp[0] = pr->n_w;
    wp[1] = pr->n_p;
    wpol[0] = pr->n_w;
    wpol[1] = pr->n_p;
    wpol[2] = 1;
    wpol[3] = pr->n_g;
    xut[0] = xurt[0] = QN_NX;
    xut[1] = xurt[1] = QN_NU;
    xut[2] = xurt[3] = QN_N_THETA;
    xurt[2] = QN_NX;
    obs[0] = QN_OBSERVER_STATE;
    obs[1] = obs[2] = QN_NX;
    obs[3] = QN_NU;
    obs[4] = QN_N_THETA;
    obs[5] = QN_OBSERVER_NOISE;
    obs[6] = 1;
    bound[0] = QN_OBSERVER_ESTIMATE;
    bound[1] = bound[2] = QN_OBSERVER_BOUNDS;
    bound[3] = QN_N_THETA;
    if (!check_function(&pr->nlp_f, 2, wp, sz) || !check_function(&pr->nlp_grad_f, 2, wp, sz)
        || !check_function(&pr->nlp_g, 2, wp, sz) || !check_function(&pr->nlp_jac_g, 2, wp, sz)
        || !check_function(&pr->nlp_hess_l, 4, wpol, sz) || !check_function(&pr->dyn_disc, 3, xut, sz)
        || !check_function(&pr->stage_cost, 4, xurt, sz) || !check_function(&pr->observer_step, 7, obs, sz)
        || !check_function(&pr->disturbance_bound, 4, bound, sz))
        return 0;
    /* Ipopt wants dense f, grad_f, g and x_next; triplets for the Jacobian and the Hessian */
    if (!is_dense_vector(pr->nlp_f.sparsity_out(0), 1) || !is_dense_vector(pr->nlp_grad_f.sparsity_out(0), pr->n_w)
        || !is_dense_vector(pr->nlp_g.sparsity_out(0), pr->n_g) || !is_dense_vector(pr->dyn_disc.sparsity_out(0), QN_NX)
        || !is_dense_vector(pr->stage_cost.sparsity_out(0), 1)
        || !is_dense_vector(pr->observer_step.sparsity_out(0), QN_OBSERVER_STATE)
        || !is_dense_vector(pr->disturbance_bound.sparsity_out(0), QN_OBSERVER_ESTIMATE))
        return 0;
    jac = pr->nlp_jac_g.sparsity_out(0);
    hess = pr->nlp_hess_l.sparsity_out(0);
    if (!jac || jac[0] != pr->n_g || jac[1] != pr->n_w || !hess || hess[0] != pr->n_w || hess[1] != pr->n_w
        || !lower_triangular(hess))
        return 0;
    sz->nnz_jac = sp_nnz(jac);
    sz->nnz_hess = sp_nnz(hess);
    if (sz->sz_arg < 7)
        sz->sz_arg = 7; /* the most arguments the runtime passes (observer_step) */
    if (sz->sz_res < 1)
        sz->sz_res = 1;
    return 1;
}

/* ---- the NLP's functions ------------------------------------------------------------------- */

static int call(qn_solver *s, const qn_function *f, const double *w, double *out)
{
    s->cas_arg[0] = w;
    s->cas_arg[1] = s->p;
    s->cas_res[0] = out;
    return f->eval(s->cas_arg, s->cas_res, s->cas_iw, s->cas_w, 0) == 0;
}

int qn_eval_f(qn_solver *s, const double *w, double *f) { return call(s, &s->problem->nlp_f, w, f); }

int qn_eval_grad_f(qn_solver *s, const double *w, double *grad_f)
{
    return call(s, &s->problem->nlp_grad_f, w, grad_f);
}

int qn_eval_g(qn_solver *s, const double *w, double *g) { return call(s, &s->problem->nlp_g, w, g); }

int qn_eval_jac_g(qn_solver *s, const double *w, double *values)
{
    return call(s, &s->problem->nlp_jac_g, w, values);
}

int qn_eval_hess_l(qn_solver *s, const double *w, double obj_factor, const double *lam_g, double *values)
{
    s->cas_arg[0] = w;
    s->cas_arg[1] = s->p;
    s->cas_arg[2] = &obj_factor;
    s->cas_arg[3] = lam_g;
    s->cas_res[0] = values;
    return s->problem->nlp_hess_l.eval(s->cas_arg, s->cas_res, s->cas_iw, s->cas_w, 0) == 0;
}

int qn_eval_stage_cost(qn_solver *s, const double *x, const double *u, const double *x_ref, double *l)
{
    s->cas_arg[0] = x;
    s->cas_arg[1] = u;
    s->cas_arg[2] = x_ref;
    s->cas_arg[3] = s->p + qn_layout_theta(&s->sz);
    s->cas_res[0] = l;
    return s->problem->stage_cost.eval(s->cas_arg, s->cas_res, s->cas_iw, s->cas_w, 0) == 0;
}

double qn_thread_cpu_time(void)
{
#ifdef CLOCK_THREAD_CPUTIME_ID
    struct timespec t;
    if (clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t) == 0)
        return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
#endif
    return -1.0;
}

/* where there is no thread CPU clock, the process's CPU time (every thread's; C's clock()) */
double qn_solve_cpu_time(const qn_solver *s)
{
    return s->thread_clock ? qn_thread_cpu_time() : (double)clock() / CLOCKS_PER_SEC;
}

double qn_monotonic_time(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

/* Once per iteration (Ipopt calls it after its initialization too, before the first step): count
 * it, and stop when this solve's wall-clock deadline has passed or it has used its CPU time.
 * Ipopt 3.11's own max_cpu_time counts the CPU time of every thread of the process, so a busy
 * thread elsewhere in the firmware would end solves early; and it reads Ipopt's CpuTime, which
 * ipopt_clock.cpp makes the monotonic clock. A thread cannot run for longer than the wall clock
 * has advanced, so until half the budget has passed on the monotonic clock (read in user space)
 * the budget cannot be spent and the thread CPU clock (a system call, 0.4-1 us here) is not read:
 * the same verdicts, one CPU clock read per solve instead of one per iteration. The process's CPU
 * time (no thread clock) counts every thread and can outrun the wall clock: read every time. */
int qn_iteration(qn_solver *s, int iter_count, double regularization)
{
    double now = qn_monotonic_time();
    s->iterations = iter_count;
    s->inertia_corrections += iter_count > 0 && regularization > 0;
    if (now > s->deadline) {
        s->deadline_passed = 1;
        return 0; /* Ipopt returns User_Requested_Stop */
    }
    if (s->thread_clock && now - s->cpu_start_wall < 0.5 * s->options.max_cpu_time)
        return 1;
    if (qn_solve_cpu_time(s) - s->cpu_start > s->options.max_cpu_time) {
        s->cpu_exceeded = 1;
        return 0;
    }
    return 1;
}
