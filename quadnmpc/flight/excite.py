"""An excitation flight, the log `quadnmpc identify` fits: a pilot (no MPC) flies a train of
doublets on the roll and pitch commands around a hover.

A doublet is +A for T seconds then -A for T: it leaves the velocity where it found it, so the
vehicle stays near its hover. Roll and pitch draw their own half-lengths T (uniform in DOUBLET_S,
seeded), so the two axes are excited independently and at every time scale from the loop's tau to
well past it. The thrust holds the altitude (a PD on z over cos(phi) cos(theta)) and a slow PD on
the horizontal position (0.5 rad/s, well below the attitude loop) keeps the vehicle near the target.
The pilot is not the MPC on purpose: the MPC answers every step with a new command, and a command
that jumps every delta is what a first-order fit of a second-order loop gets most wrong (on RotorPy's
hummingbird K came out 1.2 from a closed-loop MPC log, 1.04 from doublets). The applied input, clipped
to the config's bounds, is what the log records.
"""
from __future__ import annotations

import math

import numpy as np

from ..codegen.config import NU, Config
from ..codegen.solution import Solution, is_fallback

DOUBLET_S = (0.15, 1.2)  # s, the range of the doublets' half-lengths
EXCITATION = "excitation"  # the status of the pilot's steps in the log (no OCP was solved)
Z_GAINS = (4.0, 3.0)       # altitude PD: 1/s^2, 1/s (2 rad/s, damping 0.75)
XY_GAINS = (0.25, 0.7)     # horizontal PD: 1/s^2, 1/s (0.5 rad/s, damping 0.7)


def fell_back(status: str) -> bool:
    """solution.is_fallback for a step of any flight: a pilot's step solved no OCP, but its input
    is the pilot's own, not the previous plan's, so it is no fallback (consecutive_fallbacks is 0)."""
    return status != EXCITATION and is_fallback(status)


def doublet_train(amplitude: float, duration: float, rng: np.random.Generator) -> list[tuple[float, float]]:
    """(start time, level) of each level change over `duration`: +A, -A, +A, -A, ..."""
    changes, t = [], 0.0
    while t < duration:
        T = float(rng.uniform(*DOUBLET_S))
        changes += [(t, amplitude), (t + T, -amplitude)]
        t += 2 * T
    return changes


def level(changes: list[tuple[float, float]], t: float) -> float:
    """The train's level at time t (0 before it starts)."""
    value = 0.0
    for start, v in changes:
        if start > t + 1e-12:
            break
        value = v
    return value


class ExcitationPilot:
    """closed_loop.Controller of an excitation flight. `controller` names the config's OCP only so
    that the closed loop can log l(x, u) as for any flight; `backend` is "excite"."""
    backend = "excite"

    def __init__(self, cfg: Config, amplitude_deg: float, duration: float, seed: int):
        self.cfg, self.controller = cfg, cfg.controller
        self.u_min, self.u_max = np.array(cfg.bounds.u_min), np.array(cfg.bounds.u_max)
        self.amplitude_deg, self.duration, self.seed = amplitude_deg, duration, seed
        self.ipopt_version = "none (excitation pilot)"
        self.linear_solver = "none (excitation pilot)"
        self.reset()

    def reset(self) -> None:
        rng = np.random.default_rng(self.seed)
        self.trains = [doublet_train(math.radians(self.amplitude_deg), self.duration, rng) for _ in range(2)]
        self._k = 0

    def command(self, x: np.ndarray, x_ref: np.ndarray, t: float) -> np.ndarray:
        a = self.cfg.airframe
        (kz, dz), (kp, kd) = Z_GAINS, XY_GAINS
        phi, theta = x[6], x[7]
        thrust = (a.g + kz * (x_ref[2] - x[2]) - dz * x[5]) / (math.cos(phi) * math.cos(theta))
        ax, ay = kp * (x_ref[:2] - x[:2]) - kd * x[3:5]
        c, s = math.cos(a.yaw), math.sin(a.yaw)  # small-angle inverse of R e3 T = a + g e3
        hold = np.array([(ax * s - ay * c) / (a.g * a.K_phi), (ax * c + ay * s) / (a.g * a.K_theta)])
        doublets = np.array([level(self.trains[0], t), level(self.trains[1], t)])
        return np.clip(np.concatenate([[thrust], hold + doublets]), self.u_min, self.u_max)

    def solve(self, x0: np.ndarray, x_ref: np.ndarray) -> Solution:
        x0 = np.asarray(x0, float)
        u = self.command(x0, np.asarray(x_ref, float), self._k * self.cfg.delta)
        self._k += 1
        horizon = self.cfg.horizon
        return Solution(u=u, status=EXCITATION, iterations=0, solve_time_s=0.0, value_function=math.nan,
                        states=np.tile(x0, (horizon + 1, 1)), inputs=np.tile(u, (horizon, 1)).reshape(horizon, NU),
                        ipopt_status="not_solved")

    def metadata(self) -> dict[str, str]:
        """flight.FlightHooks: the excitation in the `run` record."""
        import json
        return {"excite": json.dumps({"amplitude_deg": self.amplitude_deg, "seed": self.seed,
                                      "doublet_s": list(DOUBLET_S)})}

    def after_step(self, rec: object, log: object) -> None:
        pass

    def result(self) -> dict[str, str]:
        return {}
