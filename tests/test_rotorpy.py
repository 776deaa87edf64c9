"""RotorPy as a plant: the documented mapping between the model's coordinates and RotorPy's, its own
physics (hover holds, wind pushes, the attitude loop follows the command), short closed-loop flights
through the CLI (JSON keys, the bounds' warning, inputs within bounds), HIL lockstep equal to the
in-process flight, campaign axes, and the one-line errors. No torch is ever imported."""
from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from pathlib import Path

from quadnmpc.campaign.spec import load_spec
from quadnmpc.codegen.config import load
from quadnmpc.codegen.model import thrust_direction
from quadnmpc.flight.plant_factory import make_plant
from quadnmpc.flight.plants import PlantOptionError, PlantOptions
from quadnmpc.flight.rotorpy_plant import (attitude_quaternion, command, roll_pitch, thrust_limits,
                                           vehicle_params)
from scipy.spatial.transform import Rotation

from conftest import REPO, ensure_built

HB = REPO / "configs" / "rotorpy_hummingbird.toml"


@pytest.fixture(scope="module", autouse=True)
def built():
    ensure_built()


def quadnmpc(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "quadnmpc", *args], capture_output=True, text=True)


def options(**kw) -> PlantOptions:
    return PlantOptions(kind="rotorpy", dt=0.005, vehicle=kw.pop("vehicle", "hummingbird"), **kw)


def test_the_quaternion_is_the_models_rotation():
    """cmd_q's rotation has the model's thrust direction R e3, R = Rz(psi) Ry(theta) Rx(phi), and
    (phi, theta) come back from it; scalar last, as RotorPy writes it."""
    rng = np.random.default_rng(3)
    for phi, theta, psi in rng.uniform(-0.8, 0.8, size=(20, 3)):
        q = attitude_quaternion(phi, theta, psi)
        R = Rotation.from_quat(q).as_matrix()  # scipy and RotorPy: [i, j, k, w]
        np.testing.assert_allclose(R[:, 2], np.array(thrust_direction(phi, theta, psi)).ravel(), atol=1e-12)
        np.testing.assert_allclose(roll_pitch(q), (phi, theta), atol=1e-12)
    np.testing.assert_allclose(attitude_quaternion(0.0, 0.0, 0.0), [0, 0, 0, 1])


def test_thrust_is_mass_times_the_models_thrust():
    m = vehicle_params("crazyflie")["mass"]
    c = command(np.array([9.81, 0.1, -0.2]), m, 0.3)
    assert c["cmd_thrust"] == pytest.approx(m * 9.81)
    np.testing.assert_allclose(roll_pitch(c["cmd_q"]), (0.1, -0.2), atol=1e-12)
    assert thrust_limits("hummingbird") == pytest.approx((0.0, 4 * 5.57e-6 * 1500**2 / 0.5))


def test_rotorpys_physics_hover_wind_and_attitude():
    """The hover input holds the hummingbird still; a 3 m/s wind pushes it downwind (drag); a
    held pitch command is followed by RotorPy's attitude loop (steady gain 1)."""
    cfg = load(HB)
    x0 = np.r_[0.0, 0.0, 1.0, np.zeros(5)]
    hover = np.array([9.81, 0.0, 0.0])
    still = make_plant(cfg, x0, options())
    windy = make_plant(cfg, x0, options(wind=(3.0, 0.0, 0.0)))
    for _ in range(20):
        still.step(hover)
        windy.step(hover)
    assert np.linalg.norm(still.state - x0) < 1e-6
    assert windy.state[0] > 0.05 and windy.state[3] > 0.1
    tilted = make_plant(cfg, x0, options())
    for _ in range(20):
        tilted.step(np.array([9.81 / np.cos(0.1), 0.0, 0.1]))
    assert tilted.state[7] == pytest.approx(0.1, abs=1e-3) and tilted.state[3] > 0.5


def test_noise_is_measurement_noise_and_seeded():
    cfg = load(HB)
    x0 = np.r_[0.0, 0.0, 1.0, np.zeros(5)]
    a, b = (make_plant(cfg, x0, options(noise_std=0.01, seed=5)) for _ in range(2))
    clean = make_plant(cfg, x0, options())
    for p in (a, b, clean):
        p.step(np.array([9.81, 0.0, 0.0]))
    np.testing.assert_array_equal(a.state, b.state)
    assert 0 < np.abs(a.state - clean.state).max() < 0.1
    np.testing.assert_allclose(a.true["x"], clean.true["x"], atol=1e-12)  # the physics is not pushed


