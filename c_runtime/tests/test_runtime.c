/* C tests of the runtime: statuses, bad input, NULL arguments, fallbacks (iterations, CPU time,
 * deadline) and their counter, options, both KKT solvers, the stray ipopt.opt, two variants in one
 * binary. Prints "ok <name>" per test and nothing else on success
 * (the library itself never prints); exits 1 at the first failure. */
#define _POSIX_C_SOURCE 200809L
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "quadnmpc_problem.h" /* the tests take descriptors apart */
#include "qn_problem_paper_proposed.h"
#include "qn_problem_paper_terminal.h"
#include "check.h"

#define N QN_PAPER_PROPOSED_HORIZON

static const double X0[QN_NX] = {2.0, 1.0, 2.0, 0, 0, 0, 0, 0};
static const double XREF[QN_NX] = {0.0, 0.0, 1.0, 0, 0, 0, 0, 0};


static int near(const double *a, const double *b, int n, double tol)
{
    int i;
    for (i = 0; i < n; ++i)
        if (fabs(a[i] - b[i]) > tol)
            return 0;
    return 1;
}

static int within_input_bounds(const qn_problem *pr, const double u[QN_NU])
{
    int i;
    for (i = 0; i < QN_NU; ++i) /* stage 0 inputs sit at w[QN_NX .. QN_NX + QN_NU) */
        if (!(u[i] >= pr->lbw[QN_NX + i] && u[i] <= pr->ubw[QN_NX + i]))
            return 0;
    return 1;
}

static void hover(const qn_problem *pr, double u[QN_NU])
{
    int i;
    for (i = 0; i < QN_NU; ++i)
        u[i] = pr->u_init[i];
}

/* Default options with a CPU-time budget a loaded test machine cannot exhaust: these tests are
 * about statuses and arithmetic, not speed (test_fallback_cpu_time sets a tiny one on purpose). */
static qn_solver *create(const qn_problem *pr)
{
    qn_options o;
    qn_options_default(pr, &o);
    o.max_cpu_time = 10.0;
    return qn_create(pr, &o);
}

static void test_status_strings(void)
{
    CHECK(strcmp(qn_status_string(QN_OK), "ok") == 0);
    CHECK(strcmp(qn_status_string(QN_ACCEPTABLE), "acceptable") == 0);
    CHECK(strcmp(qn_status_string(QN_FALLBACK_MAX_ITER), "fallback_max_iter") == 0);
    CHECK(strcmp(qn_status_string(QN_FALLBACK_CPU_TIME), "fallback_cpu_time") == 0);
    CHECK(strcmp(qn_status_string(QN_FALLBACK_SOLVER_FAILED), "fallback_solver_failed") == 0);
    CHECK(strcmp(qn_status_string(QN_FALLBACK_DEADLINE), "fallback_deadline") == 0);
    CHECK(strcmp(qn_status_string(QN_ERR_BAD_INPUT), "bad_input") == 0);
    CHECK(qn_status_has_input(QN_FALLBACK_DEADLINE) && qn_status_has_input(QN_ERR_BAD_INPUT));
    CHECK(!qn_status_has_input(QN_ERR_NULL) && !qn_status_has_input(QN_ERR_PROBLEM));
    CHECK(strcmp(qn_status_string(12345), "unknown") == 0);
    CHECK(strcmp(qn_ipopt_status_string(0), "Solve_Succeeded") == 0);
    CHECK(strcmp(qn_ipopt_status_string(QN_IPOPT_NOT_CALLED), "not_called") == 0);
    CHECK(strcmp(qn_version(), QN_VERSION) == 0);
    puts("ok status_strings");
}

static void test_null_arguments(void)
{
    qn_solver *s = NULL;
    qn_options o;
    qn_stats st;
    double u[QN_NU] = {-1, -1, -1}, x[QN_NX];
    CHECK(qn_create(NULL, NULL) == NULL);
    CHECK(qn_create_status(NULL, NULL, &s) == QN_ERR_NULL && s == NULL);
    CHECK(qn_create_status(&qn_problem_paper_proposed, NULL, NULL) == QN_ERR_NULL);
    CHECK(qn_options_default(NULL, &o) == QN_ERR_NULL);
    CHECK(qn_options_default(&qn_problem_paper_proposed, NULL) == QN_ERR_NULL);
    CHECK(qn_solve(NULL, X0, XREF, u, &st) == QN_ERR_NULL && st.status == QN_ERR_NULL);
    CHECK(st.ipopt_status == QN_IPOPT_NOT_CALLED);
    CHECK(qn_solve_tracking(NULL, X0, XREF, N + 1, u, NULL) == QN_ERR_NULL);
    s = qn_create(&qn_problem_paper_proposed, NULL);
    CHECK(s != NULL);
    CHECK(qn_solve(s, NULL, XREF, u, &st) == QN_ERR_NULL);
    CHECK(qn_solve(s, X0, NULL, u, NULL) == QN_ERR_NULL);
    CHECK(qn_solve(s, X0, XREF, NULL, &st) == QN_ERR_NULL);
    CHECK(u[0] == -1 && u[1] == -1 && u[2] == -1); /* untouched */
    CHECK(qn_get_predicted_states(s, NULL, N + 1) == QN_ERR_NULL);
    CHECK(qn_get_predicted_inputs(NULL, x, N) == QN_ERR_NULL);
    CHECK(qn_reset_warm_start(NULL) == QN_ERR_NULL);
    CHECK(qn_get_options(s, NULL) == QN_ERR_NULL);
    CHECK(qn_set_options(s, NULL) == QN_ERR_NULL);
    CHECK(qn_horizon(NULL) == -1 && qn_get_problem(NULL) == NULL);
    CHECK(qn_eval_dynamics(NULL, X0, u, x) == QN_ERR_NULL);
    qn_free(s);
    qn_free(NULL);
    puts("ok null_arguments");
}

