/* A solver's KKT workspace (kkt_ldl.h): what LDL's analysis and factorization of Ipopt's KKT matrix
 * derive from its structure alone, kept from the first analysis of a solver to its last solve.
 * Ipopt re-runs MA27AD at every solve (ReOptimizeTNLP) on the same n, nz, IRN and ICN; this keeps
 *   - the analysis' IKEEP (stage order, elimination tree, column counts): MA27AD copies it on a hit;
 *   - the upper triangle of P A P' as a gather list (row k of the up-looking LDL reads Ipopt's
 *     values a[e] of column P[k], in qn_kkt_upper_csc's order), so no permuted matrix is built;
 *   - the pattern of every row of L in the topological order ldl_numeric visits it, with the slot
 *     of each L(k, i) in L's columns: no elimination-tree walk per row.
 * The factorization then does ldl_numeric's floating-point operations in ldl_numeric's order: its
 * factors are LDL's bit for bit. Only matrices of the named stages in the stage order are kept
 * (an AMD-ordered matrix takes LDL's path every time); a match is checked entry by entry. */
#include <stddef.h>
#include <string.h>

#include "kkt_ldl.h"

struct qn_kkt_work {
    int n, nz_max, lnz_max;       /* the capacity, fixed at qn_kkt_work_init */
    int valid, nz, lnz;           /* the structure kept, when valid */
    qn_kkt_stages stages;         /* the stages it was analysed under (their shape) */
    int *irn, *icn;               /* nz_max each: Ipopt's triplets */
    int *ikeep;                   /* 3n: P, the elimination tree, column counts */
    int *lp;                      /* n + 1: L's column starts */
    int *cp, *cy, *ce;            /* row k of the upper triangle, j = P[k]: cy[cp[j]..cp[j+1]) += a[ce[..]] */
    int *rp, *ri, *rs;            /* row k of L: columns ri[rp[k]..rp[k+1]), their slots rs in L */
    int *scratch;                 /* 3n: the build's marks, pattern stack and column fill */
};

#define ALIGN 16

static size_t aligned(size_t bytes) { return (bytes + ALIGN - 1) / ALIGN * ALIGN; }

static size_t ints_of(size_t n, size_t nz_max, size_t lnz_max)
{
    return 2 * nz_max + 3 * n + 2 * (n + 1) + 2 * nz_max + (n + 1) + 2 * lnz_max + 3 * n;
}

size_t qn_kkt_work_bytes(int n, int nz_max, int lnz_max)
{
    if (n < 1 || nz_max < 0 || lnz_max < 0)
        return 0;
    return aligned(sizeof(qn_kkt_work)) + sizeof(int) * ints_of((size_t)n, (size_t)nz_max, (size_t)lnz_max);
}

qn_kkt_work *qn_kkt_work_init(void *mem, int n, int nz_max, int lnz_max)
{
    qn_kkt_work *w = mem;
    int *c;
    if (!mem || qn_kkt_work_bytes(n, nz_max, lnz_max) == 0)
        return NULL;
    memset(w, 0, sizeof *w);
    w->n = n;
    w->nz_max = nz_max;
    w->lnz_max = lnz_max;
    c = (int *)((char *)mem + aligned(sizeof(qn_kkt_work)));
    w->irn = c;
    w->icn = w->irn + nz_max;
    w->ikeep = w->icn + nz_max;
    w->lp = w->ikeep + 3 * n;
    w->cp = w->lp + n + 1;
    w->cy = w->cp + n + 1;
    w->ce = w->cy + nz_max;
    w->rp = w->ce + nz_max;
    w->ri = w->rp + n + 1;
    w->rs = w->ri + lnz_max;
    w->scratch = w->rs + lnz_max;
    return w;
}

int qn_kkt_work_nz(const qn_kkt_work *w) { return w && w->valid ? w->nz : 0; }

static int same_shape(const qn_kkt_stages *a, const qn_kkt_stages *b)
{
    return a->horizon == b->horizon && a->stage == b->stage && a->g_block == b->g_block;
}

static size_t ints(int count) { return sizeof(int) * (size_t)count; }

/* The named workspace, when it holds exactly this structure. */
static const qn_kkt_work *kept(int n, int nz, const int *irn, const int *icn)
{
    const qn_kkt_stages *named = qn_kkt_named_stages();
    const qn_kkt_work *w = named ? named->work : NULL;
    if (!w || !w->valid || w->n != n || w->nz != nz || nz < 1 || !same_shape(&w->stages, named))
        return NULL;
    return memcmp(w->irn, irn, ints(nz)) == 0 && memcmp(w->icn, icn, ints(nz)) == 0 ? w : NULL;
}

int qn_kkt_cache_analysis(int n, int nz, const int *irn, const int *icn, int *ikeep, long *lnz)
{
    const qn_kkt_work *w = kept(n, nz, irn, icn);
    if (!w)
        return 0;
    memcpy(ikeep, w->ikeep, ints(3 * n));
    *lnz = w->lnz;
    qn_kkt_set_last_ordering(1);
    return 1;
}

