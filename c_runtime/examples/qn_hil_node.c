/* The controller as its own process, for hardware-in-the-loop runs (`quadnmpc hil`): receives state
 * packets over UDP on 127.0.0.1, solves with libquadnmpc, replies with the input (qn_hil_protocol.h).
 *
 *   qn_hil_node --variant NAME [--port P] [--deadline S] [--tol T] [--max-iter N] [--max-cpu-time S]
 *               [--linear-solver ldl|mumps|block] [--observer 0|1] [--weights q1,..,q8,r1,r2,r3]
 *               [--idle-timeout S] [--watch-stdin]
 *   qn_hil_node --print-layout
 *
 * Stdout line 1 (then nothing more): `qn_hil_node port=P variant=... horizon=N delta=... digest=...
 * ipopt=... request_size=... reply_size=... statuses=ok,acceptable,...`; port 0 (the default)
 * binds an ephemeral port. Every solve gets qn_options.deadline_s = --deadline (default: the
 * control period delta), so no reply is later than that plus one Ipopt iteration. A datagram of
 * the wrong size, magic or version is dropped and counted; a non-finite state or reference is
 * counted and given to qn_solve, whose bad_input status carries the fallback input. A request
 * repeating the last answered seq (a retransmission) gets the same reply again, without a solve.
 * Requests that queued up while a solve ran are read together and only the newest is solved (the
 * others are counted as skipped): the controller acts on the latest measurement.
 * Stops on SIGINT/SIGTERM, when its parent dies (Linux), at EOF on stdin (--watch-stdin), or after
 * --idle-timeout seconds without a request; exit code 0 then, 1 on a runtime failure, 2 on bad
 * arguments. Variants: -DQN_HIL_VARIANTS='X(paper_proposed) X(paper_terminal)'. The wire's encoding
 * is qn_hil_wire.c. */
#define _POSIX_C_SOURCE 200809L
#include <errno.h>
#include <math.h>
#include <signal.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#ifdef __linux__
#include <sys/prctl.h>
#endif

#include "qn_hil_wire.h"

#ifndef QN_HIL_VARIANTS
#define QN_HIL_VARIANTS X(paper_proposed) X(paper_terminal)
#endif

#define X(v) extern const qn_problem qn_problem_##v;
QN_HIL_VARIANTS
#undef X

#define POLL_SLICE_MS 100 /* how long a stop request can go unseen */

/* Set by the signal handler: the only state a handler may touch. */
static volatile sig_atomic_t stop_signal = 0;

static void on_signal(int signum) { stop_signal = signum; }

typedef struct node_args {
    const char *variant;
    unsigned port;
    double deadline_s, idle_timeout_s;
    int watch_stdin, print_layout;
    qn_options options;
    int have_tol, have_max_iter, have_cpu, have_solver, have_observer, have_weights;
    double weights[QN_NX + QN_NU]; /* q then r, for qn_set_weights */
} node_args;

typedef struct node {
    qn_solver *solver;
    int sock, n_nodes;
    uint32_t malformed;
    uint32_t skipped;
    int answered;                /* a reply is cached */
    uint64_t last_seq;
    unsigned last_flight;
    double *states;              /* (N + 1) * QN_NX */
    unsigned char *reply;        /* the last reply, QN_HIL_REPLY_SIZE(n_nodes) bytes */
} node;

static const qn_problem *find_variant(const char *name)
{
#define X(v) if (strcmp(name, #v) == 0) return &qn_problem_##v;
    QN_HIL_VARIANTS
#undef X
    return NULL;
}

