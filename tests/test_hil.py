"""Hardware-in-the-loop style: the C library that flies (through pybind) in closed loop against the
Python plants, every run logged to MCAP and read back."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from quadnmpc.flight.closed_loop import hover_reference, run
from quadnmpc.codegen.config import DEFAULT_CONFIG, load
from quadnmpc.flight.fly import fly
from quadnmpc.cli.log_report import summary
from quadnmpc.logs.reader import read_run
from quadnmpc.flight.plants import PlantOptions, Simulator
from conftest import ensure_built
from quadnmpc.pybind.controller import CController


@pytest.fixture(scope="module")
def cfg():
    """The paper setting; a CPU-time budget that a loaded CI machine does not run into, so that the
    test is about the closed loop, not about the machine's load (bench-bounded measures that)."""
    ensure_built()
    cfg = load(DEFAULT_CONFIG)
    return cfg.replace(solver=dataclasses.replace(cfg.solver, max_cpu_time=10.0))


def start(position: tuple[float, ...]) -> np.ndarray:
    x0 = np.zeros(8)
    x0[:3] = position
    return x0


@pytest.mark.parametrize("controller", ["proposed", "terminal"])
@pytest.mark.parametrize("i", [0, 3, 5])  # S1, S4, S6: near, low and far
def test_c_library_converges_and_the_log_replays_the_euler_plant(cfg, tmp_path, controller, i):
    x_ref = hover_reference(cfg.scenario.target)
    result, path = fly(cfg, controller, "c", start(cfg.scenario.starts[i]), x_ref, cfg.scenario.tmax,
                       cfg.scenario.tolerance, PlantOptions(), tmp_path / "run.mcap", progress=False)
    assert result.converged and np.linalg.norm(result.x_final - x_ref) <= cfg.scenario.tolerance
    assert result.metrics.value_monotone
    steps = read_run(path).steps
    assert len(steps) == result.metrics.steps
    # Every logged step is the Euler model (11) of the one before, as the library itself computes it.
    ctl = CController(cfg, controller)
    for a, b in zip(steps, steps[1:]):
        np.testing.assert_allclose(b["x"], ctl.dynamics(a["x"], a["u"]), rtol=0, atol=1e-12)
        assert np.all(a["u"] >= cfg.bounds.u_min) and np.all(a["u"] <= cfg.bounds.u_max)
    np.testing.assert_allclose(ctl.dynamics(steps[-1]["x"], steps[-1]["u"]), result.x_final, atol=1e-12)
    s = summary(path)
    for key, value in result.metrics.as_json().items():
        assert s[key] == pytest.approx(value), key


@pytest.mark.parametrize("controller", ["proposed", "terminal"])
def test_c_library_on_the_rk4_plant_with_mismatch_noise_and_delay(cfg, controller):
    """The vehicle is not the model: 20 % slower attitude loop, 10 % weaker gains, state noise and
    every input one step late. Every solve still succeeds and the vehicle holds near the target."""
    opts = PlantOptions(kind="rk4", tau_scale=1.2, gain_scale=0.9, noise_std=1e-4, seed=7, delay=True)
    x_ref = hover_reference(cfg.scenario.target)
    result = run(cfg, CController(cfg, controller), Simulator(cfg, start(cfg.scenario.starts[0]), opts),
                 x_ref, 20.0, None)
    assert all(r.status == "ok" for r in result.records)
    assert np.linalg.norm(result.x_final[:3] - x_ref[:3]) < 0.02


def test_a_constant_push_leaves_an_offset_downwind(cfg):
    """No integral action in either OCP: a constant 0.3 m/s^2 push along x settles to an offset along
    +x, small against the 2.4 m the vehicle flew."""
    opts = PlantOptions(kind="rk4", disturbance=(0.3, 0.0, 0.0))
    x_ref = hover_reference(cfg.scenario.target)
    result = run(cfg, CController(cfg, "proposed"), Simulator(cfg, start(cfg.scenario.starts[0]), opts),
                 x_ref, 20.0, None)
    offset = result.x_final[:3] - x_ref[:3]
    assert 0.01 < offset[0] < 0.1 and abs(offset[1]) < 0.01 and abs(offset[2]) < 0.02
    assert np.linalg.norm(result.x_final[3:6]) < 0.01  # settled, not drifting
