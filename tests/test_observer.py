"""The disturbance observer and the offset-free targets (docs/observer.md): a constant disturbance on
the RK4 plant leaves tens of mm without the observer and well under 1 mm with it, in both backends
alike; qn_set_disturbance, bad measurements, the bound of the estimate and the reset."""
from __future__ import annotations

import dataclasses
import json

import casadi as ca
import numpy as np
import pytest

from quadnmpc.codegen.config import DEFAULT_CONFIG, load
from quadnmpc.codegen.model import equilibrium
from quadnmpc.codegen.reference import CasadiController
from quadnmpc.flight.closed_loop import hover_reference, run
from quadnmpc.flight.plants import PlantOptions, Simulator
from conftest import ensure_built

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
    opts = PlantOptions(kind="rk4", disturbance=WIND, gain_scale=0.95)  # b too: the attitude gain unlike the model's
    plant_py, plant_c = Simulator(cfg, x0, opts), Simulator(cfg, x0, opts)
    xr = hover_reference(TARGET)
    for k in range(60):
        a, b = py.solve(plant_py.state, xr), c.solve(plant_c.state, xr)
        assert a.status == b.status == "ok", k
        np.testing.assert_allclose(b.u, a.u, rtol=0, atol=1e-9, err_msg=str(k))
        np.testing.assert_allclose(b.disturbance, a.disturbance, rtol=0, atol=1e-9, err_msg=str(k))
        np.testing.assert_allclose(b.attitude_bias, a.attitude_bias, rtol=0, atol=1e-9, err_msg=str(k))
        plant_py.step(a.u)
        plant_c.step(b.u)
        np.testing.assert_allclose(plant_c.state, plant_py.state, rtol=0, atol=1e-9, err_msg=str(k))
    assert np.linalg.norm(b.disturbance - WIND) < 0.05  # it has found the disturbance
    assert np.all(np.abs(b.attitude_bias) > 1e-4)       # and the attitude's mismatch


@pytest.mark.parametrize("controller", CONTROLLERS)
def test_the_attitude_bias_removes_the_offset_of_an_attitude_gain_mismatch(cfg, controller) -> None:
    """The vehicle's attitude loop holds 0.9 K u, the model's K u (an identified K 10 % too large), under
    a disturbance that tilts it by 6 deg: d alone leaves a steady offset (the model commands the tilt
    through the wrong K and the cost trades position against the attitude error); the estimated
    attitude bias b = 0.9 K u - K u explains the mismatch, and the offset goes."""
    wind, gain = (1.0, -0.5, 0.0), 0.9
    x0 = np.concatenate([TARGET, np.zeros(5)])
    without_b = cfg.replace(observer=dataclasses.replace(cfg.observer, attitude_bias_rate=1e-12,
                                                         initial_attitude_bias_std=1e-12))
    offsets, last = {}, {}
    for name, setting, ctl in (("d only", without_b, CasadiController(without_b, controller, disturbance_observer=True)),
                               ("d and b", cfg, c_controller(cfg, controller, True))):
        plant = Simulator(setting, x0, PlantOptions(kind="rk4", disturbance=wind, gain_scale=gain))
        r = run(setting, ctl, plant, hover_reference(TARGET), 10.0, None)
        assert r.fallbacks == 0
        offsets[name] = 1e3 * float(np.mean(r.position_errors[-int(round(2.0 / cfg.delta)):]))
        last[name] = r.records[-1]
    assert offsets["d only"] > 4.0 and offsets["d and b"] < 1.0, offsets
    # b is the mismatch at the equilibrium attitude: what the loop holds minus K u = att / 0.9
    _, phi, theta = equilibrium_of(cfg, wind)
    np.testing.assert_allclose(last["d and b"].attitude_bias, np.array([phi, theta]) * (1 - 1 / gain), rtol=0.02)
    assert np.all(np.abs(last["d only"].attitude_bias) < 1e-9)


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


def test_the_estimate_follows_the_input_bounds_in_force(cfg) -> None:
    """qn_set_input_bounds narrows the pitch commands to +-5 deg: a d set before is bounded again at
    once, and the observer's estimate stays where the narrowed commands hold the equilibrium."""
    x0, xr = np.concatenate([TARGET, np.zeros(5)]), hover_reference(TARGET)
    lo, hi = (np.array(b, float) for b in (cfg.bounds.u_min, cfg.bounds.u_max))
    lo[2], hi[2] = np.radians([-5.0, 5.0])
    firmware = c_controller(cfg, "proposed", False)
    firmware.set_disturbance([2.0, 0.0, 0.0])  # beyond the +-10 deg commands already
    wide = equilibrium_of(cfg, firmware.solve(x0, xr).disturbance)[2]
    assert wide == pytest.approx(-cfg.airframe.K_theta * np.radians(cfg.bounds.pitch_cmd_deg[1]), abs=1e-12)
    firmware.set_input_bounds(lo, hi)
    narrow = equilibrium_of(cfg, firmware.solve(x0, xr).disturbance)[2]
    assert narrow == pytest.approx(cfg.airframe.K_theta * lo[2], abs=1e-12)
    observer = c_controller(cfg, "proposed", True)
    observer.set_input_bounds(lo, hi)
    plant = Simulator(cfg, x0, PlantOptions(kind="rk4", disturbance=(2.0, 0.0, 0.0)))
    r = run(cfg, observer, plant, xr, 3.0, None)
    u = np.array([s.u for s in r.records])
    assert np.all(u >= lo) and np.all(u <= hi)
    last = r.records[-1]
    theta = equilibrium_of(cfg, last.disturbance)[2]
    assert theta == pytest.approx(cfg.airframe.K_theta * lo[2] + last.attitude_bias[1], abs=1e-12)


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


