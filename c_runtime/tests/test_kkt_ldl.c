/* The MA27 contract of kkt_ldl.c and kkt_block.c, driven the way Ipopt 3.11's
 * Ma27TSolverInterface drives it (fresh IW and A after the analysis, values rewritten into
 * A[0..nz) before every factorization, W sized by MAXFRT), against a dense LDL^T with known
 * inertia and, for KKT matrices of the OCP's pattern, LAPACK's eigenvalues; and the KKT ordering. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "kkt_block.h"
#include "kkt_ldl.h"
#include "quadnmpc.h"

static int failures;

#define CHECK(cond, ...)                                                   \
    do {                                                                   \
        if (!(cond)) {                                                     \
            ++failures;                                                    \
            printf("FAIL %s:%d: ", __FILE__, __LINE__);                    \
            printf(__VA_ARGS__);                                           \
            printf("\n");                                                  \
        }                                                                  \
    } while (0)

#define MAXN 80 /* a KKT matrix of horizon 3 */
#define MAXNZ (2 * MAXN * MAXN)

/* One implementation of the contract (MA27ID is shared). */
typedef struct adapter {
    const char *name;
    void (*ad)(int *, int *, const int *, const int *, int *, int *, int *, int *, int *, int *, int *, double *,
               int *, double *);
    void (*bd)(int *, int *, const int *, const int *, double *, int *, int *, int *, int *, int *, int *, int *,
               int *, double *, int *);
    void (*cd)(int *, double *, int *, int *, int *, double *, int *, double *, int *, int *, int *, double *);
} adapter;

static const adapter ADAPTERS[] = {
    {"ldl", qn_ma27ad, qn_ma27bd, qn_ma27cd},
    {"block", qn_kkt_block_ma27ad, qn_kkt_block_ma27bd, qn_kkt_block_ma27cd},
};
static const adapter *kkt; /* the one under test */

/* LAPACK: the eigenvalues of a symmetric matrix, the inertia's independent reference */
extern void dsyev_(const char *jobz, const char *uplo, const int *n, double *a, const int *lda, double *w,
                   double *work, const int *lwork, int *info);

/* A symmetric matrix given to the adapter as 1-based triplets. */
typedef struct triplets {
    int n, nz, irn[MAXNZ], icn[MAXNZ];
    double val[MAXNZ];
} triplets;

static void add(triplets *t, int i, int j, double v)
{
    t->irn[t->nz] = i + 1;
    t->icn[t->nz] = j + 1;
    t->val[t->nz] = v;
    ++t->nz;
}

/* A = L D L' for a unit lower L and a diagonal D of chosen signs: the inertia is D's. */
static void known_inertia(int n, const double *d, unsigned seed, double a[MAXN][MAXN])
{
    double l[MAXN][MAXN];
    int i, j, k;
    srand(seed);
    for (i = 0; i < n; ++i)
        for (j = 0; j < n; ++j)
            l[i][j] = i == j ? 1.0 : (j < i && rand() % 3 == 0 ? (double)rand() / RAND_MAX - 0.5 : 0.0);
    for (i = 0; i < n; ++i)
        for (j = 0; j < n; ++j) {
            a[i][j] = 0.0;
            for (k = 0; k < n; ++k)
                a[i][j] += l[i][k] * d[k] * l[j][k];
        }
}

/* The entries of A: lower or upper triangle alternately, every third split into two duplicates. */
static void to_triplets(int n, double a[MAXN][MAXN], triplets *t)
{
    int i, j, e = 0;
    t->n = n;
    t->nz = 0;
    for (j = 0; j < n; ++j)
        for (i = j; i < n; ++i) {
            int r = (e % 2) ? i : j, c = (e % 2) ? j : i;
            if (a[i][j] == 0.0 && i != j)
                continue;
            if (e++ % 3 == 0) {
                add(t, r, c, 0.25 * a[i][j]);
                add(t, c, r, 0.75 * a[i][j]);
            } else {
                add(t, r, c, a[i][j]);
            }
        }
}

