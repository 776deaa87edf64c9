"""Bounded time, the part that is not a timing (issue 6, item 3): when a solve runs out of its CPU
budget, the controller applies the fallback input, the previous plan's next input, and repeated
overruns walk along that plan; once the budget is back, the next solve starts warm from the plan
walked so far (a cold start after every miss would never meet a budget below its cost again).

How long an overrun takes (wall time of the call against max_cpu_time) is measured, not asserted:
bench/bounded_time.py (`make bench-bounded`), numbers in docs/reliability.md.
"""
from __future__ import annotations

import numpy as np
import pytest

from quadnmpc.codegen import solution
from quadnmpc.codegen.config import DEFAULT_CONFIG, load
from conftest import ensure_built

X0 = np.array([2.0, 1.0, 2.0, 0, 0, 0, 0, 0])
XREF = np.array([0.0, 0.0, 1.0, 0, 0, 0, 0, 0])
NO_BUDGET = 1e-9  # s: exhausted at the first check, whatever the machine
# The runtime enforces max_cpu_time on the calling thread's CPU clock from its intermediate callback
# (Ipopt then reports User_Requested_Stop); without that clock, Ipopt's own limit reports this one.
OUT_OF_TIME = {"User_Requested_Stop", "Maximum_CpuTime_Exceeded"}


@pytest.fixture(scope="module")
def cfg():
    ensure_built()
    return load(DEFAULT_CONFIG)


@pytest.fixture(scope="module")
def CController(cfg):
    from quadnmpc.pybind.controller import CController
    return CController


@pytest.mark.parametrize("controller", ["proposed", "terminal"])
def test_an_exhausted_budget_applies_the_previous_plans_next_input(cfg, CController, controller):
    lo, hi = np.array(cfg.bounds.u_min), np.array(cfg.bounds.u_max)
    c = CController(cfg, controller, max_cpu_time=30.0)
    plan = c.solve(X0, XREF)
    assert plan.solved
    x = c.dynamics(X0, plan.u)
    c.set_options(max_cpu_time=NO_BUDGET)
    for k in (1, 2, 3):  # each overrun applies the next input of the same plan
        s = c.solve(x, XREF)
        assert s.status == solution.FALLBACK_CPU_TIME and s.ipopt_status in OUT_OF_TIME
        assert s.iterations >= 0 and np.isnan(s.value_function) and not s.solved
        np.testing.assert_array_equal(s.u, plan.inputs[k])
        assert np.all(s.u >= lo) and np.all(s.u <= hi)
        np.testing.assert_array_equal(s.states[0], plan.states[k])  # the plan, advanced k stages
        x = c.dynamics(x, s.u)
    c.set_options(max_cpu_time=30.0)
    back = c.solve(x, XREF)
    fresh = CController(cfg, controller, max_cpu_time=30.0).solve(x, XREF)  # cold
    assert back.solved and fresh.solved and back.consecutive_fallbacks == 0
    np.testing.assert_allclose(back.u, fresh.u, rtol=0, atol=1e-6)  # the same optimum, from the walked plan


def test_an_overrun_walks_off_the_end_of_the_plan_on_its_last_input(cfg, CController):
    """More overruns in a row than the horizon has stages: the last planned input is held."""
    c = CController(cfg, "proposed", max_cpu_time=30.0)
    plan = c.solve(X0, XREF)
    c.set_options(max_cpu_time=NO_BUDGET)
    us = [c.solve(X0, XREF).u for _ in range(cfg.horizon + 3)]
    np.testing.assert_array_equal(us[0], plan.inputs[1])
    for u in us[cfg.horizon - 1:]:
        np.testing.assert_array_equal(u, plan.inputs[-1])


def fly(c, forced: range, budget_after: dict, tmax: float, delta: float, tolerance: float):
    """A closed loop on the Euler plant whose solves have no CPU time at the steps in `forced`;
    from then on the options `budget_after`. Returns the final state, fallbacks and the state and
    solution of the first step after the forced run."""
    x, fallbacks, back = X0.copy(), 0, None
    for k in range(int(round(tmax / delta))):
        if k == forced.start:
            c.set_options(max_cpu_time=NO_BUDGET)
        if k == forced.stop:
            c.set_options(**budget_after)
        s = c.solve(x, XREF)
        fallbacks += not s.solved
        if k == forced.stop:
            back = (x.copy(), s)
        x = c.dynamics(x, s.u)
        if np.linalg.norm(x - XREF) < tolerance:
            break
    return x, fallbacks, back


@pytest.mark.parametrize("controller", ["proposed", "terminal"])
def test_a_flight_recovers_from_a_run_of_forced_fallbacks(cfg, CController, controller):
    """Ten periods in a row without a solution during the approach: the vehicle flies on the walked
    plan, the solve once the budget is back starts warm from it, and the flight converges."""
    c = CController(cfg, controller, max_cpu_time=30.0)
    x, fallbacks, back = fly(c, range(20, 30), dict(max_cpu_time=30.0), cfg.scenario.tmax, cfg.delta,
                             cfg.scenario.tolerance)
    assert fallbacks == 10 and back[1].solved
    assert np.linalg.norm(x - XREF) < cfg.scenario.tolerance, x


def test_a_budget_below_the_cold_start_cost_is_met_again(cfg, CController):
    """The trap of a cold start after every miss (docs/reliability.md): a budget that warm solves
    meet and a cold one does not (here an iteration budget, so the test is about the arithmetic,
    not the machine) is never met again once missed. From the walked plan it is."""
    budget = dict(max_cpu_time=30.0, max_iter=12)
    c = CController(cfg, "terminal", max_cpu_time=30.0)
    x, fallbacks, (x_back, back) = fly(c, range(20, 23), budget, cfg.scenario.tmax, cfg.delta,
                                       cfg.scenario.tolerance)
    cold = CController(cfg, "terminal", **budget).solve(x_back, XREF)
    assert cold.status == solution.FALLBACK_MAX_ITER  # a cold start does not fit the budget
    assert back.solved and back.iterations <= 12
    assert fallbacks == 3
    assert np.linalg.norm(x - XREF) < cfg.scenario.tolerance, x
