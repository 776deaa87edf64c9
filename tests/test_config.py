"""Bad configurations: each a one-line error naming the file and the key, exit code 2, nothing written."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from quadnmpc.codegen import config

PAPER = config.DEFAULT_CONFIG.read_text()

# (what the user wrote wrong, text replaced in paper.toml, what the message must name)
BAD = [
    ("unknown key", ("horizon = 20", "horizon = 20\nhorizn = 3"), "[mpc] horizn"),
    ("unknown section", ("[bounds]", "[bound]\nx = 1\n[bounds]"), "bound"),
    ("missing value", ("tau_phi = 0.0914    # s", ""), "[airframe] tau_phi"),
    ("negative time constant", ("tau_theta = 0.0984", "tau_theta = -0.0984"), "[airframe] tau_theta"),
    ("negative weight", ("R = [0.014, 1.5, 1.2]", "R = [0.014, -1.5, 1.2]"), "[weights] R"),
    ("too few weights", ("R = [0.014, 1.5, 1.2]", "R = [0.014, 1.5]"), "[weights] R"),
    ("N < 2", ("horizon = 20", "horizon = 1"), "[mpc] horizon"),
    ("N not an integer", ("horizon = 20", "horizon = 20.5"), "[mpc] horizon"),
    ("inverted bounds", ("thrust = [5.0, 15.0]", "thrust = [15.0, 5.0]"), "[bounds] thrust"),
    ("thrust below hover", ("thrust = [5.0, 15.0]", "thrust = [5.0, 9.5]"), "[bounds] thrust"),
    ("commands without 0", ("roll_cmd_deg = [-10.0, 10.0]", "roll_cmd_deg = [2.0, 15.0]"), "[bounds] roll_cmd_deg"),
    ("delta = 0", ("delta = 0.05", "delta = 0.0"), "[mpc] delta"),
    ("negative delta", ("delta = 0.05", "delta = -0.05"), "[mpc] delta"),
    ("wrong type", ("delta = 0.05", 'delta = "fast"'), "[mpc] delta"),
    ("unknown controller", ('controller = "proposed"', 'controller = "lqr"'), "controller"),
    ("rho < 1", ("rho = 1 ", "rho = 0 "), "[certificate] rho"),
    ("not TOML", ("[mpc]", "[mpc"), "not valid TOML"),
]


def write(tmp_path: Path, old: str, new: str) -> Path:
    assert old in PAPER, old
    p = tmp_path / "bad.toml"
    p.write_text(PAPER.replace(old, new, 1))
    return p


@pytest.mark.parametrize("what,edit,key", BAD, ids=[b[0] for b in BAD])
def test_load_rejects(tmp_path, what, edit, key):
    p = write(tmp_path, *edit)
    with pytest.raises(config.ConfigError) as e:
        config.load(p)
    msg = str(e.value)
    assert "\n" not in msg and str(p) in msg and key in msg


@pytest.mark.parametrize("what,edit,key", BAD[:4] + BAD[6:7], ids=[b[0] for b in BAD[:4] + BAD[6:7]])
def test_cli_exits_2_with_one_line_and_writes_nothing(tmp_path, what, edit, key):
    p = write(tmp_path, *edit)
    log = tmp_path / "out" / "run.mcap"
    r = subprocess.run([sys.executable, "-m", "quadnmpc", "run", "--config", str(p), "--backend", "casadi",
                        "--log", str(log)], capture_output=True, text=True)
    assert r.returncode == 2
    assert r.stderr.count("\n") == 1 and key in r.stderr and r.stderr.startswith("quadnmpc: error:")
    assert not (tmp_path / "out").exists()


def test_missing_file_is_one_line(tmp_path):
    with pytest.raises(config.ConfigError, match="no such file"):
        config.load(tmp_path / "nope.toml")


def test_overrides_are_validated_like_the_file():
    with pytest.raises(config.ConfigError, match=r"\[mpc\] horizon"):
        config.load(None, {"mpc.horizon": 1})
    assert config.load(None, {"mpc.horizon": 30}).horizon == 30


def test_digest_changes_with_the_ocp_not_with_the_scenario(cfg):
    assert cfg.replace(horizon=21).digest != cfg.digest
    assert cfg.replace(controller="terminal").digest == cfg.digest
