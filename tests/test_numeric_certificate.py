"""The numeric certificate: the Riccati growth near hover against Ipopt on the nonlinear OCP, its
alpha_N and stabilizing horizon, the config key, the CLI and codegen's refusal per method."""
from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from quadnmpc.flight.closed_loop import hover_reference
from quadnmpc.codegen import certificate as cert
from quadnmpc.codegen import emit, riccati
from quadnmpc.codegen.config import ConfigError, load
from quadnmpc.codegen.reference import CasadiController

X_REF = hover_reference([0.0, 0.0, 1.0])
KEYS = ("delta", "sigma", "lambda", "rho", "horizon", "gamma", "alpha_N", "stabilizing_horizon", "weights_ok",
        "weight_limits", "method")


def quadnmpc(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "quadnmpc", *args], capture_output=True, text=True)


@pytest.mark.parametrize("controller", ["proposed", "terminal"])
def test_riccati_value_matches_ipopt_at_small_offsets(cfg, controller):
    """V_N(x) = x' P_N x to second order: at 1 cm along the worst direction and along a random one
    (velocity and attitude too), Ipopt's V_N on the nonlinear OCP with its bounds agrees to 1e-4
    relative (dropping the cross weight S of u~(x) alone changes P_N by percents)."""
    lq = riccati.hover_lq(cfg, controller)
    P = riccati.value_matrices(lq, cfg.horizon)[-1]
    ctl = CasadiController(cfg, controller)
    rng = np.random.default_rng(1)
    for d in (riccati.worst_direction(lq, P), rng.normal(size=8) * [1, 1, 1, 1, 1, 1, 0.2, 0.2]):
        dx = 0.01 * d / np.linalg.norm(d)
        ctl.reset()
        sol = ctl.solve(X_REF + dx, X_REF)
        assert sol.status == "ok"
        assert sol.value_function == pytest.approx(dx @ P @ dx, rel=1e-4)


def test_large_offsets_saturate_and_cost_more_than_the_quadratic(cfg):
    """1 m from x_r the input bounds are active: V_N exceeds x' P_N x (here by more than 5 %)."""
    P = riccati.value_matrices(riccati.hover_lq(cfg), cfg.horizon)[-1]
    dx = np.zeros(8)
    dx[0] = 1.0
    sol = CasadiController(cfg, "proposed").solve(X_REF + dx, X_REF)
    assert sol.value_function > 1.05 * (dx @ P @ dx)


def test_dropping_the_cross_weight_fails_the_ipopt_check(cfg):
    """The check above can fail: without the cross weight S (u~ taken constant, its J'RJ dropped) the
    Riccati value misses Ipopt's by more than 1e-3 (ten times the check's 1e-4) along its own worst
    direction."""
    lq = riccati.hover_lq(cfg)
    no_cross = riccati.HoverLQ(lq.A, lq.B, np.diag(cfg.Q), np.zeros_like(lq.S), lq.R, lq.P0, lq.Q)
    P = riccati.value_matrices(no_cross, cfg.horizon)[-1]
    d = riccati.worst_direction(no_cross, P)
    dx = 0.01 * d / np.linalg.norm(d)
    sol = CasadiController(cfg, "proposed").solve(X_REF + dx, X_REF)
    assert abs(sol.value_function / (dx @ P @ dx) - 1) > 1e-3


def test_growth_is_the_worst_ratio_and_at_rest_is_only_a_lower_bound(cfg):
    """gamma_N = max_x V_N(x) / ||x||^2_Q: Ipopt at the worst direction attains it, and every state at
    rest (position offsets only) gives less: sampling at rest underestimates the growth."""
    lq = riccati.hover_lq(cfg)
    P = riccati.value_matrices(lq, cfg.horizon)[-1]
    gamma_N = riccati.growth_of(lq, P)
    assert cert.certify(cfg, "numeric").gamma[-1] == pytest.approx(gamma_N, rel=1e-12)
    dx = 0.01 * riccati.worst_direction(lq, P)
    assert dx @ P @ dx / (dx @ lq.Q @ dx) == pytest.approx(gamma_N, rel=1e-9)
    ctl = CasadiController(cfg, "proposed")
    sol = ctl.solve(X_REF + dx, X_REF)
    assert sol.value_function / (dx @ lq.Q @ dx) == pytest.approx(gamma_N, rel=1e-4)
    Wp = np.diag(1 / np.sqrt(np.diag(lq.Q)))[:3, :3]
    at_rest = float(np.linalg.eigvalsh(Wp @ P[:3, :3] @ Wp)[-1])
    assert at_rest < gamma_N - 0.5


