"""Hardware in the loop over a socket: the controller node (qn_hil_node) as its own process, the
Python plant across a UDP link (quadnmpc hil)."""
from __future__ import annotations

import dataclasses
import json
import os
import signal
import socket
import struct
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from quadnmpc.flight.closed_loop import hover_reference
from quadnmpc.codegen.config import DEFAULT_CONFIG, load
from conftest import REPO
from quadnmpc.flight.fly import fly
from quadnmpc.hil.fly import fly_hil
from quadnmpc.hil.link import LinkOptions
from quadnmpc.hil.node import NodeError, node_command
from quadnmpc.hil.protocol import (REPLY_FIELDS, REPLY_HEAD, REPLY_MAGIC, REQUEST, VERSION, decode_reply,
                                   encode_request, layout, reply_size)
from quadnmpc.cli.log_report import summary
from quadnmpc.logs.writer import part_path
from quadnmpc.logs.reader import read_run
from quadnmpc.flight.plants import PlantOptions, held_input
from conftest import BUILD, ensure_built


NATIVE_NODE = BUILD / "bin" / "qn_hil_node"


@pytest.fixture(scope="module")
def cfg():
    """The paper setting with budgets (CPU time, wall-clock deadline) that a loaded CI machine does
    not run into, the same for the node and the in-process controller: the comparison is about the
    link, not about the machine's load."""
    ensure_built()
    subprocess.run(["make", "-C", str(REPO), "--no-print-directory", str(NATIVE_NODE.relative_to(REPO))],
                   check=True, stdout=subprocess.DEVNULL)
    cfg = load(DEFAULT_CONFIG)
    return cfg.replace(solver=dataclasses.replace(cfg.solver, max_cpu_time=10.0, deadline_s=10.0))


def start(cfg, i: int = 0) -> np.ndarray:
    x0 = np.zeros(8)
    x0[:3] = cfg.scenario.starts[i]
    return x0


def hil(cfg, tmp_path, controller="proposed", link=LinkOptions(), tmax=None, on_step=None, node="native"):
    return fly_hil(cfg, controller, node, link, start(cfg), hover_reference(cfg.scenario.target),
                   tmax or cfg.scenario.tmax, cfg.scenario.tolerance, PlantOptions(), tmp_path / "hil.mcap",
                   progress=False, on_step=on_step, build=BUILD)


def test_the_node_and_the_plant_agree_on_the_packet_layout():
    out = subprocess.run([str(NATIVE_NODE), "--print-layout"], capture_output=True, text=True, check=True).stdout
    node = {name: (int(offset), int(size)) for name, offset, size in (line.split() for line in out.splitlines())}
    assert node == layout()
    assert REQUEST.size == node["request.size"][0] and REPLY_HEAD.size == node["reply.states"][0]


def test_a_reply_that_is_not_one_is_refused():
    statuses = ("ok", "bad_input")
    good = REPLY_HEAD.pack(REPLY_MAGIC, VERSION, 0, 7, 0, 5, 0, 0, 9.81, 0.0, 0.0, 1e-3, 2.0, 0.1, 2, 4,
                           0.3, -0.2, 0.1, 0.004, -0.002) + np.arange(16.0).tobytes()
    assert len(REPLY_FIELDS) == 16 and len(good) == reply_size(2)
    r = decode_reply(good, statuses, 2)
    assert r is not None and r.seq == 7 and r.status == "ok" and r.skipped == 4 and r.states[1, 7] == 15.0
    assert r.disturbance.tolist() == [0.3, -0.2, 0.1] and r.attitude_bias.tolist() == [0.004, -0.002]
    nan_u = bytearray(good)
    nan_u[32:40] = struct.pack("<d", float("nan"))
    bad_magic = b"XXXX" + good[4:]
    bad_status = good[:16] + struct.pack("<i", 2) + good[20:]
    for data in (good[:-1], good + b"\0", bad_magic, bytes(nan_u), bad_status):
        assert decode_reply(data, statuses, 2) is None
    assert decode_reply(good, statuses, 3) is None  # another horizon


