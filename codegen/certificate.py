"""The stability certificate of Theorem 1: a growth bound gamma_i, the performance index (8) and the
stabilizing horizon, with the weight condition (16) of Theorem 2.

Two methods give the growth: "paper", Theorem 2's bound (17)/(25) from the maneuver (18); and
"numeric", the growth of the OCP near hover computed by its Riccati recursion (riccati.py), which
holds for the config's weights (the paper's bound does not: docs/results.md)."""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Iterable

from . import riccati
from .config import CERTIFICATE_METHODS, Config, ConfigError

METHODS = CERTIFICATE_METHODS
# Methods whose verdict does not hold, and where that is shown: Theorem 2's growth bound is exceeded
# by the OCP's own value function (docs/results.md), so its alpha_N certifies nothing.
REFUTED = {"paper": "docs/results.md"}
MIN_HORIZON = 4        # thrust and attitude rates of a thrice-differentiable maneuver need N >= 4
NUMERIC_MIN_HORIZON = 2  # (8) is defined for N >= 2; the numeric growth needs no maneuver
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


def first_positive_horizon(gammas: Iterable[float], min_horizon: int) -> int | None:
    """The smallest N >= min_horizon with alpha_N > 0 for the growth gamma_1, gamma_2, ... (read up
    to SEARCH_LIMIT terms), or None."""
    log_p = 0.0
    for n, g in enumerate(gammas, 1):
        if n > SEARCH_LIMIT:
            break
        if n >= 2:
            log_p += math.log1p(-1.0 / g)
            if n >= min_horizon and _alpha(g, log_p) > 0:
                return n
    return None


# (16) bounds r_i by a gain times one entry of Q: r1 by q6, r2 by q7, r3 by q8 (0-based below).
WEIGHT_LIMIT_ROWS = (5, 6, 7)


def weight_limit_gains(cfg: Config, sigma: float) -> tuple[float, float, float]:
    """The gains of the weight condition (16): r_i <= gain_i q_(WEIGHT_LIMIT_ROWS[i])."""
    a = cfg.airframe
    return (sigma / 16.0, sigma * (a.K_phi / a.tau_phi) ** 2, sigma * (a.K_theta / a.tau_theta) ** 2)


def stabilizing_horizon(delta: float, sigma: float, lam: int, rho: int) -> int | None:
    """The smallest N >= 4 with alpha_N > 0 for the paper's growth bound, or None when none is
    found up to SEARCH_LIMIT."""
    return first_positive_horizon(growth_bound(SEARCH_LIMIT, delta, sigma, lam, rho), MIN_HORIZON)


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
    method: str = "paper"

    @property
    def holds(self) -> bool:
        """The method's growth is a true bound of the OCP's value function (REFUTED: not the paper's)."""
        return self.method not in REFUTED

    @property
    def stable(self) -> bool:
        """Theorem 1 applies at the configured horizon: alpha_N > 0, and for the paper's growth
        bound also N >= 4 (its maneuver needs them: (25) alone gives alpha_3 > 0) and (16), which
        Theorem 2 needs (the numeric growth is that of the config's weights)."""
        if self.method == "numeric":
            return self.alpha_N > 0 and self.horizon >= NUMERIC_MIN_HORIZON
        return self.alpha_N > 0 and self.horizon >= MIN_HORIZON and self.weights_ok

    def as_json(self) -> dict[str, Any]:
        return {
            "delta": self.delta, "sigma": self.sigma, "lambda": self.lambda_, "rho": self.rho,
            "horizon": self.horizon, "gamma": self.gamma, "alpha_N": self.alpha_N,
            "stabilizing_horizon": self.stabilizing_horizon, "weights_ok": self.weights_ok,
            "weight_limits": self.weight_limits, "angles_ok": self.angles_ok, "stable": self.stable,
            "method": self.method, "refuted": not self.holds,
        }


