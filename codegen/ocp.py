"""The optimal control problem (2)-(3) by direct multiple shooting, for both controllers.

Decision vector w = [X_0, U_0, X_1, U_1, ..., X_{N-1}, U_{N-1}, X_N] (stage-interleaved, so the
KKT matrix is banded and a warm start is a shift by one stage). Parameters p = [x0, x_ref_0..x_ref_N]:
the measured state and a reference for every node (a constant reference is repeated; tracking
feeds a trajectory). Constraints g = [X_0 - x0, X_{k+1} - f_delta(X_k, U_k) for k < N], all equalities.

This one builder serves the casadi backend (reference.py) and the C code generation (emit.py).
"""
from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np
import scipy.linalg

from .config import CONTROLLERS, NU, NX, Config
from . import observer
from .model import equilibrium, equilibrium_input, euler_step, hover_input, input_reference

# Ipopt's algorithmic settings, shared by both backends (the C runtime receives them through the
# generated problem descriptor). Tolerance, iteration and time limits come from the config.
IPOPT_OPTIONS: dict[str, float | int | str] = {
    "mu_strategy": "monotone",  # adaptive: fewer warm iterations for terminal only, longer cold starts (docs/benchmarks.md)
    "bound_relax_factor": 0.0,  # the applied input must lie inside (12), not 1e-8 outside it
    "warm_start_bound_push": 1e-9,
    "warm_start_bound_frac": 1e-9,
    "warm_start_slack_bound_frac": 1e-9,
    "warm_start_slack_bound_push": 1e-9,
    "warm_start_mult_bound_push": 1e-9,
    # mu^1.9 (Ipopt: 1.5): from a warm start's 5e-5 to tol in one barrier update, -17..20 % iterations
    "mu_superlinear_decrease_power": 1.9,
    # one KKT solve per step, no residual check or refinement: the same iterations, -15 % instructions
    "fast_step_computation": "yes",
}
# What a solve sets by how it starts, in both backends: cold (x0 on every node, after a reset) or
# warm (the previous plan and its multipliers, shifted by one stage). The same keys in both. Warm:
# mu_init near the plan (1e-6 hit max_iter on mismatch); barrier_tol_factor 1000 (Ipopt: 10) ends a
# barrier subproblem before it creeps along weakly active bounds at a fixed mu. kappa_sigma stays
# Ipopt's: 1e3 failed RotorPy's wind with the observer (docs/benchmarks.md, sixth pass).
START_OPTIONS: dict[str, dict[str, float | int | str]] = {
    "cold": {"warm_start_init_point": "no", "mu_init": 0.1, "barrier_tol_factor": 10.0},  # Ipopt's
    "warm": {"warm_start_init_point": "yes", "mu_init": 5e-5, "barrier_tol_factor": 1000.0},
}


# The run-time parameters theta at the end of p: the weights (diag Q, diag R), the terminal weight
# T (row-major; zero for the proposed controller), the constants of the model (11), the estimated
# disturbance d (world-frame acceleration, m/s^2; 0 unless an observer or the firmware sets it) and
# the estimated attitude bias b (rad: what the attitude loop holds beyond K u; the observer's). They
# are symbols of the generated functions, so one function set serves every setting of a
# (controller, N), and the runtime can change the weights and d between solves.
MODEL_CONSTANTS = ("delta", "tau_phi", "K_phi", "tau_theta", "K_theta", "g", "yaw")
THETA_BLOCKS = (("q", NX), ("r", NU), ("T", NX * NX), ("model", len(MODEL_CONSTANTS)), ("d", 3), ("b", 2))
N_THETA = sum(n for _, n in THETA_BLOCKS)


def theta_slice(block: str) -> slice:
    """Where a block of theta lives inside theta."""
    start = 0
    for name, n in THETA_BLOCKS:
        if name == block:
            return slice(start, start + n)
        start += n
    raise KeyError(block)


