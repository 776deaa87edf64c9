"""quadnmpc.cli.log_report and `quadnmpc log`: metrics and plots from the file alone, errors in one line."""
from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from test_mcap_log import RECORDS, corrupted, record

from quadnmpc.cli import main
from quadnmpc.flight.closed_loop import RunResult, StepRecord
from quadnmpc.flight.excite import EXCITATION
from quadnmpc.codegen.certificate import decrease_alpha
from quadnmpc.codegen.config import load
from quadnmpc.codegen.model import euler_function
from quadnmpc.cli.log_report import plot, summary
from quadnmpc.logs.writer import RunLog, part_path
from quadnmpc.logs.reader import read_run
from quadnmpc.logs.recovery import recover
from quadnmpc.flight.fly import result_record
from quadnmpc.logs.schema import LogError, jsonable
from quadnmpc.flight.metrics import run_metrics

METRIC_KEYS = ("steps", "converged", "rms_mm", "ta_ms", "tma_ms", "value_monotone")


def near_target(k: int, offset: float) -> StepRecord:
    """A step of a run that has almost arrived: position error `offset` m along x."""
    rec = record(k)
    x = rec.x_ref.copy()
    x[0] += offset
    return StepRecord(**{**rec.__dict__, "x": x})


def meta(tolerance: str = "0.001") -> dict[str, str]:
    return {"controller": "proposed", "backend": "c", "tolerance": tolerance}


def logged(path: Path, records: list[StepRecord], converged: bool) -> Path:
    """A finished log with the closed loop's result record."""
    result = RunResult("proposed", "c", list(records), converged, records[-1].x)
    with RunLog(path, meta()) as log:
        for r in records:
            log.write_step(r)
        return log.finish(result_record(result))


def interrupted(path: Path, records: list[StepRecord], tolerance: str = "0.001") -> Path:
    """A log closed by Ctrl-C: no closed-loop result, converged must come from the states."""
    with pytest.raises(KeyboardInterrupt):
        with RunLog(path, meta(tolerance)) as log:
            for r in records:
                log.write_step(r)
            raise KeyboardInterrupt
    return part_path(path)


def test_summary_equals_run_metrics_on_the_same_data(tmp_path):
    result = RunResult("proposed", "c", list(RECORDS), True, RECORDS[-1].x)
    s = summary(logged(tmp_path / "run.mcap", RECORDS, True))
    expected = result.metrics.as_json()
    for key in METRIC_KEYS:
        assert s[key] == expected[key], key
    direct = run_metrics(np.array([r.x for r in RECORDS]), np.array([r.x_ref for r in RECORDS]),
                         [r.solve_time_s for r in RECORDS], [r.value_function for r in RECORDS], True)
    assert s["rms_mm"] == direct.rms_mm and s["tma_ms"] == direct.tma_ms
    assert s["lyapunov_ok"] is result.lyapunov_ok is False  # RECORDS[2] violates (9)
    assert s["value_monotone"] is False  # RECORDS[2] has V_N = NaN
    assert (s["status"], s["controller"], s["backend"]) == ("finished", "proposed", "c")


def test_summary_of_a_clean_run(tmp_path):
    records = [record(k) for k in range(10)]
    s = summary(logged(tmp_path / "run.mcap", records, False))
    assert s["value_monotone"] is True and s["lyapunov_ok"] is True and s["converged"] is False
    assert s["steps"] == 10


def test_summary_counts_fallbacks_and_the_longest_run_of_them(tmp_path):
    """The fallback steps (solution.is_fallback of their status) and consecutive_fallbacks as the
    controller reported it on /control/step, read back from the file."""
    counts = [0, 1, 2, 3, 0, 0, 1, 0]
    records = [StepRecord(**{**record(k).__dict__, "consecutive_fallbacks": n,
                             "status": "fallback_max_iter" if n else "ok"}) for k, n in enumerate(counts)]
    path = logged(tmp_path / "run.mcap", records, False)
    assert [s["consecutive_fallbacks"] for s in read_run(path).steps] == counts
    s = summary(path)
    assert (s["fallbacks"], s["max_consecutive_fallbacks"]) == (4, 3)
    assert summary(logged(tmp_path / "clean.mcap", [record(k) for k in range(4)], False))["fallbacks"] == 0


def test_excitation_steps_are_no_fallbacks(tmp_path):
    """A pilot's steps (`run --excite`, status excitation) solve no OCP but fall back on nothing:
    the log summary and the closed loop count none, as consecutive_fallbacks (0) says."""
    records = [StepRecord(**{**record(k).__dict__, "status": EXCITATION}) for k in range(6)]
    s = summary(logged(tmp_path / "excite.mcap", records, False))
    assert (s["fallbacks"], s["max_consecutive_fallbacks"]) == (0, 0)
    assert RunResult("proposed", "excite", records, False, records[-1].x).fallbacks == 0