@pytest.mark.parametrize("controller", ["proposed", "terminal"])
def test_lockstep_hil_flies_the_in_process_closed_loop(cfg, tmp_path, controller):
    """Same start, same plant: the node across the link gives the inputs and states of `run
    --backend c` (the library in-process), to 1e-12, and the log reads back like a run's."""
    x_ref = hover_reference(cfg.scenario.target)
    ref, _ = fly(cfg, controller, "c", start(cfg), x_ref, cfg.scenario.tmax, cfg.scenario.tolerance,
                 PlantOptions(), tmp_path / "run.mcap", progress=False)
    run = hil(cfg, tmp_path, controller)
    got = run.result
    assert got.converged and len(got.records) == len(ref.records)
    for a, b in zip(got.records, ref.records):
        np.testing.assert_allclose(a.x, b.x, rtol=0, atol=1e-12)
        np.testing.assert_allclose(a.u, b.u, rtol=0, atol=1e-12)
        assert a.status == b.status and a.iterations == b.iterations
    np.testing.assert_allclose(got.x_final, ref.x_final, rtol=0, atol=1e-12)
    assert got.decrease_ratios == pytest.approx(ref.decrease_ratios, rel=1e-9)
    assert run.link["lost"] == 0 and run.link["lost_steps"] == 0 and run.link["malformed"] == 0
    s = summary(run.path)
    assert s["steps"] == len(ref.records) and s["converged"] and s["backend"] == "hil"
    assert s["deadline_misses"] == run.link["deadline_misses"] and s["rtt_ms_max"] == pytest.approx(run.link["rtt_ms_max"])
    links = read_run(run.path).links
    assert [r["k"] for r in links] == list(range(len(ref.records)))
    # the node's own (9) monitor (qn_stats.decrease_ratio) is the in-process library's
    np.testing.assert_allclose([r.decrease_ratio for r in got.records], [r.decrease_ratio for r in ref.records],
                               rtol=1e-9, atol=0)
    assert np.isnan(got.records[0].decrease_ratio) and np.isfinite(got.records[1].decrease_ratio)


def test_lockstep_with_ten_percent_loss_retransmits_and_flies_the_same(cfg, tmp_path):
    clean = hil(cfg, tmp_path).result
    run = hil(cfg, tmp_path, link=LinkOptions(loss=0.1, seed=3))
    assert run.link["lost"] > 20 and run.link["lost_steps"] == 0  # about 10 % of ~500 datagrams
    assert len(run.result.records) == len(clean.records)
    for a, b in zip(run.result.records, clean.records):
        np.testing.assert_array_equal(a.u, b.u)
    attempts = [r["attempts"] for r in read_run(run.path).links]
    assert max(attempts) > 1 and sum(a - 1 for a in attempts) <= run.link["lost"]


def test_latency_delays_every_datagram_and_lockstep_still_flies_the_same(cfg, tmp_path):
    clean = hil(cfg, tmp_path, tmax=1.0).result
    run = hil(cfg, tmp_path, link=LinkOptions(latency_s=0.004), tmax=1.0)
    rtt = [r["rtt_s"] for r in read_run(run.path).links]
    assert len(rtt) == 20 and min(rtt) >= 0.008  # 4 ms each way, by construction (not a timing claim)
    for a, b in zip(run.result.records, clean.records):
        np.testing.assert_array_equal(a.u, b.u)


