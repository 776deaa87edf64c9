/* A mixed-API fuzz of the whole firmware API at the scale of a fleet (issue 21, `make fuzz`):
 *
 *   fuzz [CALLS [SEED]]     default 1000000 calls, seed 1; prints the seed and a report
 *
 * Two solvers (paper_proposed, paper_terminal) take random calls in a random order: solves
 * (qn_solve, qn_solve_until with past, near, infinite and NaN deadlines, qn_solve_tracking and
 * qn_solve_tracking_until, the same deadlines, with right and wrong node counts) from states and
 * references near hover, wild (+-10 m, +-10 m/s, +-1.5 rad) or broken (NaN, Inf, 1e12);
 * qn_set_options (valid and invalid tol, max_iter, budgets, print levels 0..12 and beyond, a
 * linear-solver change, decrease_alpha), qn_set_weights / qn_check_weights (within (16), outside
 * it, zero, NaN), qn_set_input_bounds (narrower, wider, inverted, NaN), the disturbance observer on
 * and off (and invalid), qn_set_disturbance (small, beyond what the bounds can hold, NaN, Inf),
 * qn_reset_warm_start, the predicted-buffer getters with every size, qn_eval_dynamics, and
 * qn_free + qn_create / qn_create_in. Every call must return a status documented for it; a solve
 * whose status carries an input must give one that is finite and within the input bounds in
 * effect, and a finite disturbance estimate; a refused setting must leave the old one (read back
 * and compared bit for bit). Ipopt's output (print levels > 0) goes to stdout: run with stdout to
 * /dev/null; the report goes to stderr.
 * Exit code 0 when every check held, 1 at the first failure (with the call number and seed). */
#define _POSIX_C_SOURCE 200809L
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "quadnmpc.h"
#include "qn_problem_paper_proposed.h"
#include "qn_problem_paper_terminal.h"

#define N_STATUS 32
#define MAX_NODES (QN_PAPER_PROPOSED_HORIZON + 2)

static long call_no;
static unsigned long seed;