/* Dense solve by Gaussian elimination with partial pivoting (the reference). */
static void dense_solve(int n, double a[MAXN][MAXN], const double *b, double *x)
{
    double m[MAXN][MAXN + 1];
    int i, j, k;
    for (i = 0; i < n; ++i) {
        for (j = 0; j < n; ++j)
            m[i][j] = a[i][j];
        m[i][n] = b[i];
    }
    for (k = 0; k < n; ++k) {
        int p = k;
        for (i = k + 1; i < n; ++i)
            if (fabs(m[i][k]) > fabs(m[p][k]))
                p = i;
        for (j = 0; j <= n; ++j) {
            double tmp = m[k][j];
            m[k][j] = m[p][j];
            m[p][j] = tmp;
        }
        for (i = k + 1; i < n; ++i) {
            double f = m[i][k] / m[k][k];
            for (j = k; j <= n; ++j)
                m[i][j] -= f * m[k][j];
        }
    }
    for (i = n - 1; i >= 0; --i) {
        x[i] = m[i][n];
        for (j = i + 1; j < n; ++j)
            x[i] -= m[i][j] * x[j];
        x[i] /= m[i][i];
    }
}

/* What Ipopt does between the calls, with garbage wherever the contract promises nothing. */
typedef struct factorization {
    int info[20], ikeep[3 * MAXN], liw, la, nsteps, maxfrt;
    int *iw;
    double *a;
} factorization;

static void fill_garbage(int *iw, int liw, double *a, int la)
{
    int i;
    for (i = 0; i < liw; ++i)
        iw[i] = -12345;
    for (i = 0; i < la; ++i)
        a[i] = NAN;
}

static int analyse(const triplets *t, factorization *f)
{
    int icntl[30], liw = 2 * (2 * t->nz + 3 * t->n + 1), iflag = 0, n = t->n, nz = t->nz;
    int *iw = malloc(sizeof(int) * (size_t)liw), *iw1 = malloc(sizeof(int) * (size_t)(2 * n));
    double cntl[5], ops;
    qn_ma27id(icntl, cntl);
    kkt->ad(&n, &nz, t->irn, t->icn, iw, &liw, f->ikeep, iw1, &f->nsteps, &iflag, icntl, cntl, f->info, &ops);
    free(iw);
    free(iw1);
    f->iw = NULL;
    f->a = NULL;
    if (f->info[0] != 0)
        return f->info[0];
    f->liw = f->info[5]; /* Ipopt: ma27_liw_init_factor x INFO(6); 1.0 in quadnmpc */
    f->la = f->info[4];
    f->iw = malloc(sizeof(int) * (size_t)f->liw);
    f->a = malloc(sizeof(double) * (size_t)f->la);
    fill_garbage(f->iw, f->liw, f->a, f->la);
    return 0;
}

static int factorize(const triplets *t, factorization *f)
{
    int icntl[30], n = t->n, nz = t->nz, *iw1 = malloc(sizeof(int) * (size_t)(2 * n));
    double cntl[5];
    qn_ma27id(icntl, cntl);
    memcpy(f->a, t->val, sizeof(double) * (size_t)t->nz);
    kkt->bd(&n, &nz, t->irn, t->icn, f->a, &f->la, f->iw, &f->liw, f->ikeep, &f->nsteps, &f->maxfrt, iw1, icntl,
            cntl, f->info);
    free(iw1);
    return f->info[0];
}

static void solve(const triplets *t, factorization *f, double *rhs)
{
    int icntl[30], n = t->n, *iw1 = malloc(sizeof(int) * (size_t)f->nsteps);
    double cntl[5], *w = malloc(sizeof(double) * (size_t)f->maxfrt);
    qn_ma27id(icntl, cntl);
    kkt->cd(&n, f->a, &f->la, f->iw, &f->liw, w, &f->maxfrt, rhs, iw1, &f->nsteps, icntl, cntl);
    free(iw1);
    free(w);
}

static void release(factorization *f)
{
    free(f->iw);
    free(f->a);
}

