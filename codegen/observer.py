"""The disturbance observer (docs/observer.md): a Kalman filter on the model augmented with an estimated
world-frame acceleration d and an attitude bias b, and the bound that keeps the equilibrium under
(d, b) inside the input bounds.

Per axis the translational filter's state is [p, v, d]: zero-order-hold kinematics over one sampling
interval with the acceleration the previous input commanded, a = R e3(x_prev) T_prev - g e3, and a
random-walk d; it measures p and v. The three axes share one 3 x 3 covariance (the same model and
noise on each). Per attitude axis the state is [phi, b]: the attitude loop of (10) held over the step
exactly, phi+ = a phi + (1 - a)(K u + b) with a = exp(-delta / tau), and a random-walk b; it measures
phi. b is what the vehicle's attitude holds beyond K u in steady state (a gain or trim mismatch of the
attitude loop), which d cannot explain: without it a steady attitude mismatch leaves a position
offset (Pannocchia and Rawlings: the disturbance model must explain every steady output mismatch).
Both are CasADi functions: generated into C (the runtime's observer.c calls them) and called as they
are by the casadi backend, so the two backends run the same arithmetic. The bookkeeping around them
(when to restart, what a reset or a bad measurement does) is `Observer` below and observer.c.
"""
from __future__ import annotations

import casadi as ca
import numpy as np

from .config import NU, NX, OBSERVER_NOISE, ObserverSettings

# The observer's state s = [p^ (3), v^ (3), d^ (3), b^ (2), (phi^, theta^), P (3 x 3, row-major),
# P_phi, P_theta (2 x 2 each, row-major)]; the estimate the OCP carries is [d^, b^] (ESTIMATE).
N_STATE = 30
D_SLICE = slice(6, 9)
B_SLICE = slice(9, 11)
ESTIMATE = slice(6, 11)
# The bound's inputs: the equilibrium's [T, phi_cmd, theta_cmd] and attitude [phi, theta], low and high.
N_BOUNDS = NU + 2
# A measurement whose normalized innovation squared (over its 8 states, against the filter's own
# innovation covariance) exceeds this is no measurement of the predicted vehicle (a glitch, or a
# reset of the state estimate): about 100 standard deviations on one state, where a chi-square of
# 8 degrees of freedom passes 100 once in 1e17. The filter restarts from it, d^ and b^ kept, as
# after a NaN; the next good measurement restarts it again.
INNOVATION_GATE = 1e4


def _kalman_update(P_pred, H, Rn, n: int):
    """Gain K, the Joseph-form covariance of one update (stays symmetric and positive) and the
    inverse innovation covariance S^-1 (for the gate)."""
    S_inv = ca.inv(H @ P_pred @ H.T + Rn)
    K = P_pred @ H.T @ S_inv
    IKH = ca.SX.eye(n) - K @ H
    return K, IKH @ P_pred @ IKH.T + K @ Rn @ K.T, S_inv


def _translation(model, s, x, x_prev, u_prev, sa, sr, sp, sv):
    """The [p, v, d] filter of every axis: p^ (3), v^ (3), d^ (3), P (9), and the normalized
    innovation squared of the p, v measured."""
    from .model import thrust_direction
    dt = model.delta
    F = ca.vertcat(ca.horzcat(1, dt, dt ** 2 / 2), ca.horzcat(0, 1, dt), ca.horzcat(0, 0, 1))
    G = ca.vertcat(dt ** 2 / 2, dt, 0)  # how an acceleration held over the step moves [p, v, d]
    Qn = sa ** 2 * (G @ G.T) + ca.diag(ca.vertcat(0, 0, sr ** 2 * dt))
    H = ca.horzcat(ca.SX.eye(2), ca.SX.zeros(2, 1))
    P_pred = F @ ca.reshape(s[13:22], 3, 3).T @ F.T + Qn
    K, P_new, S_inv = _kalman_update(P_pred, H, ca.diag(ca.vertcat(sp ** 2, sv ** 2)), 3)
    accel = thrust_direction(x_prev[6], x_prev[7], model.yaw) * u_prev[0] - ca.vertcat(0, 0, model.g)
    z, nis = [], 0
    for i in range(3):
        zi = F @ ca.vertcat(s[i], s[3 + i], s[6 + i]) + G * accel[i]
        innovation = ca.vertcat(x[i], x[3 + i]) - H @ zi
        z.append(zi + K @ innovation)
        nis += innovation.T @ S_inv @ innovation
    return [*(z[i][j] for j in range(3) for i in range(3))], ca.reshape(P_new.T, 9, 1), nis


