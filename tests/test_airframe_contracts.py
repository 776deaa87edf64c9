"""Issue 20's contracts that need no library of their own (tests/test_your_airframe.py has the
whole path): codegen --config adds or replaces variants and keeps the others, the `name` key,
one-line misses before anything flies, --weights in the runtime's words, the campaign summary."""
from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import pytest

from quadnmpc.cli import main
from quadnmpc.cli import run as run_command
from quadnmpc.codegen import config, emit
from conftest import REPO, ensure_built
from quadnmpc.campaign.runner import RESULTS, read_rows

PAPER = config.DEFAULT_CONFIG.read_text()


def write(path: Path, *edits: tuple[str, str]) -> Path:
    text = PAPER
    for old, new in edits:
        assert old in text, old
        text = text.replace(old, new, 1)
    path.write_text(text)
    return path


def one_line(capsys, argv: list[str]) -> str:
    with pytest.raises(SystemExit) as e:
        main(argv)
    out = capsys.readouterr()
    assert e.value.code == 2 and out.err.startswith("quadnmpc: error: ") and out.err.count("\n") == 1, out.err
    return out.err


def test_codegen_config_adds_and_replaces_variants_and_keeps_the_others(tmp_path: Path) -> None:
    out = tmp_path / "generated"
    a = write(tmp_path / "a.toml")
    b = write(tmp_path / "b.toml", ('controller = "proposed"', 'name = "heavy"\ncontroller = "proposed"'),
              ("K_phi = 0.7551", "K_phi = 0.7"))
    emit.generate([a], out, merge=True)
    emit.generate([b], out, merge=True)
    man = json.loads((out / "manifest.json").read_text())
    assert [v["name"] for v in man["variants"]] == ["a_proposed", "a_terminal", "heavy_proposed", "heavy_terminal"]
    assert {v["config_path"] for v in man["variants"]} == {"../a.toml", "../b.toml"}
    assert set(man["files"]) == {p.name for p in out.iterdir()} - {"manifest.json"}
    before = (out / "qn_problem_heavy_proposed.c").read_bytes()
    write(a, ("K_theta = 0.7226", "K_theta = 0.7"))  # a edited: its variants are replaced, heavy's kept
    emit.generate([a], out, merge=True)
    man2 = json.loads((out / "manifest.json").read_text())
    assert [v["name"] for v in man2["variants"]] == [v["name"] for v in man["variants"]]
    assert man2["variants"][0]["digest"] != man["variants"][0]["digest"]
    assert (out / "qn_problem_heavy_proposed.c").read_bytes() == before
    emit.generate([a], out)  # without merge (make codegen): the folder is exactly the configs given
    assert [v["name"] for v in json.loads((out / "manifest.json").read_text())["variants"]] == \
        ["a_proposed", "a_terminal"]


def test_two_configs_with_one_name_and_a_bad_name_are_one_line(tmp_path: Path, capsys) -> None:
    a = write(tmp_path / "a.toml", ('controller = "proposed"', 'name = "cf"\ncontroller = "proposed"'))
    b = write(tmp_path / "b.toml", ('controller = "proposed"', 'name = "cf"\ncontroller = "proposed"'))
    err = one_line(capsys, ["codegen", "--config", str(a), "--config", str(b), "--out", str(tmp_path / "g")])
    assert "same variant names (cf)" in err and "`name` key" in err
    err = one_line(capsys, ["codegen", "--config", str(write(tmp_path / "9lives.toml")), "--out", str(tmp_path / "g")])
    assert "9lives" in err and "C identifier" in err and "`name` key" in err
    assert not (tmp_path / "g").exists()


def test_a_variant_not_in_the_library_or_stale_is_one_line_before_anything_flies(tmp_path: Path, capsys) -> None:
    ensure_built()
    cf = write(tmp_path / "cf.toml")
    log = tmp_path / "run.mcap"
    for command in (["run"], ["hil"], ["track", "--laps", "2"]):
        err = one_line(capsys, [*command, "--config", str(cf), "--log", str(log)])
        assert f"variant cf_proposed of {cf} is not in the C library" in err
        # not the checkout's config: a folder of its own, never the checkout's generated/
        assert f"`quadnmpc codegen --config {cf} --out DIR` and `quadnmpc build --generated DIR --out BUILD`" in err
        assert "QUADNMPC_BUILD=BUILD" in err and str(REPO / "generated") not in err
    stale = write(tmp_path / "paper.toml", ("K_phi = 0.7551", "K_phi = 0.75"))  # variant paper_*, other digest
    err = one_line(capsys, ["run", "--config", str(stale), "--log", str(log)])
    assert f"variant paper_proposed in the C library" in err and f"another version of {stale}" in err
    assert f"--config {stale} --out DIR`" in err and str(REPO / "generated") not in err  # the shipped paper_* stay
    spec = tmp_path / "camp.toml"
    spec.write_text('[campaign]\nconfigs = ["' + str(config.DEFAULT_CONFIG) + '", "cf.toml"]\n'
                    '[starts]\nlist = [[1.0, 0.0, 1.0]]\n')
    err = one_line(capsys, ["campaign", str(spec), "--out", str(tmp_path / "camp")])
    assert "variant cf_proposed" in err  # before the first flight: nothing flown, nothing written
    assert not log.exists() and not (tmp_path / "camp").exists()


