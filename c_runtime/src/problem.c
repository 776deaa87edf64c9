/* What a descriptor answers without a solver: its identity and certificate (qn_get_problem_info)
 * and its Euler model (11) (qn_eval_dynamics, for plants, examples and the cold start). */
#include "internal.h"

qn_status qn_get_problem_info(const qn_problem *problem, qn_problem_info *info)
{
    if (!problem || !info)
        return QN_ERR_NULL;
    if (problem->abi_version != QN_ABI_VERSION)
        return QN_ERR_PROBLEM;
    info->name = problem->name;
    info->controller_name = problem->controller_name;
    info->config_digest = problem->config_digest;
    info->horizon = problem->horizon;
    info->delta = problem->delta;
    info->certificate_method = problem->certificate_method;
    info->alpha_N = problem->alpha_N;
    info->stabilizing_horizon = problem->stabilizing_horizon;
    info->certified_stable = problem->certified_stable;
    return QN_OK;
}

/* ---- the Euler model, for plants and examples --------------------------------------------- */

#define DYN_WORK 64 /* the Euler model needs far less; a larger one is QN_ERR_PROBLEM */

qn_status qn_eval_dynamics(const qn_problem *problem, const double x[QN_NX], const double u[QN_NU],
                           double x_next[QN_NX])
{
    const double *arg[DYN_WORK];
    double *res[DYN_WORK];
    qn_casadi_int iw[DYN_WORK];
    double w[DYN_WORK];
    qn_casadi_int sz_arg = 0, sz_res = 0, sz_iw = 0, sz_w = 0;
    const qn_function *f;
    if (!problem || !x || !u || !x_next)
        return QN_ERR_NULL;
    if (problem->abi_version != QN_ABI_VERSION)
        return QN_ERR_PROBLEM; /* another ABI's descriptor: dyn_disc is not where this one reads it */
    f = &problem->dyn_disc;
    if (!f->eval || !f->work || f->work(&sz_arg, &sz_res, &sz_iw, &sz_w) != 0 || sz_arg > DYN_WORK
        || sz_res > DYN_WORK || sz_iw > DYN_WORK || sz_w > DYN_WORK || problem->nx != QN_NX || problem->nu != QN_NU
        || !problem->theta)
        return QN_ERR_PROBLEM;
    if (!qn_layout_all_finite(x, QN_NX) || !qn_layout_all_finite(u, QN_NU))
        return QN_ERR_BAD_INPUT;
    arg[0] = x;
    arg[1] = u;
    arg[2] = problem->theta; /* the generated model constants (qn_set_weights changes only weights) */
    res[0] = x_next;
    return f->eval(arg, res, iw, w, 0) == 0 ? QN_OK : QN_ERR_PROBLEM;
}
