/* What is still allocated once a solver exists (issue 21, caller-owned memory): malloc, calloc,
 * realloc and the aligned allocators are interposed in this executable (ELF symbol interposition:
 * every shared library, Ipopt's C++ operator new, MUMPS's Fortran ALLOCATE and libgfortran
 * included, calls these), counting calls and bytes while a flag is up.
 *
 * Checks: quadnmpc itself allocates nothing after create: qn_create_in into a caller buffer, then
 * a solve refused before Ipopt (bad input), the getters, qn_set_weights, qn_set_input_bounds,
 * qn_set_options (that one enters Ipopt's option list) and qn_eval_dynamics count 0 allocations;
 * and prints what Ipopt allocates per solve (a 60-step closed loop of warm solves, LDL and MUMPS):
 * median and max calls and bytes, for docs/c_runtime.md. Not run under ASan or valgrind (they
 * replace malloc themselves), so not in QN_CTESTS; tests/test_c_runtime.py runs it. */
#define _GNU_SOURCE
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "quadnmpc.h"
#include "qn_problem_paper_proposed.h"

extern void *__libc_malloc(size_t);
extern void *__libc_calloc(size_t, size_t);
extern void *__libc_realloc(void *, size_t);
extern void *__libc_memalign(size_t, size_t);
extern void __libc_free(void *);

static int counting;
static long calls;
static unsigned long long bytes;

static void count(size_t n)
{
    if (counting) {
        ++calls;
        bytes += n;
    }
}

void *malloc(size_t n)
{
    count(n);
    return __libc_malloc(n);
}

void *calloc(size_t m, size_t n)
{
    count(m * n);
    return __libc_calloc(m, n);
}

void *realloc(void *p, size_t n)
{
    count(n);
    return __libc_realloc(p, n);
}

void *memalign(size_t a, size_t n)
{
    count(n);
    return __libc_memalign(a, n);
}

void *aligned_alloc(size_t a, size_t n)
{
    count(n);
    return __libc_memalign(a, n);
}

int posix_memalign(void **p, size_t a, size_t n)
{
    count(n);
    *p = __libc_memalign(a, n);
    return *p ? 0 : 12; /* ENOMEM */
}

void free(void *p) { __libc_free(p); }

#define CHECK(cond)                                                                   \
    do {                                                                              \
        if (!(cond)) {                                                                \
            counting = 0;                                                             \
            fprintf(stderr, "FAIL %s:%d: %s\n", __FILE__, __LINE__, #cond);           \
            exit(1);                                                                  \
        }                                                                             \
    } while (0)

#define STEPS 60

static const double X0[QN_NX] = {2.0, 1.0, 2.0, 0, 0, 0, 0, 0};
static const double XREF[QN_NX] = {0.0, 0.0, 1.0, 0, 0, 0, 0, 0};

static int by_value(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return x < y ? -1 : x > y;
}

static void start(void)
{
    calls = 0;
    bytes = 0;
    counting = 1;
}

/* Every call of quadnmpc's that does not enter Ipopt's solve allocates nothing. */
static void test_quadnmpc_allocates_nothing(qn_solver *s)
{
    double u[QN_NU], x[QN_NX], plan[(QN_PAPER_PROPOSED_HORIZON + 1) * QN_NX], q[QN_NX], r[QN_NU], lo[QN_NU], hi[QN_NU];
    qn_options o;
    qn_stats st;
    memcpy(x, X0, sizeof x);
    x[3] = NAN;
    CHECK(qn_get_options(s, &o) == QN_OK && qn_get_weights(s, q, r) == QN_OK && qn_get_input_bounds(s, lo, hi) == QN_OK);
    start();
    CHECK(qn_solve(s, x, XREF, u, &st) == QN_ERR_BAD_INPUT);
    CHECK(qn_get_predicted_states(s, plan, QN_PAPER_PROPOSED_HORIZON + 1) == QN_OK);
    CHECK(qn_get_predicted_inputs(s, plan, QN_PAPER_PROPOSED_HORIZON) == QN_OK);
    CHECK(qn_set_weights(s, q, r) == QN_OK && qn_set_input_bounds(s, lo, hi) == QN_OK);
    CHECK(qn_set_options(s, &o) == QN_OK && qn_reset_warm_start(s) == QN_OK);
    CHECK(qn_eval_dynamics(&qn_problem_paper_proposed, X0, u, x) == QN_OK);
    counting = 0;
    CHECK(calls == 0 && bytes == 0);
    puts("ok quadnmpc_allocates_nothing_after_create");
}

static void per_solve(int linear_solver)
{
    static double n_calls[STEPS], n_bytes[STEPS];
    qn_options o;
    qn_solver *s;
    qn_stats st;
    double x[QN_NX], xn[QN_NX], u[QN_NU];
    size_t size;
    void *buf;
    int k;
    CHECK(qn_options_default(&qn_problem_paper_proposed, &o) == QN_OK);
    o.max_cpu_time = 10.0;
    o.linear_solver = linear_solver;
    CHECK(qn_solver_size(&qn_problem_paper_proposed, &o, &size) == QN_OK && (buf = malloc(size)) != NULL);
    start();
    CHECK(qn_create_in(buf, size, &qn_problem_paper_proposed, &o, &s) == QN_OK);
    counting = 0;
    printf("ok create (%s): the Ipopt application: %ld allocations, %llu bytes\n",
           linear_solver == QN_LINEAR_SOLVER_LDL ? "ldl" : "mumps", calls, bytes);
    memcpy(x, X0, sizeof x);
    CHECK(qn_solve(s, x, XREF, u, &st) == QN_OK); /* the cold first solve, not counted */
    if (linear_solver == QN_LINEAR_SOLVER_LDL)
        test_quadnmpc_allocates_nothing(s);
    for (k = 0; k < STEPS; ++k) {
        CHECK(qn_eval_dynamics(&qn_problem_paper_proposed, x, u, xn) == QN_OK);
        memcpy(x, xn, sizeof x);
        start();
        CHECK(qn_solve(s, x, XREF, u, &st) == QN_OK);
        counting = 0;
        n_calls[k] = (double)calls;
        n_bytes[k] = (double)bytes;
    }
    qn_free(s);
    free(buf);
    qsort(n_calls, STEPS, sizeof *n_calls, by_value);
    qsort(n_bytes, STEPS, sizeof *n_bytes, by_value);
    CHECK(n_calls[0] > 0); /* the hook sees Ipopt's allocations */
    printf("ok per_warm_solve (%s, %d solves): allocations median %.0f max %.0f, bytes median %.0f max %.0f\n",
           linear_solver == QN_LINEAR_SOLVER_LDL ? "ldl" : "mumps", STEPS, n_calls[STEPS / 2], n_calls[STEPS - 1],
           n_bytes[STEPS / 2], n_bytes[STEPS - 1]);
}

int main(void)
{
    per_solve(QN_LINEAR_SOLVER_LDL);
    per_solve(QN_LINEAR_SOLVER_MUMPS);
    puts("PASS");
    return 0;
}
