/* The paper's point stabilisation, flown the way firmware would run quadnmpc: one solver created
 * at start-up, one qn_solve per control period, the Euler model (11) as the plant.
 *
 *   firmware_point_stabilisation [proposed|terminal] [x y z]
 *
 * Prints one CSV line per step: t, x1..x8, u1..u3, V_N, solve time, iterations, status, and the
 * runtime's monitor of (9): decrease_ratio (NaN where undefined) and decrease_ok. Exit code 0 when the
 * run converged (||x - x_ref|| < 1 mm within 30 s), 1 otherwise, 2 on bad arguments or a library
 * whose ABI or version (major.minor) is not the headers' (checked at start-up, as firmware should).
 *
 * QN_MAX_CPU_TIME=<s> in the environment replaces the config's CPU budget per solve (50 ms): an
 * emulated or much slower computer (make test-aarch64 runs this under qemu-aarch64) needs more. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "quadnmpc.h"
#include "qn_problem_paper_proposed.h"
#include "qn_problem_paper_terminal.h"

#define T_MAX 30.0       /* s */
#define TOLERANCE 1e-3   /* m, ||x - x_ref|| of a converged run */

static double distance(const double *a, const double *b)
{
    double s = 0.0;
    int i;
    for (i = 0; i < QN_NX; ++i)
        s += (a[i] - b[i]) * (a[i] - b[i]);
    return sqrt(s);
}

int main(int argc, char **argv)
{
    const qn_problem *problem = &qn_problem_paper_proposed;
    double x[QN_NX] = {2.0, 1.0, 2.0, 0, 0, 0, 0, 0};
    const double x_ref[QN_NX] = {0.0, 0.0, 1.0, 0, 0, 0, 0, 0};
    double u[QN_NU], x_next[QN_NX], t = 0.0;
    qn_problem_info info;
    qn_solver *solver;
    qn_options options;
    qn_stats stats;
    const char *budget = getenv("QN_MAX_CPU_TIME");
    char *end;
    qn_status rc;
    int k, i, usage;

    /* the library linked in must be the one these headers describe (a swapped shared library, or
     * headers of another version, would misread every struct) */
    if (qn_abi_version() != QN_ABI_VERSION || qn_version_number() / 100 != (QN_VERSION_MAJOR * 100 + QN_VERSION_MINOR)) {
        fprintf(stderr, "libquadnmpc %s (ABI %d) does not match these headers, %s (ABI %d)\n", qn_version(),
                qn_abi_version(), QN_VERSION, QN_ABI_VERSION);
        return 2;
    }
    /* a start is three finite numbers or none: a typo must not fly from somewhere else */
    usage = argc != 1 && argc != 2 && argc != 5;
    if (argc > 1 && strcmp(argv[1], "terminal") == 0)
        problem = &qn_problem_paper_terminal;
    else if (argc > 1 && strcmp(argv[1], "proposed") != 0)
        usage = 1;
    for (i = 0; argc == 5 && i < 3; ++i) {
        x[i] = strtod(argv[2 + i], &end);
        usage |= end == argv[2 + i] || *end != '\0' || !isfinite(x[i]);
    }
    if (usage) {
        fprintf(stderr, "usage: %s [proposed|terminal] [x y z] (the start, finite numbers in m)\n", argv[0]);
        return 2;
    }

    qn_get_problem_info(problem, &info);
    rc = qn_options_default(problem, &options);
    if (rc == QN_OK && budget != NULL) {
        options.max_cpu_time = strtod(budget, &end);
        if (end == budget || *end != '\0') {
            fprintf(stderr, "QN_MAX_CPU_TIME: not a number of seconds: %s\n", budget);
            return 2;
        }
    }
    if (rc == QN_OK)
        rc = qn_create_status(problem, &options, &solver);
    if (rc != QN_OK) {
        fprintf(stderr, "qn_create: %s\n", qn_status_string(rc));
        return 2;
    }
    printf("t,x1,x2,x3,x4,x5,x6,x7,x8,u1,u2,u3,V_N,solve_time_s,iterations,status,decrease_ratio,decrease_ok\n");
    for (k = 0; t <= T_MAX && distance(x, x_ref) >= TOLERANCE; ++k) {
        rc = qn_solve(solver, x, x_ref, u, &stats);
        printf("%.3f", t);
        for (i = 0; i < QN_NX; ++i)
            printf(",%.9g", x[i]);
        for (i = 0; i < QN_NU; ++i)
            printf(",%.9g", u[i]);
        printf(",%.9g,%.6f,%d,%s,%.9g,%d\n", stats.cost, stats.solve_time_s, stats.iterations, qn_status_string(rc),
               stats.decrease_ratio, stats.decrease_ok);
        if (!qn_status_has_input(rc))
            break; /* no input to apply (a programming error: NULL argument) */
        if (qn_eval_dynamics(problem, x, u, x_next) != QN_OK)
            break;
        memcpy(x, x_next, sizeof x);
        t = (k + 1) * info.delta;
    }
    qn_free(solver);
    return distance(x, x_ref) < TOLERANCE ? 0 : 1;
}
