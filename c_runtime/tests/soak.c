/* Soak benchmark (issue 6, `make soak`): many solves from C, resident memory and heap at the start,
 * after warm-up and at the end, and the distribution of the solve time (wall time of qn_solve).
 *
 *   soak [SOLVES [MAX_CPU_TIME]]   default 100000 solves, the variants' own budget (50 ms)
 *
 * `make sanitize` runs a short soak under ASan with a budget out of reach, so that the solved path
 * (accept, warm start) runs there too: ASan's allocator makes every solve overrun 50 ms.
 *
 * The solves are closed-loop flights, the way firmware runs the controller: the paper's six starts
 * S1..S6 and two far ones, alternating the two variants (paper_proposed, paper_terminal), each flight
 * until ||x - x_ref|| < 1 mm or 300 steps. Along the way the rarer paths are exercised too:
 *   - every flight starts with qn_reset_warm_start (a new flight forgets the old plan);
 *   - every 10th flight frees and recreates its solver (qn_free / qn_create);
 *   - every 997th solve gets a NaN in x0 (QN_ERR_BAD_INPUT, the fallback input is applied);
 *   - every 25th flight runs 3 solves with max_cpu_time = 1e-9 (QN_FALLBACK_CPU_TIME), then restores.
 *
 * Memory must not grow. The judgement compares the end with the state after warm-up (the first
 * WARMUP_MAX solves: glibc's arenas, MUMPS's and Ipopt's first allocations settle there), both solvers
 * alive at both points:
 *   heap in use (mallinfo2 uordblks + hblkhd: every malloc of the process, Ipopt's C++ `new` and
 *     MUMPS's Fortran ALLOCATE too) may not grow by more than HEAP_SLACK bytes: a leak of a single
 *     16-byte block per solve would add 1.6 MB over 100,000 solves;
 *   anonymous resident memory (RssAnon: heap, mmaps, stacks) after malloc_trim(0), i.e. once glibc
 *     has returned the free pages it keeps, may not grow by more than RSS_SLACK_KB.
 * VmRSS, RssAnon and RssFile (pages of the binary and the shared libraries, which grow as rarely
 * used code paths of Ipopt and MUMPS are paged in) are printed along the way with glibc's arena
 * size and its free bytes, so allocator retention and code paging can be told from a leak. After both solvers are
 * freed, the heap must be back to what it was before they were created (within HEAP_SLACK).
 * Exit code 0 when memory held, 1 when it grew or a solve returned an undocumented status, 2 on
 * bad arguments. Prints a short report (key: value lines) for docs/reliability.md. */
#define _GNU_SOURCE
#include <malloc.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "quadnmpc.h"
#include "quadnmpc_problem.h" /* the descriptors' data */
#include "qn_problem_paper_proposed.h"
#include "qn_problem_paper_terminal.h"

#define WARMUP_MAX 2000 /* solves of warm-up; a tenth of a shorter run */
#define MAX_STEPS 300
#define HEAP_SLACK (64 * 1024)
#define RSS_SLACK_KB 1024
#define N_STARTS 8
#define N_STATUS (QN_ERR_PROBLEM + 1)

static const double STARTS[N_STARTS][3] = {
    {2.0, 1.0, 2.0}, {-2.0, 1.5, 0.5}, {1.5, -2.0, 3.0}, {-1.0, -1.0, 0.2},
    {3.0, 0.0, 1.0}, {-2.5, 2.5, 2.5}, {8.0, 0.0, 1.0}, {-10.0, 10.0, 5.0},
};
static const double XREF[QN_NX] = {0.0, 0.0, 1.0, 0, 0, 0, 0, 0};