def test_without_a_result_converged_is_the_last_state_within_the_tolerance(tmp_path):
    records = [near_target(k, 0.1 / (k + 1)) for k in range(5)] + [near_target(5, 0.0005)]
    part = interrupted(tmp_path / "a.mcap", records)
    s = summary(part)
    assert s["status"] == "interrupted" and s["converged"] is True
    assert summary(interrupted(tmp_path / "b.mcap", records, tolerance="0.0001"))["converged"] is False
    assert summary(interrupted(tmp_path / "c.mcap", records, tolerance="None"))["converged"] is False


def test_summary_reports_a_recovered_run(tmp_path):
    path = logged(tmp_path / "run.mcap", RECORDS, True)
    cut = tmp_path / "cut.mcap.part"
    cut.write_bytes(path.read_bytes()[: path.stat().st_size // 2])
    assert main(["log", "recover", str(cut)]) == 0
    s = summary(tmp_path / "cut-recovered.mcap")
    assert s["status"] == "recovered" and 0 < s["steps"] < len(RECORDS)


def test_plot_writes_a_png(tmp_path):
    out = plot(logged(tmp_path / "run.mcap", RECORDS, True), tmp_path / "run.png")
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and out.stat().st_size > 20_000


def test_plot_of_a_run_without_steps_is_an_error(tmp_path):
    with pytest.raises(LogError, match="no steps"):
        plot(interrupted(tmp_path / "run.mcap", []), tmp_path / "run.png")


def cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "quadnmpc", *args], capture_output=True, text=True)


def test_cli_summary_json_is_the_summary(tmp_path):
    path = logged(tmp_path / "run.mcap", RECORDS, True)
    r = cli("log", "summary", str(path), "--json")
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout) == jsonable(summary(path))  # NaN is null in JSON



def test_cli_summary_for_people(tmp_path, capsys):
    assert main(["log", "summary", str(logged(tmp_path / "run.mcap", RECORDS, True))]) == 0
    out = capsys.readouterr().out
    assert "(finished)" in out and "converged in 30 steps" in out and "(9) held at every step: no" in out


def test_cli_summary_names_the_bar_of_decrease_ok(tmp_path, capsys):
    """decrease_ok is the ratio against decrease_alpha (the `run` record's), not alpha_N: the text
    names that bar and its value; a log from before the field names the bar alone."""
    with RunLog(tmp_path / "run.mcap", {**meta(), "decrease_alpha": "0.5"}) as log:
        for r in RECORDS:
            log.write_step(r)
        path = log.finish({"converged": "true"})
    assert main(["log", "summary", str(path)]) == 0
    out = capsys.readouterr().out
    assert "decrease ratio of (9): >= decrease_alpha (0.5) at " in out and "alpha_N" not in out
    assert summary(path)["decrease_alpha"] == 0.5
    assert main(["log", "summary", str(logged(tmp_path / "older.mcap", RECORDS, True))]) == 0
    assert "decrease ratio of (9): >= decrease_alpha at " in capsys.readouterr().out


def test_cli_summary_json_stays_json_without_steps(tmp_path, capsys):
    assert main(["log", "summary", str(interrupted(tmp_path / "run.mcap", [])), "--json"]) == 0
    s = json.loads(capsys.readouterr().out, parse_constant=pytest.fail)  # NaN is not JSON: null
    assert s["steps"] == 0 and s["rms_mm"] is None and s["status"] == "interrupted"


def test_cli_recover_and_plot(tmp_path, capsys):
    path = logged(tmp_path / "run.mcap", RECORDS, True)
    assert main(["log", "recover", str(path), "--out", str(tmp_path / "copy.mcap")]) == 0
    assert "30 steps" in capsys.readouterr().out and len(read_run(tmp_path / "copy.mcap").steps) == 30
    assert main(["log", "plot", str(tmp_path / "copy.mcap"), "--out", str(tmp_path / "copy.png")]) == 0
    assert (tmp_path / "copy.png").stat().st_size > 0


def assert_one_line_error(r: subprocess.CompletedProcess) -> None:
    assert r.returncode == 2, r.stderr
    assert r.stderr.startswith("quadnmpc: error: ") and r.stderr.count("\n") == 1 and r.stdout == ""


def fails_in_one_line(capsys, *args: str) -> str:
    """`quadnmpc ARGS` in this process: exit 2 and one line on stderr; returns the line."""
    with pytest.raises(SystemExit) as e:
        main(list(args))
    out = capsys.readouterr()
    assert e.value.code == 2 and out.out == ""
    assert out.err.startswith("quadnmpc: error: ") and out.err.count("\n") == 1
    return out.err


