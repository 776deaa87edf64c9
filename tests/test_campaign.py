"""`quadnmpc campaign`: the smoke campaign on Dask flies the same flights as `quadnmpc run`, on a
LocalCluster and on a scheduler and workers of their own, resumes an interrupted campaign with the
missing cases only, reports, and refuses a bad spec in one line."""
from __future__ import annotations

import json
import math
import subprocess
import sys
import time
from pathlib import Path

import pytest

from quadnmpc.campaign.runner import RESULTS, read_rows, write_rows
from quadnmpc.campaign.spec import load_spec
from quadnmpc.cli import main
from conftest import REPO
from conftest import ensure_built

SMOKE = REPO / "configs" / "campaigns" / "smoke.toml"


@pytest.fixture(scope="module", autouse=True)
def built():
    ensure_built()


def campaign(capsys, *argv: str) -> dict:
    assert main(["campaign", *argv, "--json"]) == 0
    return json.loads(capsys.readouterr().out)


@pytest.fixture(scope="module")
def smoke(tmp_path_factory) -> Path:
    """The smoke campaign on a LocalCluster of two worker processes."""
    out = tmp_path_factory.mktemp("smoke")
    r = subprocess.run([sys.executable, "-m", "quadnmpc", "campaign", str(SMOKE), "--out", str(out), "--workers", "2",
                        "--json"], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    o = json.loads(r.stdout)
    assert (o["cases"], o["flown"], o["skipped"], o["failed"], o["workers"]) == (16, 16, 0, 0, 2)
    return out


def test_rows_are_the_flights_of_quadnmpc_run(smoke, capsys, tmp_path) -> None:
    rows = read_rows(smoke / RESULTS)
    spec = load_spec(SMOKE)
    assert sorted(r["key"] for r in rows) == sorted(c.key for c in spec.cases)
    assert all(r["error"] == "" and r["worker"].startswith("tcp://") for r in rows)
    # four of the sixteen flown again by `run`: each controller from each start, each at another mismatch pair
    combos = sorted({(r["controller"], r["start_x"]) for r in rows})
    pairs = sorted({(r["tau_scale"], r["gain_scale"]) for r in rows})
    chosen = [next(r for r in rows if (r["controller"], r["start_x"]) == c and (r["tau_scale"], r["gain_scale"]) == m)
              for c, m in zip(combos, pairs)]
    assert len(combos) == len(pairs) == len(chosen) == 4
    for r in chosen:
        out = campaign_free_run(capsys, r, tmp_path)
        assert (r["steps"], r["converged"]) == (out["steps"], out["converged"]), r["key"]
        assert math.isclose(r["rms_mm"], out["rms_mm"], rel_tol=1e-12), r["key"]


def campaign_free_run(capsys, r: dict, tmp_path: Path) -> dict:
    argv = ["run", "--controller", r["controller"], "--plant", "rk4", "--tau-scale", repr(r["tau_scale"]),
            "--gain-scale", repr(r["gain_scale"]), "--start", *(repr(r[k]) for k in ("start_x", "start_y", "start_z")),
            "--tmax", repr(r["tmax"]), "--log", str(tmp_path / f"{r['key']}.mcap"), "--json"]
    assert main(argv) == 0
    return json.loads(capsys.readouterr().out)


def test_resume_flies_only_the_missing_cases(smoke, capsys, tmp_path) -> None:
    rows = read_rows(smoke / RESULTS)
    out = tmp_path / "interrupted"
    out.mkdir()
    write_rows(out / RESULTS, rows[:12])  # what an interrupted campaign left
    o = campaign(capsys, str(SMOKE), "--out", str(out), "--workers", "1", "--resume")
    assert (o["skipped"], o["flown"], o["failed"]) == (12, 4, 0)
    resumed = read_rows(out / RESULTS)
    assert sorted(r["key"] for r in resumed) == sorted(r["key"] for r in rows)
    by_key = {r["key"]: r for r in rows}
    for r in resumed:
        assert r["steps"] == by_key[r["key"]]["steps"] and r["rms_mm"] == by_key[r["key"]]["rms_mm"]


def test_a_finished_campaign_is_not_overwritten(smoke, capsys) -> None:
    before = (smoke / RESULTS).read_bytes()
    with pytest.raises(SystemExit) as e:
        main(["campaign", str(SMOKE), "--out", str(smoke)])
    assert e.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--resume" in err[0]
    assert (smoke / RESULTS).read_bytes() == before


def test_report_summarises_and_draws(smoke, capsys) -> None:
    assert main(["campaign", "report", str(smoke), "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["runs"] == 16 and set(s["controllers"]) == {"proposed", "terminal"}
    assert s["controllers"]["terminal"]["converged"] == 8
    assert set(s["axes"]) == {"tau_scale", "gain_scale"}
    for f in s["figures"]:
        assert Path(f).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def one_mismatch(tmp_path: Path) -> Path:
    """The smoke campaign at one mismatch pair (tau x1.2, K x0.8): 4 flights, each of which
    converges, for the tests of where flights run (each worker process costs seconds to start)."""
    spec = tmp_path / "one_mismatch.toml"
    spec.write_text(SMOKE.read_text().replace("tau_scale = [0.8, 1.2]", "tau_scale = [1.2]")
                    .replace("gain_scale = [0.8, 1.2]", "gain_scale = [0.8]")
                    .replace('configs = ["../paper.toml"]', f'configs = ["{REPO / "configs" / "paper.toml"}"]'))
    return spec


def test_on_a_scheduler_and_workers_of_their_own(tmp_path, capsys) -> None:
    """`dask scheduler` and two `dask worker` processes on 127.0.0.1, started and stopped here."""
    dask = str(Path(sys.executable).with_name("dask"))
    file = tmp_path / "scheduler.json"
    procs = [subprocess.Popen([dask, "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
                               "--scheduler-file", str(file)], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
    try:
        deadline = time.monotonic() + 60
        while not file.exists() and time.monotonic() < deadline:
            time.sleep(0.2)
        address = json.loads(file.read_text())["address"]
        procs += [subprocess.Popen([dask, "worker", address, "--nthreads", "1", "--no-dashboard"],
                                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL) for _ in range(2)]
        from distributed import Client
        with Client(address, timeout="30s") as c:
            c.wait_for_workers(2, timeout=60)
        spec = one_mismatch(tmp_path)
        o = campaign(capsys, str(spec), "--out", str(tmp_path / "out"), "--scheduler", address)
        assert (o["flown"], o["failed"], o["workers"]) == (4, 0, 2)
        rows = read_rows(tmp_path / "out" / RESULTS)
        assert all(r["converged"] for r in rows) and all(r["worker"].startswith("tcp://127.0.0.1") for r in rows)
    finally:
        for p in procs:
            p.terminate()
        for p in procs:
            p.wait(timeout=30)


def test_a_worker_that_dies_costs_its_case_only(tmp_path) -> None:
    """A flight that kills its worker is retried once on a fresh worker, then recorded as failed;
    the other flights land."""
    from crashing_task import CRASH_START, crash_on_one_start

    from quadnmpc.campaign.runner import run_campaign
    spec = load_spec(one_mismatch(tmp_path))
    o = run_campaign(spec, tmp_path, 2, None, False, task=crash_on_one_start)
    rows = read_rows(tmp_path / RESULTS)
    dead = [r for r in rows if r["error"]]
    assert len(rows) == 4 and o.failed == len(dead) == 1  # the terminal controller from S1
    assert all((r["start_x"], r["start_y"], r["start_z"]) == CRASH_START and r["controller"] == "terminal"
               for r in dead)
    assert all("KilledWorker" in r["error"] for r in dead)
    attempts = [f.name for f in (tmp_path / "logs").glob("attempt-*")]
    assert len(attempts) == 2 * len(dead)  # each tried twice: once, and the one retry
    assert {a.split("-")[1] for a in attempts} == {r["key"] for r in dead}
    assert all(r["converged"] for r in rows if not r["error"])


BAD = [
    ("unknown section", ("[stop]", "[halt]"), "[halt]"),
    ("unknown key", ("window = 5.0", "windw = 5.0"), "[stop] windw"),
    ("unknown controller", ('controllers = ["proposed", "terminal"]', 'controllers = ["pid"]'), "[campaign] controllers"),
    ("missing config", ('configs = ["../paper.toml"]', 'configs = ["../nosuch.toml"]'), "[campaign] configs"),
    ("two kinds of starts", ("list = [", "box = { lo = [0, 0, 0], hi = [1, 1, 1], samples = 2 }\nlist = ["), "[starts]"),
    ("bad range", ("tau_scale = [0.8, 1.2]", "tau_scale = { range = [0.8, 1.2, -0.1] }"), "[plant] tau_scale"),
    ("mismatch out of range", ("gain_scale = [0.8, 1.2]", "gain_scale = [0.8, 20.0]"), "gain_scale"),
    ("bad log mode", ('mcap = "failures"', 'mcap = "some"'), "[log] mcap"),
    ("name out of logs/campaigns", ('name = "smoke"', 'name = "../../escaped"'), "[campaign] name"),
    ("name of two folders", ('name = "smoke"', 'name = "a/b"'), "[campaign] name"),
]


@pytest.mark.parametrize("name,edit,key", BAD, ids=[b[0] for b in BAD])
def test_a_bad_spec_is_one_line_and_exit_2(tmp_path, capsys, name, edit, key) -> None:
    text = SMOKE.read_text()
    assert edit[0] in text
    spec = tmp_path / "campaigns" / "bad.toml"
    spec.parent.mkdir()
    (tmp_path / "paper.toml").write_text((REPO / "configs" / "paper.toml").read_text())
    spec.write_text(text.replace(edit[0], edit[1], 1))
    out = tmp_path / "out"
    with pytest.raises(SystemExit) as e:
        main(["campaign", str(spec), "--out", str(out)])
    assert e.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and key in err[0] and str(spec) in err[0], err
    assert not out.exists()


@pytest.mark.parametrize("where", ["an existing file", "under a file"])
def test_an_output_folder_that_cannot_be_made_is_one_line_before_the_cluster(tmp_path, capsys, monkeypatch,
                                                                             where) -> None:
    """--out an existing file, or under one: one line, exit 2, and no cluster is started for it."""
    from quadnmpc.campaign import runner

    def no_cluster(*_: object) -> None:
        raise AssertionError("a cluster was started")
    monkeypatch.setattr(runner, "_client", no_cluster)
    (tmp_path / "f").write_text("x")
    out = tmp_path / "f" if where == "an existing file" else tmp_path / "f" / "camp"
    with pytest.raises(SystemExit) as e:
        main(["campaign", str(one_mismatch(tmp_path)), "--out", str(out)])
    err = capsys.readouterr().err.strip().splitlines()
    assert e.value.code == 2 and len(err) == 1 and str(out) in err[0], err
    assert (tmp_path / "f").read_text() == "x"


def test_a_report_folder_that_cannot_be_made_is_one_line(smoke, tmp_path, capsys) -> None:
    folder = tmp_path / "done"
    folder.mkdir()
    write_rows(folder / RESULTS, read_rows(smoke / RESULTS))
    (folder / "report").write_text("x")
    with pytest.raises(SystemExit) as e:
        main(["campaign", "report", str(folder)])
    err = capsys.readouterr().err.strip().splitlines()
    assert e.value.code == 2 and len(err) == 1 and str(folder / "report") in err[0], err
    assert (folder / "report").read_text() == "x"
