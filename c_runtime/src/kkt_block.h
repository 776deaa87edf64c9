/* Private to c_runtime/: Ipopt's MA27 contract (kkt_ldl.h, same arguments and INFO codes) on the
 * stage blocks of the OCP's KKT matrix (kkt_block.c: dense fronts, Bunch-Kaufman pivots); any
 * matrix that is not an OCP's goes to the LDL adapter of kkt_ldl.h. */
#ifndef QN_KKT_BLOCK_H
#define QN_KKT_BLOCK_H

#ifdef __cplusplus
extern "C" {
#endif

/* MA27AD: the stage order and the fronts' sizes (INFO[4], INFO[5]: the LA and LIW of MA27BD). */
void qn_kkt_block_ma27ad(int *n, int *nz, const int *irn, const int *icn, int *iw, int *liw, int *ikeep, int *iw1,
                         int *nsteps, int *iflag, int *icntl, double *cntl, int *info, double *ops);

/* MA27BD: the block LDL^T; INFO[14] the negative eigenvalues, -5 a singular matrix. */
void qn_kkt_block_ma27bd(int *n, int *nz, const int *irn, const int *icn, double *a, int *la, int *iw, int *liw,
                         int *ikeep, int *nsteps, int *maxfrt, int *iw1, int *icntl, double *cntl, int *info);

/* MA27CD: solve with the factors of the last MA27BD, RHS overwritten by the solution. */
void qn_kkt_block_ma27cd(int *n, double *a, int *la, int *iw, int *liw, double *w, int *maxfrt, double *rhs, int *iw1,
                         int *nsteps, int *icntl, double *cntl);

#ifdef __cplusplus
}
#endif

#endif /* QN_KKT_BLOCK_H */
