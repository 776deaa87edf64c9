"""Plants the controller flies against: the Euler model (11) it predicts with, the continuous
model (10) integrated by RK4 at a finer step, with optional mismatch, disturbance, noise and delay,
or RotorPy's multirotor in wind (rotorpy_plant.py)."""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..codegen.config import NU, NX, Airframe, Config
from ..codegen.model import continuous_dynamics, hover_input, rk4_step

PLANTS = ("euler", "rk4", "rotorpy")
VEHICLES = ("hummingbird", "crazyflie")  # RotorPy's airframes (rotorpy/vehicles/<name>_params.py)
GUSTS = ("none", "sinusoid")             # the wind's time-varying part (rotorpy only)
# RotorPy's step: its attitude loop runs at 1/dt and holds the motor commands over a step. 5 ms
# (200 Hz) is within 0.7 deg of 1 ms on 11 deg attitude steps and 4x cheaper (docs/real_air.md).
ROTORPY_DT = 0.005


def default_dt(kind: str) -> float:
    """The plant's integration step when none is given: RotorPy's 5 ms, else RK4's 1 ms."""
    return ROTORPY_DT if kind == "rotorpy" else PlantOptions().dt


class PlantOptionError(ValueError):
    """A plant option out of range; the message is one line."""


@dataclass(frozen=True)
class PlantOptions:
    kind: str = "euler"                                       # "euler": (11) at delta; "rk4": (10) by RK4;
                                                              # "rotorpy": RotorPy's Multirotor
    dt: float = 1e-3                                          # s, RK4 step, or RotorPy's step (its attitude loop)
    tau_scale: float = 1.0                                    # true tau_phi, tau_theta = scale * model's
    gain_scale: float = 1.0                                   # true K_phi, K_theta = scale * model's
    disturbance: tuple[float, float, float] = (0.0, 0.0, 0.0)  # m/s^2, constant world-frame acceleration
    noise_std: float = 0.0                                    # std of Gaussian noise added to the state each step
    seed: int = 0                                             # of the noise
    delay: bool = False                                       # apply each input one step late
    vehicle: str = ""                                         # rotorpy: one of VEHICLES
    wind: tuple[float, float, float] = (0.0, 0.0, 0.0)        # m/s, constant world-frame wind (rotorpy)
    gust: str = "none"                                        # rotorpy: "sinusoid" adds RotorPy's SinusoidWind
    gust_amplitude: tuple[float, float, float] = (3.0, 2.0, 0.0)  # m/s per world axis (sinusoid)
    gust_frequency: tuple[float, float, float] = (0.1, 0.2, 0.0)  # Hz per world axis (sinusoid)

    def validate(self, delta: float) -> None:
        def bad(name: str, msg: str) -> PlantOptionError:
            return PlantOptionError(f"plant option {name}: {msg}")
        if self.kind not in PLANTS:
            raise bad("kind", f"must be one of {', '.join(PLANTS)} (got {self.kind!r})")
        if not (0 < self.dt <= delta) or not np.isfinite(self.dt):
            raise bad("dt", f"must be in (0, delta = {delta}] s (got {self.dt})")
        if self.kind != "euler" and abs(delta / self.dt - round(delta / self.dt)) > 1e-9:
            raise bad("dt", f"must divide delta = {delta} s into whole steps (got {self.dt})")
        for name in ("tau_scale", "gain_scale"):
            v = getattr(self, name)
            if not (0.1 <= v <= 10.0):
                raise bad(name, f"must be in [0.1, 10] (got {v})")
        if len(self.disturbance) != 3 or not np.all(np.isfinite(self.disturbance)) or \
                np.linalg.norm(self.disturbance) > 50.0:
            raise bad("disturbance", f"must be 3 finite accelerations of norm <= 50 m/s^2 (got {self.disturbance})")
        if not (np.isfinite(self.noise_std) and self.noise_std >= 0):
            raise bad("noise_std", f"must be a number >= 0 (got {self.noise_std})")
        if self.seed < 0:
            raise bad("seed", f"must be >= 0 (got {self.seed})")
        for name in ("wind", "gust_amplitude", "gust_frequency"):
            v = getattr(self, name)
            if len(v) != 3 or not np.all(np.isfinite(v)) or np.linalg.norm(v) > 30.0:
                raise bad(name, f"must be 3 finite numbers of norm <= 30 (got {v})")
        if min(self.gust_frequency) < 0:
            raise bad("gust_frequency", f"must be >= 0 Hz (got {self.gust_frequency})")
        if self.gust not in GUSTS:
            raise bad("gust", f"must be one of {', '.join(GUSTS)} (got {self.gust!r})")
        if self.kind == "rotorpy" and self.vehicle not in VEHICLES:
            raise bad("vehicle", f"must be one of {', '.join(VEHICLES)} (got {self.vehicle!r})")
        # an option the flight would not use is refused, not ignored
        default = PlantOptions()
        for name, why in self.ignored().items():
            if getattr(self, name) != getattr(default, name):
                raise bad(name, why)

    def ignored(self) -> dict[str, str]:
        """The options this plant does not use, each with why (in the order they are checked)."""
        out: dict[str, str] = {}
        if self.kind == "rotorpy":  # RotorPy's physics is its own
            out.update(dict.fromkeys(("tau_scale", "gain_scale", "disturbance"),
                                     "applies to the euler and rk4 plants only (rotorpy: use the wind)"))
        else:
            out.update(dict.fromkeys(("vehicle", "wind", "gust"), "needs the rotorpy plant (--plant rotorpy)"))
        if self.kind == "euler":
            out["dt"] = "the euler plant steps (11) at delta: dt applies to the rk4 and rotorpy plants only"
        if self.gust != "sinusoid":
            out.update(dict.fromkeys(("gust_amplitude", "gust_frequency"),
                                     "applies to the sinusoid gust only (--gust sinusoid)"))
        return out

    def as_json(self) -> dict[str, object]:
        return dataclasses.asdict(self)