@dataclass(frozen=True)
class ModelConstants:
    """Airframe and delta as model.py reads them (numbers, or the symbols of theta)."""
    delta: Any
    tau_phi: Any
    K_phi: Any
    tau_theta: Any
    K_theta: Any
    g: Any
    yaw: Any

    @classmethod
    def of(cls, cfg: Config) -> "ModelConstants":
        a = cfg.airframe
        return cls(cfg.delta, a.tau_phi, a.K_phi, a.tau_theta, a.K_theta, a.g, a.yaw)

    @classmethod
    def symbols(cls, theta: ca.SX) -> "ModelConstants":
        m = theta[theta_slice("model")]
        return cls(*(m[i] for i in range(len(MODEL_CONSTANTS))))

    def values(self) -> np.ndarray:
        return np.array([float(getattr(self, k)) for k in MODEL_CONSTANTS])


def theta_values(cfg: Config, T: np.ndarray | None) -> np.ndarray:
    """theta for a setting: its weights, T (zero when there is none), its model constants, d = 0."""
    theta = np.zeros(N_THETA)
    theta[theta_slice("q")] = cfg.Q
    theta[theta_slice("r")] = cfg.R
    theta[theta_slice("T")] = np.zeros(NX * NX) if T is None else np.asarray(T, float).ravel()
    theta[theta_slice("model")] = ModelConstants.of(cfg).values()
    return theta


@dataclass(frozen=True)
class Layout:
    """Where each stage lives in w, in g and in p."""
    horizon: int

    @property
    def stage(self) -> int:
        return NX + NU

    @property
    def n_w(self) -> int:
        return self.horizon * self.stage + NX

    @property
    def n_g(self) -> int:
        return (self.horizon + 1) * NX

    @property
    def n_p(self) -> int:
        return (self.horizon + 2) * NX + N_THETA

    @property
    def g_block(self) -> int:
        """Entries of g per block: X_0 - x0, then X_{k+1} - f(X_k, U_k)."""
        return NX

    @property
    def p_x0(self) -> int:
        return 0

    @property
    def p_ref(self) -> int:
        """x_ref_0 in p; x_ref_k follows at p_ref + k NX."""
        return self.p_x0 + NX

    @property
    def theta(self) -> slice:
        return slice(self.p_ref + (self.horizon + 1) * NX, self.n_p)

    def x(self, k: int) -> slice:
        return slice(k * self.stage, k * self.stage + NX)

    def u(self, k: int) -> slice:
        return slice(k * self.stage + NX, (k + 1) * self.stage)

    def states(self, w: np.ndarray) -> np.ndarray:
        return np.stack([w[self.x(k)] for k in range(self.horizon + 1)])

    def inputs(self, w: np.ndarray) -> np.ndarray:
        return np.stack([w[self.u(k)] for k in range(self.horizon)])

    def shift_primal(self, w: np.ndarray) -> np.ndarray:
        """The previous plan advanced by one stage, its last stage repeated (the warm start)."""
        out = np.empty_like(w)
        out[: -self.stage] = w[self.stage:]
        out[-self.stage:] = w[-self.stage:]
        return out

    def shift_constraints(self, lam_g: np.ndarray) -> np.ndarray:
        """Multipliers of g advanced by one stage, the last block repeated."""
        out = np.empty_like(lam_g)
        out[:-NX] = lam_g[NX:]
        out[-NX:] = lam_g[-NX:]
        return out

    def parameters(self, x0: np.ndarray, x_ref: np.ndarray, theta: np.ndarray) -> np.ndarray:
        """p from x0, either one reference (8,) or one per node (N+1, 8), and theta."""
        refs = np.broadcast_to(np.asarray(x_ref, float), (self.horizon + 1, NX))
        return np.concatenate([np.asarray(x0, float), refs.ravel(), np.asarray(theta, float)])