static void test_options(void)
{
    qn_options o, got;
    qn_solver *s = NULL;
    CHECK(qn_options_default(&qn_problem_paper_proposed, &o) == QN_OK);
    CHECK(o.tol == 1e-8 && o.max_iter == 100 && o.max_cpu_time == 0.05 && o.print_level == 0);
    o.tol = -1.0;
    CHECK(qn_create_status(&qn_problem_paper_proposed, &o, &s) == QN_ERR_OPTIONS && s == NULL);
    qn_options_default(&qn_problem_paper_proposed, &o);
    o.max_cpu_time = NAN;
    CHECK(qn_create(&qn_problem_paper_proposed, &o) == NULL);
    qn_options_default(&qn_problem_paper_proposed, &o);
    o.print_level = 13;
    CHECK(qn_create(&qn_problem_paper_proposed, &o) == NULL);
    qn_options_default(&qn_problem_paper_proposed, &o);
    CHECK(o.deadline_s == 0.0 && o.linear_solver == QN_LINEAR_SOLVER_LDL);
    o.deadline_s = -1e-3;
    CHECK(qn_create(&qn_problem_paper_proposed, &o) == NULL);
    o.deadline_s = INFINITY;
    CHECK(qn_create(&qn_problem_paper_proposed, &o) == NULL);
    qn_options_default(&qn_problem_paper_proposed, &o);
    o.linear_solver = QN_LINEAR_SOLVER_BLOCK + 1;
    CHECK(qn_create(&qn_problem_paper_proposed, &o) == NULL);
    qn_options_default(&qn_problem_paper_proposed, &o);
    CHECK(o.decrease_alpha == 0.0); /* the numeric alpha_N of the paper setting is < 0: "V_N decreases" */
    o.decrease_alpha = 1.5;
    CHECK(qn_create(&qn_problem_paper_proposed, &o) == NULL);
    o.decrease_alpha = NAN;
    CHECK(qn_create(&qn_problem_paper_proposed, &o) == NULL);
    qn_options_default(&qn_problem_paper_proposed, &o);
    o.max_iter = 7;
    s = qn_create(&qn_problem_paper_proposed, &o);
    CHECK(s != NULL);
    CHECK(qn_get_options(s, &got) == QN_OK && got.max_iter == 7);
    o.max_iter = -1;
    CHECK(qn_set_options(s, &o) == QN_ERR_OPTIONS);
    CHECK(qn_get_options(s, &got) == QN_OK && got.max_iter == 7);
    CHECK(qn_horizon(s) == N && qn_get_problem(s) == &qn_problem_paper_proposed);
    qn_free(s);
    puts("ok options");
}

static void test_descriptor_checked(void)
{
    qn_problem bad = qn_problem_paper_proposed;
    qn_solver *s = NULL;
    bad.n_w += 1;
    CHECK(qn_create_status(&bad, NULL, &s) == QN_ERR_PROBLEM && s == NULL);
    bad = qn_problem_paper_proposed;
    bad.abi_version = QN_ABI_VERSION + 1;
    CHECK(qn_create_status(&bad, NULL, &s) == QN_ERR_PROBLEM);
    {   /* every function that reads a descriptor refuses another ABI's, info and x_next untouched */
        const double x[QN_NX] = {0.0, 0.0, 1.0, 0, 0, 0, 0, 0}, u[QN_NU] = {9.81, 0.0, 0.0};
        double x_next[QN_NX] = {-1.0};
        size_t bytes = 1;
        qn_problem_info info;
        memset(&info, 0, sizeof info);
        CHECK(qn_eval_dynamics(&bad, x, u, x_next) == QN_ERR_PROBLEM && x_next[0] == -1.0);
        CHECK(qn_get_problem_info(&bad, &info) == QN_ERR_PROBLEM && info.name == NULL);
        CHECK(qn_solver_size(&bad, NULL, &bytes) == QN_ERR_PROBLEM && bytes == 0);
    }
    bad = qn_problem_paper_proposed;
    bad.nlp_hess_l = qn_problem_paper_proposed.nlp_jac_g; /* wrong function in a slot */
    CHECK(qn_create_status(&bad, NULL, &s) == QN_ERR_PROBLEM);
    puts("ok descriptor_checked");
}

/* An option Ipopt does not know, in a descriptor: QN_ERR_OPTIONS from qn_create. (Ipopt writes a
 * complaint on its console journal, which options set before the first solve cannot silence;
 * the test keeps it off stdout and reports its size.) */
static void test_bad_option_in_descriptor(void)
{
    qn_problem bad = qn_problem_paper_proposed;
    qn_ipopt_option opt = {"no_such_ipopt_option", QN_IPOPT_NUM, NULL, 0, 1.0};
    qn_solver *s = NULL;
    char path[] = "/tmp/qn_stdout_XXXXXX";
    int rc, saved, fd = mkstemp(path);
    long bytes;
    FILE *f;
    bad.ipopt_options = &opt;
    bad.n_ipopt_options = 1;
    CHECK(fd >= 0);
    fflush(stdout);
    saved = dup(1);
    dup2(fd, 1);
    rc = qn_create_status(&bad, NULL, &s);
    fflush(stdout);
    dup2(saved, 1);
    close(saved);
    close(fd);
    f = fopen(path, "r");
    CHECK(f != NULL && fseek(f, 0, SEEK_END) == 0);
    bytes = ftell(f);
    fclose(f);
    remove(path);
    CHECK(rc == QN_ERR_OPTIONS && s == NULL);
    printf("ok bad_option_in_descriptor (Ipopt wrote %ld bytes)\n", bytes);
}

