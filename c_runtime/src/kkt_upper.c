/* The upper triangle of P A P' as LDL reads it (kkt_ldl.h), for LDL's analysis and factorization
 * (kkt_ldl.c) and the KKT workspace's gather list (kkt_cache.c): entry (r, c) of either triangle
 * goes to the column eliminated later, in entry order. Duplicates stay (LDL sums them). */
#include "kkt_ldl.h"

void qn_kkt_upper_csc(int n, int nz, const int *irn, const int *icn, const double *a, const int *pinv, int *ap,
                      int *ai, double *ax, int *ae, int *next)
{
    int e, j;
    for (j = 0; j <= n; ++j)
        ap[j] = 0;
    for (e = 0; e < nz; ++e) {
        int r = irn[e] - 1, c = icn[e] - 1;
        ++ap[(pinv[r] > pinv[c] ? r : c) + 1];
    }
    for (j = 0; j < n; ++j)
        ap[j + 1] += ap[j];
    for (j = 0; j < n; ++j)
        next[j] = ap[j];
    for (e = 0; e < nz; ++e) {
        int r = irn[e] - 1, c = icn[e] - 1, col = pinv[r] > pinv[c] ? r : c, at = next[col]++;
        ai[at] = col == r ? c : r;
        if (ax)
            ax[at] = a[e];
        if (ae)
            ae[at] = e;
    }
}
