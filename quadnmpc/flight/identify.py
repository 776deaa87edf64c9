"""Identifying the attitude loop of (10) from a flight log: tau and K of

    phi' = (K_phi u_2 - phi) / tau_phi,    theta' = (K_theta u_3 - theta) / tau_theta,

with the commands held over each step (the closed loop's zero-order hold). Held over delta, the
first-order loop is exactly y_{k+1} = a y_k + (1 - a) K u_k with a = exp(-delta / tau).

The fit is output error: the model is simulated from the commands alone (from the first measured
attitude) and (tau, K) minimise the simulated output's error (scipy.optimize.least_squares). The
one-step equation-error fit (linear least squares on y_{k+1} = a y_k + b u_k) only initialises it:
on a loop that is not first order its K is biased (issue 19: 1.04 for RotorPy's hummingbird, whose
steady gain is exactly 1). The first FIT_SPLIT of the samples fit, the rest is held out, and the
fit reported is on the held-out part: 100 (1 - ||y - y_sim|| / ||y - mean y||) percent (NRMSE).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from scipy.optimize import least_squares

from ..logs.reader import read_run
from ..logs.schema import LogError

FIT_SPLIT = 0.7           # the first 70 % fit, the last 30 % is held out
MIN_SAMPLES = 40          # steps: at least a few time constants on each side of the split
MIN_EXCITATION_RAD = math.radians(0.2)  # std of a command below this is no excitation


class IdentifyError(ValueError):
    """A log that cannot identify the airframe; the message is one line."""


@dataclass(frozen=True)
class AxisFit:
    tau: float           # s
    K: float             # -
    fit_percent: float   # NRMSE fit of the simulated output on the held-out samples
    equation_error: tuple[float, float]  # (tau, K) of the one-step fit that initialised it


@dataclass(frozen=True)
class Identification:
    phi: AxisFit
    theta: AxisFit
    samples: int
    delta: float
    source: str

    def as_json(self) -> dict[str, Any]:
        return {"tau_phi": self.phi.tau, "K_phi": self.phi.K, "tau_theta": self.theta.tau, "K_theta": self.theta.K,
                "fit_phi": self.phi.fit_percent, "fit_theta": self.theta.fit_percent, "samples": self.samples}

    def toml(self) -> str:
        """The [airframe] table's attitude loop, the fit in a comment (g and yaw are the vehicle's)."""
        return (f"[airframe]\n"
                f"# identified by `quadnmpc identify` from {self.source}: {self.samples} steps of {self.delta:g} s,\n"
                f"# output-error fit on the held-out last {100 * (1 - FIT_SPLIT):.0f} %: "
                f"roll {self.phi.fit_percent:.1f} %, pitch {self.theta.fit_percent:.1f} % (NRMSE)\n"
                f"tau_phi = {self.phi.tau:.4f}    # s\n"
                f"K_phi = {self.phi.K:.4f}      # -\n"
                f"tau_theta = {self.theta.tau:.4f}  # s\n"
                f"K_theta = {self.theta.K:.4f}    # -\n")


def simulate(tau: float, K: float, u: np.ndarray, y0: float, delta: float) -> np.ndarray:
    """The first-order loop's output y_0..y_n from y0 under the held commands u_0..u_{n-1}."""
    a = math.exp(-delta / tau)
    y = np.empty(len(u) + 1)
    y[0] = y0
    for k, uk in enumerate(u):
        y[k + 1] = a * y[k] + (1 - a) * K * uk
    return y


def equation_error(u: np.ndarray, y: np.ndarray, delta: float) -> tuple[float, float]:
    """(tau, K) of the one-step least-squares fit y_{k+1} = a y_k + b u_k (a clipped into (0, 1))."""
    (a, b), *_ = np.linalg.lstsq(np.column_stack([y[:-1], u]), y[1:], rcond=None)
    a = min(max(a, 1e-3), 1 - 1e-6)
    return -delta / math.log(a), b / (1 - a)


def nrmse_fit(y: np.ndarray, y_sim: np.ndarray) -> float:
    return float(100.0 * (1.0 - np.linalg.norm(y - y_sim) / max(np.linalg.norm(y - y.mean()), 1e-300)))


def fit_axis(u: np.ndarray, y: np.ndarray, delta: float) -> AxisFit:
    """u: the commands u_0..u_{n-1}; y: the measured attitude y_0..y_n."""
    split = int(FIT_SPLIT * len(u))
    tau0, K0 = equation_error(u[:split], y[:split + 1], delta)
    tau0, K0 = min(max(tau0, 0.2 * delta), 100 * delta), min(max(K0, 0.05), 20.0)

    def residual(p: np.ndarray) -> np.ndarray:
        return simulate(p[0], p[1], u[:split], y[0], delta)[1:] - y[1:split + 1]

    sol = least_squares(residual, [tau0, K0], bounds=([0.05 * delta, 1e-3], [1e3 * delta, 1e3]), x_scale="jac")
    tau, K = (float(v) for v in sol.x)
    held_out = simulate(tau, K, u[split:], y[split], delta)
    return AxisFit(tau, K, nrmse_fit(y[split:], held_out), (tau0, K0))


def identify(path: str | Path) -> Identification:
    """The attitude loop of the vehicle flown in a run or hil log (steps logged on /control/step)."""
    try:
        data = read_run(path)
    except LogError as e:
        raise IdentifyError(str(e)) from None
    name = str(data.path)
    if not data.steps:
        raise IdentifyError(f"{name}: no steps logged, nothing to identify from")
    x, u, t = data.array("x"), data.array("u"), data.array("t")
    if x.ndim != 2 or x.shape[1] < 8 or u.ndim != 2 or u.shape[1] < 3:
        raise IdentifyError(f"{name}: the steps carry no attitude (x needs phi, theta; u the attitude commands)")
    att, cmd = x[:, 6:8], u[:, 1:3]
    finite = np.isfinite(att).all(axis=1) & np.isfinite(cmd).all(axis=1)
    if not finite.all():
        raise IdentifyError(f"{name}: {int((~finite).sum())} steps have no finite attitude or attitude command")
    n = len(t) - 1  # transitions y_k -> y_{k+1}
    if n < MIN_SAMPLES:
        raise IdentifyError(f"{name}: {n + 1} steps are too short to identify from (at least {MIN_SAMPLES + 1})")
    dt = np.diff(t)
    delta = float(np.median(dt))
    if not (delta > 0 and np.allclose(dt, delta, rtol=1e-6, atol=1e-9)):
        raise IdentifyError(f"{name}: the steps are not evenly spaced in time (a log with gaps)")
    fits = []
    for i, axis in enumerate(("roll", "pitch")):
        if np.std(cmd[:n, i]) < MIN_EXCITATION_RAD:
            raise IdentifyError(f"{name}: no excitation: the {axis} command varies by less than "
                                f"{math.degrees(MIN_EXCITATION_RAD):g} deg (std); fly `quadnmpc run --excite` for a log "
                                f"to identify from")
        fits.append(fit_axis(cmd[:n, i], att[:, i], delta))
    return Identification(fits[0], fits[1], n, delta, name)