@pytest.mark.parametrize("backend", ["c", "casadi"])
@pytest.mark.parametrize("jump", [1e3, 1e300])
def test_an_outlier_measurement_leaves_the_estimate(cfg, backend, jump) -> None:
    """One finite measurement far from where the filter predicts the vehicle (a glitch of the state
    estimate, x off by `jump` m) restarts the filter instead of updating it: d^ is the same at that
    step and the next (the good measurement restarts it again), and the hover holds. Without the
    gate d^ ran to its bound and the vehicle 245 mm off."""
    ctl = c_controller(cfg, "proposed", True) if backend == "c" else \
        CasadiController(cfg, "proposed", disturbance_observer=True)
    plant = Simulator(cfg, np.concatenate([TARGET, np.zeros(5)]), PlantOptions(kind="rk4", disturbance=WIND))
    xr = hover_reference(TARGET)
    for _ in range(60):
        plant.step(ctl.solve(plant.state, xr).u)
    before = ctl.solve(plant.state, xr)
    plant.step(before.u)
    meas = plant.state.copy()
    meas[0] += jump
    sol = ctl.solve(meas, xr)
    np.testing.assert_array_equal(sol.disturbance, before.disturbance)
    assert np.all(sol.u >= np.array(cfg.bounds.u_min)) and np.all(sol.u <= np.array(cfg.bounds.u_max))
    plant.step(sol.u)
    after = ctl.solve(plant.state, xr)
    np.testing.assert_array_equal(after.disturbance, before.disturbance)
    plant.step(after.u)
    for _ in range(100):
        s = ctl.solve(plant.state, xr)
        assert np.max(np.abs(s.disturbance - before.disturbance)) < 1e-3
        assert np.linalg.norm(plant.state[:3] - np.array(TARGET)) < 0.005
        plant.step(s.u)


def test_the_observer_is_switched_at_run_time(cfg) -> None:
    ctl = c_controller(cfg, "terminal", False)
    assert not ctl.options.disturbance_observer  # the paper config's [observer] default
    ctl.set_options(disturbance_observer=True)
    assert ctl.options.disturbance_observer
    assert offset_mm(cfg, ctl) < 1.0


def test_tracking_under_a_disturbance(cfg) -> None:
    """qn_solve_tracking: d shifts the input reference of every node, so a circle flown under a
    constant disturbance keeps the error of the undisturbed flight instead of an offset."""
    from quadnmpc.flight.track import Curve
    curve = Curve("circle", 1.0, 8.0)
    errors = {}
    for observer in (False, True):
        ctl = c_controller(cfg, "terminal", observer)
        plant = Simulator(cfg, curve.reference(0.0), PlantOptions(kind="rk4", disturbance=WIND))
        r = run(cfg, ctl, plant, curve.reference, 2 * curve.period, None)
        settled = [e for s, e in zip(r.records, r.position_errors) if s.t >= curve.period]
        errors[observer] = 1e3 * float(np.sqrt(np.mean(np.square(settled))))
    assert errors[True] < 0.5 * errors[False], errors


def test_the_cli_switches_it_and_says_what_it_estimated(tmp_path, capsys) -> None:
    """`run --observer on|off`: the JSON's `disturbance` is the last estimate, /control/step carries
    it at every step, `log summary` prints it."""
    from quadnmpc.cli import main
    from quadnmpc.cli.log_report import summary
    from quadnmpc.logs.reader import read_run
    ensure_built()
    out = {}
    for mode in ("off", "on"):
        log = tmp_path / f"{mode}.mcap"
        argv = ["run", "--controller", "terminal", "--plant", "rk4", "--disturbance", *map(str, WIND),
                "--start", "0.05", "0", "1", "--tmax", "4", "--observer", mode, "--log", str(log), "--json"]
        assert main(argv) == 0
        out[mode] = json.loads(capsys.readouterr().out)
        assert out[mode]["observer"] == mode
        steps = read_run(log).steps
        np.testing.assert_allclose(steps[-1]["disturbance"], out[mode]["disturbance"], rtol=0, atol=0)
        assert summary(log)["disturbance"] == out[mode]["disturbance"]
    assert out["off"]["disturbance"] == [0.0, 0.0, 0.0]
    np.testing.assert_allclose(out["on"]["disturbance"], WIND, atol=0.02)
    assert main(["log", "summary", str(tmp_path / "on.mcap")]) == 0
    assert "disturbance estimate at the last step: (0.3" in capsys.readouterr().out


def test_a_campaign_sweeps_the_observer(tmp_path, capsys) -> None:
    from quadnmpc.campaign.spec import load_spec
    from quadnmpc.cli import main
    spec = tmp_path / "obs.toml"
    spec.write_text(f'[campaign]\nconfigs = ["{DEFAULT_CONFIG}"]\ncontrollers = ["terminal"]\n'
                    'observer = [false, true]\n[starts]\nlist = [[0.05, 0.0, 1.0]]\n'
                    f'[plant]\nkind = "rk4"\ndisturbance = [{list(WIND)}]\n[stop]\ntmax = 6.0\n')
    assert [c.observer for c in load_spec(spec).cases] == [False, True]
    assert main(["campaign", str(spec), "--out", str(tmp_path / "out"), "--workers", "1", "--json"]) == 0
    capsys.readouterr()
    from quadnmpc.campaign.runner import RESULTS, read_rows
    rows = {r["observer"]: r for r in read_rows(tmp_path / "out" / RESULTS)}
    assert not rows["off"]["converged"] and rows["off"]["final_error_mm"] > 20.0
    assert rows["on"]["final_error_mm"] < 1.0, rows["on"]
