"""SIGTERM and Ctrl-C as a clean stop of a campaign (the `quadnmpc campaign` process's main thread).

A signal while the flights are in the air raises Interrupted(128 + signal) at once, wherever the
main thread waits, so the cluster closes and the rows flown are written (runner.run_campaign's
finally): exit 143 for SIGTERM, 130 for Ctrl-C. A signal while the cluster starts or closes is
held, never raised there: an exception half-way through LocalCluster's start or close is what
leaves worker processes and multiprocessing semaphores behind. A held signal is raised as soon as
the start-up is over (check, flying), or when the command ends.
"""
from __future__ import annotations

import contextlib
import signal
from types import FrameType
from typing import Any, Iterator

from ..flight.fly import Interrupted

SIGNALS = (signal.SIGTERM, signal.SIGINT)


class StopSignals:
    """The campaign's handler of SIGTERM and SIGINT for as long as the `with` block lasts."""

    def __init__(self) -> None:
        self.pending: int | None = None  # the first signal received
        self.armed = False               # raise at once (the flights are in the air)
        self._previous: dict[int, Any] = {}

    def __enter__(self) -> StopSignals:
        self._previous = {sig: signal.signal(sig, self._handler) for sig in SIGNALS}
        return self

    def __exit__(self, exc_type: type[BaseException] | None, *_: object) -> None:
        for sig, h in self._previous.items():
            signal.signal(sig, h)
        if exc_type is None:
            self.check()

    def _handler(self, signum: int, _frame: FrameType | None) -> None:
        if self.pending is None:
            self.pending = signum
        if self.armed:  # once: a second signal during the close is held
            self.armed = False
            raise Interrupted(128 + signum)

    def check(self) -> None:
        """Raise the held signal, if any."""
        if self.pending is not None:
            raise Interrupted(128 + self.pending)

    @contextlib.contextmanager
    def flying(self) -> Iterator[None]:
        """While the block runs (the cluster is up), a signal raises at once."""
        self.armed = True
        try:
            self.check()  # held during the start-up
            yield
        finally:
            self.armed = False
