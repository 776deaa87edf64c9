"""The quadrotor of Section III-A: continuous model (10), Euler prediction model (11), u~(x) of (14),
and the equilibrium under an estimated world-frame acceleration d (docs/observer.md).

State x = [p (3), v (3), phi, theta], input u = [T, phi_cmd, theta_cmd]; yaw psi held at its reference.
Every function works on CasADi symbols and on numbers alike (numbers give casadi.DM).
"""
from __future__ import annotations

import casadi as ca
import numpy as np

from .config import NU, NX, Airframe


def thrust_direction(phi, theta, psi: float):
    """R e3 with R = Rz(psi) Ry(theta) Rx(phi): the body z axis in the world frame."""
    return ca.vertcat(
        ca.cos(phi) * ca.sin(theta) * ca.cos(psi) + ca.sin(phi) * ca.sin(psi),
        ca.cos(phi) * ca.sin(theta) * ca.sin(psi) - ca.sin(phi) * ca.cos(psi),
        ca.cos(phi) * ca.cos(theta),
    )


def continuous_dynamics(x, u, a: Airframe, disturbance=None, attitude_bias=None):
    """x' = f(x, u) of (10); `disturbance` is an extra world-frame acceleration d: v' = R e3 T - g e3 + d
    (the plants' true one, or the prediction model's estimate); `attitude_bias` b (rad, 2) is what the
    attitude loop holds beyond K u: phi' = (K_phi u2 + b_phi - phi) / tau_phi (likewise theta), the
    prediction model's estimate of a steady attitude mismatch (docs/observer.md)."""
    v, phi, theta = x[3:6], x[6], x[7]
    accel = thrust_direction(phi, theta, a.yaw) * u[0] - ca.vertcat(0, 0, a.g)
    if disturbance is not None:
        accel = accel + disturbance
    b = (0, 0) if attitude_bias is None else (attitude_bias[0], attitude_bias[1])
    return ca.vertcat(
        v,
        accel,
        (a.K_phi * u[1] + b[0] - phi) / a.tau_phi,
        (a.K_theta * u[2] + b[1] - theta) / a.tau_theta,
    )


def euler_step(x, u, a: Airframe, delta: float, disturbance=None, attitude_bias=None):
    """x+ = f_delta(x, u) of (11): one forward-Euler step of (10)."""
    return x + delta * continuous_dynamics(x, u, a, disturbance, attitude_bias)


def rk4_step(x, u, a: Airframe, h: float, disturbance=None):
    """One classical Runge-Kutta step of (10), input held: the plant's integrator."""
    k1 = continuous_dynamics(x, u, a, disturbance)
    k2 = continuous_dynamics(x + h / 2 * k1, u, a, disturbance)
    k3 = continuous_dynamics(x + h / 2 * k2, u, a, disturbance)
    k4 = continuous_dynamics(x + h * k3, u, a, disturbance)
    return x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


def attitude_commands(phi, theta, a: Airframe, attitude_bias=None):
    """The commands the attitude loop of (10) holds (phi, theta) with in steady state: (phi - b) / K."""
    b = (0, 0) if attitude_bias is None else (attitude_bias[0], attitude_bias[1])
    return (phi - b[0]) / a.K_phi, (theta - b[1]) / a.K_theta


def input_reference(x, a: Airframe, disturbance=None, attitude_bias=None):
    """u~(x) of (14): the input that holds altitude and the current attitude; with a disturbance d the
    thrust that holds altitude against it, (g - d_z) / (cos phi cos theta), with an attitude bias b
    the commands that hold the attitude, (phi - b) / K."""
    phi, theta = x[6], x[7]
    lift = a.g if disturbance is None else a.g - disturbance[2]
    return ca.vertcat(lift / (ca.cos(phi) * ca.cos(theta)), *attitude_commands(phi, theta, a, attitude_bias))


def equilibrium(disturbance, a: Airframe):
    """The hover under a constant d: thrust T and attitude (phi, theta) with R e3 T = g e3 - d, the
    yaw held at a.yaw (docs/observer.md). Returns (T, phi, theta); d = 0 gives (g, 0, 0)."""
    f = ca.vertcat(0, 0, a.g) - disturbance  # the force per mass the rotors must supply
    T = ca.norm_2(f)
    n = f / ca.fmax(T, 1e-9)                  # R e3; a free fall (T = 0) has no direction
    c, s = ca.cos(a.yaw), ca.sin(a.yaw)
    bx, by = c * n[0] + s * n[1], -s * n[0] + c * n[1]  # Rz(-psi) R e3 = [cos phi sin theta, -sin phi, cos phi cos theta]
    return T, ca.asin(ca.fmin(ca.fmax(-by, -1), 1)), ca.atan2(bx, n[2])


def equilibrium_input(disturbance, a: Airframe, attitude_bias=None):
    """u_r under d (and the attitude bias b): the input that holds the equilibrium of `equilibrium`
    (the baseline's u_r)."""
    T, phi, theta = equilibrium(disturbance, a)
    return ca.vertcat(T, *attitude_commands(phi, theta, a, attitude_bias))


def hover_input(a: Airframe) -> np.ndarray:
    """u_r = [g, 0, 0]: the constant input reference of the terminal-cost baseline."""
    return np.array([a.g, 0.0, 0.0])


def euler_function(a: Airframe, delta: float) -> ca.Function:
    """(11) as a CasADi Function x, u -> x+ (the Euler plant, and generated C for firmware)."""
    x, u = ca.SX.sym("x", NX), ca.SX.sym("u", NU)
    return ca.Function("dyn_disc", [x, u], [euler_step(x, u, a, delta)], ["x", "u"], ["x_next"])