static double now_s(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

/* ---- arguments ------------------------------------------------------------------------------ */

static int usage(const char *argv0, const char *why)
{
    /* the reason last: a parent that reports the last line of stderr reports it */
    fprintf(stderr, "usage: %s --variant NAME [--port P] [--deadline S] [--tol T] [--max-iter N] "
            "[--max-cpu-time S] [--linear-solver ldl|mumps|block] [--observer 0|1] [--weights q1,..,r3]\n"
            "       [--idle-timeout S] [--watch-stdin] | --print-layout\n"
            "qn_hil_node: %s\n", argv0, why);
    return 2;
}

static int number(const char *s, double *out)
{
    char *end;
    errno = 0;
    *out = strtod(s, &end);
    return errno == 0 && end != s && *end == '\0' && isfinite(*out);
}

static int parse_args(int argc, char **argv, node_args *a)
{
    int i;
    double v;
    memset(a, 0, sizeof *a);
    a->deadline_s = -1.0; /* the control period */
    for (i = 1; i < argc; ++i) {
        const char *k = argv[i];
        if (strcmp(k, "--watch-stdin") == 0) {
            a->watch_stdin = 1;
            continue;
        }
        if (strcmp(k, "--print-layout") == 0) {
            a->print_layout = 1;
            continue;
        }
        if (i + 1 >= argc)
            return usage(argv[0], "an option lacks its value");
        ++i;
        if (strcmp(k, "--variant") == 0) {
            a->variant = argv[i];
            continue;
        }
        if (strcmp(k, "--weights") == 0) { /* q1,..,q8,r1,r2,r3: qn_check_weights judges the numbers */
            char *c = argv[i], *end;
            int j;
            for (j = 0; j < QN_NX + QN_NU; ++j, c = end + 1) {
                a->weights[j] = strtod(c, &end);
                if (end == c || *end != (j + 1 < QN_NX + QN_NU ? ',' : '\0'))
                    return usage(argv[0], "--weights takes q1,..,q8,r1,r2,r3 (11 numbers, commas)");
            }
            a->have_weights = 1;
            continue;
        }
        if (strcmp(k, "--linear-solver") == 0) {
            if (strcmp(argv[i], "ldl") == 0)
                a->options.linear_solver = QN_LINEAR_SOLVER_LDL;
            else if (strcmp(argv[i], "mumps") == 0)
                a->options.linear_solver = QN_LINEAR_SOLVER_MUMPS;
            else if (strcmp(argv[i], "block") == 0)
                a->options.linear_solver = QN_LINEAR_SOLVER_BLOCK;
            else
                return usage(argv[0], "--linear-solver must be ldl, mumps or block");
            a->have_solver = 1;
            continue;
        }
        if (!number(argv[i], &v) || v < 0)
            return usage(argv[0], "option values must be finite numbers >= 0");
        if (strcmp(k, "--port") == 0 && v <= 65535 && v == floor(v))
            a->port = (unsigned)v;
        else if (strcmp(k, "--deadline") == 0)
            a->deadline_s = v;
        else if (strcmp(k, "--idle-timeout") == 0)
            a->idle_timeout_s = v;
        else if (strcmp(k, "--tol") == 0)
            a->options.tol = v, a->have_tol = 1;
        else if (strcmp(k, "--max-iter") == 0 && v == floor(v) && v < 1e9)
            a->options.max_iter = (int)v, a->have_max_iter = 1;
        else if (strcmp(k, "--max-cpu-time") == 0)
            a->options.max_cpu_time = v, a->have_cpu = 1;
        else if (strcmp(k, "--observer") == 0 && (v == 0 || v == 1))
            a->options.disturbance_observer = (int)v, a->have_observer = 1;
        else
            return usage(argv[0], "unknown option or value out of range");
    }
    if (!a->print_layout && !a->variant)
        return usage(argv[0], "--variant is required");
    return 0;
}

/* ---- the node ------------------------------------------------------------------------------- */

static int open_socket(unsigned port, unsigned *bound)
{
    struct sockaddr_in addr;
    socklen_t len = sizeof addr;
    int sock = socket(AF_INET, SOCK_DGRAM, 0);
    if (sock < 0)
        return -1;
    memset(&addr, 0, sizeof addr);
    addr.sin_family = AF_INET;
    addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    addr.sin_port = htons((uint16_t)port);
    if (bind(sock, (struct sockaddr *)&addr, sizeof addr) != 0
        || getsockname(sock, (struct sockaddr *)&addr, &len) != 0) {
        close(sock);
        return -1;
    }
    *bound = ntohs(addr.sin_port);
    return sock;
}

/* Solve for one well-formed request and send the reply (or resend the cached one); 0, or -1 on a
 * runtime failure. */
static int answer(node *n, const unsigned char *req, const struct sockaddr *to, socklen_t to_len)
{
    double x[QN_NX], x_ref[QN_NX], u[QN_NU];
    qn_stats st;
    uint64_t seq = qn_hil_get_le(req + QN_HIL_REQ_SEQ, 8);
    unsigned flight = qn_hil_get_le(req + QN_HIL_REQ_FLIGHT, 2);
    int finite;
    qn_status rc;
    unsigned char *r = n->reply;
    if (!(n->answered && seq == n->last_seq)) {
        finite = qn_hil_get_f64s(req + QN_HIL_REQ_X, x, QN_NX);
        finite = qn_hil_get_f64s(req + QN_HIL_REQ_X_REF, x_ref, QN_NX) && finite;
        if (!finite)
            ++n->malformed;
        if (n->answered && flight != n->last_flight)
            qn_reset_warm_start(n->solver);
        rc = qn_solve(n->solver, x, x_ref, u, &st);
        if (!qn_status_has_input(rc)) {
            fprintf(stderr, "qn_hil_node: qn_solve: %s: %s\n", qn_status_string(rc), st.message);
            return -1;
        }
        if (qn_get_predicted_states(n->solver, n->states, n->n_nodes) != QN_OK)
            return -1;
        qn_hil_put_reply(r, seq, rc, &st, u, n->n_nodes, n->states);
        n->last_seq = seq;
        n->last_flight = flight;
        n->answered = 1;
    }
    qn_hil_put_le(r + QN_HIL_REP_MALFORMED, n->malformed, 4);
    qn_hil_put_le(r + QN_HIL_REP_SKIPPED, n->skipped, 4);
    /* A send that fails (no buffer) is a lost reply: the plant's link handles loss. */
    (void)sendto(n->sock, r, QN_HIL_REPLY_SIZE(n->n_nodes), 0, to, to_len);
    return 0;
}

/* Read every datagram waiting and answer the newest request among them; 0, or -1 on a failure. */
static int drain(node *n)
{
    unsigned char buf[QN_HIL_REQUEST_SIZE + 1], newest[QN_HIL_REQUEST_SIZE]; /* +1: a longer one shows */
    struct sockaddr_storage from, to;
    socklen_t from_len, to_len = 0;
    ssize_t got;
    int have = 0;
    for (;;) {
        from_len = sizeof from;
        got = recvfrom(n->sock, buf, sizeof buf, MSG_DONTWAIT, (struct sockaddr *)&from, &from_len);
        if (got < 0)
            break; /* EAGAIN: nothing more waiting (or EINTR: answer what was read) */
        if (!qn_hil_well_formed(buf, (size_t)got)) {
            ++n->malformed;
            continue;
        }
        n->skipped += (uint32_t)have;
        memcpy(newest, buf, sizeof newest);
        memcpy(&to, &from, sizeof to);
        to_len = from_len;
        have = 1;
    }
    return have ? answer(n, newest, (struct sockaddr *)&to, to_len) : 0;
}

static void print_hello(const qn_problem_info *p, unsigned port, int n_nodes)
{
    int s;
    printf("qn_hil_node port=%u variant=%s horizon=%d delta=%.17g digest=%s ipopt=%s request_size=%d "
           "reply_size=%d statuses=", port, p->name, p->horizon, p->delta, p->config_digest, qn_ipopt_version(),
           QN_HIL_REQUEST_SIZE, QN_HIL_REPLY_SIZE(n_nodes));
    for (s = 0; strcmp(qn_status_string((qn_status)s), "unknown") != 0; ++s)
        printf("%s%s", s ? "," : "", qn_status_string((qn_status)s));
    printf("\n");
    fflush(stdout);
}

/* Serve until told to stop; the exit code. */
static int serve(node *n, const node_args *a)
{
    struct pollfd fds[2];
    double last_request = now_s();
    ssize_t got;
    char sink[64];
    int nfds = a->watch_stdin ? 2 : 1;
    fds[0].fd = n->sock;
    fds[0].events = POLLIN;
    fds[1].fd = STDIN_FILENO;
    fds[1].events = POLLIN;
    while (!stop_signal) {
        if (a->idle_timeout_s > 0 && now_s() - last_request > a->idle_timeout_s) {
            fprintf(stderr, "qn_hil_node: no request for %g s; stopping\n", a->idle_timeout_s);
            return 0;
        }
        if (poll(fds, (nfds_t)nfds, POLL_SLICE_MS) < 0) {
            if (errno == EINTR)
                continue;
            perror("qn_hil_node: poll");
            return 1;
        }
        if (nfds == 2 && (fds[1].revents & (POLLIN | POLLHUP | POLLERR))) {
            got = read(STDIN_FILENO, sink, sizeof sink);
            if (got <= 0) {
                fprintf(stderr, "qn_hil_node: stdin closed (the plant is gone); stopping\n");
                return 0;
            }
        }
        if (fds[0].revents & POLLIN) {
            last_request = now_s();
            if (drain(n) < 0)
                return 1;
        }
    }
    fprintf(stderr, "qn_hil_node: signal %d; stopping\n", (int)stop_signal);
    return 0;
}

static int run_node(const node_args *a, const qn_problem *problem)
{
    node n;
    qn_options o;
    qn_problem_info info, *p = &info;
    char why[QN_MESSAGE_SIZE];
    unsigned port = 0;
    qn_status rc;
    int code;
    memset(&n, 0, sizeof n);
    qn_get_problem_info(problem, &info);
    n.n_nodes = p->horizon + 1;
    qn_options_default(problem, &o);
    if (a->have_tol)
        o.tol = a->options.tol;
    if (a->have_max_iter)
        o.max_iter = a->options.max_iter;
    if (a->have_cpu)
        o.max_cpu_time = a->options.max_cpu_time;
    if (a->have_solver)
        o.linear_solver = a->options.linear_solver;
    if (a->have_observer)
        o.disturbance_observer = a->options.disturbance_observer;
    o.deadline_s = a->deadline_s >= 0 ? a->deadline_s : p->delta;
    if (a->have_weights && qn_check_weights(problem, a->weights, a->weights + QN_NX, why) != QN_OK) {
        fprintf(stderr, "qn_hil_node: --weights: %s\n", why);
        return 2;
    }
    rc = qn_create_status(problem, &o, &n.solver);
    if (rc == QN_OK && a->have_weights) /* checked above: taken */
        rc = qn_set_weights(n.solver, a->weights, a->weights + QN_NX);
    if (rc != QN_OK) {
        fprintf(stderr, "qn_hil_node: qn_create(%s): %s\n", p->name, qn_status_string(rc));
        qn_free(n.solver);
        return rc == QN_ERR_OPTIONS ? 2 : 1;
    }
    n.states = malloc(sizeof(double) * (size_t)(n.n_nodes * QN_NX));
    n.reply = calloc(1, QN_HIL_REPLY_SIZE(n.n_nodes));
    n.sock = open_socket(a->port, &port);
    if (!n.states || !n.reply || n.sock < 0) {
        perror("qn_hil_node: start-up");
        code = 1;
    } else {
        print_hello(p, port, n.n_nodes);
        code = serve(&n, a);
    }
    if (n.sock >= 0)
        close(n.sock);
    free(n.states);
    free(n.reply);
    qn_free(n.solver);
    return code;
}

int main(int argc, char **argv)
{
    node_args a;
    const qn_problem *p;
    struct sigaction sa;
    int rc = parse_args(argc, argv, &a);
    if (rc != 0)
        return rc;
    if (a.print_layout) {
        qn_hil_print_layout();
        return 0;
    }
    p = find_variant(a.variant);
    if (!p)
        return usage(argv[0], "unknown --variant (not compiled into this node)");
#ifdef __linux__
    prctl(PR_SET_PDEATHSIG, SIGTERM); /* no orphan when the plant process dies */
#endif
    memset(&sa, 0, sizeof sa);
    sa.sa_handler = on_signal; /* no SA_RESTART: poll returns at once with EINTR */
    sigemptyset(&sa.sa_mask);
    sigaction(SIGINT, &sa, NULL);
    sigaction(SIGTERM, &sa, NULL);
    return run_node(&a, p);
}
