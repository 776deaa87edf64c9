/* Per-step solve times of the C library alone (no Python): closed loops on the Euler model (11)
 * from the given starts to x_ref = [target, 0...], for one variant of the library.
 *
 *   bench_c [OPTIONS] VARIANT ldl|mumps|block  tx ty tz  x1 y1 z1  [x2 y2 z2 ...]
 *
 *   --max-cpu-time S   the budget per solve (default: the variant's); a budget out of reach keeps
 *                      a run under valgrind (callgrind: instructions, not seconds) the same closed
 *                      loop as without
 *   --ipopt NAME=V     an Ipopt option set at create, after the descriptor's (repeatable)
 *   --warm NAME=V      an Ipopt option set before every warm solve, after the descriptor's
 *                      (V: a number, or i:INTEGER, or a string); for studies of Ipopt's options
 *                      without generating code (bench/warm_start_study.py)
 *   --inputs FILE      every applied input, as doubles, for comparing closed loops
 * Prints one line: steps, median, p99 and max solve time (ms, wall time of qn_solve), mean
 * iterations, fallbacks and the most iterations of one solve. Used by bench/bench_solve.py (`make bench`) and
 * bench_horizon.py (`make bench-horizon`). The variants it knows are given at compile time:
 * -DQN_BENCH_VARIANTS='X(paper_proposed) X(paper_terminal)'. */
#define _POSIX_C_SOURCE 199309L
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "quadnmpc.h"
#include "quadnmpc_problem.h"

#ifndef QN_BENCH_VARIANTS
#define QN_BENCH_VARIANTS X(paper_proposed) X(paper_terminal)
#endif

#define X(v) extern const qn_problem qn_problem_##v;
QN_BENCH_VARIANTS
#undef X

static const qn_problem *find_variant(const char *name)
{
#define X(v) if (strcmp(name, #v) == 0) return &qn_problem_##v;
    QN_BENCH_VARIANTS
#undef X
    return NULL;
}

#define MAX_STEPS 100000
#define T_MAX 30.0
#define TOLERANCE 1e-3

