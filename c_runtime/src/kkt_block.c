/* Ipopt's MA27 contract (kkt_ldl.h) on the stage blocks of the OCP: a block-banded LDL^T with
 * dense fronts and Bunch-Kaufman pivots, for the KKT matrix of the stages the solve named
 * (kkt_ordering.c qn_kkt_stages_of) when they are stages of X_k U_k and g blocks of QN_NX (the fronts'
 * shape); any other matrix goes to the LDL adapter (kkt_ldl.c: stage order or AMD).
 *
 * In the stage order (kkt_ordering.c) the KKT matrix is block tridiagonal: block k < N holds
 * [X_k U_k c_k] (BLOCK nodes), block N [c_N X_N], and block k couples to block k + 1 only through
 * the rows of c_{k+1} (X_{k+1} - f(X_k, U_k)). So front k is block k's dense matrix bordered by
 * c_{k+1}: eliminating block k leaves a QN_NX x QN_NX Schur complement on c_{k+1}, added to front
 * k + 1 before it is eliminated. A pivot is chosen among the front's own nodes (Bunch-Kaufman:
 * 1x1 or 2x2, LAPACK dsytf2's rule and product form), so the inertia is the count of negative
 * eigenvalues of the pivots; an exactly zero column is "singular" (-5), as for LDL.
 *
 * The fronts start sparse (the dynamics' Jacobian and a stage's Hessian couple few nodes) and
 * fill in as they are eliminated: each column is eliminated over its nonzero rows only, and the
 * solves use the same row lists.
 *
 * Memory, all in the arrays Ipopt owns (no allocation):
 *   IKEEP (3n, from the analysis to every factorization): P (stage order), P^-1, then TAG and N
 *   IW (after a factorization, for its solves): TAG, nz, N, then P, the pivots, and per node the
 *     count and the list (FRONT slots) of the rows below it in its column of L
 *   A: Ipopt's values in A[0..nz), then the fronts, each the lower triangle of a FRONT x FRONT
 *     matrix by columns (LAST x LAST for block N) */
#include <limits.h>
#include <math.h>
#include <string.h>

#include "kkt_block.h"
#include "kkt_block_fronts.h"
#include "kkt_ldl.h"
#include "quadnmpc.h"

/* Bunch-Kaufman's growth bound (1 + sqrt(17)) / 8. */
static const double ALPHA = 0.6403882032022076;

/* Where c_b's rows sit in front b (the Schur complement of front b - 1 lands there). */
static int constraint_offset(int h, int b) { return b < h ? STAGE : 0; }

static void clear_info(int *info)
{
    int i;
    for (i = 0; i < 20; ++i)
        info[i] = 0;
}

void qn_kkt_block_ma27ad(int *n, int *nz, const int *irn, const int *icn, int *iw, int *liw, int *ikeep, int *iw1,
                         int *nsteps, int *iflag, int *icntl, double *cntl, int *info, double *ops)
{
    int N = *n, NZ = *nz, h, k;
    long la, liw_needed;
    const qn_kkt_stages *st = N >= 1 && NZ >= 0 ? qn_kkt_stages_of(N, NZ, irn, icn) : NULL;
    if (!st || st->stage != STAGE || st->g_block != QN_NX) {
        qn_ma27ad(n, nz, irn, icn, iw, liw, ikeep, iw1, nsteps, iflag, icntl, cntl, info, ops);
        return;
    }
    h = st->horizon;
    clear_info(info);
    la = NZ + fronts_size(h);
    liw_needed = factor_liw(N);
    if (la > INT_MAX) {
        info[0] = -2;
        return;
    }
    qn_kkt_stage_order(st, ikeep);
    for (k = 0; k < N; ++k)
        ikeep[N + ikeep[k]] = k;
    ikeep[2 * N] = TAG;
    ikeep[2 * N + 1] = h;
    *nsteps = h + 1; /* one front per stage */
    *ops = (double)h * BLOCK * FRONT * FRONT / 2.0;
    info[4] = (int)la;
    info[5] = (int)liw_needed;
}

/* Swap rows and columns i < j (i >= k) of the active part of a lower-stored symmetric front. */
static void swap_symmetric(double *f, int m, int i, int j)
{
    int r;
    double t;
#define F(r_, c_) f[column_at(m, c_) + (r_)]
    for (r = j + 1; r < m; ++r) {
        t = F(r, i), F(r, i) = F(r, j), F(r, j) = t;
    }
    for (r = i + 1; r < j; ++r) {
        t = F(r, i), F(r, i) = F(j, r), F(j, r) = t;
    }
    t = F(i, i), F(i, i) = F(j, j), F(j, j) = t;
}

