/* Ipopt's clocks (c_runtime/src/ipopt_clock.cpp; docs/c_runtime.md, "Ipopt's clocks").
 * getrusage, what Ipopt 3.11's CpuTime and SysTime call, is interposed in this executable: it
 * counts while a flag is up and forwards to the system call. So is clock_gettime: it fails for the
 * thread CPU clock while another flag is up, as on a system without one (the runtime asks for it at
 * qn_create and at every solve; C's clock(), the process's CPU time, does not come through here).
 *
 * Checks: closed loops of qn_solve with both variants and both sparse solvers make no getrusage
 * call, so libipopt is bound to the library's clocks, which this executable exports (built with
 * QN_IPOPT_TIMING, the opt-out, they make some: Ipopt's own clocks are back). A tiny max_cpu_time
 * still ends a solve with fallback_cpu_time, on the thread CPU clock and, in a solver created
 * without one, on the process's; a budget out of reach solves there, also after the process has
 * spent more CPU time than the budget since the solver's first solve (the budget is per solve); a
 * budget far from spent costs one read of the thread CPU clock per solve, not one per iteration. */
#define _DEFAULT_SOURCE
#include <string.h>
#include <sys/resource.h>
#include <sys/syscall.h>
#include <time.h>
#include <unistd.h>

#include "quadnmpc.h"
#include "qn_problem_paper_proposed.h"
#include "qn_problem_paper_terminal.h"
#include "check.h"

static const double X0[QN_NX] = {2.0, 1.0, 2.0, 0, 0, 0, 0, 0};
static const double XREF[QN_NX] = {0.0, 0.0, 1.0, 0, 0, 0, 0, 0};

static int counting, no_thread_clock;
static long getrusage_calls, thread_clock_reads, iterations_flown;

int getrusage(int who, struct rusage *usage)
{
    getrusage_calls += counting;
    return (int)syscall(SYS_getrusage, who, usage);
}

int clock_gettime(clockid_t clock, struct timespec *t)
{
    if (clock == CLOCK_THREAD_CPUTIME_ID) {
        if (no_thread_clock)
            return -1;
        thread_clock_reads += counting;
    }
    return (int)syscall(SYS_clock_gettime, clock, t);
}

static qn_solver *create(const qn_problem *pr, int linear_solver, double max_cpu_time)
{
    qn_options o;
    qn_solver *s = NULL;
    CHECK(qn_options_default(pr, &o) == QN_OK);
    o.linear_solver = linear_solver;
    o.max_cpu_time = max_cpu_time;
    CHECK(qn_create_status(pr, &o, &s) == QN_OK);
    return s;
}

/* `steps` solved steps of the closed loop from X0; the getrusage calls they made (and in
 * thread_clock_reads and iterations_flown, their reads of the thread CPU clock and iterations) */
static long fly(qn_solver *s, int steps)
{
    double x[QN_NX], xn[QN_NX], u[QN_NU];
    qn_stats st;
    int k;
    memcpy(x, X0, sizeof x);
    getrusage_calls = thread_clock_reads = iterations_flown = 0;
    for (k = 0; k < steps; ++k) {
        counting = 1;
        CHECK(qn_solve(s, x, XREF, u, &st) == QN_OK && st.iterations > 0);
        counting = 0;
        iterations_flown += st.iterations;
        CHECK(qn_eval_dynamics(qn_get_problem(s), x, u, xn) == QN_OK);
        memcpy(x, xn, sizeof x);
    }
    return getrusage_calls;
}

static void test_no_getrusage_per_solve(void)
{
    const qn_problem *pr[2] = {&qn_problem_paper_proposed, &qn_problem_paper_terminal};
    const int solvers[2] = {QN_LINEAR_SOLVER_LDL, QN_LINEAR_SOLVER_MUMPS};
    int i, j;
    for (i = 0; i < 2; ++i)
        for (j = 0; j < 2; ++j) {
            qn_solver *s = create(pr[i], solvers[j], 10.0);
            long calls = fly(s, 10);
#ifdef QN_IPOPT_TIMING
            CHECK(calls >= 10); /* Ipopt's own clocks: several per solve */
#else
            CHECK(calls == 0);
#endif
            qn_free(s);
        }
#ifdef QN_IPOPT_TIMING
    puts("ok ipopt_own_clocks (QN_IPOPT_TIMING)");
#else
    puts("ok no_getrusage_per_solve");
#endif
}

/* A budget far from spent reads the thread CPU clock once per solve, at its start: until half of it
 * has passed on the wall clock the thread cannot have spent it (qn_iteration). */
static void test_one_cpu_clock_read_per_solve(void)
{
    qn_solver *s = create(&qn_problem_paper_proposed, QN_LINEAR_SOLVER_LDL, 10.0);
    fly(s, 10);
    CHECK(iterations_flown > 20); /* the cold first solve alone takes more */
    CHECK(thread_clock_reads == 10);
    qn_free(s);
    puts("ok one_cpu_clock_read_per_solve");
}

/* max_cpu_time = 1e-9: spent before Ipopt's first iteration */
static void check_cpu_fallback(qn_solver *s, const char *clock)
{
    qn_stats st;
    double u[QN_NU];
    CHECK(qn_solve(s, X0, XREF, u, &st) == QN_FALLBACK_CPU_TIME);
    CHECK(st.ipopt_status == 5 /* User_Requested_Stop */ && strstr(st.message, "max_cpu_time") != NULL);
    CHECK(strstr(st.message, clock) != NULL);
}

static void test_cpu_budget_on_the_thread_clock(void)
{
    qn_solver *s = create(&qn_problem_paper_terminal, QN_LINEAR_SOLVER_LDL, 1e-9);
    check_cpu_fallback(s, "this thread");
    qn_free(s);
    puts("ok cpu_budget_on_the_thread_clock");
}

static double process_cpu_time(void) { return (double)clock() / CLOCKS_PER_SEC; }

static void test_cpu_budget_without_a_thread_clock(void)
{
    qn_solver *s;
    qn_options o;
    double t0;
    no_thread_clock = 1;
    s = create(&qn_problem_paper_terminal, QN_LINEAR_SOLVER_LDL, 1e-9);
    no_thread_clock = 0; /* the solver keeps the choice of qn_create */
    check_cpu_fallback(s, "process CPU time");
    CHECK(qn_get_options(s, &o) == QN_OK);
    o.max_cpu_time = 1.0;
    CHECK(qn_set_options(s, &o) == QN_OK);
    fly(s, 3);
    /* more than the budget spent since the first solve, between solves */
    t0 = process_cpu_time();
    while (process_cpu_time() - t0 < 1.1 * o.max_cpu_time)
        ;
    fly(s, 3);
    qn_free(s);
    puts("ok cpu_budget_without_a_thread_clock");
}

int main(void)
{
    test_no_getrusage_per_solve();
    test_one_cpu_clock_read_per_solve();
    test_cpu_budget_on_the_thread_clock();
    test_cpu_budget_without_a_thread_clock();
    puts("PASS");
    return 0;
}
