"""Every `--json` output is exactly one JSON document on stdout, whatever the backend, from a fresh
process (the first solve in a process is where CasADi's Ipopt used to print its banner)."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import REPO
from conftest import ensure_built


def refuse(token: str) -> None:
    raise ValueError(f"{token} is not JSON")  # Python's json.loads takes NaN and Infinity; RFC 8259 does not


def one_document(argv: list[str]) -> object:
    r = subprocess.run([sys.executable, "-m", "quadnmpc", *argv], capture_output=True, text=True, timeout=300,
                       cwd=REPO)
    assert r.returncode == 0, r.stderr
    # raises on a banner before, or anything after, the document, and on a non-finite number
    return json.loads(r.stdout, parse_constant=refuse)


@pytest.mark.parametrize("backend", ["c", "casadi"])
def test_run_and_track(tmp_path: Path, backend: str) -> None:
    ensure_built()
    run = one_document(["run", "--backend", backend, "--tmax", "0.5", "--log", str(tmp_path / "run.mcap"), "--json"])
    assert isinstance(run, dict) and run["backend"] == backend
    track = one_document(["track", "--backend", backend, "--laps", "2", "--period", "1", "--log",
                          str(tmp_path / "track.mcap"), "--json"])
    assert isinstance(track, (dict, list))
    summary = one_document(["log", "summary", str(tmp_path / "run.mcap"), "--json"])
    assert isinstance(summary, dict) and summary["steps"] == run["steps"]


def test_certificate() -> None:
    cert = one_document(["certificate", "--json"])
    assert isinstance(cert, dict) and "alpha_N" in cert


def test_hil(tmp_path: Path) -> None:
    """The HIL node is a child process with its own stdout: none of it reaches the CLI's."""
    ensure_built()
    out = one_document(["hil", "--tmax", "0.5", "--log", str(tmp_path / "hil.mcap"), "--json"])
    assert isinstance(out, dict) and out["node"] == "native" and "deadline_misses" in out


def test_no_nan_where_nothing_was_flown(tmp_path: Path) -> None:
    """A run that starts within the tolerance flies no step: the numbers it has none of are null,
    as in `log summary --json`, not NaN; where it ended is known, so its final error is given."""
    ensure_built()
    log = tmp_path / "none.mcap"
    out = one_document(["run", "--start", "0", "0", "1.0005", "--json", "--log", str(log)])
    assert isinstance(out, dict) and out["steps"] == 0 and out["converged"]
    assert out["rms_mm"] is None and out["offset_mm"] is None and out["ta_ms"] is None
    assert out["final_error_mm"] == pytest.approx(0.5)
    summary = one_document(["log", "summary", "--json", str(log)])
    assert isinstance(summary, dict) and summary["rms_mm"] is None
    assert summary["final_error_mm"] == pytest.approx(0.5)
