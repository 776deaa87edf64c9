"""RotorPy's multirotor as a plant: its own physics (rotor speeds and motor lag, body and rotor
drag, its geometric attitude loop, wind), flown through its collective-thrust-and-attitude input.

The mapping between the model (10) and RotorPy (control_abstraction="cmd_ctatt"):
- thrust: the model's T is mass-normalised (m/s^2), RotorPy's cmd_thrust is a force: m T (N);
- attitude: (phi_cmd, theta_cmd) and the config's yaw psi are the model's Euler angles,
  R = Rz(psi) Ry(theta) Rx(phi) (codegen/model.py), i.e. scipy's intrinsic "ZYX" sequence with
  angles (psi, theta, phi); cmd_q is that rotation's quaternion, scalar last [i, j, k, w] as
  RotorPy writes it. Yaw is held at psi: every command carries it, RotorPy's loop holds it;
- the state back: p and v are RotorPy's x and v (world frame, z up, as the model's), (phi, theta)
  are the "ZYX" Euler angles of RotorPy's quaternion q.
RotorPy's step holds the motor commands of its attitude loop over dt, so dt is that loop's period;
one control interval delta is delta/dt of its steps with the input held. The wind (constant, plus
RotorPy's SinusoidWind for gusts) is evaluated at every step, as rotorpy.simulate does. Noise
(noise_std) is measurement noise here: the controller sees the state plus noise, RotorPy's physics
is never pushed off its own state. Only rotorpy's numpy modules are imported: never the torch ones
(rotorpy.wind.dryden_winds, the batched classes).
"""
from __future__ import annotations

import importlib
from typing import Any

import numpy as np
from rotorpy.vehicles.multirotor import Multirotor
from rotorpy.wind.default_winds import ConstantWind, SinusoidWind
from scipy.spatial.transform import Rotation

from ..codegen.config import NX, Config
from .plants import PlantOptions, held_input


def vehicle_params(vehicle: str) -> dict[str, Any]:
    """RotorPy's parameter dictionary of a vehicle (rotorpy/vehicles/<vehicle>_params.py)."""
    return importlib.import_module(f"rotorpy.vehicles.{vehicle}_params").quad_params


def thrust_limits(vehicle: str) -> tuple[float, float]:
    """Mass-normalised collective thrust at the rotor speed limits, m/s^2: n k_eta w^2 / m."""
    p = vehicle_params(vehicle)
    return tuple(p["num_rotors"] * p["k_eta"] * w**2 / p["mass"]  # type: ignore[return-value]
                 for w in (p["rotor_speed_min"], p["rotor_speed_max"]))


def attitude_quaternion(phi: float, theta: float, psi: float) -> np.ndarray:
    """The model's attitude R = Rz(psi) Ry(theta) Rx(phi) as RotorPy's quaternion [i, j, k, w]."""
    return Rotation.from_euler("ZYX", [psi, theta, phi]).as_quat()


def roll_pitch(q: np.ndarray) -> tuple[float, float]:
    """(phi, theta) of the model from RotorPy's quaternion [i, j, k, w]."""
    _psi, theta, phi = Rotation.from_quat(q).as_euler("ZYX")
    return float(phi), float(theta)


def command(u: np.ndarray, mass: float, psi: float) -> dict[str, np.ndarray | float]:
    """The model's input [T, phi_cmd, theta_cmd] as RotorPy's cmd_ctatt control."""
    return {"cmd_thrust": mass * float(u[0]), "cmd_q": attitude_quaternion(float(u[1]), float(u[2]), psi)}


def model_state(s: dict[str, np.ndarray]) -> np.ndarray:
    """RotorPy's state in the model's coordinates x = [p, v, phi, theta]."""
    return np.concatenate([s["x"], s["v"], roll_pitch(s["q"])])


class Wind:
    """The world-frame wind: RotorPy's ConstantWind plus, for gusts, its SinusoidWind."""

    def __init__(self, o: PlantOptions):
        self.parts = [ConstantWind(*o.wind)]
        if o.gust == "sinusoid":
            self.parts.append(SinusoidWind(amplitudes=np.array(o.gust_amplitude),
                                           frequencies=np.array(o.gust_frequency)))

    def update(self, t: float, position: np.ndarray) -> np.ndarray:
        return np.sum([np.asarray(w.update(t, position), float) for w in self.parts], axis=0)


class RotorpyPlant:
    """closed_loop.Plant on RotorPy: `state` is the measured state in the model's coordinates,
    `step(u)` advances RotorPy by delta, input held."""

    def __init__(self, cfg: Config, x0: np.ndarray, options: PlantOptions):
        options.validate(cfg.delta)
        self.options, self.psi, self.dt = options, cfg.airframe.yaw, options.dt
        self.substeps = int(round(cfg.delta / options.dt))
        p = vehicle_params(options.vehicle)
        self.mass = float(p["mass"])
        x0 = np.asarray(x0, float)
        hover = np.sqrt(self.mass * 9.81 / (p["num_rotors"] * p["k_eta"]))  # rotor speed at hover, rad/s
        self.true = {"x": x0[:3].copy(), "v": x0[3:6].copy(), "q": attitude_quaternion(x0[6], x0[7], self.psi),
                     "w": np.zeros(3), "wind": np.zeros(3), "rotor_speeds": np.full(p["num_rotors"], hover)}
        self.vehicle = Multirotor(p, self.true, control_abstraction="cmd_ctatt")
        self.wind = Wind(options)
        self.t = 0.0
        self._rng = np.random.default_rng(options.seed)
        self._pending = held_input(cfg)
        self.state = self._measure()

    def _measure(self) -> np.ndarray:
        x = model_state(self.true)
        if self.options.noise_std > 0:
            x = x + self._rng.normal(0.0, self.options.noise_std, NX)
        return x

    def step(self, u: np.ndarray) -> np.ndarray:
        applied = np.asarray(u, float)
        if self.options.delay:
            applied, self._pending = self._pending, applied.copy()
        control = command(applied, self.mass, self.psi)
        for _ in range(self.substeps):
            self.t += self.dt
            self.true["wind"] = self.wind.update(self.t, self.true["x"])
            self.true = self.vehicle.step(self.true, control, self.dt)
        self.state = self._measure()
        return self.state