@pytest.mark.parametrize("action", ["summary", "recover", "plot"])
def test_cli_corrupted_or_missing_files_exit_2_with_one_line(tmp_path, capsys, action):
    files = corrupted(tmp_path)
    extra = ["--out", str(tmp_path / "x.png")] if action == "plot" else []
    for path in [*files.values(), tmp_path / "missing.mcap"]:
        if not (action == "recover" and path == files["flipped byte"]):  # a prefix of it is salvageable
            assert str(path) in fails_in_one_line(capsys, "log", action, str(path), *extra)
    assert not (tmp_path / "x.png").exists() and not list(tmp_path.glob("*-recovered.mcap"))
    assert_one_line_error(cli("log", action, str(files["random bytes"]), *extra))  # no traceback, for real


def test_cli_unwritable_outputs_exit_2_with_one_line(tmp_path, capsys):
    path = logged(tmp_path / "run.mcap", RECORDS, True)
    (tmp_path / "file").write_text("x")
    fails_in_one_line(capsys, "log", "plot", str(path), "--out", str(tmp_path / "file" / "run.png"))
    fails_in_one_line(capsys, "log", "recover", str(path), "--out", str(tmp_path / "file" / "run.mcap"))
    assert "never overwrites" in fails_in_one_line(capsys, "log", "recover", str(path), "--out", str(path))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file", "run.mcap"]


def test_cli_summary_of_a_truncated_file_points_at_recover(tmp_path, capsys):
    path = logged(tmp_path / "run.mcap", RECORDS, True)
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(path.read_bytes()[:-100])
    assert f"quadnmpc log recover {cut}" in fails_in_one_line(capsys, "log", "summary", str(cut))


def start_run(log: Path, backend: str = "casadi") -> subprocess.Popen:
    """A long `quadnmpc run` (Euler plant, 40 m to fly), returned once a simulated second of it is
    on disk."""
    p = subprocess.Popen([sys.executable, "-m", "quadnmpc", "run", "--backend", backend, "--plant", "euler",
                          "--start", "40", "0", "1", "--tmax", "60", "--log", str(log)],
                         stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    snapshot = log.with_name("snapshot.mcap.part")
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and p.poll() is None:
        if part_path(log).exists():
            snapshot.write_bytes(part_path(log).read_bytes())
            try:
                if recover(snapshot, log.with_name("snapshot.mcap"))[1] > 20:
                    return p
            except LogError:  # caught between creating the file and writing its header
                pass
        time.sleep(0.05)
    p.kill()
    raise AssertionError("the run wrote no simulated second of steps")


def assert_euler_flight(path: Path, cfg) -> int:
    """The steps are 0..n-1 and each state is f_delta (11) of the one before."""
    steps = read_run(path).steps
    f = euler_function(cfg.airframe, cfg.delta)
    assert [s["k"] for s in steps] == list(range(len(steps)))
    for a, b in zip(steps, steps[1:]):
        np.testing.assert_allclose(b["x"], np.ravel(f(a["x"], a["u"]).full()), atol=1e-12)
    return len(steps)


def test_a_killed_quadnmpc_run_is_salvaged_by_log_recover(tmp_path, cfg):
    log = tmp_path / "run.mcap"
    p = start_run(log)
    p.send_signal(signal.SIGKILL)
    p.wait(10)
    r = cli("log", "recover", str(part_path(log)))
    assert r.returncode == 0, r.stderr
    salvaged = tmp_path / "run-recovered.mcap"
    assert assert_euler_flight(salvaged, cfg) > 20
    s = json.loads(cli("log", "summary", str(salvaged), "--json").stdout)
    assert s["status"] == "recovered" and s["controller"] == "proposed" and s["backend"] == "casadi"
    assert json.loads(read_run(salvaged).run["config"])["delta"] == cfg.delta


@pytest.mark.parametrize("backend", ["c", "casadi"])
def test_sigterm_leaves_an_interrupted_but_complete_part(tmp_path, cfg, backend):
    # The run stops between steps (a signal inside a CasADi solve would be swallowed by its Ipopt
    # interface), with exit code 128 + SIGTERM and the steps flown in a finished .part.
    log = tmp_path / "run.mcap"
    p = start_run(log, backend)
    p.send_signal(signal.SIGTERM)
    p.wait(30)
    assert p.returncode == 128 + signal.SIGTERM and not log.exists()
    data = read_run(part_path(log))
    assert data.result["status"] == "interrupted" and data.result["reason"] == "Interrupted"
    assert assert_euler_flight(part_path(log), cfg) == int(data.result["steps"]) > 20


def test_log_summary_of_a_run_says_what_the_run_said(tmp_path, capsys):
    log = tmp_path / "run.mcap"
    assert main(["run", "--backend", "casadi", "--start", "1", "0.5", "1.5", "--log", str(log), "--json"]) == 0
    flown = json.loads(capsys.readouterr().out.splitlines()[-1])  # after Ipopt's banner
    s = summary(flown["log"])
    for key in (*METRIC_KEYS, "lyapunov_ok", "controller", "backend"):
        assert s[key] == flown[key], key
    assert s["decrease_alpha"] == decrease_alpha(load(None))  # the bar the flight's decrease_ok used
    assert s["status"] == "finished" and s["converged"] is True