@dataclass(frozen=True)
class Transcription:
    """The OCP of a (controller, N) as symbols: every number of a setting (weights, T, airframe,
    delta) enters through theta at the end of p, so one transcription (and one generated function
    set) serves every setting with that controller and horizon."""
    controller: str
    layout: Layout
    w: ca.SX
    p: ca.SX
    cost: ca.SX           # J_N, whose optimum is the value function V_N
    g: ca.SX

    def functions(self) -> dict[str, ca.Function]:
        return self._functions

    @functools.cached_property
    def _functions(self) -> dict[str, ca.Function]:
        """What Ipopt evaluates, as CasADi Functions: objective, gradient, constraints, constraint
        Jacobian, and the lower triangle of the Hessian of the Lagrangian
        obj_factor * J_N + lam_g' g (Ipopt's convention); then the model (11) and the stage cost,
        both of (x, u, ..., theta)."""
        obj_factor, lam_g = ca.SX.sym("obj_factor"), ca.SX.sym("lam_g", self.layout.n_g)
        lagrangian = obj_factor * self.cost + ca.dot(lam_g, self.g)
        hess = ca.tril(ca.hessian(lagrangian, self.w)[0])
        wp, names = [self.w, self.p], ["w", "p"]
        x, u, x_ref, theta = ca.SX.sym("x", NX), ca.SX.sym("u", NU), ca.SX.sym("x_ref", NX), ca.SX.sym("theta", N_THETA)
        m = ModelConstants.symbols(theta)
        return {
            "nlp_f": ca.Function("nlp_f", wp, [self.cost], names, ["f"]),
            "nlp_grad_f": ca.Function("nlp_grad_f", wp, [ca.gradient(self.cost, self.w)], names, ["grad_f"]),
            "nlp_g": ca.Function("nlp_g", wp, [self.g], names, ["g"]),
            "nlp_jac_g": ca.Function("nlp_jac_g", wp, [ca.jacobian(self.g, self.w)], names, ["jac_g"]),
            "nlp_hess_l": ca.Function("nlp_hess_l", [self.w, self.p, obj_factor, lam_g], [hess],
                                      [*names, "obj_factor", "lam_g"], ["hess_l"]),
            "dyn_disc": ca.Function("dyn_disc", [x, u, theta],
                                    [euler_step(x, u, m, m.delta, disturbance(theta), attitude_bias(theta))],
                                    ["x", "u", "theta"], ["x_next"]),
            "stage_cost": ca.Function("stage_cost", [x, u, x_ref, theta],
                                      [stage_cost(self.controller, x, u, x_ref, theta)],
                                      ["x", "u", "x_ref", "theta"], ["l"]),
            **observer.functions(theta, m),
        }


def running_cost(x, u, x_ref, u_ref, q, r):
    """l(x, u) = ||x - x_r||^2_Q + ||u - u_ref||^2_R with Q = diag(q), R = diag(r): (13) with
    u_ref = u~(x), or the baseline's u_r."""
    dx, du = x - x_ref, u - u_ref
    return ca.dot(dx, q * dx) + ca.dot(du, r * du)


def disturbance(theta):
    """d of theta: the estimated world-frame acceleration the prediction model carries."""
    return theta[theta_slice("d")]


def attitude_bias(theta):
    """b of theta: the estimated steady attitude the loop holds beyond K u (rad, roll and pitch)."""
    return theta[theta_slice("b")]


def target(x_ref, theta):
    """The state target under d: x_ref with the equilibrium attitude of d added to its attitude
    (d = 0 adds nothing), so a constant d leaves no steady offset (docs/observer.md)."""
    _, phi, theta_eq = equilibrium(disturbance(theta), ModelConstants.symbols(theta))
    return x_ref + ca.vertcat(ca.SX.zeros(6), phi, theta_eq)


def stage_cost(controller: str, x, u, x_ref, theta):
    """The running cost of `controller`'s OCP with the weights, model constants and d of theta
    towards target(x_ref): u~(x) of (14) for the proposed controller (its thrust holding altitude
    against d), the equilibrium input u_r of d (hover [g, 0, 0] at d = 0) for the baseline; both
    command the attitude through the attitude bias b of theta."""
    m, d, b = ModelConstants.symbols(theta), disturbance(theta), attitude_bias(theta)
    u_ref = input_reference(x, m, d, b) if controller == "proposed" else equilibrium_input(d, m, b)
    return running_cost(x, u, target(x_ref, theta), u_ref, theta[theta_slice("q")], theta[theta_slice("r")])


