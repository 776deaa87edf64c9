"""The HIL wire format of c_runtime/examples/qn_hil_protocol.h, packed with `struct`.

Little-endian, fixed offsets; `layout()` gives every field's offset and size in the form that
`qn_hil_node --print-layout` prints, so a test can hold the two sides to one layout.
"""
from __future__ import annotations

import math
import struct
from dataclasses import dataclass

import numpy as np

from ..codegen.config import NU, NX

VERSION = 3
REQUEST_MAGIC = 0x53484E51  # bytes "QNHS"
REPLY_MAGIC = 0x52484E51    # bytes "QNHR"

# (name, struct code, count): the order on the wire.
REQUEST_FIELDS = (("magic", "I", 1), ("version", "H", 1), ("flight", "H", 1), ("seq", "Q", 1), ("t", "d", 1),
                  ("x", "d", NX), ("x_ref", "d", NX))
REPLY_FIELDS = (("magic", "I", 1), ("version", "H", 1), ("reserved16", "H", 1), ("seq", "Q", 1),
                ("status", "i", 1), ("iterations", "i", 1), ("consecutive_fallbacks", "i", 1),
                ("malformed", "I", 1), ("u", "d", NU), ("solve_time_s", "d", 1), ("cost", "d", 1),
                ("decrease_ratio", "d", 1), ("n_nodes", "I", 1), ("skipped", "I", 1), ("disturbance", "d", 3),
                ("attitude_bias", "d", 2))


def _format(fields: tuple[tuple[str, str, int], ...]) -> str:
    return "<" + "".join(f"{n}{code}" for _, code, n in fields)


REQUEST = struct.Struct(_format(REQUEST_FIELDS))
REPLY_HEAD = struct.Struct(_format(REPLY_FIELDS))  # followed by n_nodes x 8 predicted states


def reply_size(n_nodes: int) -> int:
    return REPLY_HEAD.size + 8 * NX * n_nodes


def layout() -> dict[str, tuple[int, int]]:
    """`message.field` -> (offset, size) in bytes, plus `request.size` and `reply.states` (where the
    plan starts) with size 0. "<" packs without padding, so a field's offset is its prefix's size."""
    out: dict[str, tuple[int, int]] = {}
    for message, fields, end in (("request", REQUEST_FIELDS, "size"), ("reply", REPLY_FIELDS, "states")):
        for i, (name, code, n) in enumerate(fields):
            out[f"{message}.{name}"] = (struct.calcsize(_format(fields[:i])), struct.calcsize(f"<{n}{code}"))
        out[f"{message}.{end}"] = (struct.calcsize(_format(fields)), 0)
    return out


def encode_request(seq: int, t: float, x: np.ndarray, x_ref: np.ndarray, flight: int = 0) -> bytes:
    """A request of flight number `flight` (the node starts cold when it changes; 16 bits)."""
    return REQUEST.pack(REQUEST_MAGIC, VERSION, flight & 0xFFFF, seq, t, *np.asarray(x, float), *np.asarray(x_ref, float))


@dataclass(frozen=True)
class Reply:
    seq: int
    status: str
    iterations: int
    consecutive_fallbacks: int
    malformed: int          # requests the node dropped or found non-finite, so far
    skipped: int            # requests superseded by a newer one while the node was busy, so far
    u: np.ndarray           # (3,)
    solve_time_s: float     # the node's qn_solve
    cost: float             # V_N(x_k); NaN unless solved
    decrease_ratio: float   # the library's (9) monitor, qn_stats.decrease_ratio; NaN when undefined
    disturbance: np.ndarray  # (3,) the estimate the solve used, qn_stats.disturbance, m/s^2
    attitude_bias: np.ndarray  # (2,) qn_stats.attitude_bias, rad
    states: np.ndarray      # (n_nodes, 8): the plan X_0..X_N


def decode_reply(data: bytes, statuses: tuple[str, ...], n_nodes: int) -> Reply | None:
    """A reply, or None for a datagram that is not one: wrong size, magic, version or node count,
    an unknown status, or an input that is not finite (never applied)."""
    if len(data) != reply_size(n_nodes):
        return None
    v = REPLY_HEAD.unpack_from(data)
    magic, version, _, seq, status, iterations, fallbacks, malformed = v[:8]
    u = np.array(v[8:8 + NU], float)
    solve_time, cost, decrease_ratio, nodes, skipped = v[8 + NU:13 + NU]
    disturbance, attitude_bias = np.array(v[13 + NU:16 + NU], float), np.array(v[16 + NU:], float)
    if magic != REPLY_MAGIC or version != VERSION or nodes != n_nodes or not 0 <= status < len(statuses) \
            or not np.all(np.isfinite(u)) or not math.isfinite(solve_time):
        return None
    states = np.frombuffer(data, "<f8", NX * n_nodes, REPLY_HEAD.size).reshape(n_nodes, NX).astype(float)
    return Reply(seq=seq, status=statuses[status], iterations=iterations, consecutive_fallbacks=fallbacks,
                 malformed=malformed, skipped=skipped, u=u, solve_time_s=solve_time, cost=cost, decrease_ratio=decrease_ratio,
                 disturbance=disturbance, attitude_bias=attitude_bias, states=states)
