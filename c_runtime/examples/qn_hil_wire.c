/* The wire of qn_hil_protocol.h for the node (qn_hil_node.c): little-endian fields at their byte
 * offsets, the reply of one solve, and the layout as compiled (`--print-layout`). */
#define _POSIX_C_SOURCE 200809L
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>

#include "qn_hil_wire.h"

/* Little-endian integers of `bytes` bytes (2, 4 or 8). */
void qn_hil_put_le(unsigned char *p, uint64_t v, int bytes)
{
    int i;
    for (i = 0; i < bytes; ++i)
        p[i] = (unsigned char)(v >> (8 * i));
}

static void put_f64(unsigned char *p, double v)
{
    uint64_t bits;
    memcpy(&bits, &v, sizeof bits);
    qn_hil_put_le(p, bits, 8);
}

uint64_t qn_hil_get_le(const unsigned char *p, int bytes)
{
    uint64_t v = 0;
    int i;
    for (i = bytes - 1; i >= 0; --i)
        v = (v << 8) | p[i];
    return v;
}

static double get_f64(const unsigned char *p)
{
    uint64_t bits = qn_hil_get_le(p, 8);
    double v;
    memcpy(&v, &bits, sizeof v);
    return v;
}

static void put_f64s(unsigned char *p, const double *v, int n)
{
    int i;
    for (i = 0; i < n; ++i)
        put_f64(p + 8 * i, v[i]);
}

int qn_hil_get_f64s(const unsigned char *p, double *v, int n) /* 1 when all finite */
{
    int i, finite = 1;
    for (i = 0; i < n; ++i) {
        v[i] = get_f64(p + 8 * i);
        finite = finite && isfinite(v[i]);
    }
    return finite;
}


/* 1 when the datagram is a request of this protocol (its numbers may still be non-finite). */
int qn_hil_well_formed(const unsigned char *req, size_t size)
{
    return size == QN_HIL_REQUEST_SIZE && qn_hil_get_le(req + QN_HIL_REQ_MAGIC, 4) == QN_HIL_REQUEST_MAGIC
           && qn_hil_get_le(req + QN_HIL_REQ_VERSION, 2) == QN_HIL_VERSION;
}

/* The layout as the node was compiled with it, one `message.field offset size` per line. */
void qn_hil_print_layout(void)
{
    printf("request.magic %d 4\nrequest.version %d 2\nrequest.flight %d 2\nrequest.seq %d 8\nrequest.t %d 8\n"
           "request.x %d %d\nrequest.x_ref %d %d\nrequest.size %d 0\n",
           QN_HIL_REQ_MAGIC, QN_HIL_REQ_VERSION, QN_HIL_REQ_FLIGHT, QN_HIL_REQ_SEQ, QN_HIL_REQ_T,
           QN_HIL_REQ_X, 8 * QN_NX, QN_HIL_REQ_X_REF, 8 * QN_NX, QN_HIL_REQUEST_SIZE);
    printf("reply.magic %d 4\nreply.version %d 2\nreply.reserved16 %d 2\nreply.seq %d 8\nreply.status %d 4\nreply.iterations %d 4\n"
           "reply.consecutive_fallbacks %d 4\nreply.malformed %d 4\nreply.u %d %d\nreply.solve_time_s %d 8\n"
           "reply.cost %d 8\nreply.decrease_ratio %d 8\nreply.n_nodes %d 4\nreply.skipped %d 4\nreply.disturbance %d 24\n"
           "reply.attitude_bias %d 16\nreply.states %d 0\n",
           QN_HIL_REP_MAGIC, QN_HIL_REP_VERSION, QN_HIL_REP_RESERVED16, QN_HIL_REP_SEQ, QN_HIL_REP_STATUS, QN_HIL_REP_ITERATIONS,
           QN_HIL_REP_CONSECUTIVE_FALLBACKS, QN_HIL_REP_MALFORMED, QN_HIL_REP_U, 8 * QN_NU,
           QN_HIL_REP_SOLVE_TIME, QN_HIL_REP_COST, QN_HIL_REP_DECREASE_RATIO, QN_HIL_REP_N_NODES,
           QN_HIL_REP_SKIPPED, QN_HIL_REP_DISTURBANCE, QN_HIL_REP_ATTITUDE_BIAS, QN_HIL_REP_STATES);
}

void qn_hil_put_reply(unsigned char *r, uint64_t seq, qn_status rc, const qn_stats *st, const double *u,
                      int n_nodes, const double *states)
{
    qn_hil_put_le(r + QN_HIL_REP_MAGIC, QN_HIL_REPLY_MAGIC, 4);
    qn_hil_put_le(r + QN_HIL_REP_VERSION, QN_HIL_VERSION, 2);
    qn_hil_put_le(r + QN_HIL_REP_RESERVED16, 0, 2);
    qn_hil_put_le(r + QN_HIL_REP_SEQ, seq, 8);
    qn_hil_put_le(r + QN_HIL_REP_STATUS, (uint32_t)rc, 4);
    qn_hil_put_le(r + QN_HIL_REP_ITERATIONS, (uint32_t)st->iterations, 4);
    qn_hil_put_le(r + QN_HIL_REP_CONSECUTIVE_FALLBACKS, (uint32_t)st->consecutive_fallbacks, 4);
    put_f64s(r + QN_HIL_REP_U, u, QN_NU);
    put_f64(r + QN_HIL_REP_SOLVE_TIME, st->solve_time_s);
    put_f64(r + QN_HIL_REP_COST, st->cost);
    put_f64(r + QN_HIL_REP_DECREASE_RATIO, st->decrease_ratio); /* the library's (9) monitor */
    qn_hil_put_le(r + QN_HIL_REP_N_NODES, (uint32_t)n_nodes, 4);
    put_f64s(r + QN_HIL_REP_DISTURBANCE, st->disturbance, 3);
    put_f64s(r + QN_HIL_REP_ATTITUDE_BIAS, st->attitude_bias, 2);
    put_f64s(r + QN_HIL_REP_STATES, states, n_nodes * QN_NX);
}