def _attitude(model, s, x, u_prev, sat, sm, sb, axis: int):
    """The [attitude, b] filter of one axis (0 roll, 1 pitch): its attitude^, b^, P (4) and the
    normalized innovation squared of the attitude measured."""
    tau, gain = (model.tau_phi, model.K_phi) if axis == 0 else (model.tau_theta, model.K_theta)
    a = ca.exp(-model.delta / tau)
    F = ca.vertcat(ca.horzcat(a, 1 - a), ca.horzcat(0, 1))
    Qn = ca.diag(ca.vertcat(sm ** 2, sb ** 2 * model.delta))
    H = ca.horzcat(1, 0)
    P_pred = F @ ca.reshape(s[22 + 4 * axis:26 + 4 * axis], 2, 2).T @ F.T + Qn
    K, P_new, S_inv = _kalman_update(P_pred, H, sat ** 2, 2)
    z = F @ ca.vertcat(s[11 + axis], s[9 + axis]) + ca.vertcat((1 - a) * gain * u_prev[1 + axis], 0)
    innovation = x[6 + axis] - z[0]
    z = z + K * innovation
    return z[0], z[1], ca.reshape(P_new.T, 4, 1), innovation ** 2 * S_inv


def observer_step(model, s, x, x_prev, u_prev, noise, anchor):
    """s+ from s and the measured state x: with anchor = 0 a Kalman predict (from x_prev under u_prev
    over delta) and update (with p, v and the attitude of x); with anchor = 1, or a measurement past
    INNOVATION_GATE, a restart: p^, v^ and the attitude^ from x, d^ and b^ kept, P the measurement
    noise and the initial d, b uncertainty. `model`: ocp.ModelConstants (symbols of theta)."""
    sa, sr, sp, sv, sd0, sat, sm, sb, sb0 = (noise[i] for i in range(len(OBSERVER_NOISE)))
    (p_v_d, P, nis), roll, pitch = (_translation(model, s, x, x_prev, u_prev, sa, sr, sp, sv),
                                    _attitude(model, s, x, u_prev, sat, sm, sb, 0),
                                    _attitude(model, s, x, u_prev, sat, sm, sb, 1))
    filtered = ca.vertcat(*p_v_d, roll[1], pitch[1], roll[0], pitch[0], P, roll[2], pitch[2])
    restarted = ca.vertcat(x[0:6], s[ESTIMATE], x[6:8],
                           ca.reshape(ca.diag(ca.vertcat(sp ** 2, sv ** 2, sd0 ** 2)), 9, 1),
                           *[ca.vertcat(sat ** 2, 0, 0, sb0 ** 2)] * 2)
    # not "nis <= gate": a NaN or Inf innovation (x of 1e300) restarts too
    outlier = ca.logic_not(nis + roll[3] + pitch[3] <= INNOVATION_GATE)
    return ca.if_else(ca.logic_or(anchor > 0.5, outlier), restarted, filtered)


def disturbance_bound(model, e, lo, hi):
    """The estimate e = [d, b] bounded by the bounds lo, hi (N_BOUNDS each: thrust, roll and pitch
    commands, then roll and pitch). b: within [-K hi_cmd, -K lo_cmd], so that the level hover's commands
    -b / K lie inside the command bounds. d: itself when its equilibrium (model.equilibrium) lies inside
    the bounds (the attitude within K [lo_cmd, hi_cmd] + b and the attitude bounds), else the d whose
    equilibrium is the nearest inside them, coordinate by coordinate: T, phi, theta clipped and mapped
    back, d = g e3 - R e3 T."""
    from .model import equilibrium, thrust_direction
    d = e[0:3]
    b = [ca.fmin(ca.fmax(e[3 + i], -gain * hi[1 + i]), -gain * lo[1 + i])
         for i, gain in enumerate((model.K_phi, model.K_theta))]
    T, phi, theta = equilibrium(d, model)
    Tc = ca.fmin(ca.fmax(T, lo[0]), hi[0])
    phic = ca.fmin(ca.fmax(phi, ca.fmax(model.K_phi * lo[1] + b[0], lo[3])), ca.fmin(model.K_phi * hi[1] + b[0], hi[3]))
    thetac = ca.fmin(ca.fmax(theta, ca.fmax(model.K_theta * lo[2] + b[1], lo[4])),
                     ca.fmin(model.K_theta * hi[2] + b[1], hi[4]))
    inside = ca.logic_and(ca.logic_and(Tc == T, phic == phi), thetac == theta)
    bounded = ca.vertcat(0, 0, model.g) - thrust_direction(phic, thetac, model.yaw) * Tc
    return ca.vertcat(ca.if_else(inside, d, bounded), *b)


