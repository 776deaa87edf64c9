"""Bad input at the command line (issue 6, item 7): the cases tests/test_config.py and
tests/test_cli.py leave out. Every one is a one-line error ("quadnmpc: error: ..." naming what is
wrong), exit code 2, and nothing written: no log, no generated directory, no plot.

Table-driven: each bad config goes through every command that reads a config (run, codegen,
certificate); codegen also refuses a horizon below the stabilizing horizon without
--allow-unstable, and leaves an existing output directory as it was.
"""
from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from quadnmpc.cli import main
from quadnmpc.codegen import config
from quadnmpc.codegen.certificate import certify

PAPER = config.DEFAULT_CONFIG.read_text()
CERTIFICATE_SECTION = PAPER[PAPER.index("[certificate]"):PAPER.index("[solver]")]
SOLVER_SECTION = PAPER[PAPER.index("[solver]"):PAPER.index("[scenario]")]

# (what is wrong, (text in paper.toml, replacement) or several such pairs, what the message must name)
BAD_CONFIGS = [
    # wrong types
    ("horizon is a bool", ("horizon = 20", "horizon = true"), "[mpc] horizon"),
    ("horizon is a string", ("horizon = 20", 'horizon = "20"'), "[mpc] horizon"),
    ("Q is a number", ("Q = [80.0, 80.0, 120.0, 80.0, 80.0, 100.0, 10.0, 10.0]", "Q = 80.0"), "[weights] Q"),
    ("R entry is a string", ("R = [0.014, 1.5, 1.2]", 'R = [0.014, "1.5", 1.2]'), "[weights] R"),
    ("bound is a table", ("thrust = [5.0, 15.0]", "thrust = {lo = 5.0, hi = 15.0}"), "[bounds] thrust"),
    ("controller is a number", ('controller = "proposed"', "controller = 1"), "controller"),
    ("section is a value", ((SOLVER_SECTION, ""), ('controller = "proposed"', 'controller = "proposed"\nsolver = 3')),
     "[solver]: must be a table"),
    ("max_iter is a float", ("max_iter = 100", "max_iter = 100.0"), "[solver] max_iter"),
    ("tol is NaN", ("tol = 1e-8", "tol = nan"), "[solver] tol"),
    ("delta is inf", ("delta = 0.05", "delta = inf"), "[mpc] delta"),
    ("start has two coordinates", ("[2.0, 1.0, 2.0],", "[2.0, 1.0],"), "[scenario] starts"),
    # missing keys and sections
    ("missing horizon", ("horizon = 20        # N, as in Kamel et al. 2017", ""), "[mpc] horizon"),
    ("missing Q", ("Q = [80.0, 80.0, 120.0, 80.0, 80.0, 100.0, 10.0, 10.0]", ""), "[weights] Q"),
    ("missing thrust bound", ("thrust = [5.0, 15.0]", ""), "[bounds] thrust"),
    ("missing section", (CERTIFICATE_SECTION, ""), "[certificate]: missing section"),
    # unknown controller
    ("unknown controller", ('controller = "proposed"', 'controller = "mpc"'), "controller"),
    ("controller in the wrong case", ('controller = "proposed"', 'controller = "Proposed"'), "controller"),
    # negative weights
    ("negative Q", ("Q = [80.0, 80.0, 120.0, 80.0", "Q = [80.0, -80.0, 120.0, 80.0"), "[weights] Q"),
    ("negative R", ("R = [0.014, 1.5, 1.2]", "R = [-0.014, 1.5, 1.2]"), "[weights] R"),
    ("negative sigma", ("sigma = 0.0025", "sigma = -0.0025"), "[certificate] sigma"),
    # the runtime's solver options
    ("negative deadline", ("print_level = 0\n", "print_level = 0\ndeadline_s = -0.01\n"), "[solver] deadline_s"),
    # what qn_set_weights and qn_create refuse (issue 20): Q[0] = 0 used to crash numpy's DARE
    ("zero Q", ("Q = [80.0, 80.0, 120.0, 80.0", "Q = [0.0, 80.0, 120.0, 80.0"), "[weights] Q: entry 0"),
    ("zero R", ("R = [0.014, 1.5, 1.2]", "R = [0.014, 0.0, 1.2]"), "[weights] R: entry 1"),
    ("print level 10", ("print_level = 0", "print_level = 10"), "[solver] print_level: must be an integer in 0..9"),
    ("negative max_iter", ("max_iter = 100", "max_iter = -1"), "[solver] max_iter"),
    ("decrease_alpha above 1", ("print_level = 0\n", "print_level = 0\ndecrease_alpha = 1.5\n"),
     "[solver] decrease_alpha: must be a number <= 1"),
    ("name not a C identifier", ('controller = "proposed"', 'name = "my-cf"\ncontroller = "proposed"'),
     "name: must be a C identifier"),
    ("unknown linear solver", ('linear_solver = "ldl"', 'linear_solver = "ma57"'), "[solver] linear_solver"),
]