static void test_inertia_and_solution(void)
{
    static const double signs[4][MAXN] = {
        {1, 1, 1, 1, 1, 1, 1, 1, 1, 1},             /* definite */
        {2, -1, 3, -0.5, 1, -4, 1, 1, -1, 2},       /* indefinite */
        {-1, -2, -3, -1, -1, -1, -2, -3, -1, -1},   /* negative definite */
        {1e-3, -1e3, 1, -1, 1e2, -1e-2, 1, 1, 1, -1} /* badly scaled */
    };
    int c, rep;
    for (c = 0; c < 4; ++c)
        for (rep = 0; rep < 5; ++rep) {
            double a[MAXN][MAXN], b[MAXN], x[MAXN], rhs[MAXN], err = 0.0;
            int n = 6 + rep, negative = 0, i;
            triplets t;
            factorization f;
            known_inertia(n, signs[c], 17u * (unsigned)(c + 1) + (unsigned)rep, a);
            to_triplets(n, a, &t);
            for (i = 0; i < n; ++i) {
                negative += signs[c][i] < 0;
                b[i] = rhs[i] = sin(1.0 + i);
            }
            CHECK(analyse(&t, &f) == 0, "analysis failed: INFO(1) = %d", f.info[0]);
            if (!f.a)
                continue;
            CHECK(factorize(&t, &f) == 0, "factorization failed: INFO(1) = %d", f.info[0]);
            CHECK(f.info[14] == negative, "case %d n %d: %d negative pivots, inertia has %d", c, n, f.info[14],
                  negative);
            CHECK(f.maxfrt >= n, "MAXFRT %d < n %d", f.maxfrt, n);
            solve(&t, &f, rhs);
            dense_solve(n, a, b, x);
            for (i = 0; i < n; ++i)
                err = fmax(err, fabs(rhs[i] - x[i]) / (1.0 + fabs(x[i])));
            CHECK(err < 1e-9, "case %d n %d: solution differs from the dense solve by %g", c, n, err);
            /* Ipopt refactorizes with new values in A[0..nz) and the same structure */
            for (i = 0; i < t.nz; ++i)
                t.val[i] *= 2.0;
            for (i = 0; i < n; ++i)
                rhs[i] = b[i];
            CHECK(factorize(&t, &f) == 0 && f.info[14] == negative, "refactorization changed the inertia");
            solve(&t, &f, rhs);
            err = 0.0;
            for (i = 0; i < n; ++i)
                err = fmax(err, fabs(2.0 * rhs[i] - x[i]) / (1.0 + fabs(x[i])));
            CHECK(err < 1e-9, "refactorized solve differs by %g", err);
            release(&f);
        }
}

/* An exactly zero pivot is "singular" (-5), so Ipopt perturbs the matrix; a tiny one is not. */
static void test_singular(void)
{
    triplets t = {0};
    factorization f;
    double rhs[2] = {1.0, 2.0};
    t.n = 2;
    add(&t, 0, 0, 1.0);
    add(&t, 1, 0, 1.0);
    add(&t, 1, 1, 1.0); /* [[1 1] [1 1]] */
    CHECK(analyse(&t, &f) == 0, "analysis of a singular matrix failed");
    CHECK(factorize(&t, &f) == -5, "singular matrix: INFO(1) = %d, expected -5", f.info[0]);
    t.val[2] = 1.0 - 1e-14; /* nonsingular, one pivot of -1e-14: legitimate, one negative eigenvalue */
    CHECK(factorize(&t, &f) == 0 && f.info[14] == 1, "tiny pivot: INFO(1) = %d, negatives %d", f.info[0],
          f.info[14]);
    solve(&t, &f, rhs);
    {
        double det = t.val[2] - 1.0, x0 = (t.val[2] - 2.0) / det, x1 = 1.0 / det; /* Cramer */
        CHECK(fabs(rhs[0] / x0 - 1.0) < 1e-6 && fabs(rhs[1] / x1 - 1.0) < 1e-6, "tiny pivot: x = (%g, %g), not (%g, %g)",
              rhs[0], rhs[1], x0, x1);
    }
    release(&f);
}

static void test_bad_arguments(void)
{
    triplets t = {0};
    factorization f;
    t.n = 3;
    add(&t, 0, 0, 1.0);
    add(&t, 3, 1, 1.0); /* row 4 of a 3x3 matrix */
    CHECK(analyse(&t, &f) == 1, "index out of range: INFO(1) = %d, expected 1", f.info[0]);
    t.n = 0;
    CHECK(analyse(&t, &f) == -1, "N = 0: INFO(1) = %d, expected -1", f.info[0]);
    t.n = 3;
    t.nz = 1;
    CHECK(analyse(&t, &f) == 0, "diagonal-only pattern refused");
    t.val[0] = 2.0;
    f.la -= 1; /* Ipopt grows LA by INFO(2) and calls again */
    CHECK(factorize(&t, &f) == -4 && f.info[1] == f.la + 1, "LA too small: INFO = %d, %d", f.info[0], f.info[1]);
    f.la += 1;
    f.liw -= 1;
    CHECK(factorize(&t, &f) == -3 && f.info[1] == f.liw + 1, "LIW too small: INFO = %d, %d", f.info[0], f.info[1]);
    release(&f);
}

