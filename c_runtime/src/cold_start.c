/* A cold solve's starting point (no plan to shift): the model (11) rolled out from x0 under the
 * linear feedback u_k = u_init - K (X_k - x_ref_k), clipped to the input bounds, then every node
 * clipped to the state bounds. K is the LQR gain of (11) at hover with the weights in effect
 * (the descriptor's, or riccati.c's after qn_set_weights): a plan that already heads for the reference, dynamically consistent but for the clipped
 * states, where x0 held on every node made Ipopt find the whole maneuver (codegen/ocp.py
 * Ocp.cold_start computes the same, sum for sum). */
#include <string.h>

#include "internal.h"

int qn_cold_start(const qn_problem *pr, const qn_sizes *sz, const double *lbw, const double *ubw, const double *p,
                  const double *K, double *w)
{
    int k, i, j;
    memcpy(w + qn_layout_x(sz, 0), p + sz->lay.p_x0, QN_NX * sizeof *w); /* the descriptor's layout */
    for (k = 0; k < sz->horizon; ++k) {
        const double *x = w + qn_layout_x(sz, k), *ref = p + sz->lay.p_ref + k * QN_NX;
        double *u = w + qn_layout_u(sz, k);
        for (i = 0; i < QN_NU; ++i) {
            double acc = 0.0;
            for (j = 0; j < QN_NX; ++j)
                acc += K[i * QN_NX + j] * (x[j] - ref[j]);
            u[i] = qn_clip(pr->u_init[i] - acc, lbw[qn_layout_u(sz, k) + i], ubw[qn_layout_u(sz, k) + i]);
        }
        if (qn_eval_dynamics(pr, x, u, w + qn_layout_x(sz, k + 1)) != QN_OK)
            return 0;
    }
    qn_layout_clip(sz, lbw, ubw, w);
    return 1;
}
