/* Indexing of the decision vector, parameters and multipliers; the warm-start shift.
 * Mirrors codegen/ocp.py Layout (emit.py stops code generation if that layout ever changes):
 *   w = [X_0, U_0, X_1, U_1, ..., X_{N-1}, U_{N-1}, X_N], stage = QN_NX + QN_NU
 *   g = [X_0 - x0, X_{k+1} - f_delta(X_k, U_k)]
 *   p = [x0, x_ref_0, ..., x_ref_N, theta]; a solve writes the head, theta stays */
#include <math.h>
#include <string.h>

#include "internal.h"

#define STAGE (QN_NX + QN_NU)

int qn_layout_x(int k) { return k * STAGE; }

int qn_layout_u(int k) { return k * STAGE + QN_NX; }

int qn_layout_theta(const qn_sizes *sz) { return (sz->horizon + 2) * QN_NX; }

void qn_layout_parameters(const qn_sizes *sz, const double *x0, const double *refs, int n_refs, double *p)
{
    int k;
    memcpy(p, x0, QN_NX * sizeof *p);
    for (k = 0; k <= sz->horizon; ++k) {
        const double *ref = n_refs == 1 ? refs : refs + k * QN_NX; /* one reference, or one per node */
        memcpy(p + (k + 1) * QN_NX, ref, QN_NX * sizeof *p);
    }
}

double qn_clip(double v, double lo, double hi)
{
    return v < lo ? lo : (v > hi ? hi : v);
}

void qn_layout_clip(const qn_sizes *sz, const double *lbw, const double *ubw, double *w)
{
    int i;
    for (i = 0; i < sz->n_w; ++i)
        w[i] = qn_clip(w[i], lbw[i], ubw[i]);
}

/* Cold start (ocp.Ocp.initial_guess): x0 on every node, u_init on every input, within bounds. */
void qn_layout_initial_guess(const qn_sizes *sz, const double *x0, const double *u_init,
                             const double *lbw, const double *ubw, double *w)
{
    int k;
    for (k = 0; k <= sz->horizon; ++k)
        memcpy(w + qn_layout_x(k), x0, QN_NX * sizeof *w);
    for (k = 0; k < sz->horizon; ++k)
        memcpy(w + qn_layout_u(k), u_init, QN_NU * sizeof *w);
    qn_layout_clip(sz, lbw, ubw, w);
}

/* The previous plan advanced by one stage, its last stage repeated (Layout.shift_primal). */
void qn_layout_shift_primal(const qn_sizes *sz, const double *src, double *dst)
{
    memmove(dst, src + STAGE, (size_t)(sz->n_w - STAGE) * sizeof *dst);
    if (dst != src)
        memcpy(dst + sz->n_w - STAGE, src + sz->n_w - STAGE, STAGE * sizeof *dst);
}

/* Multipliers of g advanced by one block of QN_NX, the last block repeated (Layout.shift_constraints). */
void qn_layout_shift_constraints(const qn_sizes *sz, const double *src, double *dst)
{
    memmove(dst, src + QN_NX, (size_t)(sz->n_g - QN_NX) * sizeof *dst);
    if (dst != src)
        memcpy(dst + sz->n_g - QN_NX, src + sz->n_g - QN_NX, QN_NX * sizeof *dst);
}

/* U_0 of a plan, clipped to the input bounds of stage 0. */
void qn_layout_first_input(const qn_sizes *sz, const double *w, const double *lbw, const double *ubw,
                           double u0[QN_NU])
{
    int i, o = qn_layout_u(0);
    (void)sz;
    for (i = 0; i < QN_NU; ++i)
        u0[i] = qn_clip(w[o + i], lbw[o + i], ubw[o + i]);
}

int qn_layout_all_finite(const double *v, int n)
{
    int i;
    for (i = 0; i < n; ++i)
        if (!isfinite(v[i]))
            return 0;
    return 1;
}