/* The pattern of Ipopt's KKT matrix of an OCP with horizon N: [w | g] (layout.c), lower triangle. */
#define STAGE (QN_NX + QN_NU)
static int kkt_pattern(int horizon, int *irn, int *icn)
{
    int n_w = horizon * STAGE + QN_NX, nz = 0, k, i, j;
    for (k = 0; k <= horizon; ++k) { /* Hessian blocks and diagonal */
        int size = k < horizon ? STAGE : QN_NX;
        for (i = 0; i < size; ++i)
            for (j = 0; j <= i; ++j) {
                irn[nz] = k * STAGE + i + 1;
                icn[nz++] = k * STAGE + j + 1;
            }
    }
    for (k = 0; k <= horizon; ++k)
        for (i = 0; i < QN_NX; ++i) {
            int row = n_w + k * QN_NX + i + 1;
            irn[nz] = row; /* X_k */
            icn[nz++] = k * STAGE + i + 1;
            if (k > 0)
                for (j = 0; j < STAGE; ++j) { /* X_{k-1}, U_{k-1} */
                    irn[nz] = row;
                    icn[nz++] = (k - 1) * STAGE + j + 1;
                }
            irn[nz] = row; /* -delta_c on the diagonal */
            icn[nz++] = row;
        }
    return nz;
}

static void test_ordering(void)
{
    enum { H = 3, N = H * (STAGE + QN_NX) + 2 * QN_NX, NZ = 4000 };
    static int irn[NZ], icn[NZ], iw[2 * (N + 1 + NZ) + 1];
    int perm[N + 1], seen[N + 1] = {0}, nz = kkt_pattern(H, irn, icn), n_w = H * STAGE + QN_NX, k, ok = 1;
    qn_kkt_stages stages = {H, STAGE, QN_NX, NULL}, longer = {H + 1, STAGE, QN_NX, NULL},
                  wider = {H, STAGE + 1, QN_NX, NULL};
    qn_kkt_use_stages(NULL);
    CHECK(qn_kkt_ordering(N, nz, irn, icn, perm, iw) == 0, "a matrix got the stage order with no stages named");
    qn_kkt_use_stages(&longer);
    CHECK(qn_kkt_ordering(N, nz, irn, icn, perm, iw) == 0, "another horizon's stages gave the stage order");
    qn_kkt_use_stages(&wider);
    CHECK(qn_kkt_ordering(N, nz, irn, icn, perm, iw) == 0, "stages of another size gave the stage order");
    qn_kkt_use_stages(&stages);
    CHECK(qn_kkt_ordering(N, nz, irn, icn, perm, iw) == 1, "the named stages' KKT matrix got AMD");
    for (k = 0; k < N; ++k)
        ok = ok && perm[k] >= 0 && perm[k] < N && !seen[perm[k]]++;
    CHECK(ok, "the stage order is not a permutation");
    CHECK(perm[0] == 0 && perm[STAGE] == n_w, "X_0, U_0 first, then c_0 (got %d, %d)", perm[0], perm[STAGE]);
    CHECK(perm[N - 1] == H * STAGE + QN_NX - 1 && perm[N - QN_NX - 1] == n_w + (H + 1) * QN_NX - 1,
          "c_N then X_N last");
    /* an entry outside the stage band (X_0 with X_2): not this OCP, AMD instead */
    irn[nz] = 2 * STAGE + 1;
    icn[nz] = 1;
    CHECK(qn_kkt_ordering(N, nz + 1, irn, icn, perm, iw) == 0, "a foreign pattern got the stage order");
    for (k = 0; k < N; ++k)
        seen[k] = 0;
    ok = 1;
    for (k = 0; k < N; ++k)
        ok = ok && perm[k] >= 0 && perm[k] < N && !seen[perm[k]]++;
    CHECK(ok, "AMD's order is not a permutation");
    CHECK(qn_kkt_ordering(N + 1, nz, irn, icn, perm, iw) == 0, "a matrix of another size got the stage order");
    qn_kkt_use_stages(NULL);
}

/* The number of negative eigenvalues (LAPACK), and whether none is within 1e-9 of zero. */
static int negative_eigenvalues(int n, double a[MAXN][MAXN], int *clear_of_zero)
{
    static double m[MAXN * MAXN], w[MAXN], work[8 * MAXN];
    int i, j, info, lwork = 8 * MAXN, negative = 0;
    for (i = 0; i < n; ++i)
        for (j = 0; j < n; ++j)
            m[i + j * n] = a[i][j];
    dsyev_("N", "L", &n, m, &n, w, work, &lwork, &info);
    *clear_of_zero = info == 0;
    for (i = 0; i < n; ++i) {
        negative += w[i] < 0.0;
        *clear_of_zero = *clear_of_zero && fabs(w[i]) > 1e-9;
    }
    return negative;
}