def test_weights_refused_in_the_runtimes_words(tmp_path: Path, capsys) -> None:
    ensure_built()
    from quadnmpc.pybind.controller import CController, WeightsRefused
    q, r = [80, 80, 120, 80, 80, 100, 10, 10], [0.014, 5.0, 1.2]
    with pytest.raises(WeightsRefused) as e:
        CController(config.load(), "proposed").set_weights(q, r)
    line = str(e.value).split(": ", 1)[1]
    assert line.startswith("r2 = 5 exceeds its limit 1.7063 of the weight condition (16)")
    for command in ("run", "hil"):
        err = one_line(capsys, [command, "--weights", *map(str, q + r), "--log", str(tmp_path / "x.mcap")])
        assert err == f"quadnmpc: error: --weights for paper_proposed: {line}\n"
    spec = tmp_path / "camp.toml"
    spec.write_text(f'[campaign]\nconfigs = ["{config.DEFAULT_CONFIG}"]\n[starts]\nlist = [[1.0, 0.0, 1.0]]\n')
    err = one_line(capsys, ["campaign", str(spec), "--weights", *map(str, q + r), "--out", str(tmp_path / "c")])
    assert f"[campaign] weights: for paper_proposed: {line}" in err


@pytest.mark.parametrize("controller", ["proposed", "terminal"])
def test_run_flies_run_time_weights_as_casadi_built_with_them(tmp_path: Path, capsys, monkeypatch,
                                                              controller: str) -> None:
    """--weights through qn_set_weights (C: the terminal weight T and the cold-start gain recomputed
    in the runtime) and the casadi backend built with them fly the same flight, another than the
    config's weights fly."""
    ensure_built()
    # the CPU budget out of reach, as in the other parity tests: on a slow machine casadi's cold first
    # solve can pass the config's 50 ms and fall back, which changes the flight (seen in CI: 2410.3 mm
    # against 2394.8 in 1 of 3 runs)
    def load_unbounded(path, overrides=None):
        cfg = config.load(path, overrides)
        return cfg.replace(solver=dataclasses.replace(cfg.solver, max_cpu_time=10.0))
    monkeypatch.setattr(run_command, "load", load_unbounded)
    w = ["100", "100", "120", "80", "80", "100", "10", "10", "0.014", "1.5", "1.2"]
    out = {}
    for backend in ("c", "casadi"):
        assert main(["run", "--controller", controller, "--backend", backend, "--tmax", "0.5", "--weights", *w,
                     "--json", "--log", str(tmp_path / f"{backend}.mcap")]) == 0
        out[backend] = json.loads(capsys.readouterr().out)
    assert out["c"]["rms_mm"] == pytest.approx(out["casadi"]["rms_mm"], rel=1e-9)
    assert out["c"]["x_final"] == pytest.approx(out["casadi"]["x_final"], abs=1e-6)
    assert main(["run", "--controller", controller, "--tmax", "0.5", "--json", "--log", str(tmp_path / "d.mcap")]) == 0
    assert json.loads(capsys.readouterr().out)["rms_mm"] != pytest.approx(out["c"]["rms_mm"], rel=1e-6)


def test_hil_flies_the_run_time_weights_from_any_folder(tmp_path: Path, capsys, monkeypatch) -> None:
    """The node of the library the C backend flies (the checkout's, from another folder), with
    --weights set in it by qn_set_weights: the in-process flight, bit for bit."""
    ensure_built()
    monkeypatch.chdir(tmp_path)
    w = ["100", "100", "120", "80", "80", "100", "10", "10", "0.014", "1.5", "1.2"]
    out = {}
    for command in ("run", "hil"):
        assert main([command, "--tmax", "0.5", "--weights", *w, "--json", "--log", f"{command}.mcap"]) == 0
        out[command] = json.loads(capsys.readouterr().out)
    assert out["hil"]["x_final"] == out["run"]["x_final"] and out["hil"]["rms_mm"] == out["run"]["rms_mm"]


