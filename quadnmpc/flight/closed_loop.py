"""The closed loop of Section IV: measure x_k, call the controller, apply u_k to the plant.

One loop for every backend and plant: a backend is a choice, not a fork in the code. The solve time
is the wall time of the controller call, measured here, the same way for every backend.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable, Protocol

import numpy as np

from ..codegen.certificate import decrease_alpha
from ..codegen.config import NX, Config
from ..codegen.ocp import build
from ..codegen.solution import Solution
from .excite import fell_back
from .metrics import RunMetrics, holding, lyapunov_held, on_bounds, run_metrics, steps_within


class Controller(Protocol):
    backend: str
    controller: str
    linear_solver: str  # the KKT solver it runs (the casadi backend: always MUMPS)

    def solve(self, x0: np.ndarray, x_ref: np.ndarray) -> Solution: ...
    def reset(self) -> None: ...


class Plant(Protocol):
    state: np.ndarray

    def step(self, u: np.ndarray) -> np.ndarray: ...


@dataclass(frozen=True)
class StepRecord:
    """One MPC step k, as logged on /control/step."""
    k: int
    t: float                      # s, simulated
    x: np.ndarray                 # the 8 states measured before the solve
    u: np.ndarray                 # the 3 inputs applied
    x_ref: np.ndarray             # the reference at this step
    value_function: float         # V_N(x_k)
    solve_time_s: float           # wall time of the controller call
    iterations: int
    status: str
    lyapunov_ok: bool | None      # (9) from the previous step with decrease_alpha (None at k = 0)
    predicted_states: np.ndarray  # X_0..X_N of the plan, (N+1, 8)
    stage_cost: float = float("nan")  # l(x_k, u_k) of the controller's OCP
    consecutive_fallbacks: int = 0    # controller calls in a row, this one included, that fell back
    decrease_ratio: float = float("nan")  # (V_N(x_{k-1}) - V_N(x_k)) / l(x_{k-1}, u_{k-1}), NaN if undefined
    decrease_ok: bool = False             # decrease_ratio >= decrease_alpha (qn_options.decrease_alpha)
    disturbance: np.ndarray = field(default_factory=lambda: np.zeros(3))  # d the prediction model carried, m/s^2
    attitude_bias: np.ndarray = field(default_factory=lambda: np.zeros(2))  # b the model's attitude loop carried, rad
    # the controller's solution-quality diagnostics (Solution; the C backend's qn_stats)
    primal_infeasibility: float = float("nan")
    dual_infeasibility: float = float("nan")
    kkt_ordering: str = "none"
    inertia_corrections: int = 0
    lock_wait_s: float = 0.0


class StepSink(Protocol):
    def write_step(self, record: StepRecord) -> None: ...


@dataclass
class RunResult:
    controller: str
    backend: str
    records: list[StepRecord] = field(default_factory=list)
    converged: bool = False
    x_final: np.ndarray | None = None
    x_ref_final: np.ndarray | None = None  # the reference when the flight ended (x_final's)
    u_bounds: tuple[list[float], list[float]] | None = None  # (u_min, u_max) in force (bounds_in_force)
    linear_solver: str = "unknown"  # the KKT solver the controller ran (Controller.linear_solver)

    @property
    def holding(self) -> dict[str, object]:
        """metrics.holding: final_error_mm, offset_mm, saturated_steps, held_at_bounds."""
        r = self.records
        final = self.x_final if self.x_final is not None else (r[-1].x if r else None)
        ref = self.x_ref_final if self.x_ref_final is not None else (r[-1].x_ref if r else None)
        if final is None or ref is None or self.u_bounds is None:
            return {"final_error_mm": float("nan"), "offset_mm": float("nan"), "saturated_steps": 0,
                    "held_at_bounds": False}
        return holding(np.array([s.t for s in r]), np.array(self.position_errors),
                       float(np.linalg.norm(final[:3] - ref[:3])),
                       on_bounds(np.array([s.u for s in r]), *self.u_bounds))

    @property
    def metrics(self) -> RunMetrics:
        r = self.records
        return run_metrics(np.array([s.x for s in r]).reshape(-1, NX), np.array([s.x_ref for s in r]).reshape(-1, NX),
                           [s.solve_time_s for s in r], [s.value_function for s in r], self.converged)

    @property
    def fallbacks(self) -> int:
        """Steps at which the controller did not solve its OCP and applied the previous plan instead."""
        return sum(fell_back(s.status) for s in self.records)

    @property
    def lyapunov_ok(self) -> bool:
        """(9) held at every step where it can be told (metrics.lyapunov_held, with decrease_alpha)."""
        return all(s.lyapunov_ok is not False for s in self.records)

    def lyapunov_holds(self, alpha: float) -> bool:
        """(9) at every step with another alpha (a study's certificate), by the same test."""
        r = self.records
        return all(lyapunov_held((a.value_function, a.stage_cost), b.value_function, alpha) is not False
                   for a, b in zip(r, r[1:]))

    @property
    def decrease_ratios(self) -> list[float]:
        """(V_N(x_k) - V_N(x_{k+1})) / l(x_k, u_k) at every step where it is defined (a fallback step
        has no V_N)."""
        r = self.records
        ratios = [decrease_ratio((a.value_function, a.stage_cost), b.value_function) for a, b in zip(r, r[1:])]
        return [x for x in ratios if np.isfinite(x)]

    @property
    def position_errors(self) -> list[float]:
        """||p_k - p_ref_k|| at every step, m."""
        return [float(np.linalg.norm(s.x[:3] - s.x_ref[:3])) for s in self.records]

    def steps_within(self, tolerance: float) -> int | None:
        """Steps until ||x_k - x_ref_k|| <= tolerance first held (the final state counts as step K),
        or None."""
        r = self.records
        if not r:
            return None
        last = [self.x_final] if self.x_final is not None else []
        x = np.array([s.x for s in r] + last)
        return steps_within(x, np.array([s.x_ref for s in r] + [r[-1].x_ref] * len(last)), tolerance)

    @property
    def alpha_achieved(self) -> float:
        """The largest alpha for which (9) held at every step: the smallest decrease ratio."""
        ratios = self.decrease_ratios
        return min(ratios) if ratios else float("nan")

    def as_json(self) -> dict[str, object]:
        return {"controller": self.controller, "backend": self.backend, "linear_solver": self.linear_solver,
                **self.metrics.as_json(),
                "lyapunov_ok": self.lyapunov_ok, "alpha_achieved": self.alpha_achieved, **self.holding,
                "value_function": [s.value_function for s in self.records],
                "x_final": None if self.x_final is None else self.x_final.tolist(),
                **self.last_estimate()}

    def last_estimate(self) -> dict[str, list[float]]:
        """The JSON's `disturbance` and `attitude_bias`: the estimate the last step's model carried."""
        if not self.records:
            return {"disturbance": [0.0, 0.0, 0.0], "attitude_bias": [0.0, 0.0]}
        last = self.records[-1]
        return {"disturbance": last.disturbance.tolist(), "attitude_bias": last.attitude_bias.tolist()}


def stage_cost(cfg: Config, controller: str) -> Callable[..., float]:
    """l(x, u) of the controller's OCP (towards x_ref, under the disturbance estimate d), for the
    relaxed Lyapunov inequality (9): the generated stage cost (codegen/ocp.py), the one the C
    runtime evaluates."""
    return build(cfg, controller).stage_cost


def decrease_ratio(previous: tuple[float, float] | None, V: float) -> float:
    """(9) from the previous step: (V_N(x_{k-1}) - V_N(x_k)) / l(x_{k-1}, u_{k-1}); NaN at the first
    step, next to a fallback (no V_N) or when l is 0. The C runtime's qn_stats.decrease_ratio, for
    backends that have no monitor of their own."""
    if previous is None or not previous[1] > 0:
        return float("nan")
    return float((previous[0] - V) / previous[1])


def bounds_in_force(cfg: Config, ctl: Controller) -> tuple[list[float], list[float]]:
    """(u_min, u_max) the controller flies under: the ones set at run time (qn_set_input_bounds,
    `run --input-bounds`: CController.input_bounds) when it has them, else the config's."""
    bounds = getattr(ctl, "input_bounds", None)
    if bounds is None:
        return cfg.bounds.u_min, cfg.bounds.u_max
    return [float(b) for b in bounds[0]], [float(b) for b in bounds[1]]


def hover_reference(target: np.ndarray | list[float]) -> np.ndarray:
    """x_r = [target, 0 x5]: hover at a position."""
    x_ref = np.zeros(NX)
    x_ref[:3] = target
    return x_ref


def run(cfg: Config, ctl: Controller, plant: Plant, x_ref: np.ndarray | Callable[[float], np.ndarray],
        tmax: float, tolerance: float | None, sink: StepSink | None = None,
        on_step: Callable[[StepRecord], None] | None = None) -> RunResult:
    """Fly until ||x_k - x_ref|| <= tolerance (None: never) or t >= tmax.

    x_ref is a constant reference (8,) or a function of time giving the reference trajectory; the
    controller then gets one reference per node, x_ref(t + j delta) for j = 0..N."""
    alpha = decrease_alpha(cfg)  # the bar of the runtime's decrease_ok (qn_options.decrease_alpha)
    l = stage_cost(cfg, ctl.controller)
    nodes = np.arange(cfg.horizon + 1) * cfg.delta
    result = RunResult(ctl.controller, ctl.backend, u_bounds=bounds_in_force(cfg, ctl),
                       linear_solver=ctl.linear_solver)
    ctl.reset()
    previous: tuple[float, float] | None = None  # V_N(x_{k-1}), l(x_{k-1}, u_{k-1})
    steps = int(round(tmax / cfg.delta))
    for k in range(steps + 1):
        t = k * cfg.delta
        x = plant.state.copy()
        ref_now = x_ref(t) if callable(x_ref) else x_ref
        if tolerance is not None and np.linalg.norm(x - ref_now) <= tolerance:
            result.converged = True
            break
        if k == steps:
            break
        refs = np.stack([x_ref(t + s) for s in nodes]) if callable(x_ref) else x_ref
        t0 = time.perf_counter()
        sol = ctl.solve(x, refs)
        elapsed = time.perf_counter() - t0
        V = sol.value_function
        lyap = lyapunov_held(previous, V, alpha)
        ratio = sol.decrease_ratio if sol.decrease_ratio is not None else decrease_ratio(previous, V)
        u = np.array(sol.u, float)
        disturbance = np.zeros(3) if sol.disturbance is None else np.array(sol.disturbance, float)
        bias = np.zeros(2) if sol.attitude_bias is None else np.array(sol.attitude_bias, float)
        rec = StepRecord(k=k, t=t, x=x, u=u, x_ref=np.array(ref_now, float), value_function=V,
                         solve_time_s=elapsed, iterations=sol.iterations, status=sol.status, lyapunov_ok=lyap,
                         predicted_states=sol.states, stage_cost=l(x, u, ref_now, disturbance, bias),
                         consecutive_fallbacks=sol.consecutive_fallbacks, decrease_ratio=ratio,
                         decrease_ok=bool(ratio >= alpha), disturbance=disturbance, attitude_bias=bias,
                         primal_infeasibility=sol.primal_infeasibility,
                         dual_infeasibility=sol.dual_infeasibility, kkt_ordering=sol.kkt_ordering,
                         inertia_corrections=sol.inertia_corrections, lock_wait_s=sol.lock_wait_s)
        result.records.append(rec)
        if sink is not None:
            sink.write_step(rec)
        if on_step is not None:
            on_step(rec)
        previous = (V, rec.stage_cost)
        plant.step(rec.u)
    result.x_final = plant.state.copy()
    result.x_ref_final = np.array(ref_now, float)
    return result