COMMANDS = ["run", "codegen", "certificate"]


def write(tmp_path: Path, edit: tuple, name: str = "bad.toml") -> Path:
    text = PAPER
    for old, new in edit if isinstance(edit[0], tuple) else (edit,):
        assert old in text, old
        text = text.replace(old, new, 1)
    p = tmp_path / name
    p.write_text(text)
    return p


def args_for(command: str, cfg: Path, out: Path) -> list[str]:
    """The command with outputs under `out` (which must stay absent)."""
    if command == "run":
        return ["run", "--config", str(cfg), "--backend", "casadi", "--log", str(out / "run.mcap")]
    if command == "codegen":
        return ["codegen", "--config", str(cfg), "--out", str(out / "generated")]
    return ["certificate", "--config", str(cfg)]


def fails_in_one_line(capsys, argv: list[str]) -> str:
    with pytest.raises(SystemExit) as e:
        main(argv)
    out = capsys.readouterr()
    assert e.value.code == 2, out.err
    assert out.err.startswith("quadnmpc: error: ") and out.err.count("\n") == 1, out.err
    assert "Traceback" not in out.err and out.out == ""
    return out.err


@pytest.mark.parametrize("command", COMMANDS)
@pytest.mark.parametrize("what,edit,key", BAD_CONFIGS, ids=[b[0] for b in BAD_CONFIGS])
def test_bad_config_is_one_line_exit_2_nothing_written(tmp_path, capsys, command, what, edit, key):
    cfg = write(tmp_path, edit)
    out = tmp_path / "out"
    err = fails_in_one_line(capsys, args_for(command, cfg, out))
    assert key in err and str(cfg) in err, err
    assert not out.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.toml"]


@pytest.mark.parametrize("what,content", [
    ("empty file", b""),
    ("not UTF-8", b"controller = \"\xff\xfe\"\n"),
    ("only one section", b"[mpc]\ndelta = 0.05\nhorizon = 20\n"),
])
@pytest.mark.parametrize("command", COMMANDS)
def test_unreadable_configs(tmp_path, capsys, command, what, content):
    cfg = tmp_path / "bad.toml"
    cfg.write_bytes(content)
    out = tmp_path / "out"
    assert str(cfg) in fails_in_one_line(capsys, args_for(command, cfg, out))
    assert not out.exists()


@pytest.mark.parametrize("command", COMMANDS)
def test_config_that_is_a_directory_or_a_bad_file_name(tmp_path, capsys, command):
    d = tmp_path / "dir.toml"
    d.mkdir()
    fails_in_one_line(capsys, args_for(command, d, tmp_path / "out"))
    spaced = tmp_path / "my config.toml"
    shutil.copy(config.DEFAULT_CONFIG, spaced)
    assert "C identifier" in fails_in_one_line(capsys, args_for(command, spaced, tmp_path / "out"))
    assert not (tmp_path / "out").exists()


