/* C tests of the firmware contract (issue 21): the library's version and ABI at run time, deadlines
 * that count the wait for the Ipopt lock (the default, timed lock and a firmware lock), absolute
 * deadlines (qn_solve_until), run-time input bounds, the diagnostics in qn_stats, caller-owned memory. Deadlines are tested by status and by the reported lock wait, never by
 * how long something took. Prints "ok <name>" per test and PASS; exits 1 at the first failure.
 *
 * The lock-wait test holds the default lock deterministically: a solver prints (print_level 5) into
 * a pipe that is full and unread, so its solve blocks inside Ipopt, holding the lock, until the test
 * drains the pipe. */
#define _DEFAULT_SOURCE /* M_PI */
#define _POSIX_C_SOURCE 200809L
#include <errno.h>
#include <fcntl.h>
#include <float.h>
#include <math.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

#include "quadnmpc.h"
#include "qn_problem_paper_proposed.h"
#include "qn_problem_paper_terminal.h"
#include "check.h"

static const double X0[QN_NX] = {2.0, 1.0, 2.0, 0, 0, 0, 0, 0};
static const double XREF[QN_NX] = {0.0, 0.0, 1.0, 0, 0, 0, 0, 0};


static double monotonic_now(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

/* Default options with a CPU budget out of reach: these tests are about statuses. */
static qn_solver *create(const qn_problem *pr, double deadline_s, int print_level)
{
    qn_options o;
    qn_solver *s = NULL;
    CHECK(qn_options_default(pr, &o) == QN_OK);
    o.max_cpu_time = 10.0;
    o.deadline_s = deadline_s;
    o.print_level = print_level;
    CHECK(qn_create_status(pr, &o, &s) == QN_OK);
    return s;
}

/* print_level 10..12 are refused (Ipopt 3.11's restoration output dereferences a null W there); 9 is
 * the highest accepted, and a refused level leaves the options in effect. */
static void test_print_levels(void)
{
    qn_options o, now;
    qn_solver *s = create(&qn_problem_paper_terminal, 0.0, 0), *t = NULL;
    int level;
    CHECK(QN_PRINT_LEVEL_MAX == 9 && qn_get_options(s, &o) == QN_OK);
    for (level = 10; level <= 12; ++level) {
        o.print_level = level;
        CHECK(qn_set_options(s, &o) == QN_ERR_OPTIONS);
        CHECK(qn_create_status(&qn_problem_paper_terminal, &o, &t) == QN_ERR_OPTIONS && t == NULL);
        CHECK(qn_get_options(s, &now) == QN_OK && now.print_level == 0);
    }
    o.print_level = QN_PRINT_LEVEL_MAX;
    CHECK(qn_set_options(s, &o) == QN_OK && qn_get_options(s, &now) == QN_OK && now.print_level == 9);
    qn_free(s);
    puts("ok print_levels");
}

static void test_versions(void)
{
    CHECK(qn_abi_version() == QN_ABI_VERSION && QN_ABI_VERSION == 6);
    CHECK(qn_version_number() == QN_VERSION_MAJOR * 10000 + QN_VERSION_MINOR * 100 + QN_VERSION_PATCH);
    CHECK(strcmp(qn_version(), QN_VERSION) == 0);
    puts("ok versions");
}

/* qn_solve_until: INFINITY is qn_solve bit for bit; a deadline in the past falls back at once; NaN
 * is bad input; the earlier of the absolute deadline and options.deadline_s ends the solve. */
static void test_solve_until(void)
{
    qn_solver *a = create(&qn_problem_paper_proposed, 0.0, 0), *b = create(&qn_problem_paper_proposed, 0.0, 0);
    double ua[QN_NU], ub[QN_NU], plan[QN_PAPER_PROPOSED_HORIZON * QN_NU];
    qn_stats sa, sb;
    int k;
    for (k = 0; k < 3; ++k) {
        CHECK(qn_solve(a, X0, XREF, ua, &sa) == QN_OK);
        CHECK(qn_solve_until(b, X0, XREF, INFINITY, ub, &sb) == QN_OK);
        CHECK(memcmp(ua, ub, sizeof ua) == 0 && sa.iterations == sb.iterations && sa.cost == sb.cost);
        CHECK(sb.lock_wait_s >= 0 && sb.lock_wait_s <= sb.solve_time_s);
    }
    CHECK(qn_solve_until(b, X0, XREF, monotonic_now() + 60.0, ub, &sb) == QN_OK);
    CHECK(qn_get_predicted_inputs(b, plan, QN_PAPER_PROPOSED_HORIZON) == QN_OK);
    /* a deadline in the past: the plan's next input */
    CHECK(qn_solve_until(b, X0, XREF, monotonic_now() - 1.0, ub, &sb) == QN_FALLBACK_DEADLINE);
    CHECK(sb.status == QN_FALLBACK_DEADLINE && sb.consecutive_fallbacks == 1 && isnan(sb.cost));
    CHECK(memcmp(ub, plan + QN_NU, sizeof ub) == 0 && strstr(sb.message, "deadline") != NULL);
    CHECK(qn_solve_until(b, X0, XREF, NAN, ub, &sb) == QN_ERR_BAD_INPUT && sb.ipopt_status == QN_IPOPT_NOT_CALLED);
    CHECK(memcmp(ub, plan + 2 * QN_NU, sizeof ub) == 0 && sb.consecutive_fallbacks == 2);
    CHECK(qn_solve_until(NULL, X0, XREF, INFINITY, ub, &sb) == QN_ERR_NULL);
    /* options.deadline_s already passed: the earlier one wins over a far absolute deadline */
    qn_free(b);
    b = create(&qn_problem_paper_proposed, 1e-9, 0);
    CHECK(qn_solve_until(b, X0, XREF, monotonic_now() + 60.0, ub, &sb) == QN_FALLBACK_DEADLINE);
    qn_free(a);
    qn_free(b);
    puts("ok solve_until");
}

/* qn_solve_tracking_until: the same contract for one reference per node. INFINITY is
 * qn_solve_tracking bit for bit; a past deadline gives the plan's next input; NaN is bad input
 * (Ipopt not called); a wrong node count is QN_ERR_SIZE. */
static void test_solve_tracking_until(void)
{
    enum { NODES = QN_PAPER_PROPOSED_HORIZON + 1 };
    qn_solver *a = create(&qn_problem_paper_proposed, 0.0, 0), *b = create(&qn_problem_paper_proposed, 0.0, 0);
    double refs[NODES * QN_NX], ua[QN_NU], ub[QN_NU], plan[QN_PAPER_PROPOSED_HORIZON * QN_NU];
    qn_stats sa, sb;
    int k;
    for (k = 0; k < NODES; ++k) { /* a reference moving along x, 2.5 cm per node */
        memcpy(refs + k * QN_NX, XREF, sizeof XREF);
        refs[k * QN_NX] += 0.025 * k;
    }
    for (k = 0; k < 3; ++k) {
        CHECK(qn_solve_tracking(a, X0, refs, NODES, ua, &sa) == QN_OK);
        CHECK(qn_solve_tracking_until(b, X0, refs, NODES, INFINITY, ub, &sb) == QN_OK);
        CHECK(memcmp(ua, ub, sizeof ua) == 0 && sa.iterations == sb.iterations && sa.cost == sb.cost);
    }
    CHECK(qn_solve_tracking_until(b, X0, refs, NODES, monotonic_now() + 60.0, ub, &sb) == QN_OK);
    CHECK(qn_get_predicted_inputs(b, plan, QN_PAPER_PROPOSED_HORIZON) == QN_OK);
    /* a deadline in the past: the plan's next input */
    CHECK(qn_solve_tracking_until(b, X0, refs, NODES, monotonic_now() - 1.0, ub, &sb) == QN_FALLBACK_DEADLINE);
    CHECK(memcmp(ub, plan + QN_NU, sizeof ub) == 0 && sb.consecutive_fallbacks == 1 && isnan(sb.cost));
    CHECK(qn_solve_tracking_until(b, X0, refs, NODES, NAN, ub, &sb) == QN_ERR_BAD_INPUT);
    CHECK(sb.ipopt_status == QN_IPOPT_NOT_CALLED && sb.consecutive_fallbacks == 2);
    CHECK(qn_solve_tracking_until(b, X0, refs, NODES - 1, INFINITY, ub, &sb) == QN_ERR_SIZE);
    CHECK(sb.status == QN_ERR_SIZE && strstr(sb.message, "nodes") != NULL);
    CHECK(qn_solve_tracking_until(NULL, X0, refs, NODES, INFINITY, ub, &sb) == QN_ERR_NULL);
    qn_free(a);
    qn_free(b);
    puts("ok solve_tracking_until");
}

/* ---- the default lock, held by a solve blocked in its output -------------------------------- */

typedef struct blocked_solve {
    qn_solver *s;
    qn_status rc;
    volatile int done;
} blocked_solve;

static void *solve_blocked(void *arg)
{
    blocked_solve *b = arg;
    double u[QN_NU];
    b->rc = qn_solve(b->s, X0, XREF, u, NULL);
    __atomic_store_n(&b->done, 1, __ATOMIC_SEQ_CST);
    return NULL;
}

/* A solve whose deadline no clock reaches (DBL_MAX) waits for the lock as one without a deadline. */
static void *solve_until_never(void *arg)
{
    blocked_solve *b = arg;
    double u[QN_NU];
    b->rc = qn_solve_until(b->s, X0, XREF, DBL_MAX, u, NULL);
    __atomic_store_n(&b->done, 1, __ATOMIC_SEQ_CST);
    return NULL;
}

static double cpu_seconds(pthread_t th)
{
    clockid_t c;
    struct timespec t;
    CHECK(pthread_getcpuclockid(th, &c) == 0 && clock_gettime(c, &t) == 0);
    return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

static void sleep_s(double s)
{
    struct timespec t = {(time_t)s, (long)((s - floor(s)) * 1e9)};
    nanosleep(&t, NULL);
}

/* A solve whose deadline passes while another solve holds the default lock returns
 * QN_FALLBACK_DEADLINE without calling Ipopt, with the fallback input (u_init: no plan yet), and its
 * stats say it waited; so does qn_solve_until, qn_solve_tracking with deadline_s and
 * qn_solve_tracking_until. */
static void test_deadline_counts_the_lock_wait(void)
{
    int fds[2], saved, attempts;
    char junk[4096] = {0}; /* written to fill a pipe: its bytes are never read, but defined */
    blocked_solve b = {NULL, QN_OK, 0}, never = {NULL, QN_ERR_NULL, 0};
    pthread_t th, never_th;
    double waited_cpu;
    int never_slept;
    qn_solver *w = create(&qn_problem_paper_terminal, 0.0, 0), *d = create(&qn_problem_paper_terminal, 0.05, 0);
    double u[QN_NU], first[QN_NU], refs[(QN_PAPER_TERMINAL_HORIZON + 1) * QN_NX];
    qn_stats st;
    qn_status rc = QN_OK;
    int k;
    CHECK(qn_get_predicted_inputs(w, refs, QN_PAPER_TERMINAL_HORIZON) == QN_OK);
    memcpy(first, refs, sizeof first); /* the hover plan's first input: the fallback before any plan */
    b.s = create(&qn_problem_paper_proposed, 0.0, 5);
    never.s = create(&qn_problem_paper_proposed, 0.0, 0); /* creating enters Ipopt: before it is held */
    fflush(stdout);
    CHECK(pipe(fds) == 0 && (saved = dup(STDOUT_FILENO)) >= 0);
    CHECK(fcntl(fds[1], F_SETFL, O_NONBLOCK) == 0);
    while (write(fds[1], junk, sizeof junk) > 0) /* fill the pipe */
        ;
    CHECK(errno == EAGAIN && fcntl(fds[1], F_SETFL, 0) == 0);
    setvbuf(stdout, NULL, _IONBF, 0); /* Ipopt's first line blocks in write() */
    CHECK(dup2(fds[1], STDOUT_FILENO) == STDOUT_FILENO);
    CHECK(pthread_create(&th, NULL, solve_blocked, &b) == 0);
    /* until the blocked solve holds the lock, a solve may still get it first: then it solves and
     * asks again at once. The lock is fair, so once the blocked solve waits, this thread's unlock
     * hands it over and the next attempt queues behind it (an unfair lock went back to this thread
     * 1000 times in a row on CI's machine) */
    for (attempts = 0; attempts < 1000; ++attempts) {
        rc = qn_solve_until(w, X0, XREF, monotonic_now() + 0.02, u, &st);
        if (rc == QN_FALLBACK_DEADLINE && st.ipopt_status == QN_IPOPT_NOT_CALLED)
            break;
        CHECK(rc == QN_OK || rc == QN_FALLBACK_DEADLINE);
        CHECK(qn_reset_warm_start(w) == QN_OK);
    }
    CHECK(rc == QN_FALLBACK_DEADLINE && st.ipopt_status == QN_IPOPT_NOT_CALLED);
    CHECK(memcmp(u, first, sizeof u) == 0 && st.iterations == 0 && isnan(st.cost));
    CHECK(st.lock_wait_s > 0 && st.lock_wait_s <= st.solve_time_s && strstr(st.message, "Ipopt lock") != NULL);
    /* deadline_s from the options: the same, for qn_solve and qn_solve_tracking */
    CHECK(qn_solve(d, X0, XREF, u, &st) == QN_FALLBACK_DEADLINE && st.ipopt_status == QN_IPOPT_NOT_CALLED);
    CHECK(st.lock_wait_s > 0 && st.consecutive_fallbacks == 1);
    for (k = 0; k <= QN_PAPER_TERMINAL_HORIZON; ++k)
        memcpy(refs + k * QN_NX, XREF, sizeof XREF);
    CHECK(qn_solve_tracking(d, X0, refs, QN_PAPER_TERMINAL_HORIZON + 1, u, &st) == QN_FALLBACK_DEADLINE);
    CHECK(st.ipopt_status == QN_IPOPT_NOT_CALLED && st.lock_wait_s > 0 && st.consecutive_fallbacks == 2);
    CHECK(qn_solve_tracking_until(w, X0, refs, QN_PAPER_TERMINAL_HORIZON + 1, monotonic_now() + 0.02, u, &st)
          == QN_FALLBACK_DEADLINE);
    CHECK(st.ipopt_status == QN_IPOPT_NOT_CALLED && st.lock_wait_s > 0 && strstr(st.message, "Ipopt lock") != NULL);
    CHECK(!__atomic_load_n(&b.done, __ATOMIC_SEQ_CST)); /* the lock holder is still blocked */
    /* a deadline of DBL_MAX sleeps in the queue: a timed wait until it would spin (its timespec
     * wrapped to a time long past); one that sleeps takes next to no CPU in 0.2 s */
    CHECK(pthread_create(&never_th, NULL, solve_until_never, &never) == 0);
    sleep_s(0.05);
    waited_cpu = cpu_seconds(never_th);
    sleep_s(0.2);
    waited_cpu = cpu_seconds(never_th) - waited_cpu;
    /* checked once the blocked solve is released: exit() now would wait for its stdout */
    never_slept = !__atomic_load_n(&never.done, __ATOMIC_SEQ_CST) && waited_cpu < 0.05;
    CHECK(fcntl(fds[0], F_SETFL, O_NONBLOCK) == 0);
    while (!__atomic_load_n(&b.done, __ATOMIC_SEQ_CST)) { /* release it: drain its output */
        struct timespec ms = {0, 1000000};
        if (read(fds[0], junk, sizeof junk) <= 0)
            nanosleep(&ms, NULL);
    }
    CHECK(pthread_join(th, NULL) == 0 && b.rc == QN_OK);
    CHECK(pthread_join(never_th, NULL) == 0 && never.rc == QN_OK); /* handed the lock next */
    CHECK(dup2(saved, STDOUT_FILENO) == STDOUT_FILENO);
    CHECK(never_slept);
    close(saved);
    close(fds[0]);
    close(fds[1]);
    /* the lock is free again: the solver without a deadline solves (no timing in this check) */
    CHECK(qn_solve(w, X0, XREF, u, &st) == QN_OK && st.consecutive_fallbacks == 0 && st.lock_wait_s >= 0);
    qn_free(b.s);
    qn_free(never.s);
    qn_free(w);
    qn_free(d);
    printf("ok deadline_counts_the_lock_wait (%d solves before the lock was held; %.4f s CPU in 0.2 s of "
           "waiting without a deadline)\n", attempts, waited_cpu);
}

/* ---- a firmware lock: no timeout, the wait still counted ------------------------------------- */

static void slow_lock(void *ctx)
{
    struct timespec t = {0, 20000000}; /* 20 ms: at least that long, whatever the machine */
    ++*(int *)ctx;
    nanosleep(&t, NULL);
}

static void slow_unlock(void *ctx) { (void)ctx; }

static void test_firmware_lock_wait(void)
{
    int locks = 0;
    qn_solver *s, *d;
    double u[QN_NU];
    qn_stats st;
    CHECK(qn_set_lock(slow_lock, slow_unlock, &locks) == QN_OK);
    s = create(&qn_problem_paper_proposed, 0.0, 0);
    d = create(&qn_problem_paper_proposed, 0.01, 0);
    CHECK(qn_solve(s, X0, XREF, u, &st) == QN_OK && st.lock_wait_s >= 0.02 && st.lock_wait_s <= st.solve_time_s);
    /* the 10 ms deadline passed during the 20 ms wait: seen before Ipopt's first iteration */
    CHECK(qn_solve(d, X0, XREF, u, &st) == QN_FALLBACK_DEADLINE && st.lock_wait_s >= 0.02);
    CHECK(st.ipopt_status == 5 /* User_Requested_Stop */ && st.iterations == 0);
    qn_free(s);
    qn_free(d);
    CHECK(locks == 6 && qn_set_lock(NULL, NULL, NULL) == QN_OK);
    puts("ok firmware_lock_wait");
}

/* ---- run-time input bounds ------------------------------------------------------------------ */

static double max_abs_attitude_command(const double *u, int n)
{
    double m = 0.0;
    int k;
    for (k = 0; k < n; ++k)
        m = fmax(m, fmax(fabs(u[k * QN_NU + 1]), fabs(u[k * QN_NU + 2])));
    return m;
}

static int within(const double *u, int n, const double lo[QN_NU], const double hi[QN_NU], double slack)
{
    int k, i;
    for (k = 0; k < n; ++k)
        for (i = 0; i < QN_NU; ++i)
            if (!(u[k * QN_NU + i] >= lo[i] - slack && u[k * QN_NU + i] <= hi[i] + slack))
                return 0;
    return 1;
}

/* Refused as a whole (the old bounds stay) unless finite, within the generated bounds and around
 * the hover input; accepted bounds hold from the next solve on, in the plan and in every input. */
static void test_input_bounds(void)
{
    enum { N = QN_PAPER_PROPOSED_HORIZON };
    qn_solver *s = create(&qn_problem_paper_proposed, 0.0, 0);
    double lo[QN_NU], hi[QN_NU], glo[QN_NU], ghi[QN_NU], a[QN_NU], b[QN_NU], u[QN_NU], plan[N * QN_NU];
    double x[QN_NX], xn[QN_NX];
    const double gentle_lo[QN_NU] = {8.0, -0.05, -0.05}, gentle_hi[QN_NU] = {11.0, 0.05, 0.05};
    qn_stats st;
    int k, i, bad;
    CHECK(qn_get_input_bounds(s, glo, ghi) == QN_OK);
    CHECK(glo[0] == 5.0 && ghi[0] == 15.0 && fabs(ghi[1] - 10.0 * M_PI / 180.0) < 1e-15 && glo[2] == -ghi[2]);
    CHECK(qn_set_input_bounds(NULL, glo, ghi) == QN_ERR_NULL && qn_set_input_bounds(s, NULL, ghi) == QN_ERR_NULL);
    CHECK(qn_get_input_bounds(s, NULL, hi) == QN_ERR_NULL);
    CHECK(qn_solve(s, X0, XREF, u, &st) == QN_OK && qn_get_predicted_inputs(s, plan, N) == QN_OK);
    CHECK(max_abs_attitude_command(plan, N) > 0.06); /* the generated bounds let it tilt further */
    for (bad = 0; bad < 7; ++bad) {
        memcpy(a, gentle_lo, sizeof a);
        memcpy(b, gentle_hi, sizeof b);
        switch (bad) {
        case 0: a[1] = NAN; break;
        case 1: b[2] = INFINITY; break;
        case 2: a[0] = b[0] = 9.0; break;         /* lo >= hi */
        case 3: a[0] = 10.0; break;               /* hover thrust (g) below lo */
        case 4: b[1] = 0.0; break;                /* hover attitude 0 on a bound: not inside */
        case 5: b[0] = 16.0; break;               /* wider than the airframe's */
        case 6: a[2] = -1.0; break;               /* wider */
        }
        CHECK(qn_set_input_bounds(s, a, b) == QN_ERR_BOUNDS);
        CHECK(qn_get_input_bounds(s, lo, hi) == QN_OK && memcmp(lo, glo, sizeof lo) == 0 && memcmp(hi, ghi, sizeof hi) == 0);
    }
    CHECK(strcmp(qn_status_string(QN_ERR_BOUNDS), "bad_bounds") == 0 && !qn_status_has_input(QN_ERR_BOUNDS));
    CHECK(qn_set_input_bounds(s, gentle_lo, gentle_hi) == QN_OK);
    CHECK(qn_get_input_bounds(s, lo, hi) == QN_OK && memcmp(lo, gentle_lo, sizeof lo) == 0 && memcmp(hi, gentle_hi, sizeof hi) == 0);
    CHECK(qn_get_predicted_inputs(s, plan, N) == QN_OK && within(plan, N, gentle_lo, gentle_hi, 0.0)); /* clipped */
    memcpy(x, X0, sizeof x);
    for (k = 0; k < 40; ++k) {
        CHECK(qn_solve(s, x, XREF, u, &st) == QN_OK);
        CHECK(within(u, 1, gentle_lo, gentle_hi, 0.0) && qn_get_predicted_inputs(s, plan, N) == QN_OK);
        CHECK(within(plan, N, gentle_lo, gentle_hi, 1e-6)); /* Ipopt's bound_relax_factor: 1e-8 relative */
        if (k == 0)
            CHECK(max_abs_attitude_command(plan, N) > 0.05 - 1e-6); /* the narrower bound is active */
        CHECK(qn_eval_dynamics(&qn_problem_paper_proposed, x, u, xn) == QN_OK);
        memcpy(x, xn, sizeof x);
    }
    /* a fallback's input is within them too */
    CHECK(qn_solve_until(s, x, XREF, 0.0, u, &st) == QN_FALLBACK_DEADLINE && within(u, 1, gentle_lo, gentle_hi, 0.0));
    /* a cold solver with the same bounds starts within them */
    qn_free(s);
    s = create(&qn_problem_paper_terminal, 0.0, 0);
    CHECK(qn_set_input_bounds(s, gentle_lo, gentle_hi) == QN_OK && qn_solve(s, X0, XREF, u, &st) == QN_OK);
    CHECK(qn_get_predicted_inputs(s, plan, N) == QN_OK && within(plan, N, gentle_lo, gentle_hi, 1e-6));
    CHECK(qn_set_input_bounds(s, glo, ghi) == QN_OK); /* the generated bounds themselves are fine */
    for (i = 0; i < QN_NU; ++i)
        CHECK(qn_get_input_bounds(s, lo, hi) == QN_OK && lo[i] == glo[i] && hi[i] == ghi[i]);
    qn_free(s);
    puts("ok input_bounds");
}

/* ---- solution-quality diagnostics -------------------------------------------------------------- */

/* One solve with Ipopt's output (print_level 5) captured in a file: its final summary's unscaled
 * "Constraint violation" and "Dual infeasibility", and its iteration lines with a regularization
 * (the lg(rg) column is not "-") after iteration 0. */
typedef struct printed {
    double primal, dual;
    int regularized;
} printed;

static printed solve_printed(qn_solver *s, const double *x0, double *u, qn_stats *st)
{
    printed p = {NAN, NAN, 0};
    char line[512], rg[32];
    FILE *f = tmpfile();
    int saved, iter;
    double d;
    qn_options o;
    CHECK(f != NULL && qn_get_options(s, &o) == QN_OK);
    o.print_level = 5;
    CHECK(qn_set_options(s, &o) == QN_OK);
    fflush(stdout);
    CHECK((saved = dup(STDOUT_FILENO)) >= 0 && dup2(fileno(f), STDOUT_FILENO) == STDOUT_FILENO);
    qn_solve(s, x0, XREF, u, st);
    fflush(stdout);
    CHECK(dup2(saved, STDOUT_FILENO) == STDOUT_FILENO);
    close(saved);
    rewind(f);
    while (fgets(line, sizeof line, f)) {
        if (sscanf(line, "Constraint violation....: %lf %lf", &d, &p.primal) == 2)
            continue;
        if (sscanf(line, "Dual infeasibility......: %lf %lf", &d, &p.dual) == 2)
            continue;
        /* iter objective inf_pr inf_du lg(mu) ||d|| lg(rg) alpha_du alpha_pr ls */
        if (sscanf(line, "%d%*[r ] %*s %*s %*s %*s %*s %31s", &iter, rg) == 2 && iter > 0 && strcmp(rg, "-") != 0)
            ++p.regularized;
    }
    fclose(f);
    o.print_level = 0;
    CHECK(qn_set_options(s, &o) == QN_OK);
    return p;
}

static int close_to(double a, double b) { return fabs(a - b) <= 1e-12 + 1e-9 * fabs(b); }

/* qn_stats' primal and dual infeasibility are the numbers Ipopt's own summary prints (unscaled), its
 * inertia corrections the iterations Ipopt printed with a regularization; the ordering is the stage
 * order with LDL and says MUMPS with MUMPS. */
static void test_diagnostics(void)
{
    /* a cold solve from here corrects the inertia in 3 of its 15 iterations (found by a search) */
    static const double far[QN_NX] = {2.2527966519132248, -4.0793676460531394, 2.7510453540603841, 0.48574380133568518,
                                      -0.12834026018545996, 9.4555004776713893, -0.62244964676091885, 0.81407309338174449};
    qn_solver *s = create(&qn_problem_paper_proposed, 0.0, 0), *m;
    qn_options o;
    double u[QN_NU], x[QN_NX] = {NAN};
    qn_stats st;
    printed p;
    int k, corrections = 0;
    const double *starts[2] = {X0, far};
    for (k = 0; k < 4; ++k) { /* cold and warm, near and far */
        if (k % 2 == 0)
            CHECK(qn_reset_warm_start(s) == QN_OK);
        p = solve_printed(s, starts[k / 2], u, &st);
        CHECK(qn_status_has_input(st.status) && st.ipopt_status != QN_IPOPT_NOT_CALLED);
        CHECK(close_to(st.primal_infeasibility, p.primal) && close_to(st.dual_infeasibility, p.dual));
        CHECK(st.inertia_corrections == p.regularized && st.inertia_corrections <= st.iterations);
        CHECK(st.kkt_ordering == QN_KKT_ORDERING_STAGE);
        corrections += st.inertia_corrections;
        if (st.status == QN_OK)
            CHECK(st.primal_infeasibility <= 1e-6);
    }
    CHECK(corrections > 0);
    CHECK(qn_solve(s, x, XREF, u, &st) == QN_ERR_BAD_INPUT && isnan(st.primal_infeasibility));
    CHECK(isnan(st.dual_infeasibility) && st.kkt_ordering == QN_KKT_ORDERING_NONE && st.inertia_corrections == 0);
    CHECK(qn_options_default(&qn_problem_paper_proposed, &o) == QN_OK);
    o.linear_solver = QN_LINEAR_SOLVER_MUMPS;
    o.max_cpu_time = 10.0;
    CHECK(qn_create_status(&qn_problem_paper_proposed, &o, &m) == QN_OK);
    CHECK(qn_solve(m, X0, XREF, u, &st) == QN_OK && st.kkt_ordering == QN_KKT_ORDERING_MUMPS);
    CHECK(st.primal_infeasibility <= 1e-6 && isfinite(st.dual_infeasibility));
    qn_free(m);
    o.linear_solver = QN_LINEAR_SOLVER_BLOCK;
    CHECK(qn_create_status(&qn_problem_paper_proposed, &o, &m) == QN_OK);
    CHECK(qn_solve(m, X0, XREF, u, &st) == QN_OK && st.kkt_ordering == QN_KKT_ORDERING_STAGE);
    qn_free(m);
    qn_free(s);
    printf("ok diagnostics (%d inertia corrections in 4 solves)\n", corrections);
}

/* ---- caller-owned memory -------------------------------------------------------------------- */

typedef struct flown {
    double u[60][QN_NU], cost[60], plan[(QN_PAPER_TERMINAL_HORIZON + 1) * QN_NX];
    int iterations[60];
} flown;

static void fly60(qn_solver *s, flown *f)
{
    double x[QN_NX], xn[QN_NX];
    qn_stats st;
    int k;
    memset(f, 0, sizeof *f);
    memcpy(x, X0, sizeof x);
    for (k = 0; k < 60; ++k) {
        CHECK(qn_solve(s, x, XREF, f->u[k], &st) == QN_OK);
        f->cost[k] = st.cost;
        f->iterations[k] = st.iterations;
        CHECK(qn_eval_dynamics(qn_get_problem(s), x, f->u[k], xn) == QN_OK);
        memcpy(x, xn, sizeof x);
    }
    CHECK(qn_get_predicted_states(s, f->plan, QN_PAPER_TERMINAL_HORIZON + 1) == QN_OK);
}

/* qn_solver_size / qn_create_in: the sizes and refusals, a solver in a misaligned caller buffer that
 * flies bit for bit as qn_create's, qn_free leaving the buffer (and what lies past it) alone. */
static void test_caller_memory(void)
{
    static flown a, b;
    qn_options o;
    qn_solver *s = NULL, *in = NULL;
    size_t bytes = 1, i;
    unsigned char *buf;
    CHECK(qn_solver_size(NULL, NULL, &bytes) == QN_ERR_NULL && qn_solver_size(&qn_problem_paper_terminal, NULL, NULL) == QN_ERR_NULL);
    CHECK(qn_options_default(&qn_problem_paper_terminal, &o) == QN_OK);
    o.tol = -1.0;
    CHECK(qn_solver_size(&qn_problem_paper_terminal, &o, &bytes) == QN_ERR_OPTIONS && bytes == 0);
    o.tol = 1e-8;
    o.max_cpu_time = 10.0;
    CHECK(qn_solver_size(&qn_problem_paper_terminal, &o, &bytes) == QN_OK && bytes > 1000);
    CHECK((buf = malloc(bytes + 1 + 64)) != NULL);
    memset(buf, 0xA5, bytes + 1 + 64);
    CHECK(qn_create_in(buf + 1, bytes - 1, &qn_problem_paper_terminal, &o, &in) == QN_ERR_SIZE && in == NULL);
    CHECK(qn_create_in(NULL, bytes, &qn_problem_paper_terminal, &o, &in) == QN_ERR_NULL);
    CHECK(qn_create_in(buf + 1, bytes, &qn_problem_paper_terminal, NULL, NULL) == QN_ERR_NULL);
    CHECK(qn_create_in(buf + 1, bytes, &qn_problem_paper_terminal, &o, &in) == QN_OK && in != NULL);
    CHECK(qn_create_status(&qn_problem_paper_terminal, &o, &s) == QN_OK);
    fly60(s, &a);
    fly60(in, &b);
    CHECK(memcmp(&a, &b, sizeof a) == 0); /* bit for bit */
    qn_free(in);
    for (i = bytes + 1; i < bytes + 1 + 64; ++i) /* nothing written past the size it asked for */
        CHECK(buf[i] == 0xA5);
    CHECK(qn_create_in(buf + 1, bytes, &qn_problem_paper_terminal, &o, &in) == QN_OK); /* the buffer is reusable */
    fly60(in, &b);
    CHECK(memcmp(&a, &b, sizeof a) == 0);
    qn_free(in);
    free(buf); /* ours: qn_free did not free it (ASan and valgrind would see a double free) */
    qn_free(s);
    printf("ok caller_memory (%zu bytes for %s)\n", bytes, "paper_terminal");
}

int main(void)
{
    alarm(600); /* a lock that never times out would hang this test: fail it instead */
    test_versions();
    test_print_levels();
    test_solve_until();
    test_solve_tracking_until();
    test_deadline_counts_the_lock_wait();
    test_firmware_lock_wait();
    test_input_bounds();
    test_diagnostics();
    test_caller_memory();
    puts("PASS");
    return 0;
}