def bounds_of(lbw: np.ndarray, ubw: np.ndarray, u0: slice, x1: slice) -> tuple[np.ndarray, np.ndarray]:
    """lo, hi of disturbance_bound from the OCP's bounds: stage 0's inputs and node 1's attitude
    (c_runtime/src/observer.c reads the same entries of the descriptor)."""
    lo = np.concatenate([lbw[u0], lbw[x1][6:8]])
    hi = np.concatenate([ubw[u0], ubw[x1][6:8]])
    return lo, hi


def functions(theta: ca.SX, model) -> dict[str, ca.Function]:
    """observer_step(s, x, x_prev, u_prev, theta, noise, anchor) and
    disturbance_bound(e, lo, hi, theta), over the symbols of theta (`model` reads them)."""
    s, x, x_prev, u_prev = ca.SX.sym("s", N_STATE), ca.SX.sym("x", NX), ca.SX.sym("x_prev", NX), ca.SX.sym("u_prev", NU)
    noise, anchor = ca.SX.sym("noise", len(OBSERVER_NOISE)), ca.SX.sym("anchor")
    e, lo, hi = ca.SX.sym("e", ESTIMATE.stop - ESTIMATE.start), ca.SX.sym("lo", N_BOUNDS), ca.SX.sym("hi", N_BOUNDS)
    return {
        "observer_step": ca.Function("observer_step", [s, x, x_prev, u_prev, theta, noise, anchor],
                                     [observer_step(model, s, x, x_prev, u_prev, noise, anchor)],
                                     ["s", "x", "x_prev", "u_prev", "theta", "noise", "anchor"], ["s_next"]),
        "disturbance_bound": ca.Function("disturbance_bound", [e, lo, hi, theta],
                                         [disturbance_bound(model, e, lo, hi)],
                                         ["e", "lo", "hi", "theta"], ["e_bounded"]),
    }


class Observer:
    """The casadi backend's estimator: the bookkeeping of c_runtime/src/observer.c around the same
    generated functions. `disturbance` and `attitude_bias` are the estimate in effect (bounded); with
    the observer off they are what set() gave (0 after a reset)."""

    def __init__(self, fns: dict[str, ca.Function], settings: ObserverSettings, lo: np.ndarray, hi: np.ndarray):
        self._step, self._bound = fns["observer_step"], fns["disturbance_bound"]
        self._noise = np.array(settings.noise())
        self._lo, self._hi = lo, hi
        self.enabled = settings.enabled
        self.reset()

    def reset(self) -> None:
        """d^ = b^ = 0; the next measurement restarts the filter (qn_reset_warm_start)."""
        self._s = np.zeros(N_STATE)
        self._pending: tuple[np.ndarray, np.ndarray] | None = None  # (x, u) of the previous call

    @property
    def disturbance(self) -> np.ndarray:
        return self._s[D_SLICE].copy()

    @property
    def attitude_bias(self) -> np.ndarray:
        return self._s[B_SLICE].copy()

    def bounded(self, e: np.ndarray, theta: np.ndarray) -> np.ndarray:
        return np.array(self._bound(e, self._lo, self._hi, theta)).ravel()

    def set(self, d: np.ndarray, theta: np.ndarray) -> bool:
        """qn_set_disturbance: False (and nothing changed) unless d is 3 finite numbers; b^ stays."""
        d = np.asarray(d, float)
        if d.shape != (3,) or not np.all(np.isfinite(d)):
            return False
        self._s[ESTIMATE] = self.bounded(np.r_[d, self._s[B_SLICE]], theta)
        return True

    def measure(self, x: np.ndarray, theta: np.ndarray) -> None:
        """Before a solve from the finite measured state x: filter (or restart), then bound d^, b^."""
        if self.enabled:
            x_prev, u_prev = self._pending if self._pending is not None else (np.zeros(NX), np.zeros(NU))
            s = np.array(self._step(self._s, x, x_prev, u_prev, theta, self._noise,
                                    0.0 if self._pending is not None else 1.0)).ravel()
            s[ESTIMATE] = self.bounded(s[ESTIMATE], theta)
            self._s = s
        self._pending = None

    def applied(self, x: np.ndarray, u: np.ndarray) -> None:
        """After a solve from x (solved or fallen back): u is the input the next step predicts with."""
        if self.enabled:
            self._pending = (np.asarray(x, float).copy(), np.asarray(u, float).copy())

    def skipped(self) -> None:
        """A call without a usable measurement: d^, b^ stay, the next measurement restarts the filter."""
        self._pending = None
