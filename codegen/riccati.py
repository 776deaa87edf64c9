"""The growth of Assumption A1.1 computed rather than bounded.

Near hover no input or attitude bound is active, so the OCP is a linear-quadratic problem: (11)
linearised at hover, x+ = A x + B u, and the second-order expansion of the running cost,
l(x, u) = x' Qs x + 2 x' S u + u' R u (for the proposed cost (13)-(14), u~(x) = u_hover + J x + ...
gives the cross weight S = -J' R). Its finite-horizon Riccati recursion gives V_i(x) = x' P_i x
exactly (to second order in the offset), so the worst growth over every direction is
gamma_i = lambda_max(Q^-1/2 P_i Q^-1/2), where ||x - x_r||^2_Q = x' Q x. (The multipliers of the
dynamics vanish at the equilibrium, so the model's curvature does not enter V's second order.)
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Iterator

import casadi as ca
import numpy as np

from .config import NU, NX, Config, ConfigError
from .model import euler_step, hover_input, input_reference
from .ocp import running_cost, terminal_weight


@dataclass(frozen=True)
class HoverLQ:
    """The OCP of one controller linearised at hover (deviations from x_r and u_hover)."""
    A: np.ndarray      # (8, 8)
    B: np.ndarray      # (8, 3)
    Qs: np.ndarray     # (8, 8) state weight of the expanded stage cost
    S: np.ndarray      # (8, 3) cross weight
    R: np.ndarray      # (3, 3)
    P0: np.ndarray     # V_0: 0 without terminal cost, T for the baseline
    Q: np.ndarray      # (8, 8) diag(q): the norm of A1.1, ||x - x_r||^2_Q


def hover_lq(cfg: Config, controller: str = "proposed") -> HoverLQ:
    """(11) and l of `controller` expanded to first and second order at hover."""
    if controller not in ("proposed", "terminal"):
        raise ValueError(f"unknown controller {controller!r}")
    a = cfg.airframe
    x, u, x_ref = ca.SX.sym("x", NX), ca.SX.sym("u", NU), np.zeros(NX)
    u_ref = input_reference(x, a) if controller == "proposed" else hover_input(a)
    l = running_cost(x, u, x_ref, u_ref, np.array(cfg.Q), np.array(cfg.R))
    xu = ca.vertcat(x, u)
    f = euler_step(x, u, a, cfg.delta)
    expand = ca.Function("hover_lq", [x, u], [ca.jacobian(f, x), ca.jacobian(f, u), ca.hessian(l, xu)[0]])
    A, B, H = (np.array(m) for m in expand(np.zeros(NX), hover_input(a)))
    H = H / 2.0  # l = z' (H/2) z to second order, z = (x, u - u_hover)
    P0 = terminal_weight(cfg) if controller == "terminal" else np.zeros((NX, NX))
    return HoverLQ(A, B, H[:NX, :NX], H[:NX, NX:], H[NX:, NX:], P0, np.diag(cfg.Q))


def riccati_step(lq: HoverLQ, P: np.ndarray) -> np.ndarray:
    """V_{i+1} from V_i: P+ = Qs + A'PA - (S + A'PB)(R + B'PB)^+ (S + A'PB)'. The pseudo-inverse
    covers R with zero entries (a PSD Hessian whose minimiser is not unique)."""
    G = lq.S + lq.A.T @ P @ lq.B
    P_next = lq.Qs + lq.A.T @ P @ lq.A - G @ np.linalg.pinv(lq.R + lq.B.T @ P @ lq.B) @ G.T
    return (P_next + P_next.T) / 2.0  # symmetric to rounding, so eigvalsh sees what it assumes


def value_matrices(lq: HoverLQ, horizon: int) -> list[np.ndarray]:
    """P_1 .. P_horizon with V_i(x) = x' P_i x."""
    out, P = [], lq.P0
    for _ in range(horizon):
        P = riccati_step(lq, P)
        out.append(P)
    return out


def check_positive_Q(cfg: Config) -> None:
    """gamma_i is a ratio to ||x - x_r||^2_Q: it is bounded only for Q > 0."""
    if min(cfg.Q) <= 0:
        raise ConfigError(f"{cfg.source}: [weights] Q: the numeric certificate needs every q_i > 0 "
                          f"(got {list(cfg.Q)})")


def _scaling(lq: HoverLQ) -> np.ndarray:
    return np.diag(1.0 / np.sqrt(np.diag(lq.Q)))  # Q^-1/2 of a diagonal Q


def growth_of(lq: HoverLQ, P: np.ndarray) -> float:
    """lambda_max(Q^-1/2 P Q^-1/2): max over x of V_i(x) / ||x - x_r||^2_Q."""
    W = _scaling(lq)
    return float(np.linalg.eigvalsh(W @ P @ W)[-1])


def worst_direction(lq: HoverLQ, P: np.ndarray) -> np.ndarray:
    """The unit-Q-norm offset x at which x'Px / x'Qx = lambda_max (its sign is arbitrary)."""
    W = _scaling(lq)
    _, vecs = np.linalg.eigh(W @ P @ W)
    return W @ vecs[:, -1]


def growth_sequence(lq: HoverLQ) -> Iterator[float]:
    """gamma_1, gamma_2, ... without end (the caller stops)."""
    P = lq.P0
    while True:
        P = riccati_step(lq, P)
        yield growth_of(lq, P)


def growth(cfg: Config, horizon: int, controller: str = "proposed") -> list[float]:
    """gamma_1 .. gamma_horizon of the OCP of `controller` near hover."""
    check_positive_Q(cfg)
    lq = hover_lq(cfg, controller)
    return [growth_of(lq, P) for P in value_matrices(lq, horizon)]
