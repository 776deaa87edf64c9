"""The C runtime: its own C tests, the pkg-config link, and its statuses and fallback driven from
Python through pybind (the same library that flies)."""
from __future__ import annotations

import dataclasses
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest

from quadnmpc.codegen.config import DEFAULT_CONFIG, NU, NX, load
from conftest import REPO
from quadnmpc.codegen.model import euler_step
from quadnmpc.codegen.ocp import build
from conftest import ensure_built

BUILD = REPO / "build"
X0 = np.array([2.0, 1.0, 2.0, 0, 0, 0, 0, 0])
XREF = np.array([0.0, 0.0, 1.0, 0, 0, 0, 0, 0])


@pytest.fixture(scope="module")
def cfg():
    """The paper setting with a CPU-time budget a loaded test machine cannot exhaust (the time-out
    fallback is tested on its own, with a tiny budget)."""
    ensure_built()
    cfg = load(DEFAULT_CONFIG)
    return cfg.replace(solver=dataclasses.replace(cfg.solver, max_cpu_time=10.0))


@pytest.fixture(scope="module")
def CController(cfg):
    from quadnmpc.pybind.controller import CController
    return CController


def make(*targets: str) -> None:
    subprocess.run(["make", "-C", str(REPO), "--no-print-directory", *targets], check=True,
                   stdout=subprocess.DEVNULL)


def test_c_tests_pass_and_library_is_silent(tmp_path: Path) -> None:
    make("qn-lib", "build/bin/test_runtime")
    r = subprocess.run([str(BUILD / "bin" / "test_runtime")], cwd=tmp_path, capture_output=True, text=True,
                       timeout=300)
    assert r.returncode == 0, r.stderr
    lines = r.stdout.splitlines()
    assert lines[-1] == "PASS"
    assert all(line.startswith("ok ") for line in lines[:-1]), "something other than the tests printed"
    assert {"ok bad_input", "ok fallback_max_iter", "ok fallback_cpu_time", "ok stray_option_file",
            "ok null_arguments"} <= set(lines)


