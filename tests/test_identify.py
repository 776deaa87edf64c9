"""`quadnmpc identify`: recovers a known attitude loop from an excitation flight (`run --excite`),
prints the keys and the [airframe] table it promises, and refuses a log it cannot identify from
in one line (exit 2)."""
from __future__ import annotations

import json
import subprocess
import sys
import tomllib

import numpy as np
import pytest

from quadnmpc.codegen.config import load
from quadnmpc.flight.identify import fit_axis, simulate

KEYS = ["tau_phi", "K_phi", "tau_theta", "K_theta", "fit_phi", "fit_theta", "samples"]


def quadnmpc(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "quadnmpc", *args], capture_output=True, text=True)


@pytest.fixture(scope="module")
def excited(tmp_path_factory):
    """An excitation flight on the RK4 plant whose loop is 1.3x slower and 0.9x as strong as the model's."""
    log = tmp_path_factory.mktemp("identify") / "excite.mcap"
    r = quadnmpc("run", "--plant", "rk4", "--tau-scale", "1.3", "--gain-scale", "0.9", "--excite", "6",
                 "--start", "0", "0", "1", "--tmax", "12", "--log", str(log), "--json")
    assert r.returncode == 0, r.stderr
    return log


def test_recovers_a_known_rk4_plant_to_2_percent(excited):
    r = quadnmpc("identify", str(excited), "--json")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert list(out) == KEYS
    a = load().airframe
    truth = {"tau_phi": 1.3 * a.tau_phi, "K_phi": 0.9 * a.K_phi, "tau_theta": 1.3 * a.tau_theta, "K_theta": 0.9 * a.K_theta}
    for k, v in truth.items():
        assert out[k] == pytest.approx(v, rel=0.02), k
    assert out["fit_phi"] > 95 and out["fit_theta"] > 95 and out["samples"] == 239


def test_toml_is_an_airframe_table(excited):
    r = quadnmpc("identify", str(excited), "--toml")
    assert r.returncode == 0, r.stderr
    table = tomllib.loads(r.stdout)["airframe"]
    assert set(table) == {"tau_phi", "K_phi", "tau_theta", "K_theta"}
    assert "fit" in r.stdout and "held-out" in r.stdout
    human = quadnmpc("identify", str(excited))
    assert "roll" in human.stdout and "pitch" in human.stdout and "held out" in human.stdout


def test_output_error_beats_the_one_step_fit_on_a_second_order_loop():
    """A critically damped second-order loop (RotorPy's kind), sampled at 50 ms: the output-error K
    is nearer its true steady gain 1 than the equation-error K, and the held-out fit is reported."""
    delta, wn = 0.05, 23.0
    rng = np.random.default_rng(1)
    u = np.repeat(rng.choice([-0.1, 0.1], size=60), rng.integers(3, 20, size=60))[:600]
    x, v, y = 0.0, 0.0, [0.0]
    h = 1e-3
    for uk in u:
        for _ in range(int(delta / h)):
            v += h * (wn**2 * (uk - x) - 2 * wn * v)
            x += h * v
        y.append(x)
    f = fit_axis(u, np.array(y), delta)
    assert abs(f.K - 1) < abs(f.equation_error[1] - 1) and abs(f.K - 1) < 0.05
    assert 80 < f.fit_percent < 100
    np.testing.assert_allclose(simulate(0.1, 2.0, np.ones(200), 0.0, delta)[-1], 2.0, rtol=1e-9)


def test_bad_logs_are_one_line_exit_2(tmp_path):
    not_a_log = tmp_path / "x.mcap"
    not_a_log.write_bytes(b"not an mcap file")
    short, still = tmp_path / "short.mcap", tmp_path / "still.mcap"
    assert quadnmpc("run", "--excite", "5", "--start", "0", "0", "1", "--tmax", "1", "--log", str(short)).returncode == 0
    # a hover at the target on the Euler plant: the commands never move
    assert quadnmpc("run", "--start", "0", "0", "1.01", "--tmax", "3", "--log", str(still)).returncode == 0
    for path, words in ((not_a_log, ""), (tmp_path / "missing.mcap", ""), (short, "too short"),
                        (still, "no excitation")):
        r = quadnmpc("identify", str(path), "--json")
        lines = r.stderr.strip().splitlines()
        assert r.returncode == 2 and len(lines) == 1 and words in lines[0], r.stderr
        assert r.stdout == ""
