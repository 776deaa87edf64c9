/* Private to kkt_block.c and kkt_block_solve.c: the layout of the stage fronts in Ipopt's arrays
 * (kkt_block.c's header comment says what each holds). */
#ifndef QN_KKT_BLOCK_FRONTS_H
#define QN_KKT_BLOCK_FRONTS_H

#include "quadnmpc.h"

#define STAGE (QN_NX + QN_NU)   /* X_k U_k */
#define BLOCK (STAGE + QN_NX)   /* X_k U_k c_k: the nodes front k < N eliminates */
#define FRONT (BLOCK + QN_NX)   /* ... and c_{k+1}, where its Schur complement goes */
#define LAST (2 * QN_NX)        /* c_N X_N: front N, nothing beyond */
#define TAG (-27)               /* IKEEP[2n] and IW[0]: a block factorization (LDL writes counts >= 0) */
#define HEADER 3                /* IW[0] = TAG, IW[1] = nz (where the fronts start in A), IW[2] = N */

/* The shape of front b of a horizon-h matrix. */
typedef struct front {
    int start;   /* its own nodes: stage positions start .. start + own */
    int own;     /* BLOCK, or LAST for front h */
    int size;    /* own + the rows of c_{b+1} it borders (0 for front h) */
    int border;  /* stage position of c_{b+1} */
    double *f;   /* the lower triangle of size x size, by columns (column_at) */
} front;

#define PACKED(m) ((m) * ((m) + 1) / 2)

static inline long fronts_size(int h) { return (long)h * PACKED(FRONT) + PACKED(LAST); }

/* What MA27BD writes into IW for an n-node matrix. */
static inline long factor_liw(int n) { return HEADER + (long)n * (3 + FRONT); }

/* Where column j of a front of size m starts, offset so that it is indexed by row (rows j.. only). */
static inline long column_at(int m, int j) { return (long)j * m - (long)j * (j + 1) / 2; }

static inline front front_of(int h, int b, double *fronts)
{
    front fr;
    fr.start = b * BLOCK;
    fr.own = b < h ? BLOCK : LAST;
    fr.size = b < h ? FRONT : LAST;
    fr.border = (b + 1) * BLOCK + (b + 1 < h ? STAGE : 0); /* c_{b+1}: after X, U, or first in block h */
    fr.f = fronts + (long)b * PACKED(FRONT);
    return fr;
}

#endif /* QN_KKT_BLOCK_FRONTS_H */
