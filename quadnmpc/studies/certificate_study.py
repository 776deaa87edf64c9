"""Both certificates side by side (issue 10): the paper's growth bound (25) and the growth computed
near hover by the Riccati recursion, for Kamel et al.'s Q and for a unit Q; and the Riccati growth
checked against Ipopt on the nonlinear OCP (with its bounds) at sampled states."""
from __future__ import annotations

from typing import Any

import numpy as np

from ..flight.closed_loop import hover_reference
from ..codegen import riccati
from ..codegen.certificate import METHODS, certify, performance_index, weight_limits
from ..codegen.config import DEFAULT_CONFIG, Config, load
from ..codegen.maneuver import flown_growth

# The offsets along the worst direction of P_N (in ||.||_Q units: ||x - x_r||_Q = size).
WORST_SIZES = (0.01, 0.1, 1.0, 10.0)


def unit_q(cfg: Config) -> Config:
    """Q = 1 and R at 90 % of the limits of (16) for that Q (the rule behind paper.toml's R, unrounded)."""
    unit = cfg.replace(Q=(1.0,) * len(cfg.Q))
    limits = weight_limits(unit, cfg.certificate.sigma)
    return unit.replace(R=tuple(0.9 * limits[k] for k in ("r1", "r2", "r3")))


def certificates(cfg: Config) -> tuple[list[dict[str, Any]], str]:
    """One row per (Q, method): gamma_N, alpha_N, the stabilizing horizon and the verdict at N."""
    rows = []
    own = "Kamel" if cfg.Q == load(DEFAULT_CONFIG).Q else f"{cfg.name}'s"  # paper.toml's Q is Kamel et al.'s
    for label, c in ((own, cfg), ("unit", unit_q(cfg))):
        for method in METHODS:
            cert = certify(c, method)
            rows.append({"Q": label, "R": "(" + ", ".join(f"{r:.3g}" for r in c.R) + ")", "method": method,
                         "N": c.horizon, "gamma_2": cert.gamma[1], "gamma_N": cert.gamma[-1], "alpha_N": cert.alpha_N,
                         "stabilizing_horizon": cert.stabilizing_horizon, "certified": cert.stable})
    x_r = hover_reference(cfg.scenario.target)
    x0 = x_r.copy()
    x0[:3] = cfg.scenario.starts[0] if cfg.scenario.starts else x_r[:3] + [1.0, 0.0, 0.0]
    flown, _ = flown_growth(cfg, x0, x_r, cfg.horizon)
    note = (f"delta = {cfg.delta:g} s, N = {cfg.horizon}, sigma = {cfg.certificate.sigma:g}, lambda = "
            f"{cfg.certificate.lambda_}. paper: gamma_i of (25), independent of Q; numeric: gamma_i = "
            "lambda_max(Q^-1/2 P_i Q^-1/2) of the proposed OCP linearised at hover (codegen/riccati.py); "
            "stabilizing_horizon: the smallest N (>= 4 for paper, >= 2 for numeric) with alpha_N > 0. The paper's "
            "own inputs (20)-(22) flown on (11) from rest at S1 cost exactly k ||x0 - x_r||^2_Q over k steps: "
            f"gamma_N = {flown[-1]:.3f}, alpha_N = {abs(performance_index(flown)):.3f}.")
    return rows, note


def growth_checks(cfg: Config, ctl: Any,
                  cases_at_rest: list[tuple[str, np.ndarray]]) -> tuple[list[dict[str, Any]], str]:
    """V_N by Ipopt (`ctl`, the proposed controller of cfg) against x' P_N x of the Riccati recursion,
    along the worst direction and at the given (named) states."""
    lq = riccati.hover_lq(cfg)
    P = riccati.value_matrices(lq, cfg.horizon)[-1]
    gamma_N = riccati.growth_of(lq, P)
    x_r = hover_reference(cfg.scenario.target)
    d = riccati.worst_direction(lq, P)
    cases = [(f"worst dir. x{s:g}", x_r + s * d) for s in WORST_SIZES] + cases_at_rest
    rows = []
    for name, x0 in cases:
        dx = x0 - x_r
        q = float(dx @ lq.Q @ dx)
        ctl.reset()
        sol = ctl.solve(x0, x_r)
        V_lq = float(dx @ P @ dx)
        rows.append({"case": name, "status": sol.status, "Q_norm": q, "V_N ipopt": sol.value_function,
                     "V_N riccati": V_lq, "ratio ipopt": sol.value_function / q, "ratio riccati": V_lq / q,
                     "gap_%": 100.0 * (sol.value_function / V_lq - 1.0)})
    note = (f"N = {cfg.horizon}, delta = {cfg.delta:g} s. ratio = V_N(x0) / ||x0 - x_r||^2_Q; the numeric growth "
            f"gamma_N = {gamma_N:.3f} is the largest ratio riccati over all x0 (attained along the worst "
            f"direction {np.round(d / np.abs(d).max(), 3).tolist()}, [p, v, phi, theta] scaled to a largest entry "
            "of 1); the paper's (25) gives "
            f"{certify(cfg).gamma[-1]:.3f}. gap_% = V_N ipopt / V_N riccati - 1: where the input bounds become "
            "active the nonlinear OCP costs more than its linearisation.")
    return rows, note