static void test_solve_and_warm_start(void)
{
    qn_solver *s = create(&qn_problem_paper_proposed);
    qn_stats st;
    double u[QN_NU], xs[(N + 1) * QN_NX], us[N * QN_NU], x1[QN_NX];
    int cold_iterations;
    CHECK(s != NULL);
    CHECK(qn_solve(s, X0, XREF, u, &st) == QN_OK);
    CHECK(st.status == QN_OK && st.ipopt_status == 0 && st.iterations > 0 && isfinite(st.cost) && st.cost > 0);
    CHECK(strcmp(st.message, "Solve_Succeeded") == 0 && st.solve_time_s > 0);
    CHECK(within_input_bounds(&qn_problem_paper_proposed, u));
    cold_iterations = st.iterations;
    CHECK(qn_get_predicted_states(s, xs, N + 1) == QN_OK && qn_get_predicted_inputs(s, us, N) == QN_OK);
    CHECK(near(xs, X0, QN_NX, 1e-9));   /* X_0 = x0 */
    CHECK(near(us, u, QN_NU, 0.0));      /* U_0 is the applied input */
    /* the plan is consistent with the Euler model (11) */
    CHECK(qn_eval_dynamics(&qn_problem_paper_proposed, xs, us, x1) == QN_OK);
    CHECK(near(x1, xs + QN_NX, QN_NX, 1e-7));
    /* warm start from the exact next state: far fewer iterations than cold */
    CHECK(qn_solve(s, x1, XREF, u, &st) == QN_OK);
    CHECK(st.iterations < cold_iterations);
    qn_free(s);
    puts("ok solve_and_warm_start");
}

static void test_bad_input(void)
{
    qn_solver *s = create(&qn_problem_paper_proposed);
    qn_stats st;
    double u[QN_NU], h[QN_NU], x[QN_NX], us[N * QN_NU], plan_next[QN_NU];
    CHECK(s != NULL);
    hover(&qn_problem_paper_proposed, h);
    /* NaN before any plan: the hover input */
    memcpy(x, X0, sizeof x);
    x[3] = NAN;
    CHECK(qn_solve(s, x, XREF, u, &st) == QN_ERR_BAD_INPUT);
    CHECK(st.status == QN_ERR_BAD_INPUT && st.ipopt_status == QN_IPOPT_NOT_CALLED && st.iterations == 0);
    CHECK(isnan(st.cost) && near(u, h, QN_NU, 0.0));
    /* Inf in x_ref, after a plan: the previous plan's next input */
    CHECK(qn_solve(s, X0, XREF, u, &st) == QN_OK);
    CHECK(qn_get_predicted_inputs(s, us, N) == QN_OK);
    memcpy(plan_next, us + QN_NU, sizeof plan_next);
    memcpy(x, XREF, sizeof x);
    x[0] = INFINITY;
    CHECK(qn_solve(s, X0, x, u, &st) == QN_ERR_BAD_INPUT);
    CHECK(near(u, plan_next, QN_NU, 0.0) && within_input_bounds(&qn_problem_paper_proposed, u));
    /* a second failure walks one more step along the plan */
    x[0] = -INFINITY;
    CHECK(qn_solve(s, X0, x, u, NULL) == QN_ERR_BAD_INPUT);
    CHECK(near(u, us + 2 * QN_NU, QN_NU, 0.0));
    /* NaN in one node of a tracking reference */
    {
        double refs[(N + 1) * QN_NX];
        int k;
        for (k = 0; k <= N; ++k)
            memcpy(refs + k * QN_NX, XREF, sizeof XREF);
        refs[N * QN_NX + 2] = NAN;
        CHECK(qn_solve_tracking(s, X0, refs, N + 1, u, &st) == QN_ERR_BAD_INPUT);
        refs[N * QN_NX + 2] = 1.0;
        CHECK(qn_solve_tracking(s, X0, refs, N + 1, u, &st) == QN_OK);
    }
    /* reset: the next fallback is the hover input again */
    CHECK(qn_reset_warm_start(s) == QN_OK);
    x[0] = NAN;
    CHECK(qn_solve(s, X0, x, u, &st) == QN_ERR_BAD_INPUT && near(u, h, QN_NU, 0.0));
    CHECK(qn_eval_dynamics(&qn_problem_paper_proposed, x, h, x) == QN_ERR_BAD_INPUT);
    qn_free(s);
    puts("ok bad_input");
}

static void test_fallback_max_iter(void)
{
    qn_options o;
    qn_solver *s;
    qn_stats st;
    double u[QN_NU], h[QN_NU], us[N * QN_NU];
    hover(&qn_problem_paper_proposed, h);
    qn_options_default(&qn_problem_paper_proposed, &o);
    o.max_iter = 1;
    o.max_cpu_time = 10.0;
    s = qn_create(&qn_problem_paper_proposed, &o);
    CHECK(s != NULL);
    /* before any plan: hover */
    CHECK(qn_solve(s, X0, XREF, u, &st) == QN_FALLBACK_MAX_ITER);
    CHECK(st.ipopt_status == -1 && strcmp(st.message, "Maximum_Iterations_Exceeded") == 0 && isnan(st.cost));
    CHECK(near(u, h, QN_NU, 0.0) && within_input_bounds(&qn_problem_paper_proposed, u));
    /* with a plan: its next input */
    qn_options_default(&qn_problem_paper_proposed, &o);
    o.max_cpu_time = 10.0;
    CHECK(qn_set_options(s, &o) == QN_OK);
    CHECK(qn_solve(s, X0, XREF, u, &st) == QN_OK);
    qn_get_predicted_inputs(s, us, N);
    o.max_iter = 1;
    CHECK(qn_set_options(s, &o) == QN_OK);
    CHECK(qn_solve(s, XREF, XREF, u, &st) == QN_FALLBACK_MAX_ITER); /* far from the plan: not in 1 iteration */
    CHECK(near(u, us + QN_NU, QN_NU, 0.0) && within_input_bounds(&qn_problem_paper_proposed, u));
    qn_free(s);
    puts("ok fallback_max_iter");
}