def true_airframe(a: Airframe, o: PlantOptions) -> Airframe:
    """The vehicle as it is, when it differs from the model the controller predicts with."""
    return dataclasses.replace(a, tau_phi=a.tau_phi * o.tau_scale, tau_theta=a.tau_theta * o.tau_scale,
                               K_phi=a.K_phi * o.gain_scale, K_theta=a.K_theta * o.gain_scale)


def transition(cfg: Config, o: PlantOptions) -> ca.Function:
    """x_k, u_k -> x_{k+1} over one sampling interval delta, input held."""
    a = true_airframe(cfg.airframe, o)
    x, u = ca.SX.sym("x", NX), ca.SX.sym("u", NU)
    d = ca.DM(o.disturbance)
    if o.kind == "euler":
        x_next = x + cfg.delta * continuous_dynamics(x, u, a, d)
    else:
        x_next = x
        for _ in range(int(round(cfg.delta / o.dt))):
            x_next = rk4_step(x_next, u, a, o.dt, d)
    return ca.Function("plant", [x, u], [x_next])


def held_input(cfg: Config) -> np.ndarray:
    """The hover input within the bounds: what the vehicle holds before any controller input."""
    return np.clip(hover_input(cfg.airframe), cfg.bounds.u_min, cfg.bounds.u_max)


class Simulator:
    """The plant: `state` is the true state, `step(u)` advances it by delta."""

    def __init__(self, cfg: Config, x0: np.ndarray, options: PlantOptions = PlantOptions()):
        options.validate(cfg.delta)
        self.options = options
        self._f = transition(cfg, options)
        self._rng = np.random.default_rng(options.seed)
        self._pending = held_input(cfg)
        self.state = np.asarray(x0, float).copy()

    def step(self, u: np.ndarray) -> np.ndarray:
        applied = u
        if self.options.delay:
            applied, self._pending = self._pending, np.asarray(u, float).copy()
        x = np.array(self._f(self.state, applied)).ravel()
        if self.options.noise_std > 0:
            x = x + self._rng.normal(0.0, self.options.noise_std, NX)
        self.state = x
        return x
