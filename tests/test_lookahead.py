"""The look-ahead study on one setting and a few steps: its settings, and a summary that equals what
its MCAP logs say."""
from __future__ import annotations

import math

import numpy as np
import pytest

from quadnmpc.flight.metrics import LYAPUNOV_SLACK, lyapunov_held

from quadnmpc.studies import lookahead
from quadnmpc.flight.closed_loop import stage_cost
from quadnmpc.codegen.certificate import certify
from quadnmpc.codegen.config import CONTROLLERS, load
from conftest import REPO
from quadnmpc.logs.reader import read_run

DELTA = ((0.1, "delta_0_1.toml"),)


@pytest.fixture(scope="module")
def flown(tmp_path_factory):
    out = tmp_path_factory.mktemp("lookahead")
    runs = lookahead.fly_all(out, REPO / "configs", lambda label: None, horizons=(20,), deltas=DELTA, starts=(4,), tmax=1.5)
    return out, runs


def test_setting_changes_only_N_lambda_and_the_cpu_limit():
    base = load(REPO / "configs" / "delta_0_1.toml")
    cfg = lookahead.setting(REPO / "configs", "delta_0_1.toml", 40)
    assert cfg.horizon == cfg.certificate.lambda_ == 40 and cfg.solver.max_cpu_time == lookahead.SOLVER_CPU_S
    assert cfg.R == base.R and cfg.Q == base.Q and cfg.delta == base.delta == 0.1
    assert lookahead.planned() == 3 * 3 * len(lookahead.STARTS) * 2


def test_runs_equal_their_logs(flown):
    out, runs = flown
    assert [(r.controller, r.start, r.horizon, r.delta) for r in runs] == [(c, "S4", 20, 0.1) for c in CONTROLLERS]
    cfg = lookahead.setting(REPO / "configs", "delta_0_1.toml", 20)
    for r in runs:
        data = read_run(out / r.log)
        assert data.run["backend"] == "casadi" and len(data.steps) == 15 and not r.converged
        err = np.linalg.norm(data.array("x")[:, :3] - data.array("x_ref")[:, :3], axis=1)
        assert r.rms_window_mm == pytest.approx(1e3 * math.sqrt(np.mean(err**2)), rel=1e-12)  # the run fills 1.5 s
        l = stage_cost(cfg, r.controller)
        V = data.array("value_function")
        ratios = [(a - b) / l(s["x"], s["u"], s["x_ref"]) for a, b, s in zip(V, V[1:], data.steps)]
        assert r.ratios == pytest.approx(ratios, rel=1e-9)
        assert math.isnan(r.time_1mm_s) and math.isnan(r.time_10cm_s)  # 1.6 m away after 1.5 s


def test_summary_pools_the_ratios_and_states_the_certificates(flown):
    _, runs = flown
    rows = lookahead.summary(runs, REPO / "configs")
    assert [(r["N"], r["delta_s"], r["controller"]) for r in rows] == [(20, 0.1, c) for c in CONTROLLERS]
    cfg = lookahead.setting(REPO / "configs", "delta_0_1.toml", 20)
    for row, run in zip(rows, runs):
        assert row["alpha_paper"] == certify(cfg).alpha_N and row["alpha_numeric"] == certify(cfg, "numeric").alpha_N
        assert row["9_numeric"] == "no cert."  # alpha_numeric < 0 at N = 20, delta = 0.1 s
        assert row["ratio_median"] == np.median(run.ratios) and row["ratio_min"] == min(run.ratios)
        assert row["time_1mm_s"] == math.inf and row["lookahead_s"] == pytest.approx(2.0)


def test_9_held_is_one_test_with_the_solver_allowance():
    """flight.metrics.lyapunov_held: the closed loop's lyapunov_ok, RunResult.lyapunov_holds (this
    study's holds_numeric) and so the log summary and campaigns all read (9) through it."""
    assert lyapunov_held((2.0, 1.0), 1.5, 0.5) is True                         # V = V_prev - alpha l
    assert lyapunov_held((2.0, 1.0), 1.5 + 0.9 * LYAPUNOV_SLACK * 2.0, 0.5) is True  # within the allowance
    assert lyapunov_held((2.0, 1.0), 1.5 + 1.1 * LYAPUNOV_SLACK * 2.0, 0.5) is False
    assert lyapunov_held(None, 1.0, 0.5) is None                                # the first step
    assert lyapunov_held((math.nan, 1.0), 1.0, 0.5) is None and lyapunov_held((2.0, 1.0), math.nan, 0.5) is None
