/* Indexing of the decision vector, parameters and multipliers; the warm-start shift. Every offset
 * is the descriptor's qn_layout (codegen/ocp.py Layout, the one description of the stages):
 *   w = stages of `stage` entries (X_k at x_offset, U_k at u_offset inside), then X_N
 *   g = blocks of g_block: X_0 - x0, X_{k+1} - f_delta(X_k, U_k)
 *   p = x0 at p_x0, x_ref_0..x_ref_N from p_ref, theta at p_theta; a solve writes all but theta */
#include <limits.h>
#include <math.h>
#include <string.h>

#include "internal.h"
#include "kkt_ldl.h"

/* 1 when [lo, lo + n) lies in [0, size) */
static int inside(int lo, int n, int size) { return lo >= 0 && n >= 0 && lo + n <= size; }

/* The layout of a descriptor is one the shift can walk: stages of `stage` entries holding X_k and
 * U_k without overlap, X_N closing w, g in blocks of QN_NX, and p's parts in bounds and apart. */
int qn_layout_valid(const qn_problem *pr)
{
    const qn_layout *l = &pr->layout;
    int N = pr->horizon, x_end = l->x_offset + QN_NX, u_end = l->u_offset + QN_NU;
    return l->stage >= QN_NX + QN_NU && inside(l->x_offset, QN_NX, l->stage) && inside(l->u_offset, QN_NU, l->stage)
           && (x_end <= l->u_offset || u_end <= l->x_offset)
           && pr->n_w == N * l->stage + QN_NX && l->x_offset == 0 && l->g_block == QN_NX
           && pr->n_g == (N + 1) * l->g_block
           && inside(l->p_x0, QN_NX, pr->n_p) && inside(l->p_ref, (N + 1) * QN_NX, pr->n_p)
           && l->p_theta + pr->n_theta == pr->n_p
           && (l->p_x0 + QN_NX <= l->p_ref || l->p_ref + (N + 1) * QN_NX <= l->p_x0)
           && l->p_ref + (N + 1) * QN_NX <= l->p_theta && l->p_x0 + QN_NX <= l->p_theta;
}

int qn_layout_x(const qn_sizes *sz, int k) { return sz->lay.x_offset + k * sz->lay.stage; }

int qn_layout_u(const qn_sizes *sz, int k) { return sz->lay.u_offset + k * sz->lay.stage; }

int qn_layout_theta(const qn_sizes *sz) { return sz->lay.p_theta; }

void qn_layout_parameters(const qn_sizes *sz, const double *x0, const double *refs, int n_refs, double *p)
{
    int k;
    memcpy(p + sz->lay.p_x0, x0, QN_NX * sizeof *p);
    for (k = 0; k <= sz->horizon; ++k) {
        const double *ref = n_refs == 1 ? refs : refs + k * QN_NX; /* one reference, or one per node */
        memcpy(p + sz->lay.p_ref + k * QN_NX, ref, QN_NX * sizeof *p);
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
        memcpy(w + qn_layout_x(sz, k), x0, QN_NX * sizeof *w);
    for (k = 0; k < sz->horizon; ++k)
        memcpy(w + qn_layout_u(sz, k), u_init, QN_NU * sizeof *w);
    qn_layout_clip(sz, lbw, ubw, w);
}

/* The previous plan advanced by one stage, its last stage repeated (Layout.shift_primal). */
void qn_layout_shift_primal(const qn_sizes *sz, const double *src, double *dst)
{
    int stage = sz->lay.stage;
    memmove(dst, src + stage, (size_t)(sz->n_w - stage) * sizeof *dst);
    if (dst != src)
        memcpy(dst + sz->n_w - stage, src + sz->n_w - stage, (size_t)stage * sizeof *dst);
}

/* Multipliers of g advanced by one block, the last block repeated (Layout.shift_constraints). */
void qn_layout_shift_constraints(const qn_sizes *sz, const double *src, double *dst)
{
    int b = sz->lay.g_block;
    memmove(dst, src + b, (size_t)(sz->n_g - b) * sizeof *dst);
    if (dst != src)
        memcpy(dst + sz->n_g - b, src + sz->n_g - b, (size_t)b * sizeof *dst);
}

/* U_0 of a plan, clipped to the input bounds of stage 0. */
void qn_layout_first_input(const qn_sizes *sz, const double *w, const double *lbw, const double *ubw,
                           double u0[QN_NU])
{
    int i, o = qn_layout_u(sz, 0);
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

/* The KKT workspace of a solver (kkt_cache.c), sized for Ipopt's augmented system of this layout:
 * nodes [w | g], triplets the Hessian's, the Jacobian's and one diagonal per block, and L in the
 * stage order: a node of X_k U_k c_k (b nodes) reaches only the later ones of its group and
 * c_{k+1}; c_N X_N (the last `last` nodes) only each other. */
static void kkt_work_sizes(const qn_sizes *sz, int *n, int *nz_max, int *lnz_max)
{
    long b = sz->lay.stage + sz->lay.g_block, nodes = (long)sz->n_w + sz->n_g, last = nodes - sz->horizon * b;
    long entries = sz->nnz_hess + (long)sz->nnz_jac + nodes;
    long l = sz->horizon * (b * (b - 1) / 2 + b * sz->lay.g_block) + last * (last - 1) / 2;
    int fits = entries <= INT_MAX / 4 && l <= INT_MAX / 4;
    *n = (int)nodes;
    *nz_max = fits ? (int)entries : -1; /* -1: no workspace (qn_kkt_work_bytes 0), LDL's path */
    *lnz_max = fits ? (int)l : -1;
}

size_t qn_layout_kkt_bytes(const qn_sizes *sz)
{
    int n, nz_max, lnz_max;
    kkt_work_sizes(sz, &n, &nz_max, &lnz_max);
    return qn_kkt_work_bytes(n, nz_max, lnz_max);
}

qn_kkt_work *qn_layout_kkt_work(const qn_sizes *sz, void *mem)
{
    int n, nz_max, lnz_max;
    kkt_work_sizes(sz, &n, &nz_max, &lnz_max);
    return qn_kkt_work_init(mem, n, nz_max, lnz_max);
}

/* This solver's stages and KKT workspace, named to the KKT solver for the solve about to run (under
 * the Ipopt lock). */
void qn_layout_kkt(const qn_sizes *sz, qn_kkt_work *work)
{
    qn_kkt_stages st;
    st.horizon = sz->horizon;
    st.stage = sz->lay.stage;
    st.g_block = sz->lay.g_block;
    st.work = work;
    qn_kkt_use_stages(&st);
}
