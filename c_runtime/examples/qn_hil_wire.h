/* The node's side of the wire of qn_hil_protocol.h (qn_hil_wire.c). Integers are little-endian of
 * `bytes` bytes (2, 4 or 8). */
#ifndef QN_HIL_WIRE_H
#define QN_HIL_WIRE_H

#include <stddef.h>
#include <stdint.h>

#include "quadnmpc.h"
#include "qn_hil_protocol.h"

void qn_hil_put_le(unsigned char *p, uint64_t v, int bytes);
uint64_t qn_hil_get_le(const unsigned char *p, int bytes);
int qn_hil_get_f64s(const unsigned char *p, double *v, int n);   /* 1 when all finite */
int qn_hil_well_formed(const unsigned char *req, size_t size);   /* a request of this protocol */
void qn_hil_print_layout(void);   /* one `message.field offset size` per line, as compiled */
/* The reply to request `seq` of one solve; the counters (malformed, skipped) are the caller's. */
void qn_hil_put_reply(unsigned char *r, uint64_t seq, qn_status rc, const qn_stats *st, const double *u,
                      int n_nodes, const double *states);

#endif /* QN_HIL_WIRE_H */
