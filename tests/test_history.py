"""A solve depends on its inputs and its own solver's past only, not on what else ran in the process.

The same sequence of states (a cold start, warm steps, a bad measurement and the warm restart from
the walked plan, a reset and a cold start from a hard state) is flown in a fresh process, and in a
process that first ran an unrelated flight on another solver (the other variant) and creates
solvers of its own around it; the inputs, statuses and iterations must be bit-identical. For both
KKT solvers. (Debian's sequential MUMPS keeps global state, which was suspected of making cold
solves depend on history; with either solver none shows here.)
"""
from __future__ import annotations

import json
import subprocess
import sys

import pytest

from conftest import ensure_built

SCRIPT = r"""
import json, sys
import numpy as np
from quadnmpc.codegen.config import DEFAULT_CONFIG, load
from quadnmpc.pybind.controller import CController

linear_solver, disturb = sys.argv[1], sys.argv[2] == "after-other-solves"
cfg = load(DEFAULT_CONFIG)
xr = np.array([0.0, 0.0, 1.0, 0, 0, 0, 0, 0])
if disturb:  # an unrelated flight on another solver, left alive, and one created and freed
    other = CController(cfg, "terminal", linear_solver=linear_solver, max_cpu_time=30.0)
    x = np.array([-2.5, 2.5, 2.5, 0, 0, 0, 0, 0])
    for _ in range(40):
        x = other.dynamics(x, other.solve(x, xr).u)
    CController(cfg, "proposed", linear_solver=linear_solver, max_cpu_time=30.0).solve(x, xr)
c = CController(cfg, "proposed", linear_solver=linear_solver, max_cpu_time=30.0)
x = np.array([2.0, 1.0, 2.0, 0, 0, 0, 0, 0])
out = []
for k in range(30):
    meas = x.copy()
    if k == 12:
        meas[3] = np.nan
    if k == 20:
        c.reset()
        x = meas = np.array([0.0, 0.0, 0.0, 0, 0, 1.0, 0, 0])  # 1 m below the target, climbing at 1 m/s
    s = c.solve(meas, xr)
    out.append([s.status, s.iterations, [v.hex() for v in s.u.tolist()]])
    x = c.dynamics(x, s.u)
print(json.dumps(out))
"""


def fly(linear_solver: str, history: str) -> list:
    r = subprocess.run([sys.executable, "-c", SCRIPT, linear_solver, history], capture_output=True, text=True,
                       timeout=300)
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout)


@pytest.mark.parametrize("linear_solver", ["ldl", "mumps"])
def test_same_states_same_inputs_whatever_ran_before(linear_solver) -> None:
    ensure_built()
    fresh, after = fly(linear_solver, "fresh"), fly(linear_solver, "after-other-solves")
    assert fresh == after
    statuses = [row[0] for row in fresh]
    assert statuses[12] == "bad_input" and statuses.count("ok") == 29
