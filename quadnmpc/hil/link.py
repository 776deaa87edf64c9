"""The plant's side of the HIL link: a controller (closed_loop.Controller) whose solves are UDP
exchanges with a node process, with simulated loss and latency, paced in lockstep or real time.

Lockstep: every step waits for its reply, so the flight is the in-process one, bit for bit. A
datagram the link drops (--loss, either way) is retransmitted at once (the node answers a repeated
seq from its cache, without a second solve); after RETRIES transmissions the step counts as lost
and the last input received is applied. A round trip longer than delta counts as a deadline miss
(on a vehicle that reply would have come late), but the plant still waits for it.
Realtime: step k's request leaves at t0 + k delta (wall clock) and its deadline is t0 + (k+1) delta;
a reply not delivered by then is a miss, and the plant applies the last input received (a late
reply of an earlier step, when one came meanwhile). No retransmission: there is no time for one.
"""
from __future__ import annotations

import math
import select
import socket
import time
from collections import deque
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..codegen.config import NU, NX, Config
from ..codegen.solution import Solution
from .node import NodeError, NodeProcess
from .protocol import Reply, decode_reply, encode_request
from ..flight.plants import held_input

PACES = ("lockstep", "realtime")
RETRIES = 5               # lockstep: transmissions of one request before its step counts as lost
REPLY_TIMEOUT_S = 5.0     # lockstep: how long a transmission waits for its reply (a real loss)
ALIVE_CHECK_S = 0.05      # how often a wait looks whether the node is still running
LOST, MISSED = "lost", "deadline_miss"  # step statuses when no reply came (not in SOLVED: fallbacks)


class LinkOptionError(ValueError):
    """A link option out of range; the message is one line."""


@dataclass(frozen=True)
class LinkOptions:
    pace: str = "lockstep"
    loss: float = 0.0       # probability that the link drops a datagram, each way
    latency_s: float = 0.0  # added to the delivery of every datagram, each way
    seed: int = 0           # of the drops

    def validate(self) -> None:
        if self.pace not in PACES:
            raise LinkOptionError(f"--pace must be one of {', '.join(PACES)} (got {self.pace!r})")
        if not (0.0 <= self.loss < 1.0):
            raise LinkOptionError(f"--loss must be in [0, 1) (got {self.loss})")
        if not (math.isfinite(self.latency_s) and 0.0 <= self.latency_s <= 1.0):
            raise LinkOptionError(f"--latency must be in [0, 1000] ms (got {1e3 * self.latency_s:g})")


_DROPPED = object()  # what Link.deliver gives for a reply the link itself dropped


class Link:
    """UDP to the node on 127.0.0.1, with the plant side's drops and delays (deterministic: one
    seeded generator, one draw per datagram in the order they are sent or received)."""

    def __init__(self, node: NodeProcess, options: LinkOptions) -> None:
        self.node, self.options = node, options
        self._rng = np.random.default_rng([options.seed, 0x4C494E4B])  # its own stream, apart from the noise's
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._sock.bind(("127.0.0.1", 0))
        self._sock.connect(("127.0.0.1", node.hello.port))  # datagrams from anyone else are not ours
        self._outbox: deque[tuple[float, bytes]] = deque()  # (due, request), delayed by latency
        self._inbox: deque[tuple[float, Reply]] = deque()   # (due, reply)
        self.lost = 0               # datagrams dropped, both ways
        self.malformed_replies = 0  # datagrams from the node that were not a reply

    def close(self) -> None:
        self._sock.close()

    def send(self, request: bytes) -> bool:
        """Queue a request for delivery after the latency; False when the link drops it."""
        if self._drop():
            return False
        self._outbox.append((time.monotonic() + self.options.latency_s, request))
        return True

    def _drop(self) -> bool:
        lost = self.options.loss > 0 and bool(self._rng.random() < self.options.loss)
        self.lost += lost
        return lost

    def deliver(self, until: float) -> Reply | object | None:
        """The next reply due by `until` (monotonic clock), _DROPPED for one the link dropped, or
        None when `until` passes first. Raises NodeError when the node has exited."""
        hello = self.node.hello
        while True:
            now = time.monotonic()
            while self._outbox and self._outbox[0][0] <= now:
                self._transmit(self._outbox.popleft()[1])
            if self._inbox and self._inbox[0][0] <= now:
                return self._inbox.popleft()[1]
            if now >= until:
                return None
            if not self.node.alive():
                raise NodeError(self.node.describe_exit())
            due = [d[0][0] for d in (self._outbox, self._inbox) if d]
            ready, _, _ = select.select([self._sock], [], [], max(0.0, min([until, now + ALIVE_CHECK_S, *due]) - now))
            if not ready:
                continue
            try:
                data = self._sock.recv(65536)
            except ConnectionRefusedError:  # the node's port is closed: it has gone (checked above)
                continue
            reply = decode_reply(data, hello.statuses, hello.horizon + 1)
            if reply is None:
                self.malformed_replies += 1
            elif self._drop():
                return _DROPPED
            else:
                self._inbox.append((time.monotonic() + self.options.latency_s, reply))

    def _transmit(self, request: bytes) -> None:
        try:
            self._sock.send(request)
        except ConnectionRefusedError:  # an earlier send found the port closed; deliver() reports it
            pass


