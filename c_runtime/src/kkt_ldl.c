/* Ipopt's MA27 contract on SuiteSparse's LDL (kkt_ldl.h): no HSL code. The contract, read from
 * Ipopt 3.11's IpMa27TSolverInterface.cpp:
 *   - only IKEEP survives from MA27AD to MA27BD: Ipopt reallocates IW after the analysis, sized by
 *     INFO(6) x ma27_liw_init_factor, and A by INFO(5) x ma27_la_init_factor, without copying;
 *   - Ipopt rewrites A[0..nz) before every factorization, so the factors live after nz;
 *   - MA27CD gets neither NZ nor IKEEP: MA27BD leaves what it needs at the head of IW;
 *   - W of MA27CD has *MAXFRT entries: the permuted right-hand side needs n;
 *   - any nonzero INFO(1) of the analysis is fatal; -3/-4 from the factorization ask for more
 *     memory (INFO(2) the size); -5 is a singular matrix, which Ipopt answers by regularizing.
 * LDL pivots in the fixed order of the analysis, without a threshold: a pivot is refused only
 * when it is exactly zero (Ipopt's +-delta_c regularization pivots are tiny and legitimate).
 * A matrix the named KKT workspace holds (kkt_cache.c) skips the analysis and factorizes on its
 * kept patterns, with LDL's operations in LDL's order; any other matrix takes LDL's path. */
#include <limits.h>

#include <ldl.h>

#include "kkt_ldl.h"

#define HEADER 2 /* IW[0] = nz (where the factors start in A), IW[1] = nnz(L) */

/* The analysis' scratch in IW: the ordering's 2 (n + nz) + 1 ints, then the symbolic's. */
static long analysis_iw(long n, long nz)
{
    long ordering = 2 * (n + nz) + 1, symbolic = 5 * n + 2 + nz;
    return ordering > symbolic ? ordering : symbolic;
}

/* What MA27BD needs, given nnz(L): the sizes the analysis reports in INFO(5), INFO(6). */
static long factor_la(long n, long nz, long lnz) { return nz + lnz + 2 * n + nz; } /* values, L, D, Y, Ax */
static long factor_liw(long n, long nz, long lnz) { return HEADER + 8 * n + 2 + lnz + nz; }

static void clear_info(int *info)
{
    int i;
    for (i = 0; i < 20; ++i)
        info[i] = 0;
}

static int indices_valid(int n, int nz, const int *irn, const int *icn)
{
    int e;
    for (e = 0; e < nz; ++e)
        if (irn[e] < 1 || irn[e] > n || icn[e] < 1 || icn[e] > n)
            return 0;
    return 1;
}

static void invert(int n, const int *p, int *pinv)
{
    int k;
    for (k = 0; k < n; ++k)
        pinv[p[k]] = k;
}

void qn_ma27id(int *icntl, double *cntl)
{
    int i;
    for (i = 0; i < 30; ++i)
        icntl[i] = 0;
    for (i = 0; i < 5; ++i)
        cntl[i] = 0.0;
    cntl[0] = 0.1; /* MA27's pivot threshold; Ipopt overrides it and LDL does not pivot */
}

/* The order, the elimination tree and the column counts of a matrix whose indices are valid, into
 * IKEEP; nnz(L) in *lnz. 0, or -1 when AMD ran out of memory. */
static int analyse(int N, int NZ, const int *irn, const int *icn, int *iw, int *ikeep, long *lnz)
{
    int *p = ikeep, *parent = ikeep + N, *counts = ikeep + 2 * N;
    int *pinv = iw, *ap = pinv + N, *ai = ap + N + 1, *next = ai + NZ;
    int *lp = next, *flag = lp + N + 1; /* next is done with once the columns are built */
    int ordering = qn_kkt_ordering(N, NZ, irn, icn, p, iw);
    if (ordering < 0)
        return -1;
    invert(N, p, pinv);
    qn_kkt_upper_csc(N, NZ, irn, icn, NULL, pinv, ap, ai, NULL, NULL, next);
    ldl_symbolic(N, ap, ai, lp, parent, counts, flag, p, pinv);
    *lnz = lp[N];
    if (ordering == 1)
        qn_kkt_cache_store(N, NZ, irn, icn, ikeep, *lnz);
    return 0;
}

void qn_ma27ad(int *n, int *nz, const int *irn, const int *icn, int *iw, int *liw, int *ikeep, int *iw1,
               int *nsteps, int *iflag, int *icntl, double *cntl, int *info, double *ops)
{
    int N = *n, NZ = *nz, k, kept;
    const int *lnz;
    long l_total;
    (void)iw1;
    (void)iflag;
    (void)icntl;
    (void)cntl;
    clear_info(info);
    if (N < 1) {
        info[0] = -1;
        return;
    }
    if (NZ < 0 || analysis_iw(N, NZ) > INT_MAX) {
        info[0] = -2;
        return;
    }
    kept = qn_kkt_cache_analysis(N, NZ, irn, icn, ikeep, &l_total); /* the structure of an earlier solve */
    if (!kept && !indices_valid(N, NZ, irn, icn)) {
        info[0] = 1;
        return;
    }
    if ((long)*liw < analysis_iw(N, NZ)) {
        info[0] = -3;
        info[1] = (int)analysis_iw(N, NZ);
        return;
    }
    if (!kept && analyse(N, NZ, irn, icn, iw, ikeep, &l_total) < 0) {
        info[0] = -2; /* AMD ran out of memory */
        return;
    }
    if (factor_la(N, NZ, l_total) > INT_MAX || factor_liw(N, NZ, l_total) > INT_MAX) {
        info[0] = -2;
        return;
    }
    lnz = ikeep + 2 * N;
    *ops = 0.0;
    for (k = 0; k < N; ++k)
        *ops += (double)lnz[k] * (double)lnz[k];
    *nsteps = 1;
    info[4] = (int)factor_la(N, NZ, l_total);
    info[5] = (int)factor_liw(N, NZ, l_total);
}