def test_codegen_refuses_every_horizon_below_the_stabilizing_horizon(tmp_path, capsys):
    """N from 2 (the smallest the config accepts) to one below the stabilizing horizon of the paper
    setting: refused without --allow-unstable, and an existing generated directory stays as it was."""
    sh = certify(config.load()).stabilizing_horizon
    assert sh is not None and sh > 2
    gen = tmp_path / "generated"
    gen.mkdir()
    (gen / "manifest.json").write_text("{}\n")  # looks like codegen's own output: it would be replaced
    (gen / "qn_problem_x.c").write_text("/* previous output */\n")
    before = {p.name: p.read_bytes() for p in gen.iterdir()}
    for n in range(2, sh):
        cfg = write(tmp_path, ("horizon = 20", f"horizon = {n}"), name=f"short{n}.toml")
        err = fails_in_one_line(capsys, ["codegen", "--config", str(cfg), "--out", str(gen)])
        assert f"horizon N = {n} is below the stabilizing horizon {sh}" in err and "--allow-unstable" in err
        # one bad config among good ones refuses the whole run
        err = fails_in_one_line(capsys, ["codegen", "--config", str(config.DEFAULT_CONFIG), "--config", str(cfg),
                                         "--out", str(gen)])
        assert f"horizon N = {n}" in err
    assert {p.name: p.read_bytes() for p in gen.iterdir()} == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["generated"] + sorted(
        f"short{n}.toml" for n in range(2, sh))


@pytest.mark.parametrize("args", [
    ["run", "--backend", "casadi", "--tmax", "nan"],
    ["run", "--backend", "casadi", "--tmax", "inf"],
    ["run", "--backend", "casadi", "--target", "0", "inf", "1"],
    ["run", "--backend", "casadi", "--disturbance", "nan", "0", "0"],
    ["run", "--backend", "casadi", "--noise-std", "-1"],
    ["run", "--backend", "casadi", "--gain-scale", "-1"],
    ["run", "--backend", "casadi", "--plant", "rk4", "--dt", "0"],
    ["run", "--backend", "casadi", "--plant", "rk4", "--gust-amplitude", "1", "1", "1"],  # no --gust sinusoid
    ["run", "--backend", "casadi", "--gust-frequency", "1", "1", "1"],
    ["run", "--backend", "casadi", "--dt", "0.003"],  # the euler plant steps at delta
    ["run", "--backend", "casadi", "--start", "1e400", "0", "1"],
])
def test_bad_run_flags_are_one_line_exit_2_and_write_no_log(tmp_path, capsys, args):
    log = tmp_path / "out" / "run.mcap"
    fails_in_one_line(capsys, [*args, "--log", str(log)])
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("args", [
    ["run", "--x0", "0", "0", "1", "0", "0", "0", "0"],     # 7 values for 8
    ["run", "--backend", "fortran"],
    ["run", "--plant", "wind"],
    ["certificate", "--horizon", "2.5"],
    ["codegen", "--out"],
    ["log", "summary"],
])
def test_argparse_errors_exit_2_without_traceback(capsys, args):
    with pytest.raises(SystemExit) as e:
        main(args)
    err = capsys.readouterr().err
    assert e.value.code == 2 and "error:" in err and "Traceback" not in err


@pytest.mark.parametrize("args,complaint", [
    (["run", "--log", ""], "not a file name"),
    (["track", "--laps", "2", "--log", ""], "not a file name"),
    (["track", "--laps", "2", "--period", "0.01"], "at least two sampling intervals"),
])
def test_a_log_that_is_no_file_and_a_lap_shorter_than_the_sampling(tmp_path, capsys, monkeypatch, args, complaint):
    """An empty --log and a lap shorter than two sampling intervals (no step of the settled laps to
    measure) were tracebacks, the second after writing its log; one line now, nothing written."""
    monkeypatch.chdir(tmp_path)
    assert complaint in fails_in_one_line(capsys, args)
    assert list(tmp_path.iterdir()) == []


def test_the_paper_certificate_needs_four_steps() -> None:
    """The paper's maneuver needs N >= 4: at N = 3 its (25) gives alpha_N > 0, which is no
    stability verdict (the JSON said stable, the stabilizing horizon 4)."""
    cfg = config.load(config.DEFAULT_CONFIG, {"mpc.horizon": 3})
    v = certify(cfg)
    assert v.alpha_N > 0 and v.stabilizing_horizon == 4 and not v.stable
    assert certify(config.load(config.DEFAULT_CONFIG, {"mpc.horizon": 4})).stable
