/* The elimination order of Ipopt's KKT matrix (kkt_ldl.h). LDL pivots in a fixed order, so the
 * order decides whether a pivot is zero: AMD takes the degree-1 rows of X_0 - x0 first and meets
 * an exactly zero pivot in about half of the factorizations; the stage order of the OCP meets none.
 *
 * Ipopt numbers the nodes [x | s | c | d]; every constraint of a quadnmpc OCP is an equality and no
 * variable is fixed, so the nodes are [w | g] in the descriptor's layout, which the solver names
 * before its solve (qn_kkt_use_stages). A matrix of exactly those stages, every entry inside their
 * band, gets the stage order; any other matrix AMD. */
#include <amd.h>

#include "kkt_ldl.h"
#include "quadnmpc.h"

typedef struct ocp_kkt {
    qn_kkt_stages st;
    int n_w;
} ocp_kkt;

/* The stages named for the next solve (see kkt_ldl.h: set and read under the Ipopt lock). */
static qn_kkt_stages current;
static int have_current = 0;

void qn_kkt_use_stages(const qn_kkt_stages *stages)
{
    have_current = stages != NULL;
    if (stages)
        current = *stages;
}

/* The stage of a primal node (X_N is stage N). */
static int primal_stage(const ocp_kkt *o, int i) { return i / o->st.stage; }

static int entry_in_band(const ocp_kkt *o, int r, int c)
{
    int rp = r < o->n_w, cp = c < o->n_w, b, k;
    if (rp && cp)
        return primal_stage(o, r) == primal_stage(o, c); /* Hessian: stage-wise costs and dynamics */
    if (!rp && !cp)
        return r == c;                             /* the diagonal of the constraint block only */
    b = ((rp ? c : r) - o->n_w) / o->st.g_block;   /* g block b: X_b and, for b >= 1, X_{b-1}, U_{b-1} */
    k = primal_stage(o, rp ? r : c);
    return k == b || (b >= 1 && k == b - 1);
}

static int recognise(int n, int nz, const int *irn, const int *icn, ocp_kkt *o)
{
    int e;
    const qn_kkt_stages *s = &current;
    if (!have_current || s->horizon < 1 || s->stage < 1 || s->x_size < 1 || s->g_block < 1)
        return 0;
    o->st = *s;
    o->n_w = s->horizon * s->stage + s->x_size;
    if (n != o->n_w + (s->horizon + 1) * s->g_block)
        return 0;
    for (e = 0; e < nz; ++e)
        if (!entry_in_band(o, irn[e] - 1, icn[e] - 1))
            return 0;
    return 1;
}

static int append_range(int *perm, int at, int first, int count)
{
    int i;
    for (i = 0; i < count; ++i)
        perm[at++] = first + i;
    return at;
}

static void stage_order(const ocp_kkt *o, int *perm)
{
    int k, at = 0, N = o->st.horizon, stage = o->st.stage, b = o->st.g_block;
    for (k = 0; k < N; ++k) {
        at = append_range(perm, at, k * stage, stage);        /* X_k, U_k */
        at = append_range(perm, at, o->n_w + k * b, b);       /* c_k */
    }
    at = append_range(perm, at, o->n_w + N * b, b);           /* c_N */
    append_range(perm, at, N * stage, o->st.x_size);          /* X_N */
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
    ocp_kkt o;
    if (recognise(n, nz, irn, icn, &o)) {
        stage_order(&o, perm);
        return 1;
    }
    return amd_ordering(n, nz, irn, icn, perm, iw);
}