/* The largest |entry| of row r of the active part (columns k.., the diagonal skipped). */
static double row_max(const double *f, int m, int k, int r)
{
    double best = 0.0;
    int c;
    for (c = k; c < r; ++c)
        if (fabs(F(r, c)) > best)
            best = fabs(F(r, c));
    for (c = r + 1; c < m; ++c)
        if (fabs(F(c, r)) > best)
            best = fabs(F(c, r));
    return best;
}

/* The rows below `from` where column k or column k2 has an entry (the fronts start sparse: the
 * dynamics' Jacobian and the Hessian of a stage couple few nodes; elimination fills them in). */
static int nonzero_rows(double *f, int m, int from, int k, int k2, int *rows)
{
    const double *a = f + column_at(m, k), *b = f + column_at(m, k2);
    int i, n = 0;
    for (i = from; i < m; ++i)
        if (a[i] != 0.0 || b[i] != 0.0)
            rows[n++] = i;
    return n;
}

/* Eliminate column k (1x1 pivot): the trailing part minus l d l' over the column's entries, then
 * L's column. */
static int eliminate_1x1(double *f, int m, int k, int *rows, int n)
{
    double *ck = f + column_at(m, k), d = ck[k];
    int a, b;
    for (a = 0; a < n; ++a) {
        int j = rows[a];
        double l = ck[j] / d, *cj = f + column_at(m, j);
        for (b = a; b < n; ++b)
            cj[rows[b]] -= l * ck[rows[b]];
    }
    for (a = 0; a < n; ++a)
        ck[rows[a]] /= d;
    return n;
}

/* Eliminate columns k, k + 1 together (2x2 pivot D): the trailing part minus [a b] D^-1 [a b]'. */
static int eliminate_2x2(double *f, int m, int k, int *rows)
{
    double *c1 = f + column_at(m, k), *c2 = f + column_at(m, k + 1);
    double d11 = c1[k], d21 = c1[k + 1], d22 = c2[k + 1], det = d11 * d22 - d21 * d21;
    int n = nonzero_rows(f, m, k + 2, k, k + 1, rows), a, b;
    for (a = 0; a < n; ++a) {
        int j = rows[a];
        double l1 = (c1[j] * d22 - c2[j] * d21) / det, l2 = (c2[j] * d11 - c1[j] * d21) / det, *cj = f + column_at(m, j);
        for (b = a; b < n; ++b)
            cj[rows[b]] -= l1 * c1[rows[b]] + l2 * c2[rows[b]];
    }
    for (a = 0; a < n; ++a) {
        int i = rows[a];
        double x = c1[i], y = c2[i];
        c1[i] = (x * d22 - y * d21) / det;
        c2[i] = (y * d11 - x * d21) / det;
    }
    return n;
}

/* Partial LDL^T of a front: its first `own` nodes eliminated with Bunch-Kaufman pivots chosen
 * among them, the bordering rows' Schur complement left in the trailing part. piv[k] = r: 1x1
 * pivot after swapping k and r; piv[k] = piv[k + 1] = -1 - r: 2x2 pivot after swapping k + 1 and
 * r. count[k] and rows + k FRONT: the rows of L's column k (of the pair, for a 2x2 pivot; 0 for
 * its second). Adds the negative eigenvalues of the pivots to *negative; the local index of an
 * exactly zero pivot column, or -1. */