def test_realtime_completes_with_its_misses_counted_and_the_last_input_held(cfg, tmp_path):
    """On the wall clock with 10 % loss each way: every step without its reply in time applies the
    last input received, and the misses are counted alike in the result and the log."""
    run = hil(cfg, tmp_path, link=LinkOptions(pace="realtime", loss=0.1, seed=1), tmax=2.0)
    records = run.result.records
    assert len(records) == 40 and run.link["lost"] > 0
    links = read_run(run.path).links
    assert run.link["deadline_misses"] == sum(r["deadline_miss"] for r in links) >= run.link["lost_steps"] > 0
    for rec, link in zip(records, links):
        assert (rec.status == "deadline_miss") == (not link["replied"])
    # The last input received: the latest replied step's, unless a late reply of a missed step came
    # in between (whose input the records do not hold); before any reply, the held hover input.
    last = held_input(cfg)
    for rec, link in zip(records, links):
        if link["late_replies"]:
            last = None
        if link["replied"]:
            last = rec.u
        elif last is not None:
            np.testing.assert_array_equal(rec.u, last)
    assert summary(run.path)["deadline_misses"] == run.link["deadline_misses"]


def test_malformed_packets_are_counted_and_the_flight_goes_on(cfg, tmp_path):
    """Junk sent to the node's port mid-flight (short, wrong magic, a NaN state) crashes nothing:
    the node counts it and the flight converges."""
    x = np.zeros(8)
    x[0] = np.nan
    junk = {3: lambda ctl: b"\x00" * 10, 6: lambda ctl: b"JUNK" + encode_request(1, 0.0, x, x)[4:],
            9: lambda ctl: encode_request(10**12, 0.0, x, np.zeros(8), ctl.flight)}  # a NaN state, framed
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)

    def inject(rec, ctl):
        if rec.k in junk:
            sock.sendto(junk[rec.k](ctl), ("127.0.0.1", ctl.node.hello.port))
            if rec.k == 9:  # the node answers a framed request, even a NaN one: with bad_input
                sock.settimeout(5.0)
                data = sock.recv(65536)
                reply = decode_reply(data, ctl.node.hello.statuses, cfg.horizon + 1)
                assert reply is not None and reply.status == "bad_input" and np.all(np.isfinite(reply.u))
    with sock:
        run = hil(cfg, tmp_path, on_step=inject)
    assert run.result.converged and run.link["malformed"] == 3


def test_a_node_killed_mid_flight_ends_the_run_with_a_readable_log(cfg, tmp_path):
    def kill(rec, ctl):
        if rec.k == 5:
            os.kill(ctl.node.pid, signal.SIGKILL)
    with pytest.raises(NodeError, match="killed by signal 9"):
        hil(cfg, tmp_path, on_step=kill)
    data = read_run(part_path(tmp_path / "hil.mcap"))
    assert len(data.steps) == 6 and len(data.links) == 6 and data.result["status"] == "interrupted"


# ---- the CLI: exit codes, and no orphan node ------------------------------------------------------

def cli(*args: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "quadnmpc", "hil", *args], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, cwd=REPO)


def gone(pid: int, timeout_s: float = 10.0) -> bool:
    """No process `pid`, or only its zombie (a reaper that is slow to wait)."""
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        try:
            state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
        except (FileNotFoundError, ProcessLookupError):
            return True
        if state in ("Z", "X"):
            return True
        time.sleep(0.05)
    return False


def node_of(proc: subprocess.Popen, log: Path, timeout_s: float = 60.0) -> int:
    """The pid of the CLI's node, once the flight is under way (its log has a first step)."""
    end = time.monotonic() + timeout_s
    children = Path(f"/proc/{proc.pid}/task/{proc.pid}/children")
    while time.monotonic() < end:
        pids = children.read_text().split() if children.exists() else []
        if pids and part_path(log).exists() and part_path(log).stat().st_size > 4096:
            return int(pids[0])
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.05)
    raise AssertionError("the flight did not start")


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGKILL])
def test_the_node_ends_with_the_cli(tmp_path, sig):
    log = tmp_path / "run.mcap"
    proc = cli("--pace", "realtime", "--tmax", "30", "--log", str(log))
    node = node_of(proc, log)
    proc.send_signal(sig)
    proc.communicate(timeout=30)
    assert proc.returncode == (128 + signal.SIGTERM if sig == signal.SIGTERM else -signal.SIGKILL)
    assert gone(node), f"node {node} outlived the CLI"
    if sig == signal.SIGTERM:
        assert read_run(part_path(log)).result["status"] == "interrupted"


