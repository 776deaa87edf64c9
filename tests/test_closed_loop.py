"""Section IV's run with the casadi backend: both controllers reach 1 mm from 2-3 m away."""
from __future__ import annotations

import numpy as np
import pytest

from quadnmpc.flight.closed_loop import run
from quadnmpc.codegen.reference import CasadiController
from quadnmpc.flight.plants import PlantOptionError, PlantOptions, Simulator


@pytest.mark.parametrize("controller", ["proposed", "terminal"])
@pytest.mark.parametrize("start", [[2.0, 1.0, 2.0], [-1.5, 2.0, 0.0]])
def test_reaches_1_mm_and_value_function_decreases(cfg, x_ref, controller, start):
    x0 = np.zeros(8)
    x0[:3] = start
    assert 2.0 <= np.linalg.norm(x0 - x_ref) <= 3.0
    result = run(cfg, CasadiController(cfg, controller), Simulator(cfg, x0), x_ref, 30.0, 1e-3)
    assert result.converged and np.linalg.norm(result.x_final - x_ref) <= 1e-3
    assert all(r.status == "ok" for r in result.records)
    if controller == "proposed":
        assert result.metrics.value_monotone
    u = np.array([r.u for r in result.records])
    assert np.all(u >= np.array(cfg.bounds.u_min) - 1e-9) and np.all(u <= np.array(cfg.bounds.u_max) + 1e-9)


def test_euler_plant_is_the_prediction_model(cfg, x_ref):
    """The plan's second node is where the Euler plant goes: the controller predicts it exactly."""
    x0 = np.zeros(8)
    x0[:3] = [1.0, 0.0, 1.5]
    ctl, plant = CasadiController(cfg, "proposed"), Simulator(cfg, x0)
    sol = ctl.solve(x0, x_ref)
    np.testing.assert_allclose(plant.step(sol.u), sol.states[1], atol=1e-8)


def test_rk4_plant_with_mismatch_still_converges(cfg, x_ref):
    x0 = np.zeros(8)
    x0[:3] = [1.0, -1.0, 2.0]
    opts = PlantOptions(kind="rk4", tau_scale=1.2, gain_scale=0.8)
    result = run(cfg, CasadiController(cfg, "proposed"), Simulator(cfg, x0, opts), x_ref, 30.0, 1e-3)
    assert result.converged


def test_fallback_before_any_plan_is_hover_within_bounds(cfg, x_ref):
    ctl = CasadiController(cfg, "proposed")
    sol = ctl.solve(np.full(8, np.nan), x_ref)
    assert sol.status == "bad_input"
    np.testing.assert_allclose(sol.u, [cfg.airframe.g, 0.0, 0.0])


@pytest.mark.parametrize("field,value", [("tau_scale", 0.0), ("gain_scale", 20.0), ("dt", -1e-3),
                                         ("dt", 0.06), ("noise_std", -1.0), ("kind", "ode45")])
def test_plant_options_out_of_range(cfg, field, value):
    with pytest.raises(PlantOptionError, match=field):
        Simulator(cfg, np.zeros(8), PlantOptions(**{field: value}))


def test_rk4_step_must_divide_delta(cfg):
    with pytest.raises(PlantOptionError, match="dt"):
        Simulator(cfg, np.zeros(8), PlantOptions(kind="rk4", dt=0.03))


@pytest.mark.parametrize("kw,message", [
    ({"dt": 0.003}, "dt: the euler plant steps .11. at delta"),
    ({"kind": "rk4", "gust_amplitude": (1.0, 1.0, 1.0)}, "gust_amplitude: applies to the sinusoid gust only"),
    ({"gust_frequency": (1.0, 1.0, 1.0)}, "gust_frequency: applies to the sinusoid gust only"),
])
def test_an_option_the_plant_would_ignore_is_refused(cfg, kw, message):
    with pytest.raises(PlantOptionError, match=message):
        Simulator(cfg, np.zeros(8), PlantOptions(**kw))


def test_disturbance_and_delay_change_the_flight(cfg, x_ref):
    x0 = np.zeros(8)
    x0[:3] = [0.5, 0.0, 1.0]
    u = np.array([cfg.airframe.g, 0.0, 0.0])
    pushed = Simulator(cfg, x0, PlantOptions(disturbance=(1.0, 0.0, 0.0)))
    pushed.step(u)
    pushed.step(u)
    assert pushed.state[3] == pytest.approx(2 * cfg.delta * 1.0)
    late = Simulator(cfg, x0, PlantOptions(delay=True))
    late.step(np.array([15.0, 0.0, 0.0]))
    assert late.state[5] == pytest.approx(0.0, abs=1e-12)  # the first step applied the hover input
    late.step(u)
    assert late.state[5] > 0
