"""A campaign task that kills its worker process on one case (for tests/test_campaign.py): what a
segfault in a flight would do. Module-level, so Dask's worker processes can import it."""
from __future__ import annotations

import os

from quadnmpc.campaign.runner import fly_case

CRASH_START = (2.0, 1.0, 2.0)


def crash_on_one_start(case, log_dir: str, log_mode: str) -> dict:
    if case.start == CRASH_START and case.controller == "terminal":
        with open(os.path.join(log_dir, f"attempt-{case.key}-{os.getpid()}"), "w"):
            pass  # one file per attempt, for the test to count
        os._exit(134)  # no cleanup, no exception: the worker is gone
    return fly_case(case, log_dir, log_mode)
