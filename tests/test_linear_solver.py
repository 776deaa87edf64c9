"""The KKT solvers of the C runtime fly the same flights: SuiteSparse LDL in the OCP's stage order
(c_runtime/src/kkt_ldl.c), the block LDL^T over the stage blocks (kkt_block.c) and Debian's MUMPS
(the general-purpose reference). Two independent closed loops on the Euler plant (11), one per
linear solver, from every scenario start of the paper setting, both controllers: same statuses and
Ipopt iterations at every step, inputs equal to 1e-9 (MUMPS) or 1e-12 (the block LDL^T, which
factorizes the same matrices in the same stage order)."""
from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from conftest import assert_iterations_agree
from quadnmpc.codegen.config import DEFAULT_CONFIG, load
from conftest import ensure_built

# the other solver and how close its inputs stay to LDL's over SECONDS of every flight
TOLERANCES = {"mumps": 1e-9, "block": 1e-12}
SECONDS = 6.0  # per start: the approach, where the bounds are active and the iterations vary


@pytest.fixture(scope="module")
def cfg():
    """A CPU-time budget out of reach: a timeout on a loaded machine is a fallback in one loop only."""
    ensure_built()
    cfg = load(DEFAULT_CONFIG)
    return cfg.replace(solver=dataclasses.replace(cfg.solver, max_cpu_time=30.0))


@pytest.mark.parametrize("other", tuple(TOLERANCES))
@pytest.mark.parametrize("controller", ("proposed", "terminal"))
def test_ldl_flies_as_the_others(cfg, controller, other) -> None:
    from quadnmpc.pybind.controller import CController
    ldl, alt = CController(cfg, controller, linear_solver="ldl"), CController(cfg, controller, linear_solver=other)
    assert (ldl.options.linear_solver, alt.options.linear_solver) == ("ldl", other)
    xr = np.concatenate([cfg.scenario.target, np.zeros(5)])
    worst = 0.0
    for start in cfg.scenario.starts:
        ldl.reset()
        alt.reset()
        x_l = x_o = np.concatenate([start, np.zeros(5)])
        iterations: tuple[list[int], list[int]] = ([], [])
        for k in range(int(round(SECONDS / cfg.delta))):
            a, b = ldl.solve(x_l, xr), alt.solve(x_o, xr)
            assert a.status == b.status == "ok", (start, k, a.status, b.status)
            iterations[0].append(a.iterations)
            iterations[1].append(b.iterations)
            worst = max(worst, float(np.max(np.abs(a.u - b.u))))
            x_l, x_o = ldl.dynamics(x_l, a.u), alt.dynamics(x_o, b.u)
        assert_iterations_agree(*iterations)
    assert worst <= TOLERANCES[other], worst


def test_linear_solver_is_fixed_at_creation(cfg) -> None:
    """Ipopt builds the linear solver with its algorithm: qn_set_options refuses a change (rather
    than ignoring it) and keeps the options in effect; an unknown name is refused at creation."""
    from quadnmpc.pybind.controller import CController, CSolverError
    c = CController(cfg, "proposed", linear_solver="mumps")
    ffi, lib = c._ffi, c._lib
    change = ffi.new("qn_options *", {"tol": 1e-8, "max_iter": 100, "max_cpu_time": 1.0, "print_level": 0,
                                      "linear_solver": lib.QN_LINEAR_SOLVER_LDL})
    assert lib.qn_set_options(c._solver, change) == lib.QN_ERR_OPTIONS
    in_effect = ffi.new("qn_options *")
    assert lib.qn_get_options(c._solver, in_effect) == lib.QN_OK
    assert in_effect.linear_solver == lib.QN_LINEAR_SOLVER_MUMPS
    with pytest.raises(CSolverError, match="linear_solver must be one of ldl, mumps, block"):
        CController(cfg, "proposed", linear_solver="ma57")


def test_the_casadi_backend_says_it_runs_mumps(cfg, tmp_path, capsys) -> None:
    """CasADi's Ipopt has MUMPS only: `run --backend casadi` says so in one line when the config names
    another KKT solver (paper.toml's "ldl"), not when it names MUMPS; the JSON and the log's run
    record name the solver that ran, for either backend."""
    from quadnmpc.cli import main
    from quadnmpc.logs.reader import read_run
    mumps = tmp_path / "mumps.toml"
    mumps.write_text(DEFAULT_CONFIG.read_text().replace('linear_solver = "ldl"', 'linear_solver = "mumps"', 1))
    assert load(mumps).solver.linear_solver == "mumps"
    for config, backend, ran, noted in ((DEFAULT_CONFIG, "casadi", "mumps", True), (mumps, "casadi", "mumps", False),
                                        (DEFAULT_CONFIG, "c", "ldl", False)):
        log = tmp_path / f"{backend}-{config.stem}.mcap"
        assert main(["run", "--config", str(config), "--backend", backend, "--tmax", "0.2", "--json",
                     "--log", str(log)]) == 0
        out, err = capsys.readouterr()
        assert json.loads(out)["linear_solver"] == ran and read_run(log).run["linear_solver"] == ran
        notes = [line for line in err.splitlines() if line.startswith("quadnmpc: note:")]
        assert notes == (['quadnmpc: note: the casadi backend runs MUMPS, CasADi\'s only KKT solver '
                          '([solver] linear_solver = "ldl" is the c backend\'s)'] if noted else [])
