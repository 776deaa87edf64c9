"""The stability certificate of Theorems 1 and 2: growth bound (17), performance index (8),
stabilizing horizon, and the weight condition (16)."""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from .config import Config

MIN_HORIZON = 4        # thrust and attitude rates of a thrice-differentiable maneuver need N >= 4
SEARCH_LIMIT = 10_000  # the stabilizing horizon is looked for up to here
ANGLE_LIMIT_DEG = 60.0  # Theorem 2 bounds |phi|, |theta| by 60 deg


def bounding_sequence(j: int, delta: float, sigma: float, lam: int, rho: int) -> float:
    """c_j of (17). Once the maneuver of lambda steps is over the state rests at x_r with
    u = u~(x_r), the stage cost is zero, and so is c_j."""
    if j >= lam:
        return 0.0
    shape = (lam**rho - j**rho) / lam**rho
    binomial_sum = sum(math.comb(rho, i) for i in range(rho))  # = 2^rho - 1
    return shape**2 + sigma / (delta**2 * lam**2) * binomial_sum**2


def growth_bound(horizon: int, delta: float, sigma: float, lam: int, rho: int) -> list[float]:
    """gamma_1 .. gamma_N of Assumption A1.1: gamma_k = sum_{j<k} c_j."""
    gamma, total = [], 0.0
    for j in range(horizon):
        total += bounding_sequence(j, delta, sigma, lam, rho)
        gamma.append(total)
    return gamma


def _alpha(gamma_n: float, log_p: float) -> float:
    """alpha_N of (8) written with P = prod_{k=2..N} (1 - 1/gamma_k) = exp(log_p), so that long
    horizons neither overflow nor cancel: alpha_N = 1 - (gamma_N - 1) P / (1 - P)."""
    return 1.0 - (gamma_n - 1.0) * math.exp(log_p) / -math.expm1(log_p)


def performance_index(gamma: list[float]) -> float:
    """alpha_N of (8) from gamma_1..gamma_N."""
    if len(gamma) < 2:
        raise ValueError("alpha_N needs N >= 2")
    if min(gamma[1:]) <= 1.0:
        raise ValueError("growth bound gamma_k must exceed 1 for k >= 2")
    return _alpha(gamma[-1], sum(math.log1p(-1.0 / g) for g in gamma[1:]))


def stabilizing_horizon(delta: float, sigma: float, lam: int, rho: int) -> int | None:
    """The smallest N >= 4 with alpha_N > 0, or None when none is found up to SEARCH_LIMIT."""
    gamma = growth_bound(SEARCH_LIMIT, delta, sigma, lam, rho)
    log_p = 0.0
    for n in range(2, SEARCH_LIMIT + 1):
        log_p += math.log1p(-1.0 / gamma[n - 1])
        if n >= MIN_HORIZON and _alpha(gamma[n - 1], log_p) > 0:
            return n
    return None


# (16) bounds r_i by a gain times one entry of Q: r1 by q6, r2 by q7, r3 by q8 (0-based below).
WEIGHT_LIMIT_ROWS = (5, 6, 7)


def weight_limit_gains(cfg: Config, sigma: float) -> tuple[float, float, float]:
    """The gains of the weight condition (16): r_i <= gain_i q_(WEIGHT_LIMIT_ROWS[i])."""
    a = cfg.airframe
    return (sigma / 16.0, sigma * (a.K_phi / a.tau_phi) ** 2, sigma * (a.K_theta / a.tau_theta) ** 2)


def weight_limits(cfg: Config, sigma: float) -> dict[str, float]:
    """The upper limits on r1, r2, r3 of the weight condition (16)."""
    gains = weight_limit_gains(cfg, sigma)
    return {f"r{i + 1}": gains[i] * cfg.Q[row] for i, row in enumerate(WEIGHT_LIMIT_ROWS)}


@dataclass(frozen=True)
class Certificate:
    delta: float
    sigma: float
    lambda_: int
    rho: int
    horizon: int
    gamma: list[float]
    alpha_N: float
    stabilizing_horizon: int | None
    weights_ok: bool
    weight_limits: dict[str, float]
    angles_ok: bool

    @property
    def stable(self) -> bool:
        """Theorem 1 applies: (16) holds and alpha_N > 0 at the configured horizon."""
        return self.weights_ok and self.alpha_N > 0

    def as_json(self) -> dict[str, Any]:
        return {
            "delta": self.delta, "sigma": self.sigma, "lambda": self.lambda_, "rho": self.rho,
            "horizon": self.horizon, "gamma": self.gamma, "alpha_N": self.alpha_N,
            "stabilizing_horizon": self.stabilizing_horizon, "weights_ok": self.weights_ok,
            "weight_limits": self.weight_limits, "angles_ok": self.angles_ok, "stable": self.stable,
        }


def certify(cfg: Config) -> Certificate:
    """The certificate of a configured controller."""
    c = cfg.certificate
    gamma = growth_bound(cfg.horizon, cfg.delta, c.sigma, c.lambda_, c.rho)
    limits = weight_limits(cfg, c.sigma)
    b = cfg.bounds
    angles_ok = all(abs(x) <= ANGLE_LIMIT_DEG for x in (*b.roll_deg, *b.pitch_deg))
    weights_ok = angles_ok and all(r <= limits[k] for r, k in zip(cfg.R, ("r1", "r2", "r3")))
    return Certificate(
        delta=cfg.delta, sigma=c.sigma, lambda_=c.lambda_, rho=c.rho, horizon=cfg.horizon,
        gamma=gamma, alpha_N=performance_index(gamma),
        stabilizing_horizon=stabilizing_horizon(cfg.delta, c.sigma, c.lambda_, c.rho),
        weights_ok=weights_ok, weight_limits=limits, angles_ok=angles_ok,
    )
