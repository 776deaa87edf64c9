/* Two solvers of different variants in one process, each in its own POSIX thread, each flying a
 * closed loop (issue 6, item 5): every input, cost, iteration count, status and the last plan are
 * bit-identical (memcmp) to the same flight run alone. Each thread creates and frees its own solver.
 *
 * The threads call the library with no lock of their own: the calls that enter Ipopt (qn_create,
 * qn_solve, qn_free) take the runtime's process-wide Ipopt lock (quadnmpc.h, Threads). Debian's
 * sequential MUMPS keeps global state (module DMUMPS_LOAD), and two IpoptSolve calls at once crash
 * it (found by this test before there was a lock: ASan reports a SEGV in
 * __dmumps_load_MOD_dmumps_upper_predict, glibc "free(): invalid next size"; docs/reliability.md).
 * qn_eval_dynamics takes no lock, so the two threads still overlap. So this checks that quadnmpc
 * shares nothing between solvers and that its own lock is enough.
 *
 * The CPU-time budget is set far out of reach (10 s): a budget that bites makes a result depend on
 * how much CPU time the solve happened to use, alone or not. (The runtime counts the budget on the
 * calling thread's CPU clock; Ipopt 3.11's own max_cpu_time counts every thread of the process.)
 *
 * Prints "ok <name>" per check and PASS; exits 1 at the first difference. Built and run by
 * `make ctest-threads` and `make sanitize` (hardening.mk). */
#define _POSIX_C_SOURCE 200809L
#include <math.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "quadnmpc.h"
#include "quadnmpc_problem.h" /* the descriptor's name */
#include "qn_problem_paper_proposed.h"
#include "qn_problem_paper_terminal.h"
#include "check.h"

#define STEPS 60
#define ROUNDS 2
#define MAX_N 64 /* largest horizon this test supports */

typedef struct flight {
    const qn_problem *problem;
    double start[3];
    /* results */
    int rc;
    double u[STEPS][QN_NU];
    double cost[STEPS];
    int status[STEPS];
    int iterations[STEPS];
    double plan[(MAX_N + 1) * QN_NX];
} flight;

static const double XREF[QN_NX] = {0.0, 0.0, 1.0, 0, 0, 0, 0, 0};


static void *fly(void *arg)
{
    flight *f = arg;
    qn_options o;
    qn_solver *s;
    qn_stats st;
    double x[QN_NX] = {0}, xn[QN_NX];
    qn_problem_info info;
    int k;
    f->rc = 1;
    if (qn_get_problem_info(f->problem, &info) != QN_OK || info.horizon > MAX_N)
        return NULL;
    qn_options_default(f->problem, &o);
    o.max_cpu_time = 10.0;
    if (qn_create_status(f->problem, &o, &s) != QN_OK)
        return NULL;
    memcpy(x, f->start, sizeof f->start);
    for (k = 0; k < STEPS; ++k) {
        f->status[k] = qn_solve(s, x, XREF, f->u[k], &st);
        f->cost[k] = st.cost;
        f->iterations[k] = st.iterations;
        if (!qn_status_has_input(f->status[k]) || qn_eval_dynamics(f->problem, x, f->u[k], xn) != QN_OK)
            break;
        memcpy(x, xn, sizeof x);
    }
    qn_get_predicted_states(s, f->plan, MAX_N + 1);
    qn_free(s);
    f->rc = k == STEPS ? 0 : 1;
    return NULL;
}

static int same(const flight *a, const flight *b)
{
    /* memcmp of doubles: bit-identical, NaN costs included */
    return a->rc == 0 && b->rc == 0 && memcmp(a->u, b->u, sizeof a->u) == 0 && memcmp(a->cost, b->cost, sizeof a->cost) == 0
        && memcmp(a->status, b->status, sizeof a->status) == 0
        && memcmp(a->iterations, b->iterations, sizeof a->iterations) == 0
        && memcmp(a->plan, b->plan, sizeof a->plan) == 0;
}

/* qn_problem is opaque to firmware (quadnmpc.h): its name comes through qn_get_problem_info */
static const char *variant_name(const flight *f)
{
    qn_problem_info info;
    return qn_get_problem_info(f->problem, &info) == QN_OK ? info.name : "?";
}

static flight *new_flight(const qn_problem *pr, double x, double y, double z)
{
    flight *f = calloc(1, sizeof *f);
    CHECK(f != NULL);
    f->problem = pr;
    f->start[0] = x;
    f->start[1] = y;
    f->start[2] = z;
    return f;
}

int main(void)
{
    flight *alone[2], *again[2], *together[2];
    pthread_t th[2];
    int r, i, solved = 0;
    alone[0] = new_flight(&qn_problem_paper_proposed, 2.0, 1.0, 2.0);
    alone[1] = new_flight(&qn_problem_paper_terminal, -2.0, 1.5, 0.5);
    for (i = 0; i < 2; ++i) {
        fly(alone[i]);
        CHECK(alone[i]->rc == 0);
        again[i] = new_flight(alone[i]->problem, alone[i]->start[0], alone[i]->start[1], alone[i]->start[2]);
        fly(again[i]);
        CHECK(same(alone[i], again[i])); /* deterministic alone */
        for (r = 0; r < STEPS; ++r)
            solved += alone[i]->status[r] == QN_OK || alone[i]->status[r] == QN_ACCEPTABLE;
    }
    CHECK(solved == 2 * STEPS);
    CHECK(memcmp(alone[0]->u, alone[1]->u, sizeof alone[0]->u) != 0); /* two different flights */
    puts("ok alone_is_deterministic");
    for (r = 0; r < ROUNDS; ++r) {
        for (i = 0; i < 2; ++i) {
            together[i] = new_flight(alone[i]->problem, alone[i]->start[0], alone[i]->start[1], alone[i]->start[2]);
            CHECK(pthread_create(&th[i], NULL, fly, together[i]) == 0);
        }
        for (i = 0; i < 2; ++i)
            CHECK(pthread_join(th[i], NULL) == 0);
        for (i = 0; i < 2; ++i) {
            CHECK(same(alone[i], together[i]));
            free(together[i]);
        }
        printf("ok two_threads_bit_identical round %d (%s, %s: %d steps each)\n", r + 1, variant_name(alone[0]),
               variant_name(alone[1]), STEPS);
    }
    for (i = 0; i < 2; ++i) {
        free(alone[i]);
        free(again[i]);
    }
    puts("PASS");
    return 0;
}