/* A KKT matrix of the OCP's pattern with random values: Hessian blocks with `hess_diag` on the
 * diagonal and random couplings, the dynamics' Jacobian [-A -B I], -delta_c on the constraints. */
static void ocp_matrix(int horizon, double hess_diag, double delta_c, unsigned seed, double a[MAXN][MAXN])
{
    static int irn[MAXNZ], icn[MAXNZ];
    int n = horizon * (STAGE + QN_NX) + 2 * QN_NX, n_w = horizon * STAGE + QN_NX, nz = kkt_pattern(horizon, irn, icn);
    int e, i, j;
    srand(seed);
    for (i = 0; i < n; ++i)
        for (j = 0; j < n; ++j)
            a[i][j] = 0.0;
    for (e = 0; e < nz; ++e) {
        int r = irn[e] - 1, c = icn[e] - 1;
        double v = (double)rand() / RAND_MAX - 0.5;
        if (r == c)
            v = r < n_w ? hess_diag : -delta_c;
        else if (r >= n_w && c == (r - n_w) / QN_NX * STAGE + (r - n_w) % QN_NX)
            v = 1.0; /* d c_k / d X_k */
        a[r][c] = a[c][r] = v;
    }
}

/* Both adapters on KKT matrices of the OCP (the block one factorizes them in stage fronts): the
 * inertia LAPACK's eigenvalues give, and the dense solution. LDL pivots in a fixed order without a
 * threshold, stable only while no pivot comes near zero: for definite Hessian blocks (case 0) and
 * N >= 3 (the stage order eliminates c_N before X_N, and c_N's pivots are near zero until the
 * inputs of 3 stages span the 8 states). The block adapter pivots: every case, also indefinite
 * Hessians and a zero diagonal, where LDL's first pivot is exactly zero (-5). */
static void test_ocp_matrices(void)
{
    static const double diagonal[] = {8.0, 0.3, -1.0, 0.0};
    static double a[MAXN][MAXN];
    static triplets t;
    int h, c, rep;
    for (h = 1; h <= 3; ++h)
        for (c = 0; c < 4; ++c)
            for (rep = 0; rep < 3; ++rep) {
                double b[MAXN], x[MAXN], rhs[MAXN], err = 0.0;
                int n = h * (STAGE + QN_NX) + 2 * QN_NX, negative, clear, i, rc;
                factorization f;
                qn_kkt_stages stages = {h, STAGE, QN_NX, NULL};
                ocp_matrix(h, diagonal[c], rep == 2 ? 1e-8 : 0.0, 101u * (unsigned)h + 7u * (unsigned)c + (unsigned)rep, a);
                to_triplets(n, a, &t);
                negative = negative_eigenvalues(n, a, &clear);
                if (!clear)
                    continue; /* a random matrix too close to singular to check an inertia */
                for (i = 0; i < n; ++i)
                    b[i] = rhs[i] = cos(0.3 * i);
                qn_kkt_use_stages(&stages);
                CHECK(analyse(&t, &f) == 0, "%s: analysis of an OCP matrix failed", kkt->name);
                qn_kkt_use_stages(NULL); /* the analysis keeps what it needs (IKEEP) */
                if (!f.a)
                    continue;
                if (kkt->ad == qn_kkt_block_ma27ad)
                    CHECK(f.nsteps == h + 1, "block: %d fronts for horizon %d", f.nsteps, h);
                rc = factorize(&t, &f);
                if ((c > 0 || h < 3) && kkt->ad == qn_ma27ad) {
                    CHECK(diagonal[c] != 0.0 || rc == -5, "ldl: zero first pivot not reported singular (%d)", rc);
                    release(&f);
                    continue;
                }
                CHECK(rc == 0, "%s h %d case %d: factorization failed: INFO(1) = %d", kkt->name, h, c, rc);
                CHECK(f.info[14] == negative, "%s h %d case %d: %d negative pivots, %d negative eigenvalues",
                      kkt->name, h, c, f.info[14], negative);
                solve(&t, &f, rhs);
                dense_solve(n, a, b, x);
                for (i = 0; i < n; ++i)
                    err = fmax(err, fabs(rhs[i] - x[i]) / (1.0 + fabs(x[i])));
                CHECK(err < 1e-8, "%s h %d case %d: solution differs from the dense solve by %g", kkt->name, h, c, err);
                release(&f);
            }
}

