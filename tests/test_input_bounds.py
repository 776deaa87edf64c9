"""Input bounds at run time (qn_set_input_bounds): from Python, refusals that keep the bounds in
effect, and `quadnmpc run --input-bounds` flying within them (the C runtime's own checks:
c_runtime/tests/test_firmware.c)."""
from __future__ import annotations

import json
import math
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from quadnmpc.logs.reader import read_run
from conftest import ensure_built

ensure_built()

GENTLE_LO, GENTLE_HI = [8.0, -0.05, -0.05], [11.0, 0.05, 0.05]


def test_set_input_bounds_from_python(cfg) -> None:
    from quadnmpc.pybind.controller import CController, CSolverError
    c = CController(cfg, "proposed", max_cpu_time=10.0)
    lo, hi = c.input_bounds
    np.testing.assert_array_equal(lo, cfg.bounds.u_min)
    np.testing.assert_array_equal(hi, cfg.bounds.u_max)
    for bad_lo, bad_hi in [([8.0, math.nan, -0.05], GENTLE_HI), ([10.0, -0.05, -0.05], GENTLE_HI),
                           (GENTLE_LO, [16.0, 0.05, 0.05]), (GENTLE_LO, [11.0, 0.0, 0.05])]:
        with pytest.raises(CSolverError, match="bad_bounds.*hover input") as e:
            c.set_input_bounds(bad_lo, bad_hi)
        assert "\n" not in str(e.value)
        np.testing.assert_array_equal(c.input_bounds[0], lo)  # the old bounds stay
    with pytest.raises(ValueError, match="shape"):
        c.set_input_bounds([1.0, 2.0], GENTLE_HI)
    c.set_input_bounds(GENTLE_LO, GENTLE_HI)
    np.testing.assert_array_equal(c.input_bounds[1], GENTLE_HI)
    s = c.solve(np.array([2.0, 1.0, 2.0, 0, 0, 0, 0, 0]), np.array([0, 0, 1.0, 0, 0, 0, 0, 0]))
    assert s.status == "ok"
    assert np.all(s.inputs >= np.array(GENTLE_LO) - 1e-6) and np.all(s.inputs <= np.array(GENTLE_HI) + 1e-6)
    assert np.max(np.abs(s.inputs[:, 1:])) > 0.05 - 1e-6  # the narrower attitude bound is active


def quadnmpc(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "quadnmpc", *args], capture_output=True, text=True, timeout=300)


def test_run_with_input_bounds_flies_within_them(tmp_path: Path) -> None:
    log = tmp_path / "gentle.mcap"
    r = quadnmpc("run", "--input-bounds", "8", "11", "-3", "3", "-2", "2", "--tmax", "2", "--json",
                 "--log", str(log))
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["log"] == str(log)
    u = np.array([s["u"] for s in read_run(log).steps])
    lo, hi = np.array([8.0, -math.radians(3), -math.radians(2)]), np.array([11.0, math.radians(3), math.radians(2)])
    assert len(u) == 40 and np.all(u >= lo) and np.all(u <= hi)
    assert np.isclose(np.max(np.abs(u[:, 1])), math.radians(3))  # the flight leans on the new bound


def test_the_narrowed_bounds_are_the_ones_counted_and_logged(tmp_path: Path) -> None:
    """--input-bounds: saturated_steps counts the inputs on the bounds in force, the run record
    holds them, and `log summary` counts from them; a log without the field uses the config's."""
    from dataclasses import replace

    from quadnmpc.cli.log_report import holding_summary
    from quadnmpc.flight.metrics import on_bounds
    log = tmp_path / "narrow.mcap"
    r = quadnmpc("run", "--input-bounds", "8", "11", "-5", "5", "-5", "5", "--tmax", "3", "--json", "--log", str(log))
    assert r.returncode == 0, r.stderr
    data = read_run(log)
    lo, hi = [8.0, -math.radians(5), -math.radians(5)], [11.0, math.radians(5), math.radians(5)]
    logged = json.loads(data.run["input_bounds"])
    assert logged["u_min"] == pytest.approx(lo) and logged["u_max"] == pytest.approx(hi)
    on = int(on_bounds(np.array([s["u"] for s in data.steps]), lo, hi).sum())
    assert on > 10 and json.loads(r.stdout)["saturated_steps"] == on
    assert holding_summary(data)["saturated_steps"] == on
    older = replace(data, metadata={**data.metadata, "run": {k: v for k, v in data.run.items() if k != "input_bounds"}})
    assert holding_summary(older)["saturated_steps"] == 0  # the config's wider bounds: none on them


@pytest.mark.parametrize("args, message", [
    (["--input-bounds", "8", "11", "-3", "3", "-2", "20"], "--input-bounds 8 11 -3 3 -2 20: .*bad_bounds"),
    (["--input-bounds", "8", "11", "-3", "3", "-2", "2", "--backend", "casadi"], "the C backend only"),
])
def test_run_refuses_bad_input_bounds_with_one_line(args: list[str], message: str, tmp_path: Path) -> None:
    log = tmp_path / "x.mcap"
    r = quadnmpc("run", *args, "--tmax", "0.5", "--log", str(log))
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert re.search(message, r.stderr) and not log.exists()