@functools.lru_cache(maxsize=None)
def transcribe(controller: str, horizon: int) -> Transcription:
    """Transcribe the OCP of `controller` ("proposed" or "terminal") with N = horizon."""
    if controller not in CONTROLLERS:
        raise ValueError(f"unknown controller {controller!r}")
    N, lay = horizon, Layout(horizon)
    w, p = ca.SX.sym("w", lay.n_w), ca.SX.sym("p", lay.n_p)
    X = [w[lay.x(k)] for k in range(N + 1)]
    U = [w[lay.u(k)] for k in range(N)]
    x0, theta = p[:NX], p[lay.theta]
    ref = [p[NX * (k + 1): NX * (k + 2)] for k in range(N + 1)]
    m = ModelConstants.symbols(theta)
    cost = 0
    for k in range(N):
        cost += stage_cost(controller, X[k], U[k], ref[k], theta)
    if controller == "terminal":  # ||X_N - x_r||^2_T, T row-major in theta
        dx = X[N] - target(ref[N], theta)
        cost += ca.bilin(ca.reshape(theta[theta_slice("T")], NX, NX).T, dx, dx)
    d, b = disturbance(theta), attitude_bias(theta)
    g = ca.vertcat(X[0] - x0, *[X[k + 1] - euler_step(X[k], U[k], m, m.delta, d, b) for k in range(N)])
    return Transcription(controller, lay, w, p, cost, g)