/* The block adapter asks for its own LA and LIW and refuses less, as MA27 does; a matrix that is
 * all zeros has no pivot in any front. */
static void test_block_workspace(void)
{
    static double a[MAXN][MAXN];
    static triplets t;
    factorization f;
    int n = 2 * (STAGE + QN_NX) + 2 * QN_NX, i;
    qn_kkt_stages stages = {2, STAGE, QN_NX, NULL};
    ocp_matrix(2, 3.0, 0.0, 5u, a);
    to_triplets(n, a, &t);
    qn_kkt_use_stages(&stages);
    CHECK(analyse(&t, &f) == 0 && f.nsteps == 3, "block analysis of a horizon-2 matrix");
    qn_kkt_use_stages(NULL);
    f.la -= 1;
    CHECK(factorize(&t, &f) == -4 && f.info[1] == f.la + 1, "block, LA too small: INFO = %d, %d", f.info[0],
          f.info[1]);
    f.la += 1;
    f.liw -= 1;
    CHECK(factorize(&t, &f) == -3 && f.info[1] == f.liw + 1, "block, LIW too small: INFO = %d, %d", f.info[0],
          f.info[1]);
    f.liw += 1;
    for (i = 0; i < t.nz; ++i)
        t.val[i] = 0.0;
    CHECK(factorize(&t, &f) == -5, "block, zero matrix: INFO(1) = %d, expected -5", f.info[0]);
    release(&f);
}

/* One analysis, factorization and solve of t by adapter k with `stages` named during the analysis:
 * INFO(1) of the factorization, the fronts in *nsteps, the solution in x (b's solution). */
static int factor_and_solve(const adapter *k, const qn_kkt_stages *stages, const triplets *t, const double *b,
                            double *x, int *nsteps)
{
    factorization f;
    int rc;
    kkt = k;
    qn_kkt_use_stages(stages);
    rc = analyse(t, &f);
    qn_kkt_use_stages(NULL); /* the analysis keeps what the factorization needs (IKEEP) */
    if (rc != 0)
        return rc;
    *nsteps = f.nsteps;
    memcpy(x, b, sizeof(double) * (size_t)t->n);
    rc = factorize(t, &f);
    if (rc == 0)
        solve(t, &f, x);
    release(&f);
    return rc;
}

/* The block adapter takes its fronts from the named stages only: unnamed, or named with another
 * shape, it is the LDL adapter on an OCP's matrix (same INFO, same fronts, the same solution bit for
 * bit); named, it factorizes in N + 1 fronts and solves as the dense solve does. */
static void test_block_needs_stages(void)
{
    static double a[MAXN][MAXN];
    static triplets t;
    enum { H = 3 };
    const qn_kkt_stages named = {H, STAGE, QN_NX, NULL}, other = {H, STAGE, QN_NX + 1, NULL};
    const qn_kkt_stages *cases[] = {NULL, &other};
    double b[MAXN], x[MAXN], y[MAXN], ref[MAXN], err = 0.0;
    int n = H * (STAGE + QN_NX) + 2 * QN_NX, c, i, fronts_block = 0, fronts_ldl = 0, rc_block, rc_ldl;
    ocp_matrix(H, 8.0, 0.0, 11u, a);
    to_triplets(n, a, &t);
    for (i = 0; i < n; ++i)
        b[i] = cos(0.7 * i);
    for (c = 0; c < 2; ++c) {
        rc_block = factor_and_solve(&ADAPTERS[1], cases[c], &t, b, x, &fronts_block);
        rc_ldl = factor_and_solve(&ADAPTERS[0], cases[c], &t, b, y, &fronts_ldl);
        CHECK(rc_block == rc_ldl && fronts_block == fronts_ldl && fronts_block != H + 1,
              "block, case %d: not the LDL adapter (INFO %d vs %d, fronts %d vs %d)", c, rc_block, rc_ldl,
              fronts_block, fronts_ldl);
        CHECK(rc_block != 0 || memcmp(x, y, sizeof(double) * (size_t)n) == 0, "block, case %d: not LDL's solution", c);
    }
    rc_block = factor_and_solve(&ADAPTERS[1], &named, &t, b, x, &fronts_block);
    CHECK(rc_block == 0 && fronts_block == H + 1, "block, named stages: INFO %d, %d fronts", rc_block, fronts_block);
    dense_solve(n, a, b, ref);
    for (i = 0; i < n; ++i)
        err = fmax(err, fabs(x[i] - ref[i]) / (1.0 + fabs(ref[i])));
    CHECK(err < 1e-8, "block, named stages: solution differs from the dense solve by %g", err);
}

