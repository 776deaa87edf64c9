"""The maneuver of Theorem 2's proof, (18) and its inputs (20)-(22), and what those inputs really do
under the prediction model (11).

The proof obtains the inputs by substituting (11) into (18) for the rows x6 (vertical velocity,
(19)-(20)), x7 and x8 (attitude, (21)-(22)) only; the position rows and the horizontal-velocity
rows of (11) are never imposed. (23) then bounds the stage cost along the states of (18), which
(11) does not produce: from rest the inputs (20)-(22) are exactly hover, the vehicle does not move,
every stage costs l*(x0) = ||x0 - x_r||^2_Q, and the growth they give is gamma_k = k, whence
alpha_N = 0 in (8).
"""
from __future__ import annotations

import math

import numpy as np

from .config import NX, Config
from .model import euler_step, input_reference
from .ocp import running_cost


def _c_rho(j: int, rho: int) -> int:
    """C_rho = sum_{i=0}^{rho-1} C(rho, i) j^i, so that (j+1)^rho - j^rho = C_rho."""
    return sum(math.comb(rho, i) * j**i for i in range(rho))


def maneuver_state(x0: np.ndarray, x_r: np.ndarray, j: int, lam: int, rho: int) -> np.ndarray:
    """x[j] of (18): x0 + (j^rho / lambda^rho) (x_r - x0), each state interpolated on its own."""
    return x0 + (j**rho / lam**rho) * (x_r - x0)


def maneuver_input(cfg: Config, x0: np.ndarray, x_r: np.ndarray, j: int) -> np.ndarray:
    """u[j] of (20), (21), (22) for the maneuver of cfg's [certificate] lambda and rho."""
    a, c, d = cfg.airframe, cfg.certificate, cfg.delta
    lam_r, C = c.lambda_**c.rho, _c_rho(j, c.rho)
    xj = maneuver_state(x0, x_r, j, c.lambda_, c.rho)
    u1 = (a.g - C / (d * lam_r) * x0[5]) / (math.cos(xj[6]) * math.cos(xj[7]))
    u2 = (-C + d / a.tau_phi * (lam_r - j**c.rho)) / (d * a.K_phi / a.tau_phi * lam_r) * x0[6]
    u3 = (-C + d / a.tau_theta * (lam_r - j**c.rho)) / (d * a.K_theta / a.tau_theta * lam_r) * x0[7]
    return np.array([u1, u2, u3])


def flown_growth(cfg: Config, x0: np.ndarray, x_r: np.ndarray, horizon: int) -> tuple[list[float], np.ndarray]:
    """The inputs (20)-(22) applied to (11) from x0: sum_{j<k} l(x_j, u_j) / ||x0 - x_r||^2_Q for
    k = 1..horizon (the growth these inputs certify), and the states x_0..x_horizon they produce."""
    Q, R = np.array(cfg.Q), np.array(cfg.R)
    dx = x0 - x_r
    l_star = float(dx @ (Q * dx))
    x, total, out, states = np.array(x0, float), 0.0, [], [np.array(x0, float)]
    for j in range(horizon):
        u = maneuver_input(cfg, x0, x_r, j)
        total += float(running_cost(x, u, x_r, np.array(input_reference(x, cfg.airframe)).ravel(), Q, R))
        out.append(total / l_star)
        x = np.array(euler_step(x, u, cfg.airframe, cfg.delta)).ravel()
        states.append(x)
    return out, np.stack(states).reshape(-1, NX)