@dataclass(frozen=True)
class Ocp:
    """The OCP of one setting: its transcription and its numbers (bounds, theta, the hover start)."""
    cfg: Config
    controller: str
    transcription: Transcription
    lbw: np.ndarray
    ubw: np.ndarray
    u_init: np.ndarray    # hover within the input bounds: the plan before there is any plan
    terminal_weight: np.ndarray | None
    cold_start_gain: np.ndarray  # K (3 x 8) of the cold start's rollout, hover_lqr's
    theta: np.ndarray     # the setting's run-time parameters (theta_values)

    @property
    def layout(self) -> Layout:
        return self.transcription.layout

    @property
    def lbg(self) -> np.ndarray:
        return np.zeros(self.layout.n_g)

    @property
    def ubg(self) -> np.ndarray:
        return np.zeros(self.layout.n_g)

    def parameters(self, x0: np.ndarray, x_ref: np.ndarray, d: np.ndarray | None = None,
                   b: np.ndarray | None = None) -> np.ndarray:
        """p of a solve: x0, the reference(s) and this setting's theta with the disturbance d and the
        attitude bias b."""
        return self.layout.parameters(x0, x_ref, self.theta_with(d, b))

    def theta_with(self, d: np.ndarray | None, b: np.ndarray | None = None) -> np.ndarray:
        """This setting's theta carrying the disturbance d and the attitude bias b (None: 0)."""
        theta = self.theta.copy()  # whose d and b are 0
        theta[theta_slice("d")] = 0.0 if d is None else d
        theta[theta_slice("b")] = 0.0 if b is None else b
        return theta

    def initial_guess(self, x0: np.ndarray) -> np.ndarray:
        """A constant plan: every node at x0 (clipped to the state bounds), every input at u_init.
        The plan before any solve (x0 = 0), whose first input is the first fallback."""
        w = np.empty(self.layout.n_w)
        for k in range(self.layout.horizon + 1):
            w[self.layout.x(k)] = x0
        for k in range(self.layout.horizon):
            w[self.layout.u(k)] = self.u_init
        return np.clip(w, self.lbw, self.ubw)

    def model(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """(11) with this setting's constants: the generated dyn_disc, evaluated in Python."""
        return np.array(self.functions()["dyn_disc"](x, u, self.theta)).ravel()

    def stage_cost(self, x: np.ndarray, u: np.ndarray, x_ref: np.ndarray, d: np.ndarray | None = None,
                   b: np.ndarray | None = None) -> float:
        """l(x, u) of the OCP with this setting's weights, the disturbance d and the attitude bias b
        (None: 0): the generated stage_cost, in Python."""
        return float(self.functions()["stage_cost"](x, u, x_ref, self.theta_with(d, b)))

    def cold_start(self, x0: np.ndarray, x_ref: np.ndarray) -> np.ndarray:
        """A cold solve's starting point: (11) rolled out from x0 under the linear feedback
        u_k = u_init - K (X_k - x_ref_k), clipped to the input bounds (K: the LQR gain of (11) at
        hover with the OCP's weights), then every node clipped to the state bounds. x_ref: (8,) or
        one row per node. The sums run in the order of the C runtime's (c_runtime/src/cold_start.c),
        so both backends start from the same point to the last bit."""
        lay, K = self.layout, self.cold_start_gain
        refs = np.broadcast_to(np.asarray(x_ref, float), (lay.horizon + 1, NX))
        w = np.empty(lay.n_w)
        x = np.asarray(x0, float)
        for k in range(lay.horizon):
            w[lay.x(k)] = x
            u = np.empty(NU)
            for i in range(NU):
                acc = 0.0
                for j in range(NX):
                    acc += K[i, j] * (x[j] - refs[k, j])
                u[i] = min(max(self.u_init[i] - acc, self.lbw[lay.u(k)][i]), self.ubw[lay.u(k)][i])
            w[lay.u(k)] = u
            x = self.model(x, u)
        w[lay.x(lay.horizon)] = x
        return np.clip(w, self.lbw, self.ubw)

    def functions(self) -> dict[str, ca.Function]:
        return self.transcription.functions()


def hover_linearisation(cfg: Config) -> tuple[np.ndarray, np.ndarray]:
    """A, B of (11) linearised at hover (the hover's position is irrelevant)."""
    a = cfg.airframe
    x, u = ca.SX.sym("x", NX), ca.SX.sym("u", NU)
    f = euler_step(x, u, a, cfg.delta)
    jac = ca.Function("hover_linearisation", [x, u], [ca.jacobian(f, x), ca.jacobian(f, u)])
    A, B = (np.array(m) for m in jac(np.zeros(NX), hover_input(a)))
    return A, B


def hover_lqr(cfg: Config) -> tuple[np.ndarray, np.ndarray]:
    """(11) linearised at hover with the OCP's weights Q, R: the DARE solution P and the LQR gain
    K = (R + B'PB)^-1 B'PA. The runtime recomputes both when the weights change (riccati.c)."""
    A, B = hover_linearisation(cfg)
    Q, R = np.diag(cfg.Q), np.diag(cfg.R)
    P = scipy.linalg.solve_discrete_are(A, B, Q, R)
    return P, np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A)


def terminal_weight(cfg: Config) -> np.ndarray:
    """T of the baseline: the DARE solution of (11) linearised at hover."""
    return hover_lqr(cfg)[0]


def build(cfg: Config, controller: str) -> Ocp:
    """The OCP of `controller` ("proposed" or "terminal") for the setting `cfg`."""
    tr = transcribe(controller, cfg.horizon)
    lay, a, b = tr.layout, cfg.airframe, cfg.bounds
    lbw, ubw = np.full(lay.n_w, -np.inf), np.full(lay.n_w, np.inf)
    for k in range(lay.horizon):
        lbw[lay.u(k)], ubw[lay.u(k)] = b.u_min, b.u_max
    for k in range(1, lay.horizon + 1):  # not on X_0: every finite x0 gives a feasible problem
        lbw[lay.x(k)][6:8] = b.angle_min
        ubw[lay.x(k)][6:8] = b.angle_max
    u_init = np.clip(hover_input(a), b.u_min, b.u_max)
    P, K = hover_lqr(cfg)  # the baseline's terminal weight, and the cold start's gain
    T = P if controller == "terminal" else None
    return Ocp(cfg, controller, tr, lbw, ubw, u_init, T, K, theta_values(cfg, T))
