/* MA27CD of the block LDL^T (kkt_block.h): a solve with the factors of the last MA27BD, front by
 * front forward (the bordering rows of c_{k+1} receive their updates), then backward. */
#include <string.h>

#include "kkt_block.h"
#include "kkt_block_fronts.h"
#include "kkt_ldl.h"

/* The right-hand side of a front: its own nodes, then the bordering c_{b+1}. */
static void gather(const front *fr, const double *w, double *y)
{
    memcpy(y, w + fr->start, sizeof(double) * (size_t)fr->own);
    memcpy(y + fr->own, w + fr->border, sizeof(double) * (size_t)(fr->size - fr->own));
}

static void scatter(const front *fr, const double *y, double *w)
{
    memcpy(w + fr->start, y, sizeof(double) * (size_t)fr->own);
    memcpy(w + fr->border, y + fr->own, sizeof(double) * (size_t)(fr->size - fr->own));
}

static void swap_values(double *y, int i, int j)
{
    double t = y[i];
    y[i] = y[j];
    y[j] = t;
}

/* The factors of one front as MA27BD left them in IW (offset to the front's first node). */
typedef struct front_factors {
    const int *piv, *count, *rows;
} front_factors;

/* y := D^-1 L^-1 P y over one front (the bordering rows receive their updates). */
static void forward(const front *fr, const front_factors *x, double *y)
{
    double *f = fr->f;
    int m = fr->size, k = 0, a;
    while (k < fr->own) {
        const double *ck = f + column_at(m, k);
        const int *rows = x->rows + k * FRONT, n = x->count[k];
        if (x->piv[k] >= 0) {
            double yk;
            swap_values(y, k, x->piv[k]);
            yk = y[k];
            for (a = 0; a < n; ++a)
                y[rows[a]] -= ck[rows[a]] * yk;
            y[k] = yk / ck[k];
            ++k;
        } else {
            const double *c2 = f + column_at(m, k + 1);
            double y1, y2, d11 = ck[k], d21 = ck[k + 1], d22 = c2[k + 1], det = d11 * d22 - d21 * d21;
            swap_values(y, k + 1, -1 - x->piv[k]);
            y1 = y[k], y2 = y[k + 1];
            for (a = 0; a < n; ++a)
                y[rows[a]] -= ck[rows[a]] * y1 + c2[rows[a]] * y2;
            y[k] = (d22 * y1 - d21 * y2) / det;
            y[k + 1] = (d11 * y2 - d21 * y1) / det;
            k += 2;
        }
    }
}

/* y := P' L^-T y over one front (the bordering rows already solved). */
static void backward(const front *fr, const front_factors *x, double *y)
{
    double *f = fr->f;
    int m = fr->size, k = fr->own - 1, a;
    while (k >= 0) {
        if (x->piv[k] >= 0) {
            const double *ck = f + column_at(m, k);
            const int *rows = x->rows + k * FRONT, n = x->count[k];
            double s = y[k];
            for (a = 0; a < n; ++a)
                s -= ck[rows[a]] * y[rows[a]];
            y[k] = s;
            swap_values(y, k, x->piv[k]);
            --k;
        } else { /* the pair k - 1, k */
            const double *c1 = f + column_at(m, k - 1), *c2 = f + column_at(m, k);
            const int *rows = x->rows + (k - 1) * FRONT, n = x->count[k - 1];
            double s1 = y[k - 1], s2 = y[k];
            for (a = 0; a < n; ++a) {
                s1 -= c1[rows[a]] * y[rows[a]];
                s2 -= c2[rows[a]] * y[rows[a]];
            }
            y[k - 1] = s1;
            y[k] = s2;
            swap_values(y, k, -1 - x->piv[k]);
            k -= 2;
        }
    }
}

void qn_kkt_block_ma27cd(int *n, double *a, int *la, int *iw, int *liw, double *w, int *maxfrt, double *rhs, int *iw1,
                         int *nsteps, int *icntl, double *cntl)
{
    int N = *n, h, b, k;
    const int *perm = iw + HEADER, *piv = perm + N, *count = piv + N, *rows = count + N;
    double *fronts, y[FRONT];
    if (iw[0] != TAG) {
        qn_ma27cd(n, a, la, iw, liw, w, maxfrt, rhs, iw1, nsteps, icntl, cntl);
        return;
    }
    if (*maxfrt < N)
        return; /* not after a successful MA27BD */
    h = iw[2];
    fronts = a + iw[1];
    for (k = 0; k < N; ++k)
        w[k] = rhs[perm[k]];
    for (b = 0; b <= h; ++b) {
        front fr = front_of(h, b, fronts);
        front_factors x = {piv + fr.start, count + fr.start, rows + (long)fr.start * FRONT};
        gather(&fr, w, y);
        forward(&fr, &x, y);
        scatter(&fr, y, w);
    }
    for (b = h; b >= 0; --b) {
        front fr = front_of(h, b, fronts);
        front_factors x = {piv + fr.start, count + fr.start, rows + (long)fr.start * FRONT};
        gather(&fr, w, y);
        backward(&fr, &x, y);
        scatter(&fr, y, w);
    }
    for (k = 0; k < N; ++k)
        rhs[perm[k]] = w[k];
}
