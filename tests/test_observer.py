"""The disturbance observer and the offset-free targets (docs/observer.md): a constant disturbance on
the RK4 plant leaves tens of mm without the observer and well under 1 mm with it, in both backends
alike; qn_set_disturbance, bad measurements, the bound of the estimate and the reset."""
from __future__ import annotations

import dataclasses

import casadi as ca
import numpy as np
import pytest

from quadnmpc.codegen.config import DEFAULT_CONFIG, load
from quadnmpc.codegen.model import equilibrium
from quadnmpc.codegen.reference import CasadiController
from quadnmpc.flight.closed_loop import hover_reference, run
from quadnmpc.flight.plants import PlantOptions, Simulator
from quadnmpc.pybind.build_ffi import ensure_built

CONTROLLERS = ("proposed", "terminal")
TARGET = (0.0, 0.0, 1.0)
WIND = (0.3, -0.2, 0.1)  # m/s^2, within what +-10 deg commands hold


@pytest.fixture(scope="module")
def cfg():
    """The paper setting with a CPU-time budget no loaded machine runs into (arithmetic, not speed)."""
    ensure_built()
    cfg = load(DEFAULT_CONFIG)
    return cfg.replace(solver=dataclasses.replace(cfg.solver, max_cpu_time=10.0))


def c_controller(cfg, controller: str, observer: bool):
    from quadnmpc.pybind.controller import CController
    return CController(cfg, controller, disturbance_observer=observer)


def offset_mm(cfg, ctl, disturbance=WIND, tmax: float = 8.0) -> float:
    """Mean distance to the target over the last 2 s of a hover at the target under a constant
    disturbance on the RK4 plant (model (10), 1 ms steps)."""
    x0 = np.concatenate([TARGET, np.zeros(5)])
    plant = Simulator(cfg, x0, PlantOptions(kind="rk4", disturbance=disturbance))
    r = run(cfg, ctl, plant, hover_reference(TARGET), tmax, None)
    assert r.fallbacks == 0
    last = int(round(2.0 / cfg.delta))
    return 1e3 * float(np.mean(r.position_errors[-last:]))


@pytest.mark.parametrize("controller", CONTROLLERS)
def test_the_observer_removes_the_offset_of_a_constant_disturbance(cfg, controller) -> None:
    without = offset_mm(cfg, c_controller(cfg, controller, False))
    with_observer = c_controller(cfg, controller, True)
    offset = offset_mm(cfg, with_observer)
    assert without > 20.0, without
    assert offset < 1.0, (offset, without)
    # the estimate is the plant's disturbance
    sol = with_observer.solve(np.concatenate([TARGET, np.zeros(5)]), hover_reference(TARGET))
    np.testing.assert_allclose(sol.disturbance, WIND, atol=0.01)


@pytest.mark.parametrize("controller", CONTROLLERS)
def test_c_and_casadi_run_the_same_observer(cfg, controller) -> None:
    """One closed loop per backend on the RK4 plant with a disturbance, from off the target: the
    inputs, the estimates and the states agree to 1e-9 at every step."""
    py = CasadiController(cfg, controller, disturbance_observer=True)
    c = c_controller(cfg, controller, True)
    x0 = np.array([0.5, -0.3, 1.2, 0.0, 0.0, 0.0, 0.0, 0.0])
    opts = PlantOptions(kind="rk4", disturbance=WIND)
    plant_py, plant_c = Simulator(cfg, x0, opts), Simulator(cfg, x0, opts)
    xr = hover_reference(TARGET)
    for k in range(60):
        a, b = py.solve(plant_py.state, xr), c.solve(plant_c.state, xr)
        assert a.status == b.status == "ok", k
        np.testing.assert_allclose(b.u, a.u, rtol=0, atol=1e-9, err_msg=str(k))
        np.testing.assert_allclose(b.disturbance, a.disturbance, rtol=0, atol=1e-9, err_msg=str(k))
        plant_py.step(a.u)
        plant_c.step(b.u)
        np.testing.assert_allclose(plant_c.state, plant_py.state, rtol=0, atol=1e-9, err_msg=str(k))
    assert np.linalg.norm(b.disturbance - WIND) < 0.05  # it has found the disturbance


