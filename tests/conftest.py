"""Shared fixtures: the paper setting and the hover reference of Section IV; the checkout the tests
run in (the package itself knows no repository)."""
from __future__ import annotations

import subprocess
from pathlib import Path

import numpy as np
import pytest

from quadnmpc.flight.closed_loop import hover_reference
from quadnmpc.codegen import config

REPO = Path(__file__).resolve().parent.parent
BUILD = REPO / "build"


def ensure_built() -> None:
    """Build the library and the cffi extension with make when the extension is missing."""
    try:
        from quadnmpc.pybind import _ffi  # noqa: F401  # type: ignore[attr-defined]
    except ImportError:
        subprocess.run(["make", "-C", str(REPO), "--no-print-directory", "qn-lib", "pybind"], check=True,
                       stdout=subprocess.DEVNULL)


@pytest.fixture(scope="session")
def cfg() -> config.Config:
    return config.load()


@pytest.fixture(scope="session")
def x_ref() -> np.ndarray:
    return hover_reference([0.0, 0.0, 1.0])


def assert_iterations_agree(a: list[int], b: list[int]) -> None:
    """Two closed loops of the same OCP whose iterates differ only in the last bits (another KKT
    solver, or the entries of the same matrices in another order): where a solve ends at the
    tolerance after 3 or 4 iterations, that may cost one iteration more or less, at a few steps."""
    assert len(a) == len(b)
    diffs = [abs(x - y) for x, y in zip(a, b)]
    assert max(diffs, default=0) <= 1, diffs
    assert sum(d > 0 for d in diffs) <= max(1, len(a) // 50), diffs