def test_gust_adds_rotorpys_sinusoid_to_the_constant_wind():
    cfg = load(HB)
    p = make_plant(cfg, np.zeros(8), options(wind=(1.0, 0.0, 0.0), gust="sinusoid",
                                             gust_amplitude=(2.0, 1.0, 0.0), gust_frequency=(0.5, 0.25, 0.0)))
    np.testing.assert_allclose(p.wind.update(0.5, np.zeros(3)), [1.0 + 2.0 * np.sin(np.pi / 2), np.sin(np.pi / 4), 0.0])


@pytest.mark.parametrize("kw,name", [
    ({"vehicle": "blimp"}, "vehicle"), ({"tau_scale": 1.2}, "tau_scale"), ({"disturbance": (0.3, 0.0, 0.0)}, "disturbance"),
    ({"gust": "dryden"}, "gust"), ({"wind": (float("nan"), 0.0, 0.0)}, "wind"), ({"dt": 0.003}, "dt"),
])
def test_bad_rotorpy_options(kw, name):
    cfg = load(HB)
    with pytest.raises(PlantOptionError, match=name):
        make_plant(cfg, np.zeros(8), PlantOptions(**{"kind": "rotorpy", "dt": 0.005, "vehicle": "hummingbird", **kw}))


def test_wind_needs_the_rotorpy_plant():
    with pytest.raises(PlantOptionError, match="wind: needs the rotorpy plant"):
        make_plant(load(), np.zeros(8), PlantOptions(kind="rk4", wind=(1.0, 0.0, 0.0)))


@pytest.mark.parametrize("args,name", [
    (["--plant", "rk4", "--vehicle", "crazyflie"], "vehicle"), (["--wind", "3", "0", "0"], "wind"),
    (["--plant", "rotorpy", "--tau-scale", "1.2"], "tau_scale"),
    # a flag the plant ignores is refused at its default value too
    (["--wind", "0", "0", "0"], "wind"), (["--plant", "rk4", "--vehicle", "hummingbird"], "vehicle"),
    (["--dt", "0.001"], "dt"), (["--plant", "rotorpy", "--gain-scale", "1"], "gain_scale"),
    (["--plant", "rotorpy", "--gust-frequency", "0.1", "0.2", "0"], "gust_frequency"),
])
def test_cli_errors_are_one_line(args, name, tmp_path):
    r = quadnmpc("run", "--tmax", "0.5", "--log", str(tmp_path / "x.mcap"), *args)
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert f"plant option {name}:" in r.stderr
    assert not (tmp_path / "x.mcap").exists()


def test_rotorpy_flight_json_and_log_summary(tmp_path):
    """A 2 s hummingbird flight in 3 m/s of wind: the JSON's new keys and the log summary's line."""
    log = tmp_path / "f.mcap"
    r = quadnmpc("run", "--config", str(HB), "--plant", "rotorpy", "--vehicle", "hummingbird", "--wind", "3", "0", "0",
                 "--start", "1.8", "1", "1", "--tmax", "2", "--json", "--log", str(log))
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["plant"] == "rotorpy" and out["steps"] == 40
    err = np.linalg.norm(np.array(out["x_final"][:3]) - [2, 1, 1])
    assert out["final_error_mm"] == pytest.approx(1e3 * err)
    assert 1.0 < out["offset_mm"] < 1000.0 and out["saturated_steps"] >= 0  # blown off, held within 1 m
    s = quadnmpc("log", "summary", str(log))
    assert s.returncode == 0 and f"final error {out['final_error_mm']:.2f} mm" in s.stdout
    assert f"offset (mean over the last 2 s) {out['offset_mm']:.2f} mm" in s.stdout


@pytest.mark.parametrize("controller", ["proposed", "terminal"])
def test_the_observer_holds_the_hummingbird_in_wind(controller, tmp_path):
    """docs/real_air.md's headline, flown: in 3 m/s of RotorPy wind the observer holds either
    controller on the target (0.03 / 0.00003 mm there; 310-480 mm off without it), every step
    solved. (Warm solves with kappa_sigma 1e3 held the proposed controller and lost the terminal
    one: every solve at max_iter from 0.55 s, 173 m off.)"""
    log = tmp_path / "w.mcap"
    r = quadnmpc("run", "--config", str(HB), "--plant", "rotorpy", "--vehicle", "hummingbird", "--wind", "3", "0", "0",
                 "--observer", "on", "--controller", controller, "--json", "--log", str(log))
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["steps"] == 400 and out["offset_mm"] < 0.1 and not out["held_at_bounds"]
    s = quadnmpc("log", "summary", "--json", str(log))
    assert json.loads(s.stdout)["fallbacks"] == 0