static double now_s(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

/* A "Name:   123 kB" line of /proc/self/status: VmRSS (all resident), RssAnon (heap, mmaps, stacks)
 * or RssFile (pages of the executable and the shared libraries, paged in as code paths are used). */
static long status_kb(const char *name)
{
    char line[256];
    long kb = -1;
    size_t n = strlen(name);
    FILE *f = fopen("/proc/self/status", "r");
    if (!f)
        return -1;
    while (fgets(line, sizeof line, f))
        if (strncmp(line, name, n) == 0 && line[n] == ':') {
            kb = strtol(line + n + 1, NULL, 10);
            break;
        }
    fclose(f);
    return kb;
}

static long rss_kb(void) { return status_kb("VmRSS"); }

static long heap_bytes(void)
{
    struct mallinfo2 m = mallinfo2();
    return (long)(m.uordblks + m.hblkhd);
}

static long arena_bytes(void) { return (long)mallinfo2().arena; }
static long free_bytes(void) { return (long)mallinfo2().fordblks; }

static long trimmed_anon_kb(void)
{
    malloc_trim(0);
    return status_kb("RssAnon");
}

static double distance(const double *a, const double *b)
{
    double s = 0.0;
    int i;
    for (i = 0; i < QN_NX; ++i)
        s += (a[i] - b[i]) * (a[i] - b[i]);
    return sqrt(s);
}

static int cmp_double(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return x < y ? -1 : x > y;
}

static double quantile(const double *sorted, long n, double q)
{
    long i = (long)ceil(q * (double)n) - 1;
    return sorted[i < 0 ? 0 : (i >= n ? n - 1 : i)];
}

static int within_input_bounds(const qn_problem *pr, const double u[QN_NU])
{
    int i;
    for (i = 0; i < QN_NU; ++i)
        if (!(u[i] >= pr->lbw[QN_NX + i] && u[i] <= pr->ubw[QN_NX + i]))
            return 0;
    return 1;
}

int main(int argc, char **argv)
{
    const qn_problem *problems[2] = {&qn_problem_paper_proposed, &qn_problem_paper_terminal};
    qn_solver *solvers[2];
    qn_options tiny[2], normal[2];
    long n = argc > 1 ? strtol(argv[1], NULL, 10) : 100000, done = 0, flights = 0, status_count[N_STATUS] = {0};
    long warmup = n >= 10 * WARMUP_MAX ? WARMUP_MAX : n / 10;
    double budget = argc > 2 ? strtod(argv[2], NULL) : 0.0;
    long rss_start, rss_warm = -1, rss_end, heap_start, heap_warm = -1, heap_end;
    long trim_warm = -1, trim_end, arena_warm = -1, arena_end, free_warm = -1, free_end;
    long anon_warm = -1, anon_end, file_warm = -1, file_end;
    long heap_before, heap_freed, rss_freed;
    long out_of_bounds = 0, undocumented = 0, converged = 0;
    double *times, t_start, total, x[QN_NX], xn[QN_NX], u[QN_NU];
    qn_stats st;
    int v, i, ok;

    if (n < 100 || argc > 3 || (argc > 2 && !(budget > 0))) {
        fprintf(stderr, "usage: %s [SOLVES >= 100 [MAX_CPU_TIME > 0]]\n", argv[0]);
        return 2;
    }
    times = malloc(sizeof *times * (size_t)n);
    if (!times)
        return 2;
    /* touch every page before the first RSS reading; with zeros gcc folds malloc + memset into
     * calloc, whose pages stay untouched and then fill in at 8 bytes per solve */
    for (i = 0; i < n; ++i)
        times[i] = -1.0;
    /* prime what Ipopt, MUMPS and libgfortran allocate once per process (and keep): one
     * create/solve/free of each variant, so before_create vs after_free measures qn_create/qn_free */
    for (v = 0; v < 2; ++v) {
        qn_solver *s;
        qn_options_default(problems[v], &normal[v]);
        if (budget > 0)
            normal[v].max_cpu_time = budget;
        s = qn_create(problems[v], &normal[v]);
        memset(x, 0, sizeof x);
        if (!s || qn_solve(s, x, XREF, u, NULL) > QN_ERR_BAD_INPUT) {
            fprintf(stderr, "priming solve of %s failed\n", problems[v]->name);
            return 1;
        }
        qn_free(s);
    }
    heap_before = heap_bytes();
    for (v = 0; v < 2; ++v) {
        if (qn_create_status(problems[v], &normal[v], &solvers[v]) != QN_OK) {
            fprintf(stderr, "qn_create(%s) failed\n", problems[v]->name);
            return 1;
        }
        tiny[v] = normal[v];
        tiny[v].max_cpu_time = 1e-9;
    }
    rss_start = rss_kb();
    heap_start = heap_bytes();
    t_start = now_s();
    printf("soak: %ld solves, variants %s and %s, warm-up %d solves\n", n, problems[0]->name, problems[1]->name,
           (int)warmup);
    printf("%10s %8s %8s %8s %12s %12s %12s %9s\n", "solves", "rss_kb", "anon_kb", "file_kb", "heap_bytes",
           "arena_bytes", "free_bytes", "elapsed_s");
    printf("%10ld %8ld %8ld %8ld %12ld %12ld %12ld %9.1f\n", 0L, rss_start, status_kb("RssAnon"), status_kb("RssFile"),
           heap_start, arena_bytes(), free_bytes(), 0.0);
    fflush(stdout);
    while (done < n) {
        int k;
        v = (int)(flights % 2);
        if (flights > 0 && flights % 10 == 0) { /* free and recreate */
            qn_free(solvers[v]);
            if (qn_create_status(problems[v], &normal[v], &solvers[v]) != QN_OK) {
                fprintf(stderr, "qn_create(%s) failed after %ld solves\n", problems[v]->name, done);
                return 1;
            }
        }
        qn_reset_warm_start(solvers[v]);
        memset(x, 0, sizeof x);
        memcpy(x, STARTS[flights % N_STARTS], 3 * sizeof *x);
        for (k = 0; k < MAX_STEPS && done < n && distance(x, XREF) >= 1e-3; ++k) {
            double x_in[QN_NX], t0;
            int rc, timed = flights % 25 == 24 && k >= 10 && k < 13;
            memcpy(x_in, x, sizeof x);
            if (done % 997 == 996)
                x_in[1] = NAN;
            if (timed && k == 10)
                qn_set_options(solvers[v], &tiny[v]);
            t0 = now_s();
            rc = qn_solve(solvers[v], x_in, XREF, u, &st);
            times[done++] = now_s() - t0;
            if (timed && k == 12)
                qn_set_options(solvers[v], &normal[v]);
            if (rc >= 0 && rc < N_STATUS)
                status_count[rc]++;
            if (rc < 0 || rc > QN_ERR_BAD_INPUT) {
                ++undocumented;
                break;
            }
            if (!within_input_bounds(problems[v], u))
                ++out_of_bounds;
            if (qn_eval_dynamics(problems[v], x, u, xn) != QN_OK) {
                ++undocumented;
                break;
            }
            memcpy(x, xn, sizeof x);
            if (done == warmup) {
                rss_warm = rss_kb();
                heap_warm = heap_bytes();
                arena_warm = arena_bytes();
                free_warm = free_bytes();
                anon_warm = status_kb("RssAnon");
                file_warm = status_kb("RssFile");
                trim_warm = trimmed_anon_kb();
            }
            if (done % (n / 10) == 0) {
                printf("%10ld %8ld %8ld %8ld %12ld %12ld %12ld %9.1f\n", done, rss_kb(), status_kb("RssAnon"),
                       status_kb("RssFile"), heap_bytes(), arena_bytes(), free_bytes(), now_s() - t_start);
                fflush(stdout);
            }
        }
        converged += distance(x, XREF) < 1e-3;
        ++flights;
    }
    total = now_s() - t_start;
    rss_end = rss_kb();
    heap_end = heap_bytes();
    arena_end = arena_bytes();
    free_end = free_bytes();
    anon_end = status_kb("RssAnon");
    file_end = status_kb("RssFile");
    trim_end = trimmed_anon_kb();
    for (v = 0; v < 2; ++v)
        qn_free(solvers[v]);
    rss_freed = rss_kb();
    heap_freed = heap_bytes();
    qsort(times, (size_t)n, sizeof *times, cmp_double);
    printf("solves: %ld\nflights: %ld (converged to 1 mm: %ld)\nelapsed_s: %.1f\n", n, flights, converged, total);
    printf("solve_time_ms: median %.3f p90 %.3f p99 %.3f p99.9 %.3f max %.3f mean %.3f\n", 1e3 * quantile(times, n, 0.5),
           1e3 * quantile(times, n, 0.9), 1e3 * quantile(times, n, 0.99), 1e3 * quantile(times, n, 0.999),
           1e3 * times[n - 1], 1e3 * total / (double)n);
    printf("statuses:");
    for (i = 0; i < N_STATUS; ++i)
        if (status_count[i])
            printf(" %s %ld", qn_status_string(i), status_count[i]);
    printf("\nundocumented statuses: %ld\ninputs outside the bounds: %ld\n", undocumented, out_of_bounds);
    printf("rss_kb: start %ld after_warmup %ld end %ld after_free %ld\n", rss_start, rss_warm, rss_end, rss_freed);
    printf("RssAnon_kb: after_warmup %ld end %ld; after malloc_trim(0): after_warmup %ld end %ld\n", anon_warm,
           anon_end, trim_warm, trim_end);
    printf("RssFile_kb (code and data pages of the binary and libraries): after_warmup %ld end %ld\n", file_warm,
           file_end);
    printf("glibc arena_bytes: after_warmup %ld end %ld; free in arena: after_warmup %ld end %ld\n", arena_warm,
           arena_end, free_warm, free_end);
    printf("heap_bytes: before_create %ld start %ld after_warmup %ld end %ld after_free %ld\n", heap_before,
           heap_start, heap_warm, heap_end, heap_freed);
    /* end: after the last solve, both solvers alive (as after warm-up); after_free: both freed,
     * to compare with before_create (what qn_create/qn_free leave behind) */
    ok = undocumented == 0 && out_of_bounds == 0 && heap_end - heap_warm <= HEAP_SLACK
         && trim_end - trim_warm <= RSS_SLACK_KB && heap_freed - heap_before <= HEAP_SLACK;
    printf("heap growth after warm-up: %ld bytes (limit %d)\n"
           "rss growth after warm-up: %ld kB (VmRSS), anonymous %ld kB after malloc_trim (limit %d)\n"
           "heap left after freeing the solvers: %ld bytes (limit %d)\n",
           heap_end - heap_warm, HEAP_SLACK, rss_end - rss_warm, trim_end - trim_warm, RSS_SLACK_KB,
           heap_freed - heap_before, HEAP_SLACK);
    printf("verdict: %s\n", ok ? "memory held" : "FAILED");
    free(times);
    return ok ? 0 : 1;
}