def test_a_killed_node_is_one_line_and_exit_1(tmp_path):
    log = tmp_path / "run.mcap"
    proc = cli("--pace", "realtime", "--tmax", "30", "--log", str(log))
    os.kill(node_of(proc, log), signal.SIGKILL)
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == 1
    assert err.count("\n") == 1 and "killed by signal 9" in err and str(part_path(log)) in err
    assert len(read_run(part_path(log)).steps) > 0


def test_bad_link_options_and_a_missing_aarch64_build_are_usage_errors(tmp_path):
    for args, words in ((["--loss", "1.5"], "--loss"), (["--latency", "-1"], "--latency"),
                        (["--deadline", "-3"], "--deadline")):
        p = subprocess.run([sys.executable, "-m", "quadnmpc", "hil", *args], capture_output=True, text=True, cwd=REPO)
        assert p.returncode == 2 and p.stderr.count("\n") == 1 and words in p.stderr, p.stderr
    env = {**os.environ, "QN_AARCH64_BUILD": str(tmp_path / "none")}
    p = subprocess.run([sys.executable, "-m", "quadnmpc", "hil", "--node", "aarch64", "--log", str(tmp_path / "a.mcap")],
                       capture_output=True, text=True, cwd=REPO, env=env)
    assert p.returncode == 2 and p.stderr.count("\n") == 1 and "make cross ARCH=aarch64" in p.stderr
    assert not (tmp_path / "a.mcap").exists() and not part_path(tmp_path / "a.mcap").exists()


# ---- the aarch64 node under qemu ------------------------------------------------------------------

def _aarch64_missing() -> str | None:
    try:
        node_command("aarch64", BUILD)
    except ValueError as e:
        return str(e)
    return None


@pytest.mark.skipif(_aarch64_missing() is not None, reason=f"aarch64 node: {_aarch64_missing()}")
def test_the_aarch64_node_under_qemu_converges_in_lockstep(cfg, tmp_path):
    out = subprocess.run(node_command("aarch64", BUILD) + ["--print-layout"], capture_output=True, text=True,
                         check=True, timeout=60).stdout
    assert {n: (int(o), int(z)) for n, o, z in (line.split() for line in out.splitlines())} == layout()
    run = hil(cfg, tmp_path, node="aarch64")
    assert run.result.converged and run.node == "aarch64" and run.link["lost_steps"] == 0
    assert json.loads(read_run(run.path).run["hil"])["node"] == "aarch64"


def test_a_missing_node_names_the_build_in_use(tmp_path, monkeypatch):
    """Without a node, the one fix offered is the one for the library in use: quadnmpc build into
    $QUADNMPC_BUILD when it is set (it said `make build` there too)."""
    from quadnmpc.hil import node
    monkeypatch.setattr(node, "BUNDLED_NODE", tmp_path / "none")
    monkeypatch.delenv("QN_HIL_NODE", raising=False)
    monkeypatch.setenv("QUADNMPC_BUILD", str(tmp_path))
    with pytest.raises(node.NodeMissing, match=f"quadnmpc build --generated DIR --out {tmp_path}") as e:
        node.native_node(None)
    assert "make build" not in str(e.value) and "bundled" not in str(e.value)
    monkeypatch.delenv("QUADNMPC_BUILD")
    with pytest.raises(node.NodeMissing, match="make build"):
        node.native_node(tmp_path)
    not_executable = tmp_path / "node"
    not_executable.write_text("")
    monkeypatch.setenv("QN_HIL_NODE", str(not_executable))
    with pytest.raises(node.NodeMissing, match="not executable"):
        node.native_node(None)
