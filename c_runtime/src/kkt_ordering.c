/* The elimination order of Ipopt's KKT matrix (kkt_ldl.h). LDL pivots in a fixed order, so the
 * order decides whether a pivot is zero: AMD takes the degree-1 rows of X_0 - x0 first and meets
 * an exactly zero pivot in about half of the factorizations; the stage order of the OCP meets none.
 *
 * Ipopt numbers the nodes [x | s | c | d]; every constraint of a quadnmpc OCP is an equality and no
 * variable is fixed, so the nodes are [w | g] in the descriptor's layout, whose stages the solve
 * names before it calls Ipopt (qn_kkt_use_stages). A matrix of exactly those stages, every entry
 * inside their band, gets the stage order; any other matrix AMD. */
#include <amd.h>

#include "kkt_ldl.h"
#include "quadnmpc.h"

/* The stages named for the solve under way (kkt_ldl.h: written and read under the Ipopt lock). */
static qn_kkt_stages named;
static int have_named = 0;

void qn_kkt_use_stages(const qn_kkt_stages *stages)
{
    have_named = stages != NULL;
    if (stages)
        named = *stages;
}

const qn_kkt_stages *qn_kkt_named_stages(void) { return have_named ? &named : NULL; }

static int n_w_of(const qn_kkt_stages *st) { return st->horizon * st->stage + QN_NX; }

/* The stage of a primal node (X_N is stage N); for a constraint node, the block of g it belongs to. */
static int entry_in_band(const qn_kkt_stages *st, int r, int c)
{
    int n_w = n_w_of(st), rp = r < n_w, cp = c < n_w, b, k;
    if (rp && cp)
        return r / st->stage == c / st->stage;      /* Hessian: stage-wise costs and dynamics */
    if (!rp && !cp)
        return r == c;                             /* the diagonal of the constraint block only */
    b = ((rp ? c : r) - n_w) / st->g_block;        /* g block b: X_b and, for b >= 1, X_{b-1}, U_{b-1} */
    k = (rp ? r : c) / st->stage;
    return k == b || (b >= 1 && k == b - 1);
}

const qn_kkt_stages *qn_kkt_stages_of(int n, int nz, const int *irn, const int *icn)
{
    const qn_kkt_stages *st = &named;
    int e;
    if (!have_named || st->horizon < 1 || st->stage < QN_NX || st->g_block < 1
        || n != n_w_of(st) + (st->horizon + 1) * st->g_block)
        return NULL;
    for (e = 0; e < nz; ++e)
        if (irn[e] < 1 || irn[e] > n || icn[e] < 1 || icn[e] > n || !entry_in_band(st, irn[e] - 1, icn[e] - 1))
            return NULL;
    return st;
}

static int append_range(int *perm, int at, int first, int count)
{
    int i;
    for (i = 0; i < count; ++i)
        perm[at++] = first + i;
    return at;
}

static int last_ordering = -1; /* see kkt_ldl.h: under the Ipopt lock */

int qn_kkt_last_ordering(void) { return last_ordering; }

void qn_kkt_set_last_ordering(int ordering) { last_ordering = ordering; }

void qn_kkt_stage_order(const qn_kkt_stages *st, int *perm)
{
    int N = st->horizon, stage = st->stage, b = st->g_block, n_w = n_w_of(st), k, at = 0;
    last_ordering = 1; /* LDL's analysis or the block LDL^T's: qn_stats.kkt_ordering */
    for (k = 0; k < N; ++k) {
        at = append_range(perm, at, k * stage, stage);        /* X_k, U_k */
        at = append_range(perm, at, n_w + k * b, b);          /* c_k */
    }
    at = append_range(perm, at, n_w + N * b, b);              /* c_N */
    append_range(perm, at, N * stage, QN_NX);                 /* X_N */
}

/* AMD on the pattern of A + A' (diagonal dropped), compressed by columns in iw. */
static int amd_ordering(int n, int nz, const int *irn, const int *icn, int *perm, int *iw)
{
    int *ap = iw, *ai = iw + n + 1, *next = ai + 2 * nz;
    int e, j, status;
    for (j = 0; j <= n; ++j)
        ap[j] = 0;
    for (e = 0; e < nz; ++e)
        if (irn[e] != icn[e]) {
            ++ap[icn[e]];
            ++ap[irn[e]];
        }
    for (j = 0; j < n; ++j)
        ap[j + 1] += ap[j];
    for (j = 0; j < n; ++j)
        next[j] = ap[j];
    for (e = 0; e < nz; ++e)
        if (irn[e] != icn[e]) {
            int r = irn[e] - 1, c = icn[e] - 1;
            ai[next[c]++] = r;
            ai[next[r]++] = c;
        }
    status = amd_order(n, ap, ai, perm, NULL, NULL);
    return status == AMD_OK || status == AMD_OK_BUT_JUMBLED ? 0 : -1;
}

int qn_kkt_ordering(int n, int nz, const int *irn, const int *icn, int *perm, int *iw)
{
    const qn_kkt_stages *st = qn_kkt_stages_of(n, nz, irn, icn);
    if (st) {
        qn_kkt_stage_order(st, perm);
        return 1;
    }
    last_ordering = 0;
    return amd_ordering(n, nz, irn, icn, perm, iw);
}