static void test_fallback_cpu_time(void)
{
    qn_options o;
    qn_solver *s;
    qn_stats st;
    double u[QN_NU], h[QN_NU];
    hover(&qn_problem_paper_terminal, h);
    qn_options_default(&qn_problem_paper_terminal, &o);
    o.max_cpu_time = 1e-9;
    s = qn_create(&qn_problem_paper_terminal, &o);
    CHECK(s != NULL);
    CHECK(qn_solve(s, X0, XREF, u, &st) == QN_FALLBACK_CPU_TIME);
    /* the runtime enforces the budget on this thread's CPU clock (Ipopt's counts every thread) */
    CHECK(st.ipopt_status == 5 /* User_Requested_Stop */ && strstr(st.message, "max_cpu_time") != NULL);
    CHECK(near(u, h, QN_NU, 0.0) && within_input_bounds(&qn_problem_paper_terminal, u));
    qn_free(s);
    puts("ok fallback_cpu_time");
}

/* The wall-clock deadline: its own status, the fallback input, the counter of fallbacks in a row;
 * with both budgets set, the one that runs out ends the solve. */
static void test_fallback_deadline(void)
{
    qn_options o;
    qn_solver *s;
    qn_stats st;
    double u[QN_NU], plan[N * QN_NU];
    int k;
    s = create(&qn_problem_paper_terminal);
    CHECK(s != NULL && qn_solve(s, X0, XREF, u, &st) == QN_OK && st.consecutive_fallbacks == 0);
    CHECK(qn_get_predicted_inputs(s, plan, N) == QN_OK);
    qn_get_options(s, &o);
    o.deadline_s = 1e-9; /* passed before Ipopt's first iteration */
    CHECK(qn_set_options(s, &o) == QN_OK);
    for (k = 1; k <= 3; ++k) {
        CHECK(qn_solve(s, X0, XREF, u, &st) == QN_FALLBACK_DEADLINE);
        CHECK(st.ipopt_status == 5 /* User_Requested_Stop */ && strstr(st.message, "deadline_s") != NULL);
        CHECK(st.consecutive_fallbacks == k && isnan(st.cost));
        CHECK(near(u, plan + k * QN_NU, QN_NU, 0.0)); /* the plan's next input, walking */
    }
    CHECK(qn_solve(s, X0, NULL, u, &st) == QN_ERR_NULL && st.consecutive_fallbacks == 3);
    o.max_cpu_time = 1e-9; /* both budgets spent: the deadline is checked first */
    CHECK(qn_set_options(s, &o) == QN_OK && qn_solve(s, X0, XREF, u, &st) == QN_FALLBACK_DEADLINE);
    o.deadline_s = 10.0;   /* now only the CPU time runs out */
    CHECK(qn_set_options(s, &o) == QN_OK && qn_solve(s, X0, XREF, u, &st) == QN_FALLBACK_CPU_TIME);
    CHECK(st.consecutive_fallbacks == 5);
    o.max_cpu_time = 10.0; /* a deadline out of reach changes nothing */
    CHECK(qn_set_options(s, &o) == QN_OK && qn_solve(s, X0, XREF, u, &st) == QN_OK);
    CHECK(st.consecutive_fallbacks == 0);
    qn_free(s);
    puts("ok fallback_deadline");
}

/* Bad input counts as a failed period too. */
static void test_consecutive_fallbacks(void)
{
    qn_solver *s = create(&qn_problem_paper_proposed);
    qn_stats st;
    double u[QN_NU], bad[QN_NX];
    memcpy(bad, X0, sizeof bad);
    bad[2] = NAN;
    CHECK(s != NULL);
    CHECK(qn_solve(s, bad, XREF, u, &st) == QN_ERR_BAD_INPUT && st.consecutive_fallbacks == 1);
    CHECK(qn_solve(s, bad, XREF, u, &st) == QN_ERR_BAD_INPUT && st.consecutive_fallbacks == 2);
    CHECK(qn_solve(s, X0, XREF, u, &st) == QN_OK && st.consecutive_fallbacks == 0);
    CHECK(qn_solve(s, bad, XREF, u, &st) == QN_ERR_BAD_INPUT && st.consecutive_fallbacks == 1);
    qn_free(s);
    puts("ok consecutive_fallbacks");
}

/* The KKT solvers fly the same closed loop (MUMPS is the reference), solvers of each kind in one
 * process, their solves interleaved; the choice is fixed. */