class SocketController:
    """mu_N computed by the node across the link; the closed loop's Controller. `steps` keeps one
    /hil/link record per solve (see logs.schema.HIL_SCHEMA)."""

    backend = "hil"

    def __init__(self, cfg: Config, controller: str, node: NodeProcess, options: LinkOptions) -> None:
        options.validate()
        self.controller, self.node, self.options = controller, node, options
        self.delta, self.horizon = cfg.delta, cfg.horizon
        self.ipopt_version = node.hello.ipopt
        self.linear_solver = cfg.solver.linear_solver  # the node runs the config's (node.py --linear-solver)
        self.link = Link(node, options)
        self._held = held_input(cfg)
        self._seq = 0
        self._flight = 0
        self.steps: list[dict[str, Any]] = []
        self.reset()

    def reset(self) -> None:
        """A new flight: its requests carry a new flight number, so the node starts cold; the clock
        restarts."""
        self._k = 0
        self._flight += 1
        self._latest: Reply | None = None
        self._fallbacks = 0
        self._t0 = 0.0
        self._tick_end = 0.0

    @property
    def flight(self) -> int:
        """The flight number the requests carry (one per reset)."""
        return self._flight

    def solve(self, x0: np.ndarray, x_ref: np.ndarray) -> Solution:
        x0, x_ref = np.asarray(x0, float), np.asarray(x_ref, float)
        if x0.shape != (NX,) or x_ref.shape != (NX,):
            raise ValueError(f"the HIL link carries one state and one hover reference ({NX},), "
                             f"got {x0.shape} and {x_ref.shape}")
        realtime = self.options.pace == "realtime"
        start = time.monotonic()
        if self._k == 0:
            self._t0 = start
        self._tick_end = self._t0 + (self._k + 1) * self.delta
        self._seq += 1
        request = encode_request(self._seq, self._k * self.delta, x0, x_ref, self._flight)
        reply, attempts, late, lost0 = None, 0, 0, self.link.lost
        while reply is None and attempts < (1 if realtime else RETRIES):
            attempts += 1
            sent = self.link.send(request)
            # lockstep: a datagram the link dropped is known dropped, so retransmit at once
            until = self._tick_end if realtime else (time.monotonic() + REPLY_TIMEOUT_S if sent else 0.0)
            while True:
                got = self.link.deliver(until)
                if got is None or (got is _DROPPED and not realtime):
                    break
                if isinstance(got, Reply):
                    if self._latest is None or got.seq > self._latest.seq:
                        self._latest = got
                    if got.seq == self._seq:
                        reply = got
                        break
                    late += 1
        rtt = time.monotonic() - start if reply is not None else math.nan
        self._record(reply, attempts, late, self.link.lost - lost0, rtt)
        self._k += 1
        return self._solution(x0, reply, LOST if not realtime else MISSED)

    def _solution(self, x0: np.ndarray, reply: Reply | None, why: str) -> Solution:
        if reply is not None:
            self._fallbacks = reply.consecutive_fallbacks
            return Solution(u=reply.u, status=reply.status, iterations=reply.iterations,
                            solve_time_s=reply.solve_time_s, value_function=reply.cost, states=reply.states,
                            inputs=np.full((self.horizon, NU), np.nan), ipopt_status="not_sent",
                            consecutive_fallbacks=reply.consecutive_fallbacks, decrease_ratio=reply.decrease_ratio,
                            disturbance=reply.disturbance, attitude_bias=reply.attitude_bias)
        self._fallbacks += 1
        last = self._latest
        return Solution(u=self._held.copy() if last is None else last.u.copy(), status=why, iterations=0,
                        solve_time_s=math.nan, value_function=math.nan,
                        states=np.tile(x0, (self.horizon + 1, 1)) if last is None else last.states,
                        inputs=np.full((self.horizon, NU), np.nan), ipopt_status="not_sent",
                        consecutive_fallbacks=self._fallbacks)

    def _record(self, reply: Reply | None, attempts: int, late: int, lost: int, rtt: float) -> None:
        self.steps.append({
            "k": self._k, "seq": self._seq, "attempts": attempts, "replied": reply is not None,
            "rtt_s": rtt, "deadline_miss": not (rtt <= self.delta), "lost": lost, "late_replies": late,
            "malformed_replies": self.link.malformed_replies,
            "node_malformed": None if self._latest is None else self._latest.malformed,
            "node_skipped": None if self._latest is None else self._latest.skipped,
            "node_status": None if reply is None else reply.status,
            "node_solve_time_s": math.nan if reply is None else reply.solve_time_s})

    def wait_tick(self) -> None:
        """Realtime: hold the plant until the wall clock reaches the end of this step."""
        if self.options.pace == "realtime":
            time.sleep(max(0.0, self._tick_end - time.monotonic()))

    def close(self) -> None:
        self.link.close()