#define CHECK(cond)                                                                                      \
    do {                                                                                                 \
        if (!(cond)) {                                                                                   \
            fprintf(stderr, "FAIL %s:%d at call %ld (seed %lu): %s\n", __FILE__, __LINE__, call_no, seed, \
                    #cond);                                                                              \
            exit(1);                                                                                     \
        }                                                                                                \
    } while (0)

/* xorshift64*: one stream from the seed, so a failure replays */
static uint64_t rng_state;
static uint64_t next_u64(void)
{
    rng_state ^= rng_state >> 12;
    rng_state ^= rng_state << 25;
    rng_state ^= rng_state >> 27;
    return rng_state * 2685821657736338717ULL;
}
static double uniform(double a, double b) { return a + (b - a) * (double)(next_u64() >> 11) * 0x1.0p-53; }
static int below(int n) { return (int)(next_u64() % (uint64_t)n); }

static double monotonic_now(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

static const double bad_numbers[] = {NAN, INFINITY, -INFINITY, 1e12, -1e12, 1e300, 5e-324, 0.0};
#define N_BAD (int)(sizeof bad_numbers / sizeof *bad_numbers)

/* A state or reference: near hover, wild, or with a broken entry. */
static void random_state(double *x, int kind)
{
    static const double wild[QN_NX] = {10, 10, 10, 10, 10, 10, 1.5, 1.5};
    int i;
    for (i = 0; i < QN_NX; ++i)
        x[i] = kind == 0 ? uniform(-0.3, 0.3) * wild[i] / 10.0 : uniform(-wild[i], wild[i]);
    if (kind == 0)
        x[2] += 1.0;
    if (kind == 2)
        x[below(QN_NX)] = bad_numbers[below(N_BAD)];
}

typedef struct fuzzed {
    const qn_problem *problem;
    qn_solver *s;
    void *buf;          /* qn_create_in's memory, or NULL */
    double lo[QN_NU], hi[QN_NU]; /* the input bounds in effect */
    double glo[QN_NU], ghi[QN_NU], hover[QN_NU]; /* the generated bounds and u_init */
} fuzzed;

static long status_count[N_STATUS], op_count[16];

static void counted(qn_status rc)
{
    CHECK((unsigned)rc < N_STATUS);
    ++status_count[rc];
}

static int is_solve_status(qn_status rc)
{
    return rc == QN_OK || rc == QN_ACCEPTABLE || rc == QN_FALLBACK_MAX_ITER || rc == QN_FALLBACK_CPU_TIME
        || rc == QN_FALLBACK_SOLVER_FAILED || rc == QN_FALLBACK_DEADLINE || rc == QN_ERR_BAD_INPUT;
}

static void check_input(const fuzzed *f, qn_status rc, const double *u)
{
    int i;
    CHECK(is_solve_status(rc) && qn_status_has_input(rc));
    for (i = 0; i < QN_NU; ++i)
        CHECK(isfinite(u[i]) && u[i] >= f->lo[i] && u[i] <= f->hi[i]);
}

static void create(fuzzed *f, const qn_options *o)
{
    size_t bytes;
    qn_status rc;
    if (below(2)) {
        CHECK(qn_solver_size(f->problem, o, &bytes) == QN_OK);
        CHECK((f->buf = malloc(bytes)) != NULL);
        rc = qn_create_in(f->buf, bytes, f->problem, o, &f->s);
    } else {
        f->buf = NULL;
        rc = qn_create_status(f->problem, o, &f->s);
    }
    CHECK(rc == QN_OK && f->s != NULL);
    CHECK(qn_get_input_bounds(f->s, f->lo, f->hi) == QN_OK);
}

static void destroy(fuzzed *f)
{
    qn_free(f->s);
    free(f->buf);
    f->s = NULL;
    f->buf = NULL;
}

/* An absolute deadline: past, near, none, broken, or the clock's epoch. */
static double random_deadline(void)
{
    double choices[5] = {monotonic_now() - 1.0, monotonic_now() + uniform(0, 0.01), INFINITY, NAN, 0.0};
    return choices[below(5)];
}

static void op_solve(fuzzed *f)
{
    double x0[QN_NX], refs[MAX_NODES * QN_NX], u[QN_NU] = {0}, until;
    int n = qn_horizon(f->s) + 1, nodes, k, which = below(3);
    qn_stats st;
    qn_status rc;
    random_state(x0, below(10) < 6 ? 0 : below(10) < 7 ? 1 : 2);
    random_state(refs, below(10) < 8 ? 0 : below(2) + 1);
    until = which ? random_deadline() : INFINITY;
    if (which == 0) {
        rc = qn_solve(f->s, x0, refs, u, &st);
    } else if (which == 1) {
        rc = qn_solve_until(f->s, x0, refs, until, u, &st);
    } else {
        nodes = below(4) ? n : below(MAX_NODES + 1);
        for (k = 1; k < MAX_NODES; ++k)
            memcpy(refs + k * QN_NX, refs, QN_NX * sizeof *refs);
        rc = below(2) ? qn_solve_tracking(f->s, x0, refs, nodes, u, &st)
                      : qn_solve_tracking_until(f->s, x0, refs, nodes, until, u, &st);
        if (nodes != n) {
            CHECK(rc == QN_ERR_SIZE && st.status == QN_ERR_SIZE);
            counted(rc);
            return;
        }
    }
    counted(rc);
    CHECK(st.status == rc && st.lock_wait_s >= 0 && st.solve_time_s >= st.lock_wait_s);
    check_input(f, rc, u);
    for (k = 0; k < 3; ++k)
        CHECK(isfinite(st.disturbance[k]));
}

static void op_options(fuzzed *f)
{
    qn_options o, before, after;
    qn_status rc;
    int valid;
    CHECK(qn_get_options(f->s, &before) == QN_OK);
    o = before;
    switch (below(8)) {
    case 0: { double v[] = {1e-8, 1e-4, 1e-2, 0.0, -1.0, NAN, INFINITY, 5e-324, 1e300}; o.tol = v[below(9)]; break; }
    case 1: { int v[] = {0, 1, 3, 20, 100, -1, -2147483647}; o.max_iter = v[below(7)]; break; }
    case 2: { double v[] = {0.05, 1e-3, 1e-9, 0.0, -1.0, NAN, INFINITY, 0.01}; o.max_cpu_time = v[below(8)]; break; }
    case 3: { double v[] = {0.0, 0.002, 0.05, 1e-9, -1e-3, NAN, INFINITY}; o.deadline_s = v[below(7)]; break; }
    case 4: o.print_level = below(10) < 8 ? 0 : below(16) - 2; break; /* -2..13 */
    case 5: o.linear_solver = below(3); break;
    case 6: { int v[] = {0, 1, 2, -1}; o.disturbance_observer = v[below(4)]; break; }
    default: { double v[] = {0.0, 0.5, 1.0, 1.5, -2.0, NAN}; o.decrease_alpha = v[below(6)]; }
    }
    valid = isfinite(o.tol) && o.tol > 0 && o.max_iter >= 0 && isfinite(o.max_cpu_time) && o.max_cpu_time > 0
         && isfinite(o.deadline_s) && o.deadline_s >= 0 && o.print_level >= 0 && o.print_level <= QN_PRINT_LEVEL_MAX
         && o.linear_solver == before.linear_solver && isfinite(o.decrease_alpha) && o.decrease_alpha <= 1
         && (o.disturbance_observer == 0 || o.disturbance_observer == 1);
    rc = qn_set_options(f->s, &o);
    counted(rc);
    CHECK(rc == (valid ? QN_OK : QN_ERR_OPTIONS));
    CHECK(qn_get_options(f->s, &after) == QN_OK);
    CHECK(memcmp(&after, valid ? &o : &before, sizeof after) == 0); /* refused: the old ones */
}

static void op_weights(fuzzed *f)
{
    double q[QN_NX], r[QN_NU], q0[QN_NX], r0[QN_NU], q1[QN_NX], r1[QN_NU];
    char message[QN_MESSAGE_SIZE];
    qn_status rc, check;
    int i;
    CHECK(qn_get_weights(f->s, q0, r0) == QN_OK);
    for (i = 0; i < QN_NX; ++i)
        q[i] = q0[i] * uniform(0.25, 4.0);
    for (i = 0; i < QN_NU; ++i)
        r[i] = r0[i] * uniform(0.1, below(3) ? 1.0 : 100.0); /* sometimes past (16) */
    if (below(5) == 0)
        (below(2) ? q : r)[below(3)] = bad_numbers[below(N_BAD)];
    check = qn_check_weights(f->problem, q, r, message);
    rc = qn_set_weights(f->s, q, r);
    counted(rc);
    CHECK((rc == QN_OK || rc == QN_ERR_WEIGHTS) && rc == check);
    CHECK(qn_get_weights(f->s, q1, r1) == QN_OK);
    if (rc == QN_OK)
        CHECK(memcmp(q1, q, sizeof q) == 0 && memcmp(r1, r, sizeof r) == 0);
    else
        CHECK(memcmp(q1, q0, sizeof q) == 0 && memcmp(r1, r0, sizeof r) == 0 && message[0] != '\0');
}

static void op_bounds(fuzzed *f)
{
    double lo[QN_NU], hi[QN_NU], lo1[QN_NU], hi1[QN_NU];
    qn_status rc;
    int i, valid = 1;
    for (i = 0; i < QN_NU; ++i) { /* narrower, often; now and then wider, inverted or broken */
        lo[i] = uniform(f->glo[i], f->hover[i]) - (below(8) == 0 ? 1.0 : 0.0);
        hi[i] = uniform(f->hover[i], f->ghi[i]) + (below(8) == 0 ? 1.0 : 0.0);
    }
    if (below(8) == 0)
        lo[below(QN_NU)] = bad_numbers[below(N_BAD)];
    if (below(16) == 0) {
        double t = lo[0];
        lo[0] = hi[0];
        hi[0] = t;
    }
    for (i = 0; i < QN_NU; ++i)
        valid = valid && isfinite(lo[i]) && isfinite(hi[i]) && lo[i] >= f->glo[i] && hi[i] <= f->ghi[i]
             && lo[i] < f->hover[i] && f->hover[i] < hi[i];
    rc = qn_set_input_bounds(f->s, lo, hi);
    counted(rc);
    CHECK(rc == (valid ? QN_OK : QN_ERR_BOUNDS));
    CHECK(qn_get_input_bounds(f->s, lo1, hi1) == QN_OK);
    if (rc == QN_OK) {
        CHECK(memcmp(lo1, lo, sizeof lo) == 0 && memcmp(hi1, hi, sizeof hi) == 0);
        memcpy(f->lo, lo, sizeof lo);
        memcpy(f->hi, hi, sizeof hi);
    } else {
        CHECK(memcmp(lo1, f->lo, sizeof lo) == 0 && memcmp(hi1, f->hi, sizeof hi) == 0);
    }
}

/* An estimate from firmware's own filter: small, beyond what the bounds can hold, or broken. */
static void op_disturbance(fuzzed *f)
{
    double d[3];
    int i, broken = below(6) == 0;
    qn_status rc;
    for (i = 0; i < 3; ++i)
        d[i] = uniform(-1, 1) * (below(4) ? 2.0 : 1e3);
    if (broken)
        d[below(3)] = bad_numbers[below(3)]; /* NaN, +Inf, -Inf */
    rc = qn_set_disturbance(f->s, d);
    counted(rc);
    CHECK(rc == (broken ? QN_ERR_BAD_INPUT : QN_OK));
}

static void op_getters(fuzzed *f)
{
    double buf[(MAX_NODES + 1) * QN_NX];
    int n = qn_horizon(f->s), size = below(n + 3), i;
    qn_status rc;
    if (below(2)) {
        rc = qn_get_predicted_states(f->s, buf, size);
        CHECK(rc == (size >= n + 1 ? QN_OK : QN_ERR_SIZE));
        for (i = 0; rc == QN_OK && i < (n + 1) * QN_NX; ++i)
            CHECK(isfinite(buf[i]));
    } else {
        rc = qn_get_predicted_inputs(f->s, buf, size);
        CHECK(rc == (size >= n ? QN_OK : QN_ERR_SIZE));
        for (i = 0; rc == QN_OK && i < n * QN_NU; ++i)
            CHECK(isfinite(buf[i]));
    }
    counted(rc);
}

static void op_dynamics(fuzzed *f)
{
    double x[QN_NX], u[QN_NU], xn[QN_NX];
    int broken = below(4) == 0;
    qn_status rc;
    random_state(x, broken ? 2 : 1);
    u[0] = uniform(5, 15);
    u[1] = uniform(-0.2, 0.2);
    u[2] = uniform(-0.2, 0.2);
    rc = qn_eval_dynamics(f->problem, x, u, xn);
    counted(rc);
    CHECK(rc == QN_OK || (rc == QN_ERR_BAD_INPUT && broken));
}

int main(int argc, char **argv)
{
    long n = argc > 1 ? strtol(argv[1], NULL, 10) : 1000000;
    fuzzed f[2];
    qn_options o;
    double t0 = monotonic_now();
    int v, i, op;
    seed = argc > 2 ? strtoul(argv[2], NULL, 10) : 1;
    memset(f, 0, sizeof f);
    f[0].problem = &qn_problem_paper_proposed;
    f[1].problem = &qn_problem_paper_terminal;
    if (n < 1) {
        fprintf(stderr, "usage: %s [CALLS [SEED]]\n", argv[0]);
        return 2;
    }
    rng_state = seed * 0x9E3779B97F4A7C15ULL + 1;
    fprintf(stderr, "fuzz: %ld calls, seed %lu\n", n, seed);
    for (v = 0; v < 2; ++v) {
        double plan[QN_PAPER_PROPOSED_HORIZON * QN_NU];
        CHECK(qn_options_default(f[v].problem, &o) == QN_OK);
        create(&f[v], &o);
        memcpy(f[v].glo, f[v].lo, sizeof f[v].lo);
        memcpy(f[v].ghi, f[v].hi, sizeof f[v].hi);
        CHECK(qn_get_predicted_inputs(f[v].s, plan, QN_PAPER_PROPOSED_HORIZON) == QN_OK); /* no plan yet: u_init */
        memcpy(f[v].hover, plan, sizeof f[v].hover);
    }
    for (call_no = 0; call_no < n; ++call_no) {
        fuzzed *g = &f[below(2)];
        /* the mix: a solve in 1 of 16 calls (solves take the time), the other calls by the ranges below */
        op = below(16) == 0 ? 0 : 8 + below(56);
        ++op_count[op < 8 ? 0 : op < 18 ? 1 : op < 26 ? 2 : op < 34 ? 3 : op < 42 ? 4 : op < 46 ? 8 : op < 58 ? 5
                   : op < 62 ? 6 : 7];
        if (op < 8)
            op_solve(g);
        else if (op < 18)
            op_options(g);
        else if (op < 26)
            op_weights(g);
        else if (op < 34)
            op_bounds(g);
        else if (op < 42)
            op_getters(g);
        else if (op < 46)
            op_disturbance(g);
        else if (op < 58)
            op_dynamics(g);
        else if (op < 62)
            counted(qn_reset_warm_start(g->s));
        else { /* a new solver: the descriptor's options, or the old ones, in fresh or caller memory */
            if (below(2) == 0)
                CHECK(qn_get_options(g->s, &o) == QN_OK);
            else
                CHECK(qn_options_default(g->problem, &o) == QN_OK);
            destroy(g);
            create(g, &o);
        }
    }
    for (v = 0; v < 2; ++v)
        destroy(&f[v]);
    fprintf(stderr, "calls: %ld (solve %ld, set_options %ld, weights %ld, input_bounds %ld, getters %ld, disturbance %ld, "
            "dynamics %ld, reset %ld, free+create %ld) in %.1f s\nstatuses:", n, op_count[0], op_count[1], op_count[2],
            op_count[3], op_count[4], op_count[8], op_count[5], op_count[6], op_count[7], monotonic_now() - t0);
    for (i = 0; i < N_STATUS; ++i)
        if (status_count[i])
            fprintf(stderr, " %s %ld", qn_status_string((qn_status)i), status_count[i]);
    fprintf(stderr, "\nundocumented statuses: 0\ninputs outside the bounds in effect: 0\nrefused settings changed: 0\n");
    return 0;
}