static void test_linear_solvers(void)
{
    static const int kinds[3] = {QN_LINEAR_SOLVER_LDL, QN_LINEAR_SOLVER_MUMPS, QN_LINEAR_SOLVER_BLOCK};
    qn_options o;
    qn_solver *s[3];
    qn_stats st[3];
    double x[3][QN_NX], u[3][QN_NU], xn[QN_NX];
    int i, k;
    qn_options_default(&qn_problem_paper_proposed, &o);
    o.max_cpu_time = 10.0;
    for (i = 0; i < 3; ++i) {
        o.linear_solver = kinds[i];
        s[i] = qn_create(&qn_problem_paper_proposed, &o);
        CHECK(s[i] != NULL);
        memcpy(x[i], X0, sizeof x[i]);
    }
    for (k = 0; k < 40 && s[0] && s[1] && s[2]; ++k) {
        for (i = 0; i < 3; ++i) {
            CHECK(qn_solve(s[i], x[i], XREF, u[i], &st[i]) == QN_OK);
            qn_eval_dynamics(&qn_problem_paper_proposed, x[i], u[i], xn);
            memcpy(x[i], xn, sizeof xn);
        }
        CHECK(st[0].iterations == st[1].iterations && near(u[0], u[1], QN_NU, 1e-9));
        CHECK(st[0].iterations == st[2].iterations && near(u[0], u[2], QN_NU, 1e-12));
    }
    o.linear_solver = QN_LINEAR_SOLVER_LDL;
    CHECK(qn_set_options(s[1], &o) == QN_ERR_OPTIONS);
    for (i = 0; i < 3; ++i)
        qn_free(s[i]);
    puts("ok linear_solvers");
}

/* A stray ipopt.opt in the working directory must change nothing: option_file_name is "". */
static void test_stray_option_file(void)
{
    char dir[] = "/tmp/qn_stray_XXXXXX", cwd[4096], path[4200];
    FILE *f;
    qn_solver *a, *b;
    qn_stats sa, sb;
    double ua[QN_NU], ub[QN_NU];
    a = create(&qn_problem_paper_proposed);
    CHECK(a != NULL && qn_solve(a, X0, XREF, ua, &sa) == QN_OK);
    CHECK(getcwd(cwd, sizeof cwd) != NULL && mkdtemp(dir) != NULL);
    snprintf(path, sizeof path, "%s/ipopt.opt", dir);
    f = fopen(path, "w");
    CHECK(f != NULL);
    fputs("max_iter 0\nprint_level 12\ntol 1e-2\nthis_is_not_an_ipopt_option yes\n", f);
    fclose(f);
    CHECK(chdir(dir) == 0);
    b = create(&qn_problem_paper_proposed);
    CHECK(b != NULL && qn_solve(b, X0, XREF, ub, &sb) == QN_OK);
    CHECK(chdir(cwd) == 0);
    remove(path);
    rmdir(dir);
    CHECK(sa.iterations == sb.iterations && near(ua, ub, QN_NU, 0.0));
    qn_free(a);
    qn_free(b);
    puts("ok stray_option_file");
}

/* Both variants in one binary, interleaved: solvers are independent values. */
static void test_two_variants(void)
{
    qn_solver *p = create(&qn_problem_paper_proposed), *t = create(&qn_problem_paper_terminal);
    qn_solver *p2 = create(&qn_problem_paper_proposed);
    double up[QN_NU], ut[QN_NU], up2[QN_NU];
    CHECK(p && t && p2);
    CHECK(qn_solve(p, X0, XREF, up, NULL) == QN_OK);
    CHECK(qn_solve(t, X0, XREF, ut, NULL) == QN_OK);
    CHECK(qn_solve(p2, X0, XREF, up2, NULL) == QN_OK);
    CHECK(near(up, up2, QN_NU, 0.0));
    CHECK(strcmp(qn_problem_paper_terminal.controller_name, "terminal") == 0);
    CHECK(qn_problem_paper_proposed.controller == QN_CONTROLLER_PROPOSED);
    qn_free(p);
    qn_free(t);
    qn_free(p2);
    puts("ok two_variants");
}

/* The closed loop of the example, shortened: converges and never leaves the input set. */
static void test_closed_loop(void)
{
    qn_solver *s = create(&qn_problem_paper_proposed);
    double x[QN_NX], u[QN_NU], xn[QN_NX];
    int k, rc;
    CHECK(s != NULL);
    memcpy(x, X0, sizeof x);
    for (k = 0; k < 200; ++k) {
        rc = qn_solve(s, x, XREF, u, NULL);
        CHECK(rc == QN_OK || rc == QN_ACCEPTABLE);
        CHECK(within_input_bounds(&qn_problem_paper_proposed, u));
        CHECK(qn_eval_dynamics(&qn_problem_paper_proposed, x, u, xn) == QN_OK);
        memcpy(x, xn, sizeof x);
    }
    CHECK(near(x, XREF, QN_NX, 0.05));
    qn_free(s);
    puts("ok closed_loop");
}

static double max_abs(const double *v, int n)
{
    double m = 0.0;
    int i;
    for (i = 0; i < n; ++i)
        m = fabs(v[i]) > m ? fabs(v[i]) : m;
    return m;
}

/* qn_set_weights: checked as a whole; the runtime's Riccati equation gives back the generated
 * (scipy's) T and cold-start gain for the generated weights; new weights change the plan. */
