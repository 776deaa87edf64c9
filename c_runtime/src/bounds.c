/* The input bounds in effect (qn_set_input_bounds): the descriptor's bounds on w, with the inputs of
 * every stage replaced; Ipopt, the cold start and the fallback read the solver's copy. */
#include <math.h>
#include <string.h>

#include "internal.h"

/* Finite, within the generated bounds (the airframe's), and the hover input strictly inside: the
 * equilibrium stays an interior point of the inputs, as the numeric certificate's LQR near hover
 * and the cold start's feedback assume. */
static int input_bounds_valid(const qn_solver *s, const double lo[QN_NU], const double hi[QN_NU])
{
    const qn_problem *pr = s->problem;
    int i;
    for (i = 0; i < QN_NU; ++i)
        if (!(isfinite(lo[i]) && isfinite(hi[i]) && lo[i] >= pr->lbw[qn_layout_u(&s->sz, 0) + i]
              && hi[i] <= pr->ubw[qn_layout_u(&s->sz, 0) + i] && lo[i] < pr->u_init[i] && pr->u_init[i] < hi[i]))
            return 0;
    return 1;
}

qn_status qn_set_input_bounds(qn_solver *s, const double lo[QN_NU], const double hi[QN_NU])
{
    int k, i;
    if (!s || !lo || !hi)
        return QN_ERR_NULL;
    if (!input_bounds_valid(s, lo, hi))
        return QN_ERR_BOUNDS;
    for (k = 0; k < s->sz.horizon; ++k)
        for (i = 0; i < QN_NU; ++i) {
            s->lbw[qn_layout_u(&s->sz, k) + i] = lo[i];
            s->ubw[qn_layout_u(&s->sz, k) + i] = hi[i];
        }
    ++s->bounds_version;
    /* the plan's inputs into the new bounds: the fallback applies them, the warm start starts there */
    qn_layout_clip(&s->sz, s->lbw, s->ubw, s->plan);
    qn_observer_rebound(s); /* the estimate's equilibrium inside the new bounds too */
    return QN_OK;
}

qn_status qn_get_input_bounds(const qn_solver *s, double lo[QN_NU], double hi[QN_NU])
{
    if (!s || !lo || !hi)
        return QN_ERR_NULL;
    memcpy(lo, s->lbw + qn_layout_u(&s->sz, 0), QN_NU * sizeof *lo);
    memcpy(hi, s->ubw + qn_layout_u(&s->sz, 0), QN_NU * sizeof *hi);
    return QN_OK;
}