static double now_s(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

static int cmp(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

static double distance(const double *a, const double *b)
{
    double s = 0.0;
    int i;
    for (i = 0; i < QN_NX; ++i)
        s += (a[i] - b[i]) * (a[i] - b[i]);
    return sqrt(s);
}

#define MAX_OPTIONS 64

static double times[MAX_STEPS];

/* A copy of a descriptor table with room for the options of the command line. */
typedef struct option_table {
    qn_ipopt_option o[MAX_OPTIONS];
    int n;
} option_table;

static void copy_table(option_table *t, const qn_ipopt_option *from, int n)
{
    t->n = n < MAX_OPTIONS ? n : MAX_OPTIONS;
    memcpy(t->o, from, sizeof(qn_ipopt_option) * (size_t)t->n);
}

/* NAME=V appended to t (its later entry wins: Ipopt keeps the last value set); 0 when malformed. */
static int append_option(option_table *t, char *arg)
{
    char *eq = strchr(arg, '='), *end;
    qn_ipopt_option *o;
    if (!eq || t->n == MAX_OPTIONS)
        return 0;
    *eq = '\0';
    o = &t->o[t->n++];
    memset(o, 0, sizeof *o);
    o->name = arg;
    if (strncmp(eq + 1, "i:", 2) == 0) {
        o->kind = QN_IPOPT_INT;
        o->int_value = atoi(eq + 3);
        return 1;
    }
    o->num_value = strtod(eq + 1, &end);
    o->kind = *end == '\0' && end != eq + 1 ? QN_IPOPT_NUM : QN_IPOPT_STR;
    o->str_value = eq + 1;
    return 1;
}

/* The qn_linear_solver of a name, or -1. */
static int kkt_solver(const char *name)
{
    if (strcmp(name, "ldl") == 0)
        return QN_LINEAR_SOLVER_LDL;
    if (strcmp(name, "mumps") == 0)
        return QN_LINEAR_SOLVER_MUMPS;
    if (strcmp(name, "block") == 0)
        return QN_LINEAR_SOLVER_BLOCK;
    return -1;
}

int main(int argc, char **argv)
{
    const qn_problem *pr;
    double x_ref[QN_NX] = {0}, x[QN_NX], u[QN_NU], xn[QN_NX];
    long iterations = 0;
    int n = 0, fallbacks = 0, most = 0, a, i, k;
    qn_solver *s;
    qn_stats st;
    qn_options opts;
    qn_problem_info info;
    double budget = 0.0;
    const char *prog = argv[0], *inputs_path = NULL;
    static option_table general, warm;
    static qn_problem custom;
    char *extra[2][MAX_OPTIONS];
    int n_extra[2] = {0, 0}, bad = 0;
    FILE *inputs = NULL;
    while (argc > 2 && strncmp(argv[1], "--", 2) == 0) {
        if (strcmp(argv[1], "--max-cpu-time") == 0)
            budget = atof(argv[2]);
        else if (strcmp(argv[1], "--inputs") == 0)
            inputs_path = argv[2];
        else if ((strcmp(argv[1], "--ipopt") == 0 || strcmp(argv[1], "--warm") == 0) && n_extra[argv[1][2] == 'w'] < MAX_OPTIONS)
            extra[argv[1][2] == 'w'][n_extra[argv[1][2] == 'w']++] = argv[2];
        else
            bad = 1;
        argc -= 2;
        argv += 2;
    }
    if (bad || argc < 9 || (argc - 6) % 3 != 0 || !(pr = find_variant(argv[1])) || kkt_solver(argv[2]) < 0) {
        fprintf(stderr, "usage: %s [--max-cpu-time S] [--ipopt NAME=V] [--warm NAME=V] [--inputs FILE] "
                        "VARIANT ldl|mumps|block tx ty tz x1 y1 z1 [x y z ...]\n", prog);
        return 2;
    }
    if (n_extra[0] || n_extra[1]) { /* the variant with its option tables extended */
        custom = *pr;
        copy_table(&general, pr->ipopt_options, pr->n_ipopt_options);
        copy_table(&warm, pr->warm_ipopt_options, pr->n_warm_ipopt_options);
        for (i = 0; i < n_extra[0]; ++i)
            bad |= !append_option(&general, extra[0][i]);
        for (i = 0; i < n_extra[1]; ++i)
            bad |= !append_option(&warm, extra[1][i]);
        if (bad) {
            fprintf(stderr, "%s: an option is not NAME=VALUE\n", prog);
            return 2;
        }
        custom.ipopt_options = general.o;
        custom.n_ipopt_options = general.n;
        custom.warm_ipopt_options = warm.o;
        custom.n_warm_ipopt_options = warm.n;
        pr = &custom;
    }
    if (inputs_path && !(inputs = fopen(inputs_path, "wb"))) {
        fprintf(stderr, "%s: cannot write %s\n", prog, inputs_path);
        return 2;
    }
    for (i = 0; i < 3; ++i)
        x_ref[i] = atof(argv[3 + i]);
    qn_get_problem_info(pr, &info);
    qn_options_default(pr, &opts);
    opts.linear_solver = kkt_solver(argv[2]);
    if (budget > 0.0)
        opts.max_cpu_time = budget;
    s = qn_create(pr, &opts);
    if (!s) {
        fprintf(stderr, "%s: qn_create refused the variant or its options\n", prog);
        return 2;
    }
    for (a = 6; a + 2 < argc; a += 3) {
        memset(x, 0, sizeof x);
        for (i = 0; i < 3; ++i)
            x[i] = atof(argv[a + i]);
        qn_reset_warm_start(s);
        for (k = 0; k * info.delta <= T_MAX && distance(x, x_ref) >= TOLERANCE && n < MAX_STEPS; ++k) {
            double t0 = now_s();
            qn_status rc = qn_solve(s, x, x_ref, u, &st);
            times[n++] = now_s() - t0;
            iterations += st.iterations;
            if (st.iterations > most)
                most = st.iterations;
            fallbacks += rc != QN_OK && rc != QN_ACCEPTABLE;
            if (inputs)
                fwrite(u, sizeof u, 1, inputs);
            qn_eval_dynamics(pr, x, u, xn);
            memcpy(x, xn, sizeof x);
        }
    }
    qn_free(s);
    if (inputs)
        fclose(inputs);
    qsort(times, (size_t)n, sizeof *times, cmp);
    printf("steps %d median_ms %.3f p99_ms %.3f max_ms %.3f iterations %.2f fallbacks %d max_iterations %d\n", n,
           1e3 * times[n / 2], 1e3 * times[(int)(0.99 * (n - 1))], 1e3 * times[n - 1], (double)iterations / n,
           fallbacks, most);
    return 0;
}
