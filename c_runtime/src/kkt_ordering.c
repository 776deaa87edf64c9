/* The elimination order of Ipopt's KKT matrix (kkt_ldl.h). LDL pivots in a fixed order, so the
 * order decides whether a pivot is zero: AMD takes the degree-1 rows of X_0 - x0 first and meets
 * an exactly zero pivot in about half of the factorizations; the stage order of the OCP meets none.
 *
 * Ipopt numbers the nodes [x | s | c | d]; every constraint of a quadnmpc OCP is an equality and no
 * variable is fixed, so the nodes are [w | g] in layout.c's order. The matrix is recognised by its
 * size and by every entry lying inside the stage band; Ipopt passes nothing else. */
#include <amd.h>

#include "kkt_ldl.h"
#include "quadnmpc.h"

#define STAGE (QN_NX + QN_NU)

typedef struct ocp_kkt {
    int horizon, n_w;
} ocp_kkt;

/* The stage of a primal node; for a constraint node, the block of g it belongs to. */
static int primal_stage(int i) { return i / STAGE; }

static int entry_in_band(const ocp_kkt *o, int r, int c)
{
    int rp = r < o->n_w, cp = c < o->n_w, b, k;
    if (rp && cp)
        return primal_stage(r) == primal_stage(c); /* Hessian: stage-wise costs and dynamics */
    if (!rp && !cp)
        return r == c;                             /* the diagonal of the constraint block only */
    b = ((rp ? c : r) - o->n_w) / QN_NX;           /* g block b: X_b and, for b >= 1, X_{b-1}, U_{b-1} */
    k = primal_stage(rp ? r : c);
    return k == b || (b >= 1 && k == b - 1);
}

int qn_kkt_stage_horizon(int n, int nz, const int *irn, const int *icn)
{
    ocp_kkt o;
    int e;
    if (n < STAGE + 3 * QN_NX || (n - 2 * QN_NX) % (STAGE + QN_NX) != 0)
        return 0;
    o.horizon = (n - 2 * QN_NX) / (STAGE + QN_NX);
    o.n_w = o.horizon * STAGE + QN_NX;
    for (e = 0; e < nz; ++e)
        if (irn[e] < 1 || irn[e] > n || icn[e] < 1 || icn[e] > n || !entry_in_band(&o, irn[e] - 1, icn[e] - 1))
            return 0;
    return o.horizon;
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

void qn_kkt_stage_order(int horizon, int *perm)
{
    last_ordering = 1; /* LDL's analysis or the block LDL^T's: qn_stats.kkt_ordering */
    int n_w = horizon * STAGE + QN_NX, k, at = 0;
    for (k = 0; k < horizon; ++k) {
        at = append_range(perm, at, k * STAGE, STAGE);            /* X_k, U_k */
        at = append_range(perm, at, n_w + k * QN_NX, QN_NX);      /* c_k */
    }
    at = append_range(perm, at, n_w + horizon * QN_NX, QN_NX);    /* c_N */
    append_range(perm, at, horizon * STAGE, QN_NX);               /* X_N */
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
    int horizon = qn_kkt_stage_horizon(n, nz, irn, icn);
    if (horizon) {
        qn_kkt_stage_order(horizon, perm);
        return 1;
    }
    last_ordering = 0;
    return amd_ordering(n, nz, irn, icn, perm, iw);
}
