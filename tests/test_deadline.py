"""The wall-clock deadline and the fallback counter, in both backends: `deadline_s` ends a solve
whose wall time has passed it (checked before Ipopt's first iteration and after each one: the C
runtime from its intermediate callback, CasADi's Ipopt 3.14 with max_wall_time), with the status
fallback_deadline and the previous plan's next input; `consecutive_fallbacks` counts the calls in a
row that fell back and is 0 after a solved step.

How far past a deadline a solve ends (the granularity of one iteration) is measured, not asserted:
bench/bounded_time.py (`make bench-bounded`), numbers in docs/reliability.md."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from quadnmpc.codegen import solution
from quadnmpc.codegen.config import DEFAULT_CONFIG, load
from quadnmpc.codegen.reference import CasadiController
from conftest import ensure_built

X0 = np.array([2.0, 1.0, 2.0, 0, 0, 0, 0, 0])
XREF = np.array([0.0, 0.0, 1.0, 0, 0, 0, 0, 0])
PASSED = 1e-9  # s: a deadline that has passed before the first iteration, whatever the machine


@pytest.fixture(scope="module")
def cfg():
    ensure_built()
    cfg = load(DEFAULT_CONFIG)
    return cfg.replace(solver=dataclasses.replace(cfg.solver, max_cpu_time=30.0))


def with_deadline(cfg, deadline_s: float):
    return cfg.replace(solver=dataclasses.replace(cfg.solver, deadline_s=deadline_s))


def test_c_deadline_falls_back_along_the_plan_and_counts(cfg) -> None:
    from quadnmpc.pybind.controller import CController
    c = CController(cfg, "terminal")
    assert c.options.deadline_s == 0.0  # the config's default: no deadline
    plan = c.solve(X0, XREF)
    assert plan.solved and plan.consecutive_fallbacks == 0
    c.set_options(deadline_s=PASSED)
    x = c.dynamics(X0, plan.u)
    for k in (1, 2, 3):
        s = c.solve(x, XREF)
        assert s.status == solution.FALLBACK_DEADLINE and s.ipopt_status == "User_Requested_Stop"
        assert s.consecutive_fallbacks == k and np.isnan(s.value_function)
        np.testing.assert_array_equal(s.u, plan.inputs[k])
        x = c.dynamics(x, s.u)
    c.set_options(deadline_s=10.0)
    s = c.solve(x, XREF)
    assert s.solved and s.consecutive_fallbacks == 0


def test_c_deadline_and_cpu_budget_the_first_to_run_out_ends_the_solve(cfg) -> None:
    from quadnmpc.pybind.controller import CController
    both = CController(cfg, "proposed", deadline_s=PASSED, max_cpu_time=PASSED).solve(X0, XREF)
    cpu = CController(cfg, "proposed", deadline_s=10.0, max_cpu_time=PASSED).solve(X0, XREF)
    wall = CController(cfg, "proposed", deadline_s=PASSED, max_cpu_time=10.0).solve(X0, XREF)
    assert both.status == wall.status == solution.FALLBACK_DEADLINE  # both spent: the deadline is checked first
    assert cpu.status == solution.FALLBACK_CPU_TIME


def test_c_deadline_is_validated(cfg) -> None:
    from quadnmpc.pybind.controller import CController, CSolverError
    with pytest.raises(CSolverError, match="bad_options"):
        CController(cfg, "proposed", deadline_s=-1.0)
    c = CController(cfg, "proposed")
    with pytest.raises(CSolverError, match="bad_options"):
        c.set_options(deadline_s=float("nan"))
    assert c.options.deadline_s == 0.0


def test_casadi_deadline_falls_back_and_counts(cfg) -> None:
    c = CasadiController(with_deadline(cfg, PASSED), "proposed")
    for k in (1, 2):
        s = c.solve(X0, XREF)
        assert s.status == solution.FALLBACK_DEADLINE and s.ipopt_status == "Maximum_WallTime_Exceeded"
        assert s.consecutive_fallbacks == k


@pytest.mark.parametrize("backend", ["c", "casadi"])
def test_bad_input_counts_and_a_solved_step_resets(cfg, backend) -> None:
    from quadnmpc.flight.backends import make_controller
    c = make_controller(cfg, "proposed", backend)
    bad = X0.copy()
    bad[1] = np.inf
    counts = [c.solve(x, XREF).consecutive_fallbacks for x in (bad, bad, X0, bad)]
    assert counts == [1, 2, 0, 1]