static int factor_front(double *f, int m, int own, int *piv, int *count, int *rows, int *negative)
{
    int k = 0;
    while (k < own) {
        const double *ck = f + column_at(m, k);
        double akk = fabs(ck[k]), colmax = 0.0, ownmax = 0.0;
        int i, r = -1, n = 0, *list = rows + k * FRONT;
        for (i = k + 1; i < m; ++i) { /* the pivot search and the column's rows, in one pass */
            double v = fabs(ck[i]);
            if (v == 0.0)
                continue;
            list[n++] = i;
            if (v > colmax)
                colmax = v;
            if (i < own && v > ownmax)
                ownmax = v, r = i;
        }
        if (akk == 0.0 && ownmax == 0.0)
            return k; /* no pivot among the front's nodes: singular, Ipopt regularizes */
        if (akk >= ALPHA * colmax || r < 0) {
            r = k; /* 1x1 in place (also when only the bordering rows are larger: no node to swap in) */
        } else {
            double rowmax = row_max(f, m, k, r);
            if (akk * rowmax >= ALPHA * colmax * colmax)
                r = k;
            else if (fabs(F(r, r)) < ALPHA * rowmax) {
                double d11, d21, d22, det;
                if (r != k + 1)
                    swap_symmetric(f, m, k + 1, r);
                {   /* column k follows its row swap */
                    double t = F(k + 1, k);
                    F(k + 1, k) = F(r, k);
                    F(r, k) = t;
                }
                d11 = F(k, k), d21 = F(k + 1, k), d22 = F(k + 1, k + 1), det = d11 * d22 - d21 * d21;
                if (det == 0.0)
                    return k;
                *negative += det < 0.0 ? 1 : (d11 < 0.0 ? 2 : 0);
                count[k] = eliminate_2x2(f, m, k, list);
                count[k + 1] = 0;
                piv[k] = piv[k + 1] = -1 - r;
                k += 2;
                continue;
            }
        }
        if (r != k) {
            swap_symmetric(f, m, k, r);
            n = nonzero_rows(f, m, k + 1, k, k, list);
        }
        *negative += F(k, k) < 0.0;
        count[k] = eliminate_1x1(f, m, k, list, n);
        piv[k] = r;
        ++k;
    }
    return -1;
}

/* Ipopt's triplets into the fronts: entry (r, c) of either triangle goes to the front of the
 * node eliminated first, in the row of the later one. */
static void assemble(int h, int nz, const int *irn, const int *icn, const double *a, const int *pinv, double *fronts)
{
    int e;
    memset(fronts, 0, sizeof(double) * (size_t)fronts_size(h));
    for (e = 0; e < nz; ++e) {
        int qr = pinv[irn[e] - 1], qc = pinv[icn[e] - 1];
        int lo = qr < qc ? qr : qc, hi = qr < qc ? qc : qr, b = lo / BLOCK;
        front fr = front_of(h, b, fronts);
        int row = hi < fr.start + fr.own ? hi - fr.start : fr.own + hi - fr.border;
        fr.f[column_at(fr.size, lo - fr.start) + row] += a[e];
    }
}

void qn_kkt_block_ma27bd(int *n, int *nz, const int *irn, const int *icn, double *a, int *la, int *iw, int *liw,
                         int *ikeep, int *nsteps, int *maxfrt, int *iw1, int *icntl, double *cntl, int *info)
{
    int N = *n, NZ = *nz, h, b, negative = 0;
    int *perm, *piv, *count, *rows;
    double *fronts;
    if (ikeep[2 * N] != TAG) {
        qn_ma27bd(n, nz, irn, icn, a, la, iw, liw, ikeep, nsteps, maxfrt, iw1, icntl, cntl, info);
        return;
    }
    clear_info(info);
    h = ikeep[2 * N + 1];
    if ((long)*liw < factor_liw(N)) {
        info[0] = -3;
        info[1] = (int)factor_liw(N);
        return;
    }
    if ((long)*la < NZ + fronts_size(h)) {
        info[0] = -4;
        info[1] = (int)(NZ + fronts_size(h));
        return;
    }
    iw[0] = TAG;
    iw[1] = NZ;
    iw[2] = h;
    perm = iw + HEADER;
    piv = perm + N;
    count = piv + N;
    rows = count + N;
    memcpy(perm, ikeep, sizeof(int) * (size_t)N);
    fronts = a + NZ;
    assemble(h, NZ, irn, icn, a, ikeep + N, fronts);
    for (b = 0; b <= h; ++b) {
        front fr = front_of(h, b, fronts);
        int zero = factor_front(fr.f, fr.size, fr.own, piv + fr.start, count + fr.start,
                                rows + (long)fr.start * FRONT, &negative), i, j;
        if (zero >= 0) {
            info[0] = -5;
            info[1] = fr.start + zero + 1;
            return;
        }
        if (b < h) { /* the Schur complement on c_{b+1} into front b + 1 */
            front next = front_of(h, b + 1, fronts);
            int at = constraint_offset(h, b + 1);
            for (j = 0; j < QN_NX; ++j) {
                double *to = next.f + column_at(next.size, at + j) + at;
                const double *from = fr.f + column_at(fr.size, fr.own + j) + fr.own;
                for (i = j; i < QN_NX; ++i)
                    to[i] += from[i];
            }
        }
    }
    info[14] = negative;
    info[8] = (int)fronts_size(h); /* reals holding the factors */
    info[9] = (int)factor_liw(N);
    *maxfrt = N; /* MA27CD's W: the right-hand side in stage order */
}

#undef F