def test_certificate_labels_the_papers_verdict_refuted(capsys) -> None:
    assert main(["certificate"]) == 0
    out = capsys.readouterr().out
    assert "REFUTED" in out and "(docs/results.md)" in out
    assert main(["certificate", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["refuted"] is True
    assert main(["certificate", "--method", "numeric", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["refuted"] is False


def test_resume_counts_every_converged_case_and_sigterm_is_one_line(tmp_path: Path, capsys) -> None:
    import os
    import signal
    import subprocess
    import sys
    import time
    ensure_built()
    spec = tmp_path / "camp.toml"
    spec.write_text(f'[campaign]\nconfigs = ["{config.DEFAULT_CONFIG}"]\ncontrollers = ["terminal"]\n'
                    '[starts]\nlist = [[0.0, 0.0, 1.5], [0.0, 0.0, 0.5]]\n[stop]\ntmax = 0.5\ntolerance = 5.0\n')
    args = ["campaign", str(spec), "--out", str(tmp_path / "c"), "--workers", "1", "--json"]
    assert main(args) == 0
    first = json.loads(capsys.readouterr().out)
    assert main(args + ["--resume"]) == 0
    again = json.loads(capsys.readouterr().out)
    assert first["converged"] == first["converged_all"] == 2  # within 5 m at the start
    assert again["flown"] == again["converged"] == 0 and again["converged_all"] == 2
    starts = ", ".join(f"[0.0, 0.0, {1.5 + 0.01 * i:.2f}]" for i in range(200))  # more than land by the signal
    spec.write_text(spec.read_text().replace("tolerance = 5.0", "tolerance = 1e-9").replace("tmax = 0.5", "tmax = 2.0")
                    .replace("[0.0, 0.0, 1.5], [0.0, 0.0, 0.5]", starts))
    t = tmp_path / "t"
    p = subprocess.Popen([sys.executable, "-m", "quadnmpc", "campaign", str(spec), "--out", str(t), "--workers", "1"],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=os.environ)
    deadline = time.monotonic() + 180
    while not (t / RESULTS).exists() and time.monotonic() < deadline:  # the first checkpoint: flights landed
        time.sleep(0.1)
    p.send_signal(signal.SIGTERM)
    out, err = p.communicate(timeout=60)
    assert p.returncode == 143, err
    assert err.count("\n") == 1 and err.startswith(f"quadnmpc: campaign {spec} interrupted (signal 15)"), err
    assert "leaked" not in err and out == ""
    kept = read_rows(t / RESULTS)  # the flights that landed, whole, and nothing else in the folder
    assert 0 < len(kept) < 200 and all(r["steps"] == 40 and r["error"] == "" for r in kept)
    assert sorted(f.name for f in t.iterdir()) == [RESULTS]


def test_a_signal_during_start_up_is_held_and_one_while_flying_stops_at_once() -> None:
    import os
    import signal
    from quadnmpc.campaign.stop import StopSignals
    from quadnmpc.flight.fly import Interrupted
    before = signal.getsignal(signal.SIGTERM)
    with pytest.raises(Interrupted) as e:
        with StopSignals() as stop:
            os.kill(os.getpid(), signal.SIGTERM)  # the cluster starting: held
            held = stop.pending
            with stop.flying():                   # the cluster up: raised before anything waits
                raise AssertionError("not reached")
    assert held == signal.SIGTERM and e.value.code == 143
    with pytest.raises(Interrupted) as e:
        with StopSignals() as stop, stop.flying():
            os.kill(os.getpid(), signal.SIGINT)
            for _ in range(10 ** 6):             # a wait for a flight: the signal ends it
                pass
            raise AssertionError("not reached")
    assert e.value.code == 130 and signal.getsignal(signal.SIGTERM) is before


def test_the_report_of_a_campaign_whose_every_flight_failed_warns_of_nothing(tmp_path: Path, capsys) -> None:
    import warnings
    from quadnmpc.campaign.runner import failed_row, write_rows
    from quadnmpc.campaign.spec import load_spec
    spec = load_spec(REPO / "configs" / "campaigns" / "smoke.toml")
    write_rows(tmp_path / RESULTS, [failed_row(c, "CLibraryError: not built") for c in spec.cases])
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # numpy's All-NaN and matplotlib's empty-data warnings among them
        assert main(["campaign", "report", str(tmp_path), "--json"]) == 0
    out = capsys.readouterr()
    s = json.loads(out.out)
    assert out.err == "" and s["controllers"]["proposed"]["errors"] == 8
    assert s["controllers"]["proposed"]["max_tma_ms"] is None  # no flight timed: JSON's null, not NaN


def test_track_flies_run_time_weights_and_refuses_bad_ones(tmp_path: Path, capsys) -> None:
    """track --weights: the config's own weights fly the same laps as no --weights (qn_set_weights of
    what the library was generated with), other weights another flight, and a refused set is the
    runtime's one line, exit 2, before anything flies."""
    ensure_built()
    cfg = config.load()
    own = [*map(str, cfg.Q), *map(str, cfg.R)]
    other = ["100", "100", "120", "80", "80", "100", "10", "10", "0.014", "1.5", "1.2"]
    out = {}
    for name, extra in (("none", []), ("own", ["--weights", *own]), ("other", ["--weights", *other])):
        assert main(["track", "--laps", "2", "--period", "2", "--radius", "0.2", "--json",
                     "--log", str(tmp_path / f"{name}.mcap"), *extra]) == 0
        out[name] = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert out["own"]["rms_mm"] == pytest.approx(out["none"]["rms_mm"], rel=1e-9)
    assert out["other"]["rms_mm"] != pytest.approx(out["none"]["rms_mm"], rel=1e-6)
    bad = ["80", "80", "120", "80", "80", "100", "10", "10", "0.014", "5.0", "1.2"]
    log = tmp_path / "bad.mcap"
    err = one_line(capsys, ["track", "--weights", *bad, "--log", str(log)])
    assert err.startswith("quadnmpc: error: --weights for paper_proposed: r2 = 5 exceeds its limit")
    assert not log.exists()
