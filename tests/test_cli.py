"""The command line: JSON contracts and usage errors (exit 2, one line)."""
from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from quadnmpc.codegen.certificate import MIN_HORIZON, growth_bound, performance_index
from quadnmpc.logs.reader import read_run


def quadnmpc(*args: str, env: dict[str, str] | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "quadnmpc", *args], capture_output=True, text=True,
                          env=None if env is None else {**os.environ, **env})


def test_certificate_json_keys_and_flags():
    r = quadnmpc("certificate", "--json", "--rho", "2", "--lambda", "20", "--horizon", "8")
    assert r.returncode == 0
    c = json.loads(r.stdout)
    for key in ("delta", "sigma", "lambda", "rho", "horizon", "gamma", "alpha_N", "stabilizing_horizon",
                "weights_ok", "weight_limits"):
        assert key in c
    assert c["rho"] == 2 and c["horizon"] == 8 and len(c["gamma"]) == 8
    assert set(c["weight_limits"]) == {"r1", "r2", "r3"}
    # the smallest N >= 4 with alpha_N > 0 for these flags, by the definition (8)
    sh = c["stabilizing_horizon"]
    gamma = growth_bound(sh, c["delta"], c["sigma"], c["lambda"], c["rho"])
    assert performance_index(gamma) > 0
    assert all(performance_index(gamma[:n]) <= 0 for n in range(MIN_HORIZON, sh))


def test_certificate_human_output():
    r = quadnmpc("certificate")
    assert r.returncode == 0 and "alpha_N" in r.stdout and "stabilizing horizon" in r.stdout


@pytest.mark.parametrize("args", [
    ["certificate", "--horizon", "1"],
    ["certificate", "--sigma", "-1"],
    ["certificate", "--delta", "0"],
    ["run", "--backend", "casadi", "--start", "nan", "0", "1"],
    ["run", "--backend", "casadi", "--x0", "0", "0", "1", "0", "0", "inf", "0", "0"],
    ["run", "--backend", "casadi", "--tau-scale", "0"],
    ["run", "--backend", "casadi", "--tmax", "-1"],
    ["run", "--max-cpu-time", "0"],
    ["track", "--max-cpu-time", "nan"],
    ["hil", "--max-cpu-time", "-1"],
])
def test_bad_input_exits_2_with_one_line(args, tmp_path):
    flies = args[0] in ("run", "track", "hil")
    r = quadnmpc(*args, "--log", str(tmp_path / "x.mcap")) if flies else quadnmpc(*args)
    assert r.returncode == 2, r.stderr
    assert r.stderr.startswith("quadnmpc: error:") and r.stderr.count("\n") == 1
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("args,prog", [
    (["frobnicate"], "quadnmpc"), ([], "quadnmpc"), (["run", "--controller", "lqr"], "quadnmpc run"),
    (["run", "--start", "1", "2"], "quadnmpc run"), (["run", "--weights", "1", "2"], "quadnmpc run"),
    (["certificate", "--rho", "two"], "quadnmpc certificate"), (["log", "summary"], "quadnmpc log summary"),
])
def test_usage_errors_are_one_line_exit_2(args, prog):
    """argparse's own errors too: one line naming the command and where its help is, no usage dump."""
    r = quadnmpc(*args)
    assert r.returncode == 2 and r.stdout == ""
    assert r.stderr.count("\n") == 1 and r.stderr.startswith(f"{prog}: error: "), r.stderr
    assert r.stderr.rstrip().endswith(f"(see {prog} -h)")


@pytest.mark.parametrize("backend", ["c", "casadi"])
def test_max_cpu_time_is_every_solves_budget(backend, tmp_path):
    """--max-cpu-time replaces the config's [solver] budget for the flight (no codegen: the variant
    stays valid): out of any solve's reach, every step is a fallback on its CPU budget, and the log
    records the budget flown."""
    log = tmp_path / "x.mcap"
    r = quadnmpc("run", "--backend", backend, "--max-cpu-time", "1e-9", "--tmax", "0.5", "--log", str(log), "--json")
    assert r.returncode == 0, r.stderr
    run = read_run(log)
    assert len(run.steps) == 10 and {s["status"] for s in run.steps} == {"fallback_cpu_time"}
    assert json.loads(run.run["config"])["solver"]["max_cpu_time"] == 1e-9


def test_an_excitation_flight_says_nothing_of_v_n_or_9(tmp_path):
    """`run --excite` solves no OCP: its text and its log summary leave out V_N, (9) and fallbacks."""
    log = tmp_path / "excite.mcap"
    run = quadnmpc("run", "--excite", "5", "--tmax", "1", "--log", str(log))
    summary = quadnmpc("log", "summary", str(log))
    assert run.returncode == summary.returncode == 0, run.stderr + summary.stderr
    for text in (run.stdout, summary.stdout):
        assert "excite backend" in text and "E (RMS position error)" in text
        assert "V_N" not in text and "(9)" not in text and "fallbacks" not in text


def test_an_excitation_flight_needs_no_c_library(tmp_path):
    """A pilot solves no OCP: `run --excite` flies with a library that lacks the variant, or none."""
    log = tmp_path / "excite.mcap"
    r = quadnmpc("run", "--excite", "5", "--tmax", "1", "--log", str(log),
                 env={"QUADNMPC_BUILD": str(tmp_path / "none")})
    assert r.returncode == 0, r.stderr
    assert len(read_run(log).steps) == 20


def test_a_missing_library_gives_one_fix(tmp_path):
    """QUADNMPC_BUILD naming no build: one line whose one fix is to build there (not also `make build`)."""
    build = tmp_path / "none"
    r = quadnmpc("run", "--log", str(tmp_path / "x.mcap"), env={"QUADNMPC_BUILD": str(build)})
    assert r.returncode == 2 and r.stderr.startswith("quadnmpc: error:") and r.stderr.count("\n") == 1, r.stderr
    assert r.stderr.count("run `") == 1 and f"run `quadnmpc build --generated DIR --out {build}`" in r.stderr
    assert "make build" not in r.stderr and list(tmp_path.iterdir()) == []


def test_configs_copies_the_shipped_configs_for_the_documented_commands(tmp_path, monkeypatch, capsys):
    """Outside the checkout the documented commands name configs/... : `configs --copy configs`
    makes that folder, campaign specs included (their configs are relative to them), and refuses
    to overwrite anything, in one line."""
    from quadnmpc.campaign.spec import load_spec
    from quadnmpc.cli import main
    from quadnmpc.codegen.config import SHIPPED_CONFIGS, load
    monkeypatch.chdir(tmp_path)
    assert main(["configs", "--copy", "configs"]) == 0
    copied = sorted(p.relative_to(tmp_path / "configs") for p in (tmp_path / "configs").rglob("*"))
    shipped = sorted(p.relative_to(SHIPPED_CONFIGS) for p in SHIPPED_CONFIGS.rglob("*") if p.suffix == ".toml"
                     or p.is_dir())
    assert copied == shipped and (tmp_path / "configs" / "campaigns" / "smoke.toml").is_file()
    assert load("configs/paper.toml").digest == load(SHIPPED_CONFIGS / "paper.toml").digest
    assert load_spec("configs/campaigns/smoke.toml").cases
    capsys.readouterr()
    for target in ("configs", "configs/paper.toml/x"):
        with pytest.raises(SystemExit) as e:
            main(["configs", "--copy", target])
        err = capsys.readouterr().err
        assert e.value.code == 2 and err.count("\n") == 1 and err.startswith("quadnmpc: error: --copy")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["configs"]  # no temporary folder left