static void test_weights(void)
{
    const qn_problem *pp = &qn_problem_paper_proposed, *pt = &qn_problem_paper_terminal;
    qn_solver *p = create(pp), *t = create(pt);
    double q[QN_NX], r[QN_NU], q0[QN_NX], r0[QN_NU], T[QN_NX * QN_NX], diff[QN_NX * QN_NX];
    double u_default[QN_NU], u_new[QN_NU], x_near[QN_NX] = {0.05, -0.05, 1.05, 0, 0, 0, 0, 0};
    int i;
    CHECK(p && t);
    CHECK(qn_get_weights(p, q0, r0) == QN_OK);
    CHECK(near(q0, pp->theta + QN_THETA_Q, QN_NX, 0.0) && near(r0, pp->theta + QN_THETA_R, QN_NU, 0.0));
    CHECK(qn_set_weights(NULL, q0, r0) == QN_ERR_NULL && qn_set_weights(p, NULL, r0) == QN_ERR_NULL);
    CHECK(qn_get_terminal_weight(p, T) == QN_OK && max_abs(T, QN_NX * QN_NX) == 0.0); /* none */

    /* refused as a whole: NaN, zero, negative, and (16) for the proposed controller */
    memcpy(q, q0, sizeof q);
    memcpy(r, r0, sizeof r);
    q[2] = NAN;
    CHECK(qn_set_weights(p, q, r) == QN_ERR_WEIGHTS);
    q[2] = 0.0;
    CHECK(qn_set_weights(p, q, r) == QN_ERR_WEIGHTS);
    q[2] = q0[2];
    r[1] = -1.0;
    CHECK(qn_set_weights(p, q, r) == QN_ERR_WEIGHTS);
    r[1] = r0[1];
    r[0] = 1.01 * pp->weight_limit_gain[0] * q0[5]; /* just above (16)'s r1 limit */
    CHECK(qn_set_weights(p, q, r) == QN_ERR_WEIGHTS);
    {   /* qn_check_weights names the weight, its value and its limit */
        char msg[QN_MESSAGE_SIZE], want[QN_MESSAGE_SIZE];
        snprintf(want, sizeof want, "r1 = %g exceeds its limit %g of the weight condition (16) (%g q6)", r[0],
                 pp->weight_limit_gain[0] * q0[5], pp->weight_limit_gain[0]);
        CHECK(qn_check_weights(pp, q, r, msg) == QN_ERR_WEIGHTS && strcmp(msg, want) == 0);
        CHECK(qn_check_weights(pt, q, r, msg) == QN_OK && msg[0] == '\0');
        CHECK(qn_check_weights(pp, q, r, NULL) == QN_ERR_WEIGHTS && qn_check_weights(NULL, q, r, msg) == QN_ERR_NULL);
        q[6] = 0.0;
        CHECK(qn_check_weights(pt, q, r, msg) == QN_ERR_WEIGHTS && strcmp(msg, "q7 = 0 must be finite and > 0") == 0);
        q[6] = q0[6];
    }
    CHECK(qn_get_weights(p, q, r) == QN_OK && near(q, q0, QN_NX, 0.0) && near(r, r0, QN_NU, 0.0));
    r[0] = 1.01 * pp->weight_limit_gain[0] * q0[5];
    CHECK(qn_set_weights(t, q0, r) == QN_OK); /* the baseline has no condition (16) */

    /* the generated weights again: T and K as scipy computed them, to 1e-9 relative */
    CHECK(qn_set_weights(t, pt->theta + QN_THETA_Q, pt->theta + QN_THETA_R) == QN_OK);
    CHECK(qn_get_terminal_weight(t, T) == QN_OK);
    for (i = 0; i < QN_NX * QN_NX; ++i)
        diff[i] = T[i] - pt->theta[QN_THETA_T + i];
    CHECK(max_abs(diff, QN_NX * QN_NX) <= 1e-9 * max_abs(pt->theta + QN_THETA_T, QN_NX * QN_NX));

    /* heavier position weights: a different, still solved plan (near the reference, where no
     * input saturates) */
    CHECK(qn_solve(p, x_near, XREF, u_default, NULL) == QN_OK);
    CHECK(qn_reset_warm_start(p) == QN_OK);
    memcpy(q, q0, sizeof q);
    for (i = 0; i < 3; ++i)
        q[i] *= 4.0;
    CHECK(qn_set_weights(p, q, r0) == QN_OK);
    CHECK(qn_solve(p, x_near, XREF, u_new, NULL) == QN_OK);
    CHECK(!near(u_default, u_new, QN_NU, 1e-6));
    qn_free(p);
    qn_free(t);
    puts("ok weights");
}

/* Buffers carry their node count; a wrong one is QN_ERR_SIZE and nothing is written. */
static void test_sizes(void)
{
    qn_solver *s = create(&qn_problem_paper_proposed);
    double refs[(N + 2) * QN_NX], xs[(N + 1) * QN_NX], us[N * QN_NU], u[QN_NU] = {-1, -1, -1};
    qn_stats st;
    int k;
    CHECK(s != NULL);
    for (k = 0; k < N + 2; ++k)
        memcpy(refs + k * QN_NX, XREF, sizeof XREF);
    CHECK(qn_solve_tracking(s, X0, refs, N, u, &st) == QN_ERR_SIZE && st.status == QN_ERR_SIZE);
    CHECK(qn_solve_tracking(s, X0, refs, N + 2, u, NULL) == QN_ERR_SIZE);
    CHECK(u[0] == -1 && u[1] == -1 && u[2] == -1);
    CHECK(qn_solve_tracking(s, X0, refs, N + 1, u, &st) == QN_OK);
    CHECK(qn_get_predicted_states(s, xs, N) == QN_ERR_SIZE);
    CHECK(qn_get_predicted_inputs(s, us, N - 1) == QN_ERR_SIZE);
    CHECK(qn_get_predicted_states(s, xs, N + 1) == QN_OK && qn_get_predicted_inputs(s, us, N) == QN_OK);
    qn_free(s);
    puts("ok sizes");
}

typedef struct { int locks, unlocks, held, max_held; } lock_count;

static void count_lock(void *ctx)
{
    lock_count *c = ctx;
    ++c->locks;
    if (++c->held > c->max_held)
        c->max_held = c->held;
}