/* LDL's analysis, factorization and solve of t with `stages` named through all three, as a solve
 * names them around Ipopt: INFO(1), the solution of b in x, IKEEP in ikeep (when INFO(1) is 0). */
static int ldl_named(const qn_kkt_stages *stages, const triplets *t, const double *b, double *x, int *ikeep)
{
    factorization f;
    int rc;
    kkt = &ADAPTERS[0];
    qn_kkt_use_stages(stages);
    rc = analyse(t, &f);
    if (rc == 0) {
        memcpy(ikeep, f.ikeep, sizeof(int) * 3 * (size_t)t->n);
        memcpy(x, b, sizeof(double) * (size_t)t->n);
        rc = factorize(t, &f);
        if (rc == 0)
            solve(t, &f, x);
        release(&f);
    }
    qn_kkt_use_stages(NULL);
    return rc;
}

/* ldl_named with the workspace named and without any: the same INFO, IKEEP and solution bit for bit. */
static int same_as_plain(const qn_kkt_stages *with_work, const triplets *t, const double *b, const char *what)
{
    qn_kkt_stages plain = *with_work;
    double x[MAXN], y[MAXN];
    int ikeep_w[3 * MAXN], ikeep_p[3 * MAXN], rc_w, rc_p, same;
    plain.work = NULL;
    rc_w = ldl_named(with_work, t, b, x, ikeep_w);
    rc_p = ldl_named(&plain, t, b, y, ikeep_p);
    same = rc_w == rc_p && (rc_w != 0 || (memcmp(ikeep_w, ikeep_p, sizeof(int) * 3 * (size_t)t->n) == 0
                                          && memcmp(x, y, sizeof(double) * (size_t)t->n) == 0));
    CHECK(same, "workspace, %s: not LDL's analysis and solution bit for bit (INFO %d vs %d)", what, rc_w, rc_p);
    return rc_w;
}

/* The solver's KKT workspace (kkt_cache.c): it keeps a stage-ordered structure from one analysis
 * to the next and to every factorization, and never changes a result: every case below is LDL's
 * own bit for bit, and any matrix it does not hold (another pattern, one too large for it, one
 * outside the stages, an IKEEP of another analysis) takes LDL's path. */