void qn_ma27bd(int *n, int *nz, const int *irn, const int *icn, double *a, int *la, int *iw, int *liw,
               int *ikeep, int *nsteps, int *maxfrt, int *iw1, int *icntl, double *cntl, int *info)
{
    int N = *n, NZ = *nz, k, done, negative = 0;
    const int *p = ikeep, *parent = ikeep + N, *lnz_symbolic = ikeep + 2 * N;
    int *lp, *li, *lnz, *pattern, *flag, *pinv, *ap, *ai, *next;
    double *lx, *d, *y, *ax;
    long l_total = 0;
    (void)nsteps;
    (void)iw1;
    (void)icntl;
    (void)cntl;
    clear_info(info);
    for (k = 0; k < N; ++k)
        l_total += lnz_symbolic[k];
    if ((long)*liw < factor_liw(N, NZ, l_total)) {
        info[0] = -3;
        info[1] = (int)factor_liw(N, NZ, l_total);
        return;
    }
    if ((long)*la < factor_la(N, NZ, l_total)) {
        info[0] = -4;
        info[1] = (int)factor_la(N, NZ, l_total);
        return;
    }
    iw[0] = NZ;
    iw[1] = (int)l_total;
    lp = iw + HEADER + N; /* P at iw + HEADER, copied below */
    li = lp + N + 1;
    lnz = li + l_total;
    pattern = lnz + N;
    flag = pattern + N;
    pinv = flag + N;
    ap = pinv + N;
    ai = ap + N + 1;
    next = ai + NZ;
    lx = a + NZ;
    d = lx + l_total;
    y = d + N;
    ax = y + N;
    lp[0] = 0;
    for (k = 0; k < N; ++k) {
        iw[HEADER + k] = p[k];
        lp[k + 1] = lp[k] + lnz_symbolic[k];
    }
    if (!qn_kkt_cache_factor(N, NZ, irn, icn, ikeep, a, li, lx, d, y, &done)) {
        invert(N, p, pinv);
        qn_kkt_upper_csc(N, NZ, irn, icn, a, pinv, ap, ai, ax, NULL, next);
        done = ldl_numeric(N, ap, ai, ax, lp, (int *)parent, lnz, li, lx, d, y, pattern, flag, iw + HEADER, pinv);
    }
    if (done < N) {
        info[0] = -5;
        info[1] = done;
        return;
    }
    for (k = 0; k < N; ++k)
        negative += d[k] < 0.0;
    info[14] = negative;
    info[8] = (int)(l_total + N);  /* reals holding the factors */
    info[9] = (int)(l_total + 2 * N + 1);
    *maxfrt = N;
}

/* P'(L D L')^-1 P b: ldl_perm, ldl_lsolve, ldl_dsolve, ldl_ltsolve and ldl_permt in two sweeps, each
 * operation in LDL's order (the same solution bit for bit). */
static void solve_factors(int n, const int *p, const int *lp, const int *li, const double *lx, const double *d,
                          double *w, double *rhs)
{
    int j, q;
    for (j = 0; j < n; ++j)
        w[j] = rhs[p[j]];
    for (j = 0; j < n; ++j) {
        double wj = w[j];
        for (q = lp[j]; q < lp[j + 1]; ++q)
            w[li[q]] = qn_ldl_minus_product(w[li[q]], lx[q], wj);
    }
    for (j = n - 1; j >= 0; --j) {
        double wj = w[j] / d[j];
        for (q = lp[j]; q < lp[j + 1]; ++q)
            wj = qn_ldl_minus_product(wj, lx[q], w[li[q]]);
        w[j] = wj;
        rhs[p[j]] = wj;
    }
}

void qn_ma27cd(int *n, double *a, int *la, int *iw, int *liw, double *w, int *maxfrt, double *rhs, int *iw1,
               int *nsteps, int *icntl, double *cntl)
{
    int N = *n, *p = iw + HEADER, *lp = p + N, *li = lp + N + 1;
    double *lx = a + iw[0], *d = lx + iw[1];
    (void)la;
    (void)liw;
    (void)iw1;
    (void)nsteps;
    (void)icntl;
    (void)cntl;
    if (*maxfrt < N)
        return; /* not after a successful MA27BD */
    solve_factors(N, p, lp, li, lx, d, w, rhs);
}
