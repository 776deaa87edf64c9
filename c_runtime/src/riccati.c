/* The discrete algebraic Riccati equation of the hover linearisation, for weights changed at run
 * time (qn_set_weights): P = A'PA - A'PB (R + B'PB)^-1 B'PA + Q gives the baseline's terminal weight
 * T and the cold start's LQR gain. codegen/ocp.py hover_lqr computes the generated weights' with
 * scipy; this is the same equation for new weights, solved by the structure-preserving doubling
 * algorithm (Chu, Fan, Lin 2005: quadratic convergence, about 10 to 20 steps here), with
 * Gaussian elimination for the small systems. Everything lives on the stack. */
#include <math.h>
#include <string.h>

#include "internal.h"

#define N QN_NX
#define M QN_NU
#define MAX_STEPS 100
#define REL_TOL 1e-14

/* Solve S X = RHS in place (S n x n, RHS n x m, row-major; S is overwritten) by Gaussian
 * elimination with partial pivoting; 0 when S is singular. */
static int solve(int n, double *S, int m, double *RHS)
{
    int i, j, k, piv;
    for (k = 0; k < n; ++k) {
        piv = k;
        for (i = k + 1; i < n; ++i)
            if (fabs(S[i * n + k]) > fabs(S[piv * n + k]))
                piv = i;
        if (!(fabs(S[piv * n + k]) > 0.0))
            return 0;
        if (piv != k) {
            for (j = 0; j < n; ++j) {
                double t = S[k * n + j]; S[k * n + j] = S[piv * n + j]; S[piv * n + j] = t;
            }
            for (j = 0; j < m; ++j) {
                double t = RHS[k * m + j]; RHS[k * m + j] = RHS[piv * m + j]; RHS[piv * m + j] = t;
            }
        }
        for (i = k + 1; i < n; ++i) {
            double f = S[i * n + k] / S[k * n + k];
            for (j = k; j < n; ++j)
                S[i * n + j] -= f * S[k * n + j];
            for (j = 0; j < m; ++j)
                RHS[i * m + j] -= f * RHS[k * m + j];
        }
    }
    for (k = n - 1; k >= 0; --k)
        for (j = 0; j < m; ++j) {
            double acc = RHS[k * m + j];
            for (i = k + 1; i < n; ++i)
                acc -= S[k * n + i] * RHS[i * m + j];
            RHS[k * m + j] = acc / S[k * n + k];
        }
    return 1;
}

/* C = op(A) B for n x n matrices, op(A) = A or A' (transpose_a) */
static void mul(const double *A, int transpose_a, const double *B, double *C)
{
    int i, j, k;
    for (i = 0; i < N; ++i)
        for (j = 0; j < N; ++j) {
            double acc = 0.0;
            for (k = 0; k < N; ++k)
                acc += (transpose_a ? A[k * N + i] : A[i * N + k]) * B[k * N + j];
            C[i * N + j] = acc;
        }
}

static void symmetrize(double *S)
{
    int i, j;
    for (i = 0; i < N; ++i)
        for (j = 0; j < i; ++j)
            S[i * N + j] = S[j * N + i] = 0.5 * (S[i * N + j] + S[j * N + i]);
}

/* SDA: A_0 = A, G_0 = B R^-1 B', H_0 = Q; with W = I + G_k H_k,
 *   A_k+1 = A_k W^-1 A_k,  G_k+1 = G_k + A_k W^-1 G_k A_k',  H_k+1 = H_k + A_k' H_k W^-1 A_k,
 * and H_k -> P. */
static int doubling(const double *A0, const double *B, const double q[N], const double r[M], double *P)
{
    double A[N * N], G[N * N], H[N * N], W[N * N], Z[N * N * 2], T1[N * N], T2[N * N];
    int i, j, k, step;
    memcpy(A, A0, sizeof A);
    memset(H, 0, sizeof H);
    for (i = 0; i < N; ++i) {
        H[i * N + i] = q[i];
        for (j = 0; j < N; ++j) {
            double acc = 0.0;
            for (k = 0; k < M; ++k)
                acc += B[i * M + k] * B[j * M + k] / r[k];
            G[i * N + j] = acc;
        }
    }
    for (step = 0; step < MAX_STEPS; ++step) {
        double change = 0.0, size = 0.0;
        mul(G, 0, H, W);
        for (i = 0; i < N; ++i)
            W[i * N + i] += 1.0;
        for (i = 0; i < N; ++i) /* Z = W^-1 [A, G] */
            for (j = 0; j < N; ++j) {
                Z[i * 2 * N + j] = A[i * N + j];
                Z[i * 2 * N + N + j] = G[i * N + j];
            }
        if (!solve(N, W, 2 * N, Z))
            return 0;
        for (i = 0; i < N; ++i)
            for (j = 0; j < N; ++j) {
                T1[i * N + j] = Z[i * 2 * N + j];     /* W^-1 A */
                T2[i * N + j] = Z[i * 2 * N + N + j]; /* W^-1 G */
            }
        mul(H, 0, T1, W);            /* H W^-1 A */
        mul(A, 1, W, Z);             /* A' H W^-1 A */
        for (i = 0; i < N * N; ++i) {
            change = fmax(change, fabs(Z[i]));
            H[i] += Z[i];
            size = fmax(size, fabs(H[i]));
        }
        symmetrize(H);
        mul(A, 0, T2, W);            /* A W^-1 G */
        for (i = 0; i < N; ++i)      /* G += (A W^-1 G) A' */
            for (j = 0; j < N; ++j) {
                double acc = 0.0;
                for (k = 0; k < N; ++k)
                    acc += W[i * N + k] * A[j * N + k];
                G[i * N + j] += acc;
            }
        symmetrize(G);
        mul(A, 0, T1, W);            /* A W^-1 A */
        memcpy(A, W, sizeof A);
        if (!isfinite(size))
            return 0;
        if (change <= REL_TOL * size) {
            memcpy(P, H, sizeof H);
            return 1;
        }
    }
    return 0;
}

int qn_riccati(const double *A, const double *B, const double q[QN_NX], const double r[QN_NU],
               double P[QN_NX * QN_NX], double K[QN_NU * QN_NX])
{
    double X[N * N], BtP[M * N], S[M * M], BtPA[M * N];
    int i, j, k;
    if (!doubling(A, B, q, r, X))
        return 0;
    for (i = 0; i < M; ++i) /* B'P */
        for (j = 0; j < N; ++j) {
            double acc = 0.0;
            for (k = 0; k < N; ++k)
                acc += B[k * M + i] * X[k * N + j];
            BtP[i * N + j] = acc;
        }
    for (i = 0; i < M; ++i) { /* S = R + B'PB, BtPA = B'PA */
        for (j = 0; j < M; ++j) {
            double acc = i == j ? r[i] : 0.0;
            for (k = 0; k < N; ++k)
                acc += BtP[i * N + k] * B[k * M + j];
            S[i * M + j] = acc;
        }
        for (j = 0; j < N; ++j) {
            double acc = 0.0;
            for (k = 0; k < N; ++k)
                acc += BtP[i * N + k] * A[k * N + j];
            BtPA[i * N + j] = acc;
        }
    }
    if (!solve(M, S, N, BtPA))
        return 0;
    memcpy(P, X, sizeof X);
    memcpy(K, BtPA, sizeof BtPA);
    return 1;
}
