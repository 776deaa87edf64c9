"""What one controller call returns, the same for every backend (casadi and C)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# Status names, shared with the C runtime's qn_status (qn_status_string gives the same words).
OK = "ok"                                    # Ipopt solved to tolerance
ACCEPTABLE = "acceptable"                    # Ipopt stopped at its acceptable level
FALLBACK_MAX_ITER = "fallback_max_iter"      # out of iterations: u is the previous plan's next input
FALLBACK_CPU_TIME = "fallback_cpu_time"      # out of CPU time: same fallback
FALLBACK_SOLVER_FAILED = "fallback_solver_failed"  # any other Ipopt failure: same fallback
FALLBACK_DEADLINE = "fallback_deadline"      # the wall-clock deadline passed: same fallback
BAD_INPUT = "bad_input"                      # NaN or Inf in x0 or x_ref; Ipopt not called
SOLVED = (OK, ACCEPTABLE)
# qn_stats.kkt_ordering by name, indexed by the C enum qn_kkt_order
KKT_ORDERINGS = ("none", "stage", "amd", "mumps")


def is_fallback(status: str) -> bool:
    """The one meaning of "fallback": the call did not solve its OCP and the input is the previous
    plan's next one (or u_init), whatever the reason (the C runtime's qn_stats.consecutive_fallbacks
    counts the same calls). Closed loop, log summary and campaigns count with it."""
    return status not in SOLVED


@dataclass(frozen=True)
class Solution:
    u: np.ndarray               # the input to apply, mu_N(x0) (or the fallback)
    status: str
    iterations: int
    solve_time_s: float         # as the backend reports it (the closed loop times the call itself)
    value_function: float       # V_N(x0) = J_N at the solution (nan when not solved)
    states: np.ndarray          # predicted X_0..X_N, shape (N+1, 8)
    inputs: np.ndarray          # predicted U_0..U_{N-1}, shape (N, 3)
    ipopt_status: int | str = 0
    consecutive_fallbacks: int = 0  # calls in a row with a fallback input, this one included
    decrease_ratio: float | None = None  # the controller's own (9) monitor (qn_stats); None: it has none
    disturbance: np.ndarray | None = None  # d (3, m/s^2) the prediction model carried (qn_stats.disturbance)
    # the C runtime's diagnostics (qn_stats), of the iterate Ipopt returned; the casadi backend has none
    primal_infeasibility: float = float("nan")  # Ipopt's unscaled constraint violation, max norm
    dual_infeasibility: float = float("nan")    # Ipopt's unscaled dual infeasibility, max norm
    kkt_ordering: str = "none"                  # KKT_ORDERINGS: how the KKT matrices were ordered
    inertia_corrections: int = 0                # iterations whose KKT matrix Ipopt regularized
    lock_wait_s: float = 0.0                    # wait for the runtime's Ipopt lock, s
    attitude_bias: np.ndarray | None = None  # b (2, rad) the model's attitude loop carried (qn_stats.attitude_bias)

    @property
    def solved(self) -> bool:
        return not is_fallback(self.status)
