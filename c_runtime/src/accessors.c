/* The solver's state between solves: the warm start and plan (reset, read), the disturbance
 * estimate (set), and what the solver was created with. */
#include <string.h>

#include "internal.h"

qn_status qn_reset_warm_start(qn_solver *s)
{
    if (!s)
        return QN_ERR_NULL;
    qn_reset_plan(s);
    qn_observer_reset(&s->observer);
    return QN_OK;
}

qn_status qn_set_disturbance(qn_solver *s, const double d[3])
{
    if (!s || !d)
        return QN_ERR_NULL;
    return qn_observer_set(s, d) ? QN_OK : QN_ERR_BAD_INPUT;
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