static void test_workspace(void)
{
    enum { H = 3, N = H * (STAGE + QN_NX) + 2 * QN_NX };
    static double a[MAXN][MAXN];
    static triplets t, u;
    static char mem[1 << 18], small[1 << 18];
    qn_kkt_stages st = {H, STAGE, QN_NX, NULL};
    double b[MAXN], x[MAXN], ref[MAXN], err = 0.0;
    int ikeep[3 * MAXN], i, rc, nz;
    CHECK(qn_kkt_work_bytes(N, MAXNZ, N * (STAGE + 2 * QN_NX)) <= sizeof mem, "workspace larger than the test's");
    st.work = qn_kkt_work_init(mem, N, MAXNZ, N * (STAGE + 2 * QN_NX));
    CHECK(st.work && qn_kkt_work_nz(st.work) == 0, "a new workspace holds a structure");
    CHECK(!qn_kkt_work_init(mem, 0, 10, 10) && qn_kkt_work_bytes(N, -1, 0) == 0, "sizes out of range accepted");
    ocp_matrix(H, 8.0, 0.0, 21u, a);
    to_triplets(N, a, &t);
    for (i = 0; i < N; ++i)
        b[i] = sin(0.4 * i) + 1.0;
    /* the first analysis keeps the structure; the next ones (fresh IW and A) hit it */
    CHECK(same_as_plain(&st, &t, b, "first analysis") == 0, "the OCP matrix did not factorize");
    CHECK(qn_kkt_work_nz(st.work) == t.nz, "the stage-ordered structure was not kept (%d of %d entries)",
          qn_kkt_work_nz(st.work), t.nz);
    qn_kkt_set_last_ordering(-1);
    rc = ldl_named(&st, &t, b, x, ikeep);
    CHECK(rc == 0 && qn_kkt_last_ordering() == 1, "a kept analysis did not report the stage order (%d)",
          qn_kkt_last_ordering());
    dense_solve(N, a, b, ref);
    for (i = 0; i < N; ++i)
        err = fmax(err, fabs(x[i] - ref[i]) / (1.0 + fabs(ref[i])));
    CHECK(err < 1e-8, "workspace: solution differs from the dense solve by %g", err);
    same_as_plain(&st, &t, b, "kept analysis");
    /* new values on the kept pattern: a regularized constraint block, then an exactly zero pivot */
    ocp_matrix(H, 8.0, 1e-8, 22u, a);
    to_triplets(N, a, &u);
    CHECK(memcmp(u.irn, t.irn, sizeof(int) * (size_t)t.nz) == 0, "the test's pattern changed with the values");
    same_as_plain(&st, &u, b, "new values");
    for (i = 0; i < u.nz; ++i)
        if (u.irn[i] == 1 && u.icn[i] == 1)
            u.val[i] = 0.0;
    CHECK(same_as_plain(&st, &u, b, "zero pivot") == -5, "workspace: the zero first pivot was not -5");
    CHECK(qn_kkt_work_nz(st.work) == t.nz, "new values replaced the kept structure");
    /* another pattern of the same stages: analysed anew and kept in place of the first */
    u = t;
    for (i = 0; i < u.nz; ++i)
        if (u.irn[i] != u.icn[i] && u.irn[i] <= STAGE && u.icn[i] <= STAGE)
            u.irn[i] = u.icn[i]; /* a Hessian coupling of stage 0 becomes a duplicate on its diagonal */
    same_as_plain(&st, &u, b, "changed pattern");
    CHECK(qn_kkt_work_nz(st.work) == u.nz, "the changed pattern was not kept");
    /* the first pattern back, then factorizations with an IKEEP the workspace did not compute (AMD's,
     * no stages named at the analysis): LDL's path on AMD's order, with or without the workspace */
    same_as_plain(&st, &t, b, "first pattern again");
    {
        const qn_kkt_stages *at_factor[2] = {&st, NULL};
        double z[2][MAXN];
        int c;
        ocp_matrix(H, 8.0, 0.1, 23u, a); /* AMD meets c_0's zero pivots when delta_c is 0 */
        to_triplets(N, a, &u);
        kkt = &ADAPTERS[0];
        for (c = 0; c < 2; ++c) {
            factorization f;
            qn_kkt_use_stages(NULL);
            CHECK(analyse(&u, &f) == 0, "AMD analysis");
            memcpy(z[c], b, sizeof(double) * (size_t)N);
            qn_kkt_use_stages(at_factor[c]);
            CHECK(factorize(&u, &f) == 0, "factorization in AMD's order");
            solve(&u, &f, z[c]);
            qn_kkt_use_stages(NULL);
            release(&f);
        }
        CHECK(memcmp(z[0], z[1], sizeof(double) * (size_t)N) == 0, "workspace: used with another analysis' IKEEP");
    }
    /* a workspace too small for the matrix: nothing kept, LDL's path */
    nz = t.nz;
    {
        qn_kkt_stages tight = st;
        tight.work = qn_kkt_work_init(small, N, nz - 1, N * (STAGE + 2 * QN_NX));
        same_as_plain(&tight, &t, b, "entries beyond nz_max");
        CHECK(qn_kkt_work_nz(tight.work) == 0, "a matrix larger than the workspace was kept");
        tight.work = qn_kkt_work_init(small, N, nz, 10);
        same_as_plain(&tight, &t, b, "L beyond lnz_max");
        CHECK(qn_kkt_work_nz(tight.work) == 0, "an L larger than the workspace was kept");
    }
    /* an entry outside the stage band: AMD, as without a workspace, and the kept structure stays */
    u = t;
    u.irn[u.nz] = 2 * STAGE + 1;
    u.icn[u.nz] = 1;
    u.val[u.nz++] = 1e-3;
    qn_kkt_set_last_ordering(-1);
    same_as_plain(&st, &u, b, "outside the band");
    CHECK(qn_kkt_last_ordering() == 0, "a matrix outside the stage band got the stage order");
    CHECK(qn_kkt_work_nz(st.work) == t.nz, "an AMD-ordered matrix replaced the kept structure");
}

int main(void)
{
    size_t i;
    for (i = 0; i < sizeof ADAPTERS / sizeof *ADAPTERS; ++i) {
        kkt = &ADAPTERS[i];
        test_inertia_and_solution();
        test_singular();
        test_bad_arguments();
        test_ocp_matrices();
    }
    kkt = &ADAPTERS[1];
    test_block_workspace();
    test_block_needs_stages();
    test_ordering();
    test_workspace();
    if (failures) {
        printf("%d failures\n", failures);
        return 1;
    }
    printf("ok kkt_ldl, kkt_block (MA27 contract, inertia, singular, workspace, OCP matrices, named stages, ordering)\n");
    return 0;
}