/* The upper triangle of P A P' as LDL reads it (qn_kkt_upper_csc), its row numbers permuted: the
 * entries of row k are those of A's column P[k], each row cy the earlier-eliminated node. */
static void gather_rows(qn_kkt_work *w, const int *pinv)
{
    int t;
    qn_kkt_upper_csc(w->n, w->nz, w->irn, w->icn, NULL, pinv, w->cp, w->cy, NULL, w->ce, w->scratch);
    for (t = 0; t < w->nz; ++t)
        w->cy[t] = pinv[w->cy[t]];
}

/* The rows of L as ldl_numeric finds them: the elimination-tree paths from every entry of row k,
 * in its topological order, each L(k, i) at the next free slot of column i. 0 when the tree or
 * the column counts do not describe this matrix. */
static int l_rows(qn_kkt_work *w)
{
    const int *lp = w->lp, *p = w->ikeep;
    int n = w->n, *parent = w->ikeep + n, *flag = w->scratch, *pattern = flag + n, *fill = pattern + n;
    int k, t, at = 0;
    for (k = 0; k < n; ++k)
        fill[k] = 0;
    for (k = 0; k < n; ++k) {
        int top = n;
        flag[k] = k;
        w->rp[k] = at;
        for (t = w->cp[p[k]]; t < w->cp[p[k] + 1]; ++t) {
            int i = w->cy[t], len = 0;
            for (; i >= 0 && flag[i] != k; i = parent[i]) {
                if (i > k)
                    return 0;
                pattern[len++] = i;
                flag[i] = k;
            }
            while (len > 0)
                pattern[--top] = pattern[--len];
        }
        for (; top < n; ++top) {
            int i = pattern[top], slot = lp[i] + fill[i]++;
            if (at >= w->lnz || slot >= lp[i + 1])
                return 0;
            w->ri[at] = i;
            w->rs[at++] = slot;
        }
    }
    w->rp[n] = at;
    return at == w->lnz;
}

void qn_kkt_cache_store(int n, int nz, const int *irn, const int *icn, const int *ikeep, long lnz)
{
    const qn_kkt_stages *named = qn_kkt_named_stages();
    qn_kkt_work *w = named ? named->work : NULL;
    int *pinv, k;
    if (!w)
        return;
    w->valid = 0;
    if (n != w->n || nz > w->nz_max || lnz > w->lnz_max)
        return; /* not the matrix the workspace was sized for: LDL's path every time */
    w->nz = nz;
    w->lnz = (int)lnz;
    w->stages = *named;
    memcpy(w->irn, irn, ints(nz));
    memcpy(w->icn, icn, ints(nz));
    memcpy(w->ikeep, ikeep, ints(3 * n));
    pinv = w->scratch + 2 * n; /* gather_rows uses the first n of scratch */
    w->lp[0] = 0;
    for (k = 0; k < n; ++k) {
        pinv[ikeep[k]] = k;
        w->lp[k + 1] = w->lp[k] + ikeep[2 * n + k];
    }
    gather_rows(w, pinv);
    w->valid = w->lp[n] == w->lnz && l_rows(w);
}

/* ldl_numeric's row k on the kept structure: the same operations in the same order. */
static int factor_rows(const qn_kkt_work *w, const double *a, int *li, double *lx, double *d, double *y)
{
    const int *cp = w->cp, *cy = w->cy, *ce = w->ce, *rp = w->rp, *ri = w->ri, *rs = w->rs, *lp = w->lp;
    const int *col = w->ikeep; /* P */
    int n = w->n, k, t, p;
    for (k = 0; k < n; ++k) {
        double dk;
        y[k] = 0.0;
        for (t = cp[col[k]]; t < cp[col[k] + 1]; ++t)
            y[cy[t]] += a[ce[t]];
        dk = y[k];
        y[k] = 0.0;
        for (t = rp[k]; t < rp[k + 1]; ++t) {
            int i = ri[t], s = rs[t];
            double yi = y[i], l_ki;
            y[i] = 0.0;
            for (p = lp[i]; p < s; ++p)
                y[li[p]] = qn_ldl_minus_product(y[li[p]], lx[p], yi);
            l_ki = yi / d[i];
            dk = qn_ldl_minus_product(dk, l_ki, yi);
            li[s] = k;
            lx[s] = l_ki;
        }
        d[k] = dk;
        if (dk == 0.0)
            return k;
    }
    return n;
}

int qn_kkt_cache_factor(int n, int nz, const int *irn, const int *icn, const int *ikeep, const double *a, int *li,
                        double *lx, double *d, double *y, int *done)
{
    const qn_kkt_work *w = kept(n, nz, irn, icn);
    if (!w || memcmp(w->ikeep, ikeep, ints(3 * n)) != 0)
        return 0;
    *done = factor_rows(w, a, li, lx, d, y);
    return 1;
}