def test_firmware_contract_c_tests_pass() -> None:
    """c_runtime/tests/test_firmware.c (issue 21): version and ABI at run time, deadlines that count
    the wait for the Ipopt lock (default and firmware locks, by status and reported wait), absolute
    deadlines, run-time input bounds, caller-owned memory, the solution-quality diagnostics."""
    make("qn-lib", "build/bin/test_firmware")
    r = subprocess.run([str(BUILD / "bin" / "test_firmware")], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stdout + r.stderr
    lines = r.stdout.splitlines()
    assert lines[-1] == "PASS" and all(line.startswith("ok ") for line in lines[:-1]), r.stdout
    assert {"ok versions", "ok solve_until", "ok firmware_lock_wait"} <= set(lines)
    assert any(line.startswith("ok deadline_counts_the_lock_wait") for line in lines)


def test_what_ipopt_still_allocates() -> None:
    """c_runtime/tests/test_alloc.c (malloc interposed): quadnmpc allocates nothing after
    qn_create_in, and the hook counts what Ipopt allocates per warm solve, with both linear solvers
    (figures in docs/c_runtime.md, "Memory")."""
    make("qn-lib", "build/bin/test_alloc")
    r = subprocess.run([str(BUILD / "bin" / "test_alloc")], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    lines = r.stdout.splitlines()
    assert lines[-1] == "PASS" and "ok quadnmpc_allocates_nothing_after_create" in lines
    assert sum(line.startswith("ok per_warm_solve (") for line in lines) == 2


def test_short_mixed_api_fuzz() -> None:
    """c_runtime/tests/fuzz.c, a short run of `make fuzz` (10^6 calls there): every call returns a
    status documented for it, every input with a status that carries one is finite and within the
    bounds in effect, refused settings leave the old ones (both variants, a fixed seed)."""
    make("qn-lib", "build/bin/fuzz")
    r = subprocess.run([str(BUILD / "bin" / "fuzz"), "3000", "7"], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                       text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    assert "fuzz: 3000 calls, seed 7" in r.stderr and "undocumented statuses: 0" in r.stderr
    assert " ok " in r.stderr and "bad_bounds" in r.stderr and "bad_options" in r.stderr


def test_kkt_solver_meets_the_ma27_contract() -> None:
    """c_runtime/tests/test_kkt_ldl.c: the LDL behind Ipopt's MA27 interface against a dense
    LDL^T (inertia, duplicates, both triangles, singular and tiny pivots, workspace requests) and the
    stage order of the OCP's KKT matrix."""
    make("qn-lib", "build/bin/test_kkt_ldl")
    r = subprocess.run([str(BUILD / "bin" / "test_kkt_ldl")], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stdout + r.stderr
    assert r.stdout.splitlines()[-1].startswith("ok kkt_ldl")


def test_kept_options_answer_as_ipopt_does() -> None:
    """c_runtime/tests/test_ipopt_options.cpp: the options list every solver gives Ipopt, which keeps
    its answers across solves, against Ipopt's own list over a random sequence of settings (same
    values, other values, refusals, prefixes, IfUnset, a file, clear, copy, another registry)."""
    make("qn-lib", "build/bin/test_ipopt_options")
    r = subprocess.run([str(BUILD / "bin" / "test_ipopt_options")], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stdout + r.stderr
    assert r.stdout.splitlines()[-1].startswith("ok ipopt_options")


def test_links_with_pkg_config() -> None:
    make("qn-lib")
    r = subprocess.run(["sh", str(REPO / "c_runtime/tests/test_pkgconfig.sh"), str(BUILD)], capture_output=True,
                       text=True, timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr


def test_firmware_example_converges() -> None:
    make("qn-lib", "build/bin/firmware_point_stabilisation")
    r = subprocess.run([str(BUILD / "bin" / "firmware_point_stabilisation"), "terminal", "1", "-1", "1.5"],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    lines = r.stdout.splitlines()
    header = lines[0].split(",")
    assert header == ["t", "x1", "x2", "x3", "x4", "x5", "x6", "x7", "x8", "u1", "u2", "u3", "V_N", "solve_time_s",
                      "iterations", "status", "decrease_ratio", "decrease_ok"]
    rows = [dict(zip(header, line.split(","))) for line in lines[1:]]
    assert all(len(row) == len(header) for row in rows)
    # the example flies with the config's 50 ms CPU budget: on a loaded machine a step may time out
    assert all(row["status"] in ("ok", "acceptable", "fallback_cpu_time") for row in rows)
    # the runtime's (9) monitor: undefined at the first step, defined after two solved steps
    assert rows[0]["decrease_ratio"] == "nan" and rows[0]["decrease_ok"] == "0"
    solved = [i for i, row in enumerate(rows) if row["status"] == "ok"]
    assert any(i - 1 in solved and row["decrease_ratio"] != "nan" for i, row in enumerate(rows) if i in solved)
    assert {row["decrease_ok"] for row in rows} <= {"0", "1"}
    assert [float(rows[0][k]) for k in ("x1", "x2", "x3")] == [1.0, -1.0, 1.5]


@pytest.mark.parametrize("args", [["foo"], ["proposed", "1", "x", "2"], ["proposed", "1", "2"], ["terminal", "1", "2", "inf"]])
def test_firmware_example_refuses_a_bad_start(args: list[str]) -> None:
    """A start that is not three finite numbers (a typo, one missing) is the usage line, exit 2,
    not a flight from a start the user did not give."""
    make("qn-lib", "build/bin/firmware_point_stabilisation")
    r = subprocess.run([str(BUILD / "bin" / "firmware_point_stabilisation"), *args], capture_output=True, text=True,
                       timeout=60)
    assert r.returncode == 2 and r.stdout == ""
    assert len(r.stderr.strip().splitlines()) == 1 and r.stderr.startswith("usage:")


@pytest.mark.parametrize("budget, code", [("1e-9", 1), ("fast", 2), ("-1", 2)])
def test_firmware_example_budget_from_environment(budget: str, code: int) -> None:
    """QN_MAX_CPU_TIME replaces the config's budget (make test-aarch64 gives emulation more): one
    out of reach of any solve makes every step a fallback; a bad value is a one-line error, exit 2."""
    make("qn-lib", "build/bin/firmware_point_stabilisation")
    r = subprocess.run([str(BUILD / "bin" / "firmware_point_stabilisation"), "proposed"], capture_output=True,
                       text=True, timeout=600, env={**os.environ, "QN_MAX_CPU_TIME": budget})
    assert r.returncode == code, r.stderr
    if code == 2:
        assert r.stdout == "" and len(r.stderr.strip().splitlines()) == 1
    else:
        assert {line.split(",")[15] for line in r.stdout.splitlines()[1:]} == {"fallback_cpu_time"}


def test_solution_fields(cfg, CController) -> None:
    c = CController(cfg, "proposed")
    assert c.backend == "c" and c.controller == "proposed" and c.variant == "paper_proposed"
    assert c.horizon == cfg.horizon and c.ipopt_version.startswith("3.")
    s = c.solve(X0, XREF)
    assert s.status == "ok" and s.solved and s.ipopt_status == "Solve_Succeeded" and s.iterations > 0
    assert s.states.shape == (cfg.horizon + 1, NX) and s.inputs.shape == (cfg.horizon, NU)
    np.testing.assert_allclose(s.states[0], X0, atol=1e-9)
    np.testing.assert_array_equal(s.inputs[0], s.u)
    assert np.isfinite(s.value_function) and s.solve_time_s > 0
    # the plan obeys the Euler model (11), and the generated dyn_disc is that model
    x1 = c.dynamics(s.states[0], s.inputs[0])
    np.testing.assert_allclose(x1, s.states[1], atol=1e-7)
    np.testing.assert_allclose(x1, np.array(euler_step(s.states[0], s.inputs[0], cfg.airframe, cfg.delta)).ravel(),
                               rtol=0, atol=1e-12)


def test_options(cfg, CController) -> None:
    c = CController(cfg, "terminal", max_iter=7)
    assert c.options.max_iter == 7 and c.options.tol == cfg.solver.tol and c.options.max_cpu_time == 10.0
    c.set_options(max_cpu_time=0.2)
    assert c.options.max_cpu_time == 0.2
    with pytest.raises(RuntimeError, match="bad_options"):
        c.set_options(tol=-1.0)
    assert c.options.tol == cfg.solver.tol
    with pytest.raises(RuntimeError, match="bad_options"):
        CController(cfg, "terminal", print_level=99)


@pytest.mark.parametrize("where", ["x0", "x_ref"])
@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_bad_input(cfg, CController, where, bad) -> None:
    c = CController(cfg, "proposed")
    u_init = build(cfg, "proposed").u_init
    x0, xr = X0.copy(), XREF.copy()
    (x0 if where == "x0" else xr)[4] = bad
    s = c.solve(x0, xr)
    assert s.status == "bad_input" and s.ipopt_status == "not_called" and s.iterations == 0
    np.testing.assert_array_equal(s.u, u_init)
    assert np.isnan(s.value_function)
    # with a plan: its next input
    plan = c.solve(X0, XREF)
    s = c.solve(x0, xr)
    assert s.status == "bad_input"
    np.testing.assert_array_equal(s.u, plan.inputs[1])


def test_fallback_max_iter(cfg, CController) -> None:
    ocp = build(cfg, "proposed")
    lo, hi = ocp.lbw[ocp.layout.u(0)], ocp.ubw[ocp.layout.u(0)]
    c = CController(cfg, "proposed", max_iter=1)
    s = c.solve(X0, XREF)
    assert s.status == "fallback_max_iter" and s.ipopt_status == "Maximum_Iterations_Exceeded"
    np.testing.assert_array_equal(s.u, ocp.u_init)
    c.set_options(max_iter=cfg.solver.max_iter)
    plan = c.solve(X0, XREF)
    assert plan.solved
    c.set_options(max_iter=1)
    for k in (1, 2, 3):  # repeated failures walk along the plan
        s = c.solve(XREF, XREF)
        assert s.status == "fallback_max_iter"
        np.testing.assert_array_equal(s.u, plan.inputs[k])
        assert np.all(s.u >= lo) and np.all(s.u <= hi)
    np.testing.assert_array_equal(s.states[0], plan.states[3])


def test_fallback_cpu_time(cfg, CController) -> None:
    c = CController(cfg, "terminal", max_cpu_time=1e-9)
    s = c.solve(X0, XREF)
    assert s.status == "fallback_cpu_time" and not s.solved
    assert s.ipopt_status == "User_Requested_Stop"  # the runtime's budget, on this thread's CPU clock
    np.testing.assert_array_equal(s.u, build(cfg, "terminal").u_init)


def test_cold_start_after_failure_and_reset(cfg, CController) -> None:
    a, b = CController(cfg, "proposed"), CController(cfg, "proposed")
    a.solve(X0, XREF)
    a.solve(X0 * np.nan, XREF)       # failure: the next solve is cold
    a.reset()
    cold = b.solve(X0 * 0.5, XREF)
    s = a.solve(X0 * 0.5, XREF)
    assert s.iterations == cold.iterations
    np.testing.assert_array_equal(s.u, cold.u)


def test_tracking_reference(cfg, CController) -> None:
    a, b = CController(cfg, "proposed"), CController(cfg, "proposed")
    one = a.solve(X0, XREF)
    per_node = b.solve(X0, np.tile(XREF, (cfg.horizon + 1, 1)))
    np.testing.assert_array_equal(one.u, per_node.u)
    ramp = np.tile(XREF, (cfg.horizon + 1, 1))
    ramp[:, 0] = np.linspace(0.0, 1.0, cfg.horizon + 1)
    assert not np.allclose(b.solve(X0, ramp).states, per_node.states)  # u0 is saturated in both
    with pytest.raises(ValueError, match="x_ref must have shape"):
        b.solve(X0, np.zeros((3, NX)))
    with pytest.raises(ValueError, match="x0 must have shape"):
        b.solve(np.zeros(7), XREF)


def test_stray_ipopt_opt_is_ignored(cfg, CController, tmp_path: Path, monkeypatch) -> None:
    expected = CController(cfg, "proposed").solve(X0, XREF)
    (tmp_path / "ipopt.opt").write_text("max_iter 0\ntol 1e-1\nprint_level 12\nnot_an_option 3\n")
    monkeypatch.chdir(tmp_path)
    s = CController(cfg, "proposed").solve(X0, XREF)
    assert s.status == "ok" and s.iterations == expected.iterations
    np.testing.assert_array_equal(s.u, expected.u)


def test_missing_variant_and_stale_digest(cfg, CController) -> None:
    from quadnmpc.pybind.controller import CLibraryError
    with pytest.raises(CLibraryError, match="not in the C library.*quadnmpc codegen --config <its config> --out DIR` and `quadnmpc build"):
        CController("nosuch_proposed")
    stale = cfg.replace(Q=tuple(q * 2 for q in cfg.Q))
    with pytest.raises(CLibraryError, match="another version of .*paper.toml .config digest differs") as e:
        CController(stale, "proposed")
    assert f"--out {REPO / 'generated'}` and `make -C {REPO} build`" in str(e.value)  # the checkout's own config
    assert "\n" not in str(e.value) and isinstance(e.value, RuntimeError)
    by_name = CController("paper_terminal")
    assert by_name.controller == "terminal" and by_name.digest == cfg.digest


def test_library_not_built_message(monkeypatch) -> None:
    import builtins

    from quadnmpc.pybind import controller
    real_import = builtins.__import__

    def no_ffi(name, globals=None, locals=None, fromlist=(), level=0):
        if fromlist and "_ffi" in fromlist:
            raise ImportError("No module named '_ffi'")
        return real_import(name, globals, locals, fromlist, level)

    monkeypatch.setattr(builtins, "__import__", no_ffi)
    with pytest.raises(controller.CLibraryError, match="run `make build`"):
        controller.CController("paper_proposed")


def test_variant_controller_mismatch(CController) -> None:
    from quadnmpc.pybind.controller import CLibraryError
    with pytest.raises(CLibraryError, match="is the terminal controller, not proposed"):
        CController("paper_terminal", "proposed")


def test_solvers_in_threads_match_serial(cfg, CController) -> None:
    """Solvers are independent values: two threads give the serial results. (Ipopt + MUMPS is not
    reentrant; pybind serializes the C solves with one lock and releases the GIL meanwhile.)"""
    import threading
    starts = [np.concatenate([s, np.zeros(5)]) for s in cfg.scenario.starts[:2]]

    def loop(ctl, x, out):
        for _ in range(5):
            s = ctl.solve(x, XREF)
            out.append(s.u.copy())
            x = ctl.dynamics(x, s.u)

    serial = []
    for x in starts:
        out: list = []
        loop(CController(cfg, "proposed"), x, out)
        serial.append(out)
    results: list[list] = [[], []]
    threads = [threading.Thread(target=loop, args=(CController(cfg, "proposed"), x, results[i]))
               for i, x in enumerate(starts)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    for a, b in zip(serial, results):
        np.testing.assert_array_equal(np.array(a), np.array(b))


def test_diagnostics_reach_python_and_the_log(cfg, CController, tmp_path: Path) -> None:
    """qn_stats' primal/dual infeasibility, KKT ordering, inertia corrections and lock wait come
    through Solution to every /control/step message (and a log without them still reads)."""
    from quadnmpc.flight.fly import fly
    from quadnmpc.flight.plants import PlantOptions
    from quadnmpc.logs.reader import read_run
    s = CController(cfg, "proposed").solve(X0, XREF)
    assert s.status == "ok" and s.kkt_ordering == "stage" and 0 <= s.primal_infeasibility <= 1e-6
    assert np.isfinite(s.dual_infeasibility) and s.inertia_corrections >= 0 and s.lock_wait_s >= 0
    assert CController(cfg, "proposed", linear_solver="mumps").solve(X0, XREF).kkt_ordering == "mumps"
    _, path = fly(cfg, "proposed", "c", X0, XREF, 0.5, None, PlantOptions(), tmp_path / "d.mcap", progress=False)
    steps = read_run(path).steps
    assert len(steps) == 10 and all(st["kkt_ordering"] == "stage" and st["primal_infeasibility"] <= 1e-6
                                    and st["inertia_corrections"] >= 0 and st["lock_wait_s"] >= 0 for st in steps)
