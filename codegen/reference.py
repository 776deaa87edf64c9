"""The casadi backend: CasADi's nlpsol('ipopt') on the OCP of ocp.py, warm-started from the previous
solution shifted by one stage. The reference the generated C controller is checked against."""
from __future__ import annotations

import dataclasses
import time

import casadi as ca
import numpy as np

from . import solution as st
from .config import NX, Config
from .observer import Observer, bounds_of
from .ocp import IPOPT_OPTIONS, START_OPTIONS, build
from .solution import Solution

IPOPT_STATUS = {
    "Solve_Succeeded": st.OK,
    "Solved_To_Acceptable_Level": st.ACCEPTABLE,
    "Maximum_Iterations_Exceeded": st.FALLBACK_MAX_ITER,
    "Maximum_CpuTime_Exceeded": st.FALLBACK_CPU_TIME,
    "Maximum_WallTime_Exceeded": st.FALLBACK_DEADLINE,
}


class CasadiController:
    """mu_N by CasADi + Ipopt in-process. CasADi's Ipopt has one KKT solver, MUMPS: the config's
    [solver] linear_solver (the C runtime's) does not apply here, and `linear_solver` says so."""

    backend = "casadi"
    linear_solver = "mumps"

    def __init__(self, cfg: Config, controller: str | None = None, *, disturbance_observer: bool | None = None):
        self.cfg = cfg
        self.controller = controller or cfg.controller
        self.ocp = build(cfg, self.controller)
        o, lay = self.ocp, self.ocp.layout
        settings = cfg.observer if disturbance_observer is None else \
            dataclasses.replace(cfg.observer, enabled=bool(disturbance_observer))
        self.observer = Observer(o.functions(), settings, *bounds_of(o.lbw, o.ubw, lay.u(0), lay.x(1)))
        s = cfg.solver
        # sb: no banner on stdout (the C runtime sets it too; stdout may carry a JSON document)
        ipopt = {**IPOPT_OPTIONS, "sb": "yes", "linear_solver": self.linear_solver, "tol": s.tol,
                 "max_iter": s.max_iter, "max_cpu_time": s.max_cpu_time, "print_level": s.print_level}
        if s.deadline_s > 0:  # Ipopt 3.14 checks its wall-clock limit between iterations, as the runtime does
            ipopt["max_wall_time"] = s.deadline_s
        tr = self.ocp.transcription
        nlp = {"x": tr.w, "p": tr.p, "f": tr.cost, "g": tr.g}
        # nlpsol's options are fixed at creation: one solver for the cold start, one for warm starts.
        self._solvers = {
            start: ca.nlpsol("mu_N", "ipopt", nlp, {"ipopt": {**ipopt, **START_OPTIONS[start]},
                                                    "print_time": False, "error_on_fail": False})
            for start in ("cold", "warm")
        }
        self.reset()

    def reset(self) -> None:
        """Forget the previous plan and the disturbance estimate: the next solve starts cold."""
        self._warm: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        self._plan: np.ndarray | None = None
        self._fallbacks = 0  # in a row; like the runtime's, kept across a reset
        self.observer.reset()

    def set_options(self, *, disturbance_observer: bool | None = None) -> None:
        """The runtime's qn_set_options for what this backend can change between solves."""
        if disturbance_observer is not None:
            self.observer.enabled = bool(disturbance_observer)

    def set_disturbance(self, d: np.ndarray | list[float]) -> None:
        """qn_set_disturbance: d (3, m/s^2), bounded; NaN or Inf raises ValueError, nothing changes."""
        if not self.observer.set(np.asarray(d, float), self.ocp.theta):
            raise ValueError(f"d must be 3 finite numbers (got {np.asarray(d).tolist()})")

    def solve(self, x0: np.ndarray, x_ref: np.ndarray) -> Solution:
        lay = self.ocp.layout
        x0, x_ref = np.asarray(x0, float), np.asarray(x_ref, float)
        if not (np.all(np.isfinite(x0)) and np.all(np.isfinite(x_ref))):
            self.observer.skipped()
            return self._fallback(st.BAD_INPUT, 0, 0.0, "not_called")
        self.observer.measure(x0, self.ocp.theta)
        args = dict(p=self.ocp.parameters(x0, x_ref, self.observer.disturbance, self.observer.attitude_bias),
                    lbx=self.ocp.lbw, ubx=self.ocp.ubw,
                    lbg=self.ocp.lbg, ubg=self.ocp.ubg)
        if self._warm is None:
            args["x0"] = self.ocp.cold_start(x0, x_ref)
            solver = self._solvers["cold"]
        else:
            w, lam_w, lam_g = self._warm
            args.update(x0=lay.shift_primal(w), lam_x0=lay.shift_primal(lam_w), lam_g0=lay.shift_constraints(lam_g))
            solver = self._solvers["warm"]
        t0 = time.perf_counter()
        res = solver(**args)
        elapsed = time.perf_counter() - t0
        stats = solver.stats()
        status = IPOPT_STATUS.get(stats["return_status"], st.FALLBACK_SOLVER_FAILED)
        iterations = int(stats.get("iter_count", 0))
        if status not in st.SOLVED:
            sol = self._fallback(status, iterations, elapsed, stats["return_status"])
        else:
            w = np.array(res["x"]).ravel()
            self._warm = (w, np.array(res["lam_x"]).ravel(), np.array(res["lam_g"]).ravel())
            self._plan = w
            self._fallbacks = 0
            sol = Solution(u=w[lay.u(0)].copy(), status=status, iterations=iterations, solve_time_s=elapsed,
                           value_function=float(res["f"]), states=lay.states(w), inputs=lay.inputs(w),
                           ipopt_status=stats["return_status"], disturbance=self.observer.disturbance,
                           attitude_bias=self.observer.attitude_bias)
        self.observer.applied(x0, sol.u)
        return sol

    def _fallback(self, status: str, iterations: int, elapsed: float, ipopt_status: str) -> Solution:
        """No new plan: apply the previous plan's next input (hover before any plan), within bounds.
        The previous plan is advanced so that repeated failures walk along it, and the next solve
        starts warm from it (cold only when there never was a plan)."""
        lay = self.ocp.layout
        self._fallbacks += 1
        if self._plan is None:
            self._plan = self.ocp.initial_guess(np.zeros(NX))
        else:
            self._plan = lay.shift_primal(self._plan)
        if self._warm is not None:  # the next solve starts from the walked plan, multipliers alongside
            _, lam_w, lam_g = self._warm
            self._warm = (self._plan, lay.shift_primal(lam_w), lay.shift_constraints(lam_g))
        u = np.clip(self._plan[lay.u(0)], self.ocp.lbw[lay.u(0)], self.ocp.ubw[lay.u(0)])
        nan = float("nan")
        return Solution(u=u, status=status, iterations=iterations, solve_time_s=elapsed, value_function=nan,
                        states=lay.states(self._plan), inputs=lay.inputs(self._plan), ipopt_status=ipopt_status,
                        consecutive_fallbacks=self._fallbacks, disturbance=self.observer.disturbance,
                        attitude_bias=self.observer.attitude_bias)
