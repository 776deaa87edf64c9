"""The disturbance observer (docs/observer.md): a Kalman filter on the model augmented with an estimated
world-frame acceleration d, and the bound that keeps the equilibrium under d inside the input bounds.

Per axis the filter's state is [p, v, d]: zero-order-hold kinematics over one sampling interval with
the acceleration the previous input commanded, a = R e3(x_prev) T_prev - g e3, and a random-walk d;
it measures p and v. The three axes share one 3 x 3 covariance (the same model and noise on each).
Both are CasADi functions: generated into C (the runtime's observer.c calls them) and called as they
are by the casadi backend, so the two backends run the same arithmetic. The bookkeeping around them
(when to restart, what a reset or a bad measurement does) is `Observer` below and observer.c.
"""
from __future__ import annotations

import casadi as ca
import numpy as np

from .config import NU, NX, ObserverSettings

# The observer's state s = [p^ (3), v^ (3), d^ (3), P (3 x 3, row-major)] and its noise numbers.
N_STATE = 18
D_SLICE = slice(6, 9)
OBSERVER_NOISE = ("acceleration_std", "disturbance_rate", "position_std", "velocity_std", "initial_disturbance_std")
# The bound's inputs: the equilibrium's [T, phi_cmd, theta_cmd] and attitude [phi, theta], low and high.
N_BOUNDS = NU + 2


def observer_step(model, s, x, x_prev, u_prev, noise, anchor):
    """s+ from s and the measured state x: with anchor = 0 a Kalman predict (from x_prev under u_prev
    over delta) and update (with p, v of x); with anchor = 1 a restart: p^, v^ from x, d^ kept, P the
    measurement noise and the initial d uncertainty. `model`: ocp.ModelConstants (symbols of theta)."""
    from .model import thrust_direction
    sa, sr, sp, sv, sd0 = (noise[i] for i in range(len(OBSERVER_NOISE)))
    dt = model.delta
    F = ca.vertcat(ca.horzcat(1, dt, dt ** 2 / 2), ca.horzcat(0, 1, dt), ca.horzcat(0, 0, 1))
    G = ca.vertcat(dt ** 2 / 2, dt, 0)  # how an acceleration held over the step moves [p, v, d]
    Qn = sa ** 2 * (G @ G.T) + ca.diag(ca.vertcat(0, 0, sr ** 2 * dt))
    Rn = ca.diag(ca.vertcat(sp ** 2, sv ** 2))
    H = ca.horzcat(ca.SX.eye(2), ca.SX.zeros(2, 1))
    P = ca.reshape(s[9:18], 3, 3).T
    accel = thrust_direction(x_prev[6], x_prev[7], model.yaw) * u_prev[0] - ca.vertcat(0, 0, model.g)
    P_pred = F @ P @ F.T + Qn
    S = H @ P_pred @ H.T + Rn
    K = P_pred @ H.T @ ca.inv(S)
    IKH = ca.SX.eye(3) - K @ H
    P_new = IKH @ P_pred @ IKH.T + K @ Rn @ K.T  # Joseph form: stays symmetric and positive
    z = []
    for i in range(3):
        zi = F @ ca.vertcat(s[i], s[3 + i], s[6 + i]) + G * accel[i]
        z.append(zi + K @ (ca.vertcat(x[i], x[3 + i]) - H @ zi))
    filtered = ca.vertcat(*(z[i][0] for i in range(3)), *(z[i][1] for i in range(3)), *(z[i][2] for i in range(3)),
                          ca.reshape(P_new.T, 9, 1))
    restarted = ca.vertcat(x[0:6], s[D_SLICE], ca.reshape(ca.diag(ca.vertcat(sp ** 2, sv ** 2, sd0 ** 2)), 9, 1))
    return ca.if_else(anchor > 0.5, restarted, filtered)


def disturbance_bound(model, d, lo, hi):
    """d itself when its equilibrium (model.equilibrium) lies inside the bounds lo, hi (N_BOUNDS each:
    thrust, roll and pitch commands, then roll and pitch), else the d whose equilibrium is the nearest
    inside them, coordinate by coordinate: T, phi, theta clipped and mapped back, d = g e3 - R e3 T."""
    from .model import equilibrium, thrust_direction
    T, phi, theta = equilibrium(d, model)
    Tc = ca.fmin(ca.fmax(T, lo[0]), hi[0])
    phic = ca.fmin(ca.fmax(phi, ca.fmax(model.K_phi * lo[1], lo[3])), ca.fmin(model.K_phi * hi[1], hi[3]))
    thetac = ca.fmin(ca.fmax(theta, ca.fmax(model.K_theta * lo[2], lo[4])), ca.fmin(model.K_theta * hi[2], hi[4]))
    inside = ca.logic_and(ca.logic_and(Tc == T, phic == phi), thetac == theta)
    bounded = ca.vertcat(0, 0, model.g) - thrust_direction(phic, thetac, model.yaw) * Tc
    return ca.if_else(inside, d, bounded)