static void count_unlock(void *ctx)
{
    lock_count *c = ctx;
    ++c->unlocks;
    --c->held;
}

/* Every call into Ipopt takes the lock the firmware gives, once, and gives it back. */
static void test_lock(void)
{
    lock_count c = {0, 0, 0, 0};
    qn_solver *s;
    qn_options o;
    double u[QN_NU];
    CHECK(qn_set_lock(count_lock, NULL, &c) == QN_ERR_NULL);
    CHECK(qn_set_lock(count_lock, count_unlock, &c) == QN_OK);
    s = create(&qn_problem_paper_proposed);
    CHECK(s != NULL && c.locks == 1);
    CHECK(qn_solve(s, X0, XREF, u, NULL) == QN_OK && c.locks == 2);
    CHECK(qn_get_options(s, &o) == QN_OK && qn_set_options(s, &o) == QN_OK && c.locks == 3);
    CHECK(qn_reset_warm_start(s) == QN_OK && c.locks == 3); /* no Ipopt, no lock */
    qn_free(s);
    CHECK(c.locks == 4 && c.unlocks == 4 && c.held == 0 && c.max_held == 1);
    CHECK(qn_set_lock(NULL, NULL, NULL) == QN_OK); /* the default again */
    s = create(&qn_problem_paper_proposed);
    CHECK(s != NULL && qn_solve(s, X0, XREF, u, NULL) == QN_OK && c.locks == 4);
    qn_free(s);
    puts("ok lock");
}

static void test_problem_info(void)
{
    qn_problem_info info;
    CHECK(qn_get_problem_info(NULL, &info) == QN_ERR_NULL);
    CHECK(qn_get_problem_info(&qn_problem_paper_terminal, &info) == QN_OK);
    CHECK(strcmp(info.name, "paper_terminal") == 0 && strcmp(info.controller_name, "terminal") == 0);
    CHECK(info.horizon == N && info.delta == qn_problem_paper_terminal.delta);
    CHECK(strlen(info.config_digest) == 64);
    /* the paper's certificate says stable but is refuted; the numeric one does not certify N = 20 */
    CHECK(strcmp(info.certificate_method, "paper") == 0 && info.alpha_N > 0 && info.certified_stable == 0);
    puts("ok problem_info");
}

/* The Euler model (11) with a constant world-frame acceleration d: the generated model, then delta d
 * on the velocity (the plant of the disturbance tests). */
static void disturbed_step(const qn_problem *pr, const double x[QN_NX], const double u[QN_NU], const double d[3],
                           double next[QN_NX])
{
    int i;
    CHECK(qn_eval_dynamics(pr, x, u, next) == QN_OK);
    for (i = 0; i < 3; ++i)
        next[3 + i] += pr->delta * d[i];
}

/* Distance to XREF after 10 s hovering at it under d, the observer on or off. */
static double hover_offset(const qn_problem *pr, int observer, const double d[3], qn_stats *st)
{
    qn_options o;
    qn_solver *s;
    double x[QN_NX], next[QN_NX], u[QN_NU], err = 0.0;
    int k, i;
    qn_options_default(pr, &o);
    o.max_cpu_time = 10.0;
    o.disturbance_observer = observer;
    s = qn_create(pr, &o);
    CHECK(s != NULL);
    memcpy(x, XREF, sizeof x);
    for (k = 0; k < (int)(10.0 / pr->delta); ++k) {
        CHECK(qn_solve(s, x, XREF, u, st) == QN_OK && within_input_bounds(pr, u));
        disturbed_step(pr, x, u, d, next);
        memcpy(x, next, sizeof x);
    }
    for (i = 0; i < 3; ++i)
        err += (x[i] - XREF[i]) * (x[i] - XREF[i]);
    qn_free(s);
    return sqrt(err);
}

static void test_disturbance(void)
{
    const qn_problem *pr = &qn_problem_paper_terminal;
    const double d[3] = {0.3, -0.2, 0.1}, zero[3] = {0, 0, 0}, too_heavy[3] = {0, 0, -20.0};
    double bad[3] = {0, 0, 0}, bad_x[QN_NX], u[QN_NU], T;
    qn_options o;
    qn_stats st;
    qn_solver *s;
    qn_options_default(pr, &o);
    CHECK(o.disturbance_observer == 0); /* the paper config's [observer] enabled = false */
    o.disturbance_observer = 2;
    CHECK(qn_create(pr, &o) == NULL);

    /* offset-free: tens of mm without the observer, none with it */
    CHECK(hover_offset(pr, 0, d, &st) > 0.02 && near(st.disturbance, zero, 3, 0.0));
    CHECK(hover_offset(pr, 1, d, &st) < 1e-4 && near(st.disturbance, d, 3, 1e-3));

    /* qn_set_disturbance: NULL, NaN and Inf refused with the estimate kept; a reset clears it */
    s = create(pr);
    CHECK(s != NULL);
    CHECK(qn_set_disturbance(NULL, d) == QN_ERR_NULL && qn_set_disturbance(s, NULL) == QN_ERR_NULL);
    CHECK(qn_set_disturbance(s, d) == QN_OK);
    bad[1] = NAN;
    CHECK(qn_set_disturbance(s, bad) == QN_ERR_BAD_INPUT);
    bad[1] = -INFINITY;
    CHECK(qn_set_disturbance(s, bad) == QN_ERR_BAD_INPUT);
    CHECK(qn_solve(s, XREF, XREF, u, &st) == QN_OK && near(st.disturbance, d, 3, 0.0));
    memcpy(bad_x, XREF, sizeof bad_x);
    bad_x[4] = NAN;
    CHECK(qn_solve(s, bad_x, XREF, u, &st) == QN_ERR_BAD_INPUT && near(st.disturbance, d, 3, 0.0)
          && within_input_bounds(pr, u));
    CHECK(qn_reset_warm_start(s) == QN_OK);
    CHECK(qn_solve(s, XREF, XREF, u, &st) == QN_OK && near(st.disturbance, zero, 3, 0.0));

    /* bounded: a d that needs more thrust than 15 m/s^2 becomes the one that needs exactly 15 */
    CHECK(qn_set_disturbance(s, too_heavy) == QN_OK);
    CHECK(qn_solve(s, XREF, XREF, u, &st) == QN_OK && within_input_bounds(pr, u));
    T = pr->theta[QN_THETA_MODEL + 5] - st.disturbance[2]; /* g - d_z */
    CHECK(fabs(T - pr->ubw[QN_NX]) < 1e-12 && st.disturbance[0] == 0.0 && st.disturbance[1] == 0.0);
    qn_free(s);
    puts("ok disturbance");
}

