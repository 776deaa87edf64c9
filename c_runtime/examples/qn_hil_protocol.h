/* The wire format between a plant (quadnmpc hil, Python) and the controller node (qn_hil_node):
 * one UDP datagram per message on the loopback interface, little-endian, at fixed byte offsets
 * (no C struct is sent, so padding and the host's byte order never reach the wire). quadnmpc/hil/protocol.py
 * packs the same layout with `struct`; `qn_hil_node --print-layout` prints these offsets and a test
 * checks that both sides agree.
 *
 * Request, plant -> node (QN_HIL_REQUEST_SIZE bytes):
 *   0  u32 magic "QNHS"   4  u16 version   6  u16 flight   8  u64 seq   16  f64 t (s, simulated)
 *   24 f64 x[8] (the measured state)   88  f64 x_ref[8] (the hover reference)
 *   flight: the plant's flight number; a request of another flight than the last one solved starts
 *   cold (qn_reset_warm_start), so a lost or repeated first request cannot reset twice or not at all
 * Reply, node -> plant (QN_HIL_REPLY_SIZE(n_nodes) bytes):
 *   0  u32 magic "QNHR"   4  u16 version   6  u16 reserved (0)   8  u64 seq (of the request it answers)
 *   16 i32 status (a qn_status)   20 i32 iterations   24 i32 consecutive_fallbacks
 *   28 u32 malformed (requests the node dropped or found non-finite, so far)
 *   32 f64 u[3]   56 f64 solve_time_s (the node's qn_solve)   64 f64 cost (V_N(x), NaN unless solved)
 *   72 f64 decrease_ratio (qn_stats.decrease_ratio: (9) over the last two solves, NaN when undefined)
 *   80 u32 n_nodes (N + 1)   84 u32 skipped (requests superseded by a newer one while the node was
 *   busy, so far: it solves for the newest state only)
 *   88 f64 disturbance[3] (qn_stats.disturbance: the estimate the solve used, m/s^2)
 *   112 f64 attitude_bias[2] (qn_stats.attitude_bias: the attitude bias the solve used, rad; version 3)
 *   128 f64 predicted_states[n_nodes][8]
 */
#ifndef QN_HIL_PROTOCOL_H
#define QN_HIL_PROTOCOL_H

#define QN_HIL_VERSION 3u
#define QN_HIL_REQUEST_MAGIC 0x53484e51u /* bytes "QNHS" */
#define QN_HIL_REPLY_MAGIC 0x52484e51u   /* bytes "QNHR" */

#define QN_HIL_REQ_MAGIC 0
#define QN_HIL_REQ_VERSION 4
#define QN_HIL_REQ_FLIGHT 6
#define QN_HIL_REQ_SEQ 8
#define QN_HIL_REQ_T 16
#define QN_HIL_REQ_X 24
#define QN_HIL_REQ_X_REF 88
#define QN_HIL_REQUEST_SIZE 152

#define QN_HIL_REP_MAGIC 0
#define QN_HIL_REP_VERSION 4
#define QN_HIL_REP_RESERVED16 6
#define QN_HIL_REP_SEQ 8
#define QN_HIL_REP_STATUS 16
#define QN_HIL_REP_ITERATIONS 20
#define QN_HIL_REP_CONSECUTIVE_FALLBACKS 24
#define QN_HIL_REP_MALFORMED 28
#define QN_HIL_REP_U 32
#define QN_HIL_REP_SOLVE_TIME 56
#define QN_HIL_REP_COST 64
#define QN_HIL_REP_DECREASE_RATIO 72
#define QN_HIL_REP_N_NODES 80
#define QN_HIL_REP_SKIPPED 84
#define QN_HIL_REP_DISTURBANCE 88
#define QN_HIL_REP_ATTITUDE_BIAS 112
#define QN_HIL_REP_STATES 128
#define QN_HIL_REPLY_SIZE(n_nodes) (QN_HIL_REP_STATES + 8 * 8 * (n_nodes))

#endif /* QN_HIL_PROTOCOL_H */