def bounds_of(lbw: np.ndarray, ubw: np.ndarray, u0: slice, x1: slice) -> tuple[np.ndarray, np.ndarray]:
    """lo, hi of disturbance_bound from the OCP's bounds: stage 0's inputs and node 1's attitude
    (c_runtime/src/observer.c reads the same entries of the descriptor)."""
    lo = np.concatenate([lbw[u0], lbw[x1][6:8]])
    hi = np.concatenate([ubw[u0], ubw[x1][6:8]])
    return lo, hi


def functions(theta: ca.SX, model) -> dict[str, ca.Function]:
    """observer_step(s, x, x_prev, u_prev, theta, noise, anchor) and
    disturbance_bound(d, lo, hi, theta), over the symbols of theta (`model` reads them)."""
    s, x, x_prev, u_prev = ca.SX.sym("s", N_STATE), ca.SX.sym("x", NX), ca.SX.sym("x_prev", NX), ca.SX.sym("u_prev", NU)
    noise, anchor = ca.SX.sym("noise", len(OBSERVER_NOISE)), ca.SX.sym("anchor")
    d, lo, hi = ca.SX.sym("d", 3), ca.SX.sym("lo", N_BOUNDS), ca.SX.sym("hi", N_BOUNDS)
    return {
        "observer_step": ca.Function("observer_step", [s, x, x_prev, u_prev, theta, noise, anchor],
                                     [observer_step(model, s, x, x_prev, u_prev, noise, anchor)],
                                     ["s", "x", "x_prev", "u_prev", "theta", "noise", "anchor"], ["s_next"]),
        "disturbance_bound": ca.Function("disturbance_bound", [d, lo, hi, theta],
                                         [disturbance_bound(model, d, lo, hi)],
                                         ["d", "lo", "hi", "theta"], ["d_bounded"]),
    }


class Observer:
    """The casadi backend's estimator: the bookkeeping of c_runtime/src/observer.c around the same
    generated functions. `disturbance` is the estimate in effect (bounded); with the observer off it
    is what set() gave (0 after a reset)."""

    def __init__(self, fns: dict[str, ca.Function], settings: ObserverSettings, lo: np.ndarray, hi: np.ndarray):
        self._step, self._bound = fns["observer_step"], fns["disturbance_bound"]
        self._noise = np.array(settings.noise())
        self._lo, self._hi = lo, hi
        self.enabled = settings.enabled
        self.reset()

    def reset(self) -> None:
        """d^ = 0; the next measurement restarts the filter (qn_reset_warm_start)."""
        self._s = np.zeros(N_STATE)
        self._pending: tuple[np.ndarray, np.ndarray] | None = None  # (x, u) of the previous call

    @property
    def disturbance(self) -> np.ndarray:
        return self._s[D_SLICE].copy()

    def bounded(self, d: np.ndarray, theta: np.ndarray) -> np.ndarray:
        return np.array(self._bound(d, self._lo, self._hi, theta)).ravel()

    def set(self, d: np.ndarray, theta: np.ndarray) -> bool:
        """qn_set_disturbance: False (and nothing changed) unless d is 3 finite numbers."""
        d = np.asarray(d, float)
        if d.shape != (3,) or not np.all(np.isfinite(d)):
            return False
        self._s[D_SLICE] = self.bounded(d, theta)
        return True

    def measure(self, x: np.ndarray, theta: np.ndarray) -> None:
        """Before a solve from the finite measured state x: filter (or restart), then bound d^."""
        if self.enabled:
            x_prev, u_prev = self._pending if self._pending is not None else (np.zeros(NX), np.zeros(NU))
            s = np.array(self._step(self._s, x, x_prev, u_prev, theta, self._noise,
                                    0.0 if self._pending is not None else 1.0)).ravel()
            s[D_SLICE] = self.bounded(s[D_SLICE], theta)
            self._s = s
        self._pending = None

    def applied(self, x: np.ndarray, u: np.ndarray) -> None:
        """After a solve from x (solved or fallen back): u is the input the next step predicts with."""
        if self.enabled:
            self._pending = (np.asarray(x, float).copy(), np.asarray(u, float).copy())

    def skipped(self) -> None:
        """A call without a usable measurement: d^ stays, the next measurement restarts p^, v^."""
        self._pending = None