def certify(cfg: Config, method: str = "paper") -> Certificate:
    """The certificate of a configured controller by `method` ("paper" or "numeric"). The numeric
    one raises ConfigError unless Q > 0 (its growth is a ratio to ||x - x_r||^2_Q)."""
    if method not in METHODS:
        raise ValueError(f"unknown certificate method {method!r}")
    c = cfg.certificate
    if method == "paper":
        gamma = growth_bound(cfg.horizon, cfg.delta, c.sigma, c.lambda_, c.rho)
        horizon = stabilizing_horizon(cfg.delta, c.sigma, c.lambda_, c.rho)
    else:
        riccati.check_positive_Q(cfg)
        lq = riccati.hover_lq(cfg, "proposed")
        gamma = [g for _, g in zip(range(cfg.horizon), riccati.growth_sequence(lq))]
        horizon = first_positive_horizon(riccati.growth_sequence(lq), NUMERIC_MIN_HORIZON)
    limits = weight_limits(cfg, c.sigma)
    b = cfg.bounds
    angles_ok = all(abs(x) <= ANGLE_LIMIT_DEG for x in (*b.roll_deg, *b.pitch_deg))
    weights_ok = angles_ok and all(r <= limits[k] for r, k in zip(cfg.R, ("r1", "r2", "r3")))
    return Certificate(
        delta=cfg.delta, sigma=c.sigma, lambda_=c.lambda_, rho=c.rho, horizon=cfg.horizon,
        gamma=gamma, alpha_N=performance_index(gamma), stabilizing_horizon=horizon,
        weights_ok=weights_ok, weight_limits=limits, angles_ok=angles_ok, method=method,
    )


def enforced(cfg: Config) -> Certificate:
    """The certificate of the config's own method ([certificate] method): the one codegen enforces,
    whose alpha_N the descriptor carries and the closed loop checks (9) against."""
    return certify(cfg, cfg.certificate.method)


def certified_stable(cfg: Config) -> bool:
    """Theorem 1 applies to the config at its horizon by a certificate that holds (today only the
    numeric one): the descriptor's and qn_problem_info's certified_stable."""
    return any(v.get("stable", False) and not v.get("refuted", True) for v in verdicts(cfg).values())


def default_decrease_alpha(cfg: Config) -> float:
    """The bar of decrease_ok when [solver] decrease_alpha is not given: the numeric certificate's
    alpha_N where it is > 0 (then (9) holds near hover with it), else 0 ("V_N decreases")."""
    v = verdicts(cfg)["numeric"]
    return max(v.get("alpha_N", 0.0), 0.0)


def decrease_alpha(cfg: Config) -> float:
    """qn_options.decrease_alpha of the config: [solver] decrease_alpha, else the default."""
    a = cfg.solver.decrease_alpha
    return default_decrease_alpha(cfg) if a is None else a


def weight_refusal(cfg: Config, controller: str, q: Iterable[float], r: Iterable[float]) -> str | None:
    """Why qn_set_weights would refuse q, r for the variant (cfg, controller), in the C runtime's
    words (c_runtime/src/weights.c, qn_check_weights), or None when it would take them."""
    q, r = [float(x) for x in q], [float(x) for x in r]
    for name, values in (("q", q), ("r", r)):
        for i, x in enumerate(values):
            if not (math.isfinite(x) and x > 0):
                return f"{name}{i + 1} = {x:g} must be finite and > 0"
    if controller == "proposed":
        for i, (gain, row) in enumerate(zip(weight_limit_gains(cfg, cfg.certificate.sigma), WEIGHT_LIMIT_ROWS)):
            if r[i] > gain * q[row]:
                return (f"r{i + 1} = {r[i]:g} exceeds its limit {gain * q[row]:g} of the weight condition (16) "
                        f"({gain:g} q{row + 1})")
    return None


def verdicts(cfg: Config) -> dict[str, dict[str, Any]]:
    """Both methods' certificates as JSON objects, for a descriptor or a report: method ->
    Certificate.as_json(), or {"method": m, "error": why} when the method does not apply."""
    out: dict[str, dict[str, Any]] = {}
    for m in METHODS:
        try:
            out[m] = certify(cfg, m).as_json()
        except ConfigError as e:
            out[m] = {"method": m, "error": str(e)}
    return out


def verdict_line(v: dict[str, Any]) -> str:
    """One line for a verdict of verdicts(): the method, alpha_N and the stabilizing horizon."""
    if "error" in v:
        return f"{v['method']} certificate: not available ({v['error']})"
    sh = v["stabilizing_horizon"]
    verdict = "stable" if v["stable"] else "not certified"
    if v["refuted"]:
        verdict = f"would say {verdict}, but its bound is refuted ({REFUTED[v['method']]})"
    return (f"{v['method']} certificate: alpha_N = {v['alpha_N']:.4g} at N = {v['horizon']}, stabilizing horizon "
            f"{sh if sh is not None else 'none found'}: {verdict}")