@pytest.mark.parametrize("backend", ["c", "casadi"])
def test_a_known_disturbance_set_by_firmware(cfg, backend) -> None:
    """Observer off, the true d set from outside: offset-free too; a NaN d is refused and changes nothing."""
    ctl = c_controller(cfg, "terminal", False) if backend == "c" else \
        CasadiController(cfg, "terminal", disturbance_observer=False)
    ctl.set_disturbance(WIND)
    x0 = np.concatenate([TARGET, np.zeros(5)])
    sol = ctl.solve(x0, hover_reference(TARGET))
    np.testing.assert_array_equal(sol.disturbance, WIND)
    for bad in ([np.nan, 0.0, 0.0], [0.0, np.inf, 0.0]):
        with pytest.raises(ValueError):
            ctl.set_disturbance(bad)
        np.testing.assert_array_equal(ctl.solve(x0, hover_reference(TARGET)).disturbance, WIND)
    ctl.reset()  # the reset forgets it
    np.testing.assert_array_equal(ctl.solve(x0, hover_reference(TARGET)).disturbance, np.zeros(3))


def equilibrium_of(cfg, d) -> tuple[float, float, float]:
    T, phi, theta = equilibrium(ca.DM(d), cfg.airframe)
    return float(T), float(phi), float(theta)


@pytest.mark.parametrize("backend", ["c", "casadi"])
def test_the_estimate_is_bounded_by_the_input_bounds(cfg, backend) -> None:
    """A wind beyond what +-10 deg commands hold: the estimate stops where the equilibrium attitude
    reaches K times the command bound, and every input stays within bounds. A set d beyond the
    thrust bound is bounded the same way."""
    make = (lambda obs: c_controller(cfg, "proposed", obs)) if backend == "c" else \
        (lambda obs: CasadiController(cfg, "proposed", disturbance_observer=obs))
    pitch_limit = cfg.airframe.K_theta * np.radians(cfg.bounds.pitch_cmd_deg[1])
    ctl = make(True)
    x0 = np.concatenate([TARGET, np.zeros(5)])
    plant = Simulator(cfg, x0, PlantOptions(kind="rk4", disturbance=(4.0, 0.0, 0.0)))
    r = run(cfg, ctl, plant, hover_reference(TARGET), 3.0, None)
    u = np.array([s.u for s in r.records])
    assert np.all(u >= np.array(cfg.bounds.u_min)) and np.all(u <= np.array(cfg.bounds.u_max))
    d = ctl.solve(plant.state, hover_reference(TARGET)).disturbance
    T, phi, theta = equilibrium_of(cfg, d)
    assert theta == pytest.approx(-pitch_limit, abs=1e-12) and d[0] > 1.0
    firmware = make(False)
    firmware.set_disturbance([0.0, 0.0, -20.0])  # would need 29.8 m/s^2 of thrust
    d = firmware.solve(x0, hover_reference(TARGET)).disturbance
    assert equilibrium_of(cfg, d)[0] == pytest.approx(cfg.bounds.thrust[1], abs=1e-12)


@pytest.mark.parametrize("backend", ["c", "casadi"])
def test_a_bad_measurement_leaves_the_estimate(cfg, backend) -> None:
    ctl = c_controller(cfg, "proposed", True) if backend == "c" else \
        CasadiController(cfg, "proposed", disturbance_observer=True)
    x0 = np.concatenate([TARGET, np.zeros(5)])
    plant = Simulator(cfg, x0, PlantOptions(kind="rk4", disturbance=WIND))
    xr = hover_reference(TARGET)
    for _ in range(40):
        plant.step(ctl.solve(plant.state, xr).u)
    before = ctl.solve(plant.state, xr)
    plant.step(before.u)
    for bad in (np.nan, np.inf):
        meas = plant.state.copy()
        meas[4] = bad
        sol = ctl.solve(meas, xr)
        assert sol.status == "bad_input"
        np.testing.assert_array_equal(sol.disturbance, before.disturbance)
        assert np.all(sol.u >= np.array(cfg.bounds.u_min)) and np.all(sol.u <= np.array(cfg.bounds.u_max))
        plant.step(sol.u)
    after = ctl.solve(plant.state, xr)  # restarts p^, v^ from this measurement: d^ carries on
    assert after.status == "ok"
    np.testing.assert_array_equal(after.disturbance, before.disturbance)
    ctl.reset()
    np.testing.assert_array_equal(ctl.solve(plant.state, xr).disturbance, np.zeros(3))


def test_the_observer_is_switched_at_run_time(cfg) -> None:
    ctl = c_controller(cfg, "terminal", False)
    assert not ctl.options.disturbance_observer  # the paper config's [observer] default
    ctl.set_options(disturbance_observer=True)
    assert ctl.options.disturbance_observer
    assert offset_mm(cfg, ctl) < 1.0