def test_wind_beyond_the_bounds_says_so_and_inputs_stay_within(tmp_path):
    """The paper's +-10 deg cannot hold the hummingbird in (5, 2, 0) m/s: one line on stderr, and
    every input the plant got was within the bounds."""
    from quadnmpc.logs.reader import read_run
    log = tmp_path / "w.mcap"
    r = quadnmpc("run", "--plant", "rotorpy", "--vehicle", "hummingbird", "--wind", "5", "2", "0", "--start", "0.1", "0", "1",
                 "--tmax", "3", "--json", "--log", str(log))
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["held_at_bounds"] and out["saturated_steps"] >= 40
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "bounds cannot hold" in lines[0]
    cfg = load()
    u = read_run(log).array("u")
    assert np.all(u >= np.array(cfg.bounds.u_min)) and np.all(u <= np.array(cfg.bounds.u_max))


def test_hil_lockstep_flies_the_in_process_flight(tmp_path):
    """quadnmpc hil in lockstep with the RotorPy plant is `quadnmpc run`'s flight, bit for bit."""
    common = ["--config", str(HB), "--plant", "rotorpy", "--wind", "2", "0", "0", "--start", "1.5", "1", "1",
              "--tmax", "1", "--json"]
    a = quadnmpc("run", *common, "--log", str(tmp_path / "a.mcap"))
    b = quadnmpc("hil", *common, "--log", str(tmp_path / "b.mcap"))
    assert a.returncode == 0 and b.returncode == 0, (a.stderr, b.stderr)
    ja, jb = json.loads(a.stdout), json.loads(b.stdout)
    assert ja["x_final"] == jb["x_final"] and ja["offset_mm"] == jb["offset_mm"]


def test_campaign_axes_vehicle_table_and_polar_wind(tmp_path):
    spec = tmp_path / "c" / "wind.toml"
    spec.parent.mkdir()
    spec.write_text(f"""
[campaign]
configs = {{ hummingbird = "{REPO}/configs/rotorpy_hummingbird.toml", crazyflie = "{REPO}/configs/rotorpy_crazyflie.toml" }}
controllers = ["proposed"]
[starts]
list = [[2.0, 1.0, 1.0]]
[plant]
kind = "rotorpy"
wind_speed = [0.0, 3.0]
wind_heading_deg = [0.0, 90.0]
gust = ["none", "sinusoid"]
""")
    cases = load_spec(spec).cases
    # 2 vehicles x (still air once + 3 m/s at 2 headings) x 2 gusts
    assert len(cases) == 2 * 3 * 2 and len({c.key for c in cases}) == len(cases)
    assert {(Path(c.config).stem, c.plant.vehicle) for c in cases} == {
        ("rotorpy_hummingbird", "hummingbird"), ("rotorpy_crazyflie", "crazyflie")}
    winds = {c.plant.wind for c in cases}
    assert winds == {(0.0, 0.0, 0.0), (3.0, 0.0, 0.0), (0.0, 3.0, 0.0)}
    assert all(c.plant.dt == 0.005 for c in cases)
    row = cases[-1].columns()
    assert {"vehicle", "wind_speed", "wind_heading_deg", "gust"} <= set(row)


def test_a_tiny_rotorpy_campaign(tmp_path, capsys):
    """Two one-second RotorPy flights on Dask: rows with the offset and the saturated steps."""
    from quadnmpc.campaign.runner import read_rows
    from quadnmpc.cli import main
    spec = tmp_path / "c" / "tiny.toml"
    spec.parent.mkdir()
    spec.write_text(f"""
[campaign]
configs = {{ hummingbird = "{REPO}/configs/rotorpy_hummingbird.toml" }}
controllers = ["proposed"]
[starts]
list = [[2.2, 1.0, 1.0]]
[plant]
kind = "rotorpy"
wind = [[0.0, 0.0, 0.0], [3.0, 0.0, 0.0]]
[stop]
tmax = 1.0
""")
    assert main(["campaign", str(spec), "--out", str(tmp_path / "out"), "--workers", "1", "--json"]) == 0
    o = json.loads(capsys.readouterr().out)
    assert (o["flown"], o["failed"]) == (2, 0)
    rows = sorted(read_rows(tmp_path / "out" / "runs.parquet"), key=lambda r: r["wind_speed"])
    assert [r["vehicle"] for r in rows] == ["hummingbird"] * 2 and rows[1]["wind_x"] == 3.0
    assert rows[0]["offset_mm"] < rows[1]["offset_mm"]  # downwind of the target, the wind holds it off


def test_torch_is_never_imported():
    code = ("import sys; import quadnmpc.flight.rotorpy_plant, quadnmpc.cli; "
            "print('torch' in sys.modules)")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.stdout.strip() == "False", r.stderr
