"""The relaxed Lyapunov inequality (9) online in the C runtime (qn_stats.decrease_ratio and
decrease_ok): the same number as the closed loop's own computation from V_N and l, and NaN where
(9) has no previous step to compare with."""
from __future__ import annotations

import math

import numpy as np
import pytest

from quadnmpc.flight.closed_loop import decrease_ratio, run
from quadnmpc.codegen.config import CONTROLLERS
from quadnmpc.flight.plants import PlantOptions, Simulator
from conftest import ensure_built

ensure_built()


@pytest.mark.parametrize("controller", CONTROLLERS)
def test_the_runtime_monitor_is_the_closed_loops_computation(cfg, controller) -> None:
    from quadnmpc.pybind.controller import CController
    c = CController(cfg, controller)
    x0 = np.concatenate([cfg.scenario.starts[0], np.zeros(5)])
    xr = np.concatenate([cfg.scenario.target, np.zeros(5)])
    result = run(cfg, c, Simulator(cfg, x0, PlantOptions()), xr, 6.0, None)
    r = result.records
    assert math.isnan(r[0].decrease_ratio) and not r[0].decrease_ok
    python = [decrease_ratio((a.value_function, a.stage_cost), b.value_function) for a, b in zip(r, r[1:])]
    np.testing.assert_allclose([b.decrease_ratio for b in r[1:]], python, rtol=1e-9, atol=0)
    assert all(b.decrease_ok == (b.decrease_ratio >= c.options.decrease_alpha) for b in r)
    assert sum(math.isfinite(b.decrease_ratio) for b in r) == len(r) - 1  # defined at every later step


def test_nan_next_to_a_fallback_after_a_reset_and_after_new_weights(cfg) -> None:
    from quadnmpc.pybind.controller import CController
    c = CController(cfg, "proposed")
    xr = np.concatenate([cfg.scenario.target, np.zeros(5)])
    x = np.concatenate([cfg.scenario.starts[1], np.zeros(5)])
    ratios, events = [], {5: "nan", 10: "reset", 15: "weights"}
    for k in range(20):
        event = events.get(k)
        if event == "reset":
            c.reset()
        elif event == "weights":
            q, r = c.weights
            c.set_weights(q * 1.5, r)
        meas = x.copy()
        if event == "nan":
            meas[0] = np.nan
        sol = c.solve(meas, xr)
        ratios.append(sol.decrease_ratio)
        x = c.dynamics(x, sol.u)
    undefined = {0, 5, 6, 10, 15}  # first, the fallback and the step after it, a reset, new weights
    for k, v in enumerate(ratios):
        assert math.isnan(v) == (k in undefined), (k, v)


def ok_share(result) -> float:
    """The share of the steps with a defined decrease ratio at which decrease_ok held."""
    defined = [b for b in result.records if math.isfinite(b.decrease_ratio)]
    return sum(b.decrease_ok for b in defined) / len(defined)


@pytest.mark.parametrize("controller", CONTROLLERS)
def test_the_monitor_is_quiet_on_a_nominal_flight_and_rings_on_a_failing_one(cfg, controller) -> None:
    """decrease_alpha's default (0 here: the numeric alpha_N of N = 20 is < 0) holds on >= 99 % of a
    nominal flight's steps; with every input one step late into a plant of 0.3 times the model's
    attitude gain the flight does not converge, and decrease_ok fails on many steps."""
    from quadnmpc.pybind.controller import CController
    c = CController(cfg, controller)
    assert c.options.decrease_alpha == 0.0
    x0 = np.concatenate([cfg.scenario.starts[0], np.zeros(5)])
    xr = np.concatenate([cfg.scenario.target, np.zeros(5)])
    nominal = run(cfg, c, Simulator(cfg, x0, PlantOptions()), xr, 8.0, None)
    failing = run(cfg, c, Simulator(cfg, x0, PlantOptions(delay=True, gain_scale=0.3)), xr, 8.0, None)
    assert failing.steps_within(cfg.scenario.tolerance) is None  # never within the 1 mm of convergence
    assert ok_share(nominal) >= 0.99 and ok_share(failing) < 0.9, (ok_share(nominal), ok_share(failing))