def test_numeric_certificate_of_the_paper_setting(cfg):
    c = cert.certify(cfg, "numeric")
    assert c.method == "numeric" and len(c.gamma) == cfg.horizon and c.gamma[0] == pytest.approx(1.0)
    assert all(b >= a for a, b in zip(c.gamma, c.gamma[1:]))
    assert c.alpha_N == pytest.approx(cert.performance_index(c.gamma))
    n = c.stabilizing_horizon
    assert n is not None and n > cfg.horizon and not c.stable  # N = 20 is not certified
    assert cert.certify(cfg.replace(horizon=n), "numeric").alpha_N > 0
    assert cert.certify(cfg.replace(horizon=n - 1), "numeric").alpha_N <= 0
    assert cert.certify(cfg.replace(horizon=n), "numeric").stable


def test_numeric_growth_depends_on_Q_the_paper_bound_does_not(cfg):
    unit = cfg.replace(Q=(1.0,) * 8)
    assert cert.certify(unit).gamma == cert.certify(cfg).gamma
    assert cert.certify(unit, "numeric").gamma[-1] != pytest.approx(cert.certify(cfg, "numeric").gamma[-1], rel=1e-3)


def test_numeric_certificate_needs_Q_positive(cfg):
    with pytest.raises(ConfigError, match="q_i > 0"):
        cert.certify(cfg.replace(Q=(80.0, 80.0, 120.0, 80.0, 80.0, 100.0, 0.0, 10.0)), "numeric")
    both = cert.verdicts(cfg.replace(Q=(0.0,) * 8))
    assert "error" in both["numeric"] and both["paper"]["method"] == "paper"


def test_config_method_key(tmp_path, cfg):
    text = (tmp_path / "x.toml")
    src = (cfg.source and open(cfg.source).read())
    text.write_text(src.replace("rho = 1 ", 'method = "numeric"\nrho = 1 ', 1))
    numeric = load(text)
    assert numeric.certificate.method == "numeric" and cfg.certificate.method == "paper"
    assert numeric.digest == cfg.digest  # the method does not shape the OCP
    text.write_text(src.replace("rho = 1 ", 'method = "exact"\nrho = 1 ', 1))
    with pytest.raises(ConfigError, match=r"\[certificate\] method: must be one of paper, numeric"):
        load(text)


def test_codegen_refuses_per_the_configs_method_and_names_the_other(cfg):
    emit.check_stable(cfg, allow_unstable=False)  # paper: N = 20 >= 4
    numeric = cfg.replace(certificate=cfg.certificate.__class__(**{**vars(cfg.certificate), "method": "numeric"}))
    with pytest.raises(emit.UnstableHorizonError) as e:
        emit.check_stable(numeric, allow_unstable=False)
    msg = str(e.value)
    sh = cert.certify(cfg, "numeric").stabilizing_horizon
    assert f"below the stabilizing horizon {sh} of the numeric certificate" in msg
    assert "paper certificate: alpha_N = 0.9212" in msg and "\n" not in msg
    emit.check_stable(numeric, allow_unstable=True)
    emit.check_stable(numeric.replace(horizon=sh), allow_unstable=False)


def test_codegen_prints_both_verdicts(tmp_path, capsys):
    from quadnmpc.cli import main
    from quadnmpc.codegen.config import DEFAULT_CONFIG
    assert main(["codegen", "--config", str(DEFAULT_CONFIG), "--out", str(tmp_path / "generated")]) == 0
    err = capsys.readouterr().err
    assert ("paper certificate: alpha_N = 0.9212 at N = 20, stabilizing horizon 4: would say stable, but its "
            "bound is refuted (docs/results.md) (the config's method)") in err
    assert "numeric certificate: alpha_N = -1.458 at N = 20, stabilizing horizon 43: not certified" in err


def test_cli_method_json_keys():
    for method in ("paper", "numeric"):
        r = quadnmpc("certificate", "--method", method, "--json")
        assert r.returncode == 0, r.stderr
        c = json.loads(r.stdout)
        assert all(k in c for k in KEYS) and c["method"] == method
    r = quadnmpc("certificate", "--json")
    assert json.loads(r.stdout)["method"] == "paper"
    r = quadnmpc("certificate", "--method", "numeric")
    assert r.returncode == 0 and "Riccati" in r.stdout and "stabilizing horizon" in r.stdout


def test_cli_bad_method_exits_2():
    r = quadnmpc("certificate", "--method", "exact")
    assert r.returncode == 2 and "invalid choice" in r.stderr