/* Occurrences of text in the file at path (read whole: Ipopt's log of a flight is a few MB). */
static int count_in_file(const char *path, const char *text)
{
    FILE *f = fopen(path, "rb");
    long size = -1;
    char *all, *at;
    int count = 0;
    CHECK(f != NULL && fseek(f, 0, SEEK_END) == 0 && (size = ftell(f)) >= 0 && fseek(f, 0, SEEK_SET) == 0);
    all = malloc((size_t)size + 1);
    CHECK(all != NULL && fread(all, 1, (size_t)size, f) == (size_t)size);
    all[size] = '\0';
    for (at = strstr(all, text); at != NULL; at = strstr(at + strlen(text), text))
        ++count;
    free(all);
    fclose(f);
    return count;
}

/* The descriptor with Ipopt's detailed log (print level 6, J_DETAILED) written to path. */
static qn_problem logging_to(const char *path, qn_ipopt_option *table, int room)
{
    qn_problem pr = qn_problem_paper_proposed;
    int n = pr.n_ipopt_options;
    CHECK(n + 2 <= room);
    memcpy(table, pr.ipopt_options, sizeof *table * (size_t)n);
    table[n] = (qn_ipopt_option){"output_file", QN_IPOPT_STR, path, 0, 0.0};
    table[n + 1] = (qn_ipopt_option){"file_print_level", QN_IPOPT_INT, NULL, 6, 0.0};
    pr.ipopt_options = table;
    pr.n_ipopt_options = n + 2;
    return pr;
}

/* Ipopt keeps its spaces, KKT structure and scaling from one solve to the next only where it would
 * build the same again (ipopt_app.cpp, same_structure): a flight from X0 is bit for bit the flight
 * of a solver made to rebuild them at every solve (qn_set_input_bounds, here with the bounds in
 * effect). Ipopt's log has a line from its scaling at every rebuild: the second solver rebuilt at
 * every solve, the first only while the objective was scaled (the first ~2 s from X0). */
static void test_kept_structure(void)
{
    static const char *BUILT = "Scaling parameter for objective function";
    char kept_log[] = "/tmp/qn_kept_XXXXXX", built_log[] = "/tmp/qn_built_XXXXXX";
    qn_ipopt_option kept_table[64], built_table[64];
    qn_problem kept_pr, built_pr;
    qn_solver *kept, *built;
    double x[QN_NX], xn[QN_NX], u[QN_NU], v[QN_NU], lo[QN_NU], hi[QN_NU];
    qn_stats a, b;
    int k, rebuilt, steps = 120;
    CHECK(close(mkstemp(kept_log)) == 0 && close(mkstemp(built_log)) == 0);
    kept_pr = logging_to(kept_log, kept_table, 64);
    built_pr = logging_to(built_log, built_table, 64);
    kept = create(&kept_pr);
    built = create(&built_pr);
    CHECK(kept && built && qn_get_input_bounds(built, lo, hi) == QN_OK);
    memcpy(x, X0, sizeof x);
    for (k = 0; k < steps; ++k) {
        CHECK(qn_set_input_bounds(built, lo, hi) == QN_OK);
        CHECK(qn_solve(kept, x, XREF, u, &a) == QN_OK && qn_solve(built, x, XREF, v, &b) == QN_OK);
        CHECK(memcmp(u, v, sizeof u) == 0 && a.iterations == b.iterations);
        CHECK(qn_eval_dynamics(&qn_problem_paper_proposed, x, u, xn) == QN_OK);
        memcpy(x, xn, sizeof x);
    }
    qn_free(kept);
    qn_free(built);
    rebuilt = count_in_file(kept_log, BUILT);
    CHECK(rebuilt >= 1 && rebuilt <= steps / 2 && count_in_file(built_log, BUILT) == steps);
    remove(kept_log);
    remove(built_log);
    printf("ok kept_structure (rebuilt at %d of %d solves)\n", rebuilt, steps);
}

int main(void)
{
    test_status_strings();
    test_null_arguments();
    test_options();
    test_descriptor_checked();
    test_solve_and_warm_start();
    test_bad_input();
    test_fallback_max_iter();
    test_fallback_cpu_time();
    test_fallback_deadline();
    test_consecutive_fallbacks();
    test_linear_solvers();
    test_stray_option_file();
    test_two_variants();
    test_closed_loop();
    test_bad_option_in_descriptor();
    test_weights();
    test_sizes();
    test_lock();
    test_problem_info();
    test_disturbance();
    test_kept_structure();
    puts("PASS");
    return 0;
}
