"""Parity of the C controller (libquadnmpc through pybind) with the casadi backend: the same first
control from several states, and the same closed loop on the Euler plant, for both controllers."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from conftest import assert_iterations_agree
from quadnmpc.codegen.config import DEFAULT_CONFIG, load
from quadnmpc.codegen.model import euler_function
from quadnmpc.codegen.reference import CasadiController
from conftest import ensure_built

CONTROLLERS = ("proposed", "terminal")
U_TOL = 1e-6


@pytest.fixture(scope="module")
def cfg():
    """The paper setting with a CPU-time budget no loaded test machine runs into: parity is about
    the arithmetic, and a timeout in one backend only would be a fallback in that one alone."""
    ensure_built()
    cfg = load(DEFAULT_CONFIG)
    return cfg.replace(solver=dataclasses.replace(cfg.solver, max_cpu_time=10.0))


def target(cfg) -> np.ndarray:
    return np.concatenate([cfg.scenario.target, np.zeros(5)])


def states(cfg) -> list[np.ndarray]:
    """The scenario's starts at rest, plus moving and tilted states (one beyond the attitude bound)."""
    xs = [np.concatenate([s, np.zeros(5)]) for s in cfg.scenario.starts]
    xs.append(np.array([0.5, -0.3, 1.2, 1.0, -0.5, 0.3, 0.2, -0.1]))
    xs.append(np.array([-1.0, 2.0, 0.5, -2.0, 0.0, 1.5, -0.4, 0.3]))
    xs.append(np.array([0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.2, 0.0]))  # roll 69 deg > 60 deg (X_0 unbounded)
    return xs


@pytest.mark.parametrize("controller", CONTROLLERS)
def test_first_control(cfg, controller) -> None:
    from quadnmpc.pybind.controller import CController
    py, c = CasadiController(cfg, controller), CController(cfg, controller)
    xr = target(cfg)
    for x0 in states(cfg):
        py.reset()
        c.reset()
        a, b = py.solve(x0, xr), c.solve(x0, xr)
        assert a.status == b.status == "ok", x0
        np.testing.assert_allclose(b.u, a.u, rtol=0, atol=U_TOL, err_msg=str(x0))
        np.testing.assert_allclose(b.value_function, a.value_function, rtol=1e-8)
        np.testing.assert_allclose(b.states, a.states, rtol=0, atol=1e-5)
        assert b.iterations == a.iterations
        assert b.ipopt_status == a.ipopt_status


@pytest.mark.parametrize("controller", CONTROLLERS)
def test_closed_loop(cfg, controller) -> None:
    """Two loops on the Euler plant (11), one per backend, compared step by step (warm starts,
    statuses and the applied inputs). The backends hand Ipopt the same functions with their
    entries in different orders (CasADi's nlpsol the upper triangle of the Hessian, the runtime the
    lower), so their iterates differ in the last bits."""
    from quadnmpc.pybind.controller import CController
    py, c = CasadiController(cfg, controller), CController(cfg, controller)
    plant = euler_function(cfg.airframe, cfg.delta)
    xr = target(cfg)
    x_py = x_c = np.concatenate([cfg.scenario.starts[0], np.zeros(5)])
    steps = int(round(8.0 / cfg.delta))
    worst, iterations = 0.0, ([], [])
    for k in range(steps):
        a, b = py.solve(x_py, xr), c.solve(x_c, xr)
        assert a.status == b.status, k
        iterations[0].append(a.iterations)
        iterations[1].append(b.iterations)
        worst = max(worst, float(np.max(np.abs(a.u - b.u))))
        assert worst <= U_TOL, (k, worst)
        x_py = np.array(plant(x_py, a.u)).ravel()
        x_c = np.array(plant(x_c, b.u)).ravel()
        np.testing.assert_allclose(x_c, x_py, rtol=0, atol=U_TOL)
    assert np.linalg.norm(x_c[:3] - xr[:3]) < 0.1  # on the way in after 8 s
    assert_iterations_agree(*iterations)


def test_closed_loop_with_a_fallback(cfg) -> None:
    """A bad measurement in the middle of a run: both backends apply the previous plan's next input
    and restart cold on the next step."""
    from quadnmpc.pybind.controller import CController
    py, c = CasadiController(cfg, "proposed"), CController(cfg, "proposed")
    plant = euler_function(cfg.airframe, cfg.delta)
    xr = target(cfg)
    x = np.concatenate([cfg.scenario.starts[1], np.zeros(5)])
    for k in range(30):
        meas = x.copy()
        if k in (10, 11):
            meas[2] = np.nan
        a, b = py.solve(meas, xr), c.solve(meas, xr)
        assert a.status == b.status and a.iterations == b.iterations, k
        assert a.consecutive_fallbacks == b.consecutive_fallbacks == (k - 9 if k in (10, 11) else 0), k
        np.testing.assert_allclose(b.u, a.u, rtol=0, atol=U_TOL)
        x = np.array(plant(x, a.u)).ravel()
