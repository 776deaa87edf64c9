/* How well a wall-clock deadline holds beside busy threads, with and without a real-time priority
 * (`make bench-deadline`; docs/c_runtime.md, "Deadlines"):
 *
 *   deadline_sched [SOLVES [DEADLINE_S [BUSY_THREADS]]]   default 2000 solves, 2 ms, 3 threads
 *
 * The control thread (this process's main thread, at whatever priority it was started with, e.g.
 * under `chrt -f 50`) flies closed loops of paper_proposed from S1  and a CPU budget out of reach, one solve per 10 ms period by qn_solve_until(period start + DEADLINE_S),
 * sleeping until the next period (clock_nanosleep), restarting each flight when it converged (a flight's first, cold solve has
 * no deadline and is not counted: it makes the plan later solves warm-start from); BUSY_THREADS spin at
 * SCHED_OTHER meanwhile. Prints the scheduling policy, the statuses, the mean iterations and the
 * distribution of the return time from the period's start (the deadline's reference: a late wake-up
 * counts). */
#define _GNU_SOURCE
#include <math.h>
#include <pthread.h>
#include <sched.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "quadnmpc.h"
#include "qn_problem_paper_proposed.h"

#define MAX_BUSY 16
#define PERIOD_NS 10000000L /* 10 ms control period: the thread sleeps between solves, as firmware does */

static volatile int stop;

static void *spin(void *arg)
{
    volatile unsigned long n = 0;
    struct sched_param none = {0};
    (void)arg;
    pthread_setschedparam(pthread_self(), SCHED_OTHER, &none); /* never inherit the real-time class */
    while (!stop)
        ++n;
    return NULL;
}

static double now(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

static int by_value(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return x < y ? -1 : x > y;
}

static double quantile(const double *sorted, long n, double q)
{
    long i = (long)ceil(q * (double)n) - 1;
    return sorted[i < 0 ? 0 : (i >= n ? n - 1 : i)];
}

int main(int argc, char **argv)
{
    static const double start[QN_NX] = {2.0, 1.0, 2.0, 0, 0, 0, 0, 0};
    static const double x_ref[QN_NX] = {0.0, 0.0, 1.0, 0, 0, 0, 0, 0};
    long n = argc > 1 ? strtol(argv[1], NULL, 10) : 2000, k, counts[32] = {0}, iters = 0;
    double deadline = argc > 2 ? strtod(argv[2], NULL) : 2e-3, x[QN_NX], xn[QN_NX], u[QN_NU], *t;
    int busy = argc > 3 ? atoi(argv[3]) : 3, i, policy;
    struct sched_param sp;
    struct timespec period;
    pthread_t th[MAX_BUSY];
    qn_options o;
    qn_solver *s;
    qn_stats st;
    if (n < 1 || !(deadline > 0) || busy < 0 || busy > MAX_BUSY) {
        fprintf(stderr, "usage: %s [SOLVES [DEADLINE_S [BUSY_THREADS <= %d]]]\n", argv[0], MAX_BUSY);
        return 2;
    }
    qn_options_default(&qn_problem_paper_proposed, &o);
    o.max_cpu_time = 10.0;
    if (qn_create_status(&qn_problem_paper_proposed, &o, &s) != QN_OK || !(t = malloc(sizeof *t * (size_t)n)))
        return 1;
    for (i = 0; i < busy; ++i)
        pthread_create(&th[i], NULL, spin, NULL);
    memcpy(x, start, sizeof x);
    qn_solve(s, x, x_ref, u, &st); /* a flight's first, cold solve has no deadline (the plan to warm-start from) */
    qn_set_options(s, &o);
    clock_gettime(CLOCK_MONOTONIC, &period);
    for (k = 0; k < n; ++k) { /* one solve a period, each until its period's start + the deadline */
        double t0 = (double)period.tv_sec + 1e-9 * (double)period.tv_nsec;
        qn_status rc = qn_solve_until(s, x, x_ref, t0 + deadline, u, &st);
        t[k] = now() - t0; /* from the period's start: a late wake-up counts too */
        iters += st.iterations;
        ++counts[(unsigned)rc < 32 ? rc : 31];
        if (!qn_status_has_input(rc) || qn_eval_dynamics(&qn_problem_paper_proposed, x, u, xn) != QN_OK)
            return 1;
        memcpy(x, xn, sizeof x);
        period.tv_nsec += PERIOD_NS;
        if (period.tv_nsec >= 1000000000) {
            period.tv_nsec -= 1000000000;
            ++period.tv_sec;
        }
        clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &period, NULL);
        if (fabs(x[0] - x_ref[0]) + fabs(x[1] - x_ref[1]) + fabs(x[2] - x_ref[2]) < 1e-3) { /* a new flight */
            memcpy(x, start, sizeof x);
            qn_reset_warm_start(s);
            qn_solve(s, x, x_ref, u, &st);
        }
    }
    stop = 1;
    for (i = 0; i < busy; ++i)
        pthread_join(th[i], NULL);
    pthread_getschedparam(pthread_self(), &policy, &sp);
    qsort(t, (size_t)n, sizeof *t, by_value);
    printf("policy: %s priority %d, %d busy threads, deadline %.3f ms, %ld solves\n",
           policy == SCHED_FIFO ? "SCHED_FIFO" : policy == SCHED_RR ? "SCHED_RR" : "SCHED_OTHER", sp.sched_priority,
           busy, 1e3 * deadline, n);
    printf("statuses:");
    for (i = 0; i < 32; ++i)
        if (counts[i])
            printf(" %s %ld", qn_status_string((qn_status)i), counts[i]);
    printf("\niterations per solve: %.2f\n", (double)iters / (double)n);
    printf("return_ms (from the period's start): median %.3f p99 %.3f p99.9 %.3f max %.3f\n", 1e3 * quantile(t, n, 0.5),
           1e3 * quantile(t, n, 0.99), 1e3 * quantile(t, n, 0.999), 1e3 * t[n - 1]);
    free(t);
    qn_free(s);
    return 0;
}
