/* Private to c_runtime/: Ipopt's MA27 contract implemented on SuiteSparse (AMD, LDL), and the
 * elimination order it uses. Plain C types, no Ipopt header: the C tests include it directly.
 *
 * Ipopt 3.11 calls these through its linear-solver loader (LSL_setMA27; option linear_solver ma27)
 * with MA27's Fortran calling convention: every argument by pointer, 1-based triplets (IRN, ICN)
 * of the lower or upper triangle, duplicates summed. Every result lives in the arrays Ipopt owns
 * (the solver's KKT workspace, kkt_cache.c, only keeps what the structure determines):
 *   IKEEP (3n, kept from analysis to every factorization): P, the elimination tree, column counts
 *   IW (LIW, kept from a factorization to its solves): a header, P, L's pattern, then scratch
 *   A (LA): Ipopt's values in A[0..nz) (rewritten before each factorization), then L and D. */
#ifndef QN_KKT_LDL_H
#define QN_KKT_LDL_H

#include <math.h>
#include <stddef.h>

#ifdef __cplusplus
extern "C" {
#endif

/* a - b c as Debian's libldl computes its updates: GCC contracts them into one fused multiply-add
 * where the target has a fast one (aarch64; not x86-64's baseline), so the kept factorization of
 * kkt_cache.c and MA27CD fuse the same ones and stay LDL's bit for bit (test_kkt_ldl checks it on
 * each target it runs on). */
static inline double qn_ldl_minus_product(double a, double b, double c)
{
#ifdef FP_FAST_FMA
    return fma(-b, c, a);
#else
    return a - b * c;
#endif
}

/* MA27ID: default controls (ICNTL[30], CNTL[5]); none of them changes the factorization. */
void qn_ma27id(int *icntl, double *cntl);

/* MA27AD, the analysis: the elimination order and the symbolic factorization. INFO[0] = 0, or
 * -1 (N < 1), -2 (NZ < 0 or sizes beyond int), 1 (an index out of range); INFO[4] and INFO[5] are
 * the LA and LIW that MA27BD needs. */
void qn_ma27ad(int *n, int *nz, const int *irn, const int *icn, int *iw, int *liw, int *ikeep, int *iw1,
               int *nsteps, int *iflag, int *icntl, double *cntl, int *info, double *ops);

/* MA27BD, the numeric LDL^T. INFO[0] = 0; -3 / -4 (LIW / LA too small, INFO[1] the size needed);
 * -5 (an exactly zero pivot: singular, INFO[1] its index, so Ipopt regularizes). INFO[14] is the
 * number of negative pivots (the inertia Ipopt checks); *MAXFRT the length of MA27CD's W. */
void qn_ma27bd(int *n, int *nz, const int *irn, const int *icn, double *a, int *la, int *iw, int *liw,
               int *ikeep, int *nsteps, int *maxfrt, int *iw1, int *icntl, double *cntl, int *info);

/* MA27CD: solve with the factors of the last MA27BD, RHS overwritten by the solution. */
void qn_ma27cd(int *n, double *a, int *la, int *iw, int *liw, double *w, int *maxfrt, double *rhs, int *iw1,
               int *nsteps, int *icntl, double *cntl);

/* kkt_ordering.c: the stages of the OCP whose KKT matrix Ipopt analyses next, from the descriptor's
 * qn_layout: N stages of `stage` primal entries (X_k, U_k), X_N (QN_NX entries), then g in N + 1
 * blocks of g_block. Ipopt hands the MA27 calls only the matrix, so a solve names its solver's
 * stages before it calls Ipopt and names none (NULL) after it (layout.c qn_layout_kkt); process-wide
 * like the Ipopt it serves, written and read only under the runtime's Ipopt lock. */
typedef struct qn_kkt_work qn_kkt_work; /* kkt_cache.c */
typedef struct qn_kkt_stages {
    int horizon, stage, g_block;
    qn_kkt_work *work; /* the solver's KKT workspace, or NULL: LDL's path at every call */
} qn_kkt_stages;
void qn_kkt_use_stages(const qn_kkt_stages *stages);
const qn_kkt_stages *qn_kkt_named_stages(void); /* the named stages, or NULL */

/* kkt_ordering.c: the order in which to eliminate the nodes of Ipopt's KKT matrix (perm[k] = node
 * eliminated k-th, 0-based). For the KKT matrix of the named stages (nodes [w | g], every entry
 * inside the stage band) the stage order
 *     X_0 U_0 c_0  X_1 U_1 c_1  ...  X_{N-1} U_{N-1} c_{N-1}  c_N X_N
 * (c_k: the multipliers of X_k - x0 or X_k - f(X_{k-1}, U_{k-1})), which meets no zero pivot where
 * a fill-reducing order meets many (c_0's rows have one entry); any other matrix, or any matrix
 * when no stages are named, gets AMD.
 * Returns 1 (stage order), 0 (AMD) or -1 (out of memory: AMD allocates). iw: 2 (n + nz) + 1 ints. */
int qn_kkt_ordering(int n, int nz, const int *irn, const int *icn, int *perm, int *iw);

/* kkt_upper.c: the upper triangle of P A P' by columns in A's numbering (ap: n + 1 starts, ai the other
 * node of each entry), each column's entries in entry order, as LDL reads it; ax (with a) their
 * values, ae their entries, either NULL when not wanted; pinv: P^-1; next: n ints of scratch. */
void qn_kkt_upper_csc(int n, int nz, const int *irn, const int *icn, const double *a, const int *pinv, int *ap,
                      int *ai, double *ax, int *ae, int *next);

/* kkt_ordering.c, its parts: the named stages when the matrix is their KKT matrix (n matches, every
 * index in 1..n, every entry inside their band), else NULL; and their stage order. */
const qn_kkt_stages *qn_kkt_stages_of(int n, int nz, const int *irn, const int *icn);
void qn_kkt_stage_order(const qn_kkt_stages *st, int *perm);

/* kkt_cache.c: a solver's KKT workspace, which keeps what LDL derives from the structure of the
 * named stages' KKT matrix (IKEEP, the permuted upper triangle, the rows of L) from the first
 * analysis of a solver to its last solve, in memory the solver owns (no allocation). Sized for an
 * n-node matrix of at most nz_max entries and lnz_max entries in L; bytes 0: sizes out of range.
 * init: mem of qn_kkt_work_bytes at a 16-byte boundary; NULL when the sizes are out of range. */
size_t qn_kkt_work_bytes(int n, int nz_max, int lnz_max);
qn_kkt_work *qn_kkt_work_init(void *mem, int n, int nz_max, int lnz_max);
int qn_kkt_work_nz(const qn_kkt_work *w); /* the entries of the structure it holds, 0 for none */

/* kkt_cache.c, for MA27AD and MA27BD. analysis: 1 when the named workspace holds this structure
 * (IKEEP copied, *lnz = nnz(L), the stage order recorded as the last ordering), else 0. store:
 * keep a stage-ordered analysis in the named workspace when it fits (else the workspace is
 * emptied). factor: 0 unless the named workspace holds this structure and this IKEEP; else 1, L's
 * row indices in li, L and D as ldl_numeric computes them (bit for bit), *done the index of an
 * exactly zero pivot or n; y: n doubles of scratch. */
int qn_kkt_cache_analysis(int n, int nz, const int *irn, const int *icn, int *ikeep, long *lnz);
void qn_kkt_cache_store(int n, int nz, const int *irn, const int *icn, const int *ikeep, long lnz);
int qn_kkt_cache_factor(int n, int nz, const int *irn, const int *icn, const int *ikeep, const double *a, int *li,
                        double *lx, double *d, double *y, int *done);

/* kkt_ordering.c: the order of the last analysis in this process (LDL's or the block LDL^T's, each
 * through qn_kkt_ordering or qn_kkt_stage_order): 1 (stage order), 0 (AMD), or -1 when none ran
 * since a solve set it to -1. Process-wide like the Ipopt it
 * serves, and touched only under the runtime's Ipopt lock: a solve sets -1, Ipopt's analysis sets
 * the order it used, the solve reads it (its qn_stats.kkt_ordering). */
int qn_kkt_last_ordering(void);
void qn_kkt_set_last_ordering(int ordering);

#ifdef __cplusplus
}
#endif

#endif /* QN_KKT_LDL_H */
