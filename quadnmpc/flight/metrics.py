"""Run metrics of Table I, computed one way for the closed loop and for a log read back."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping, Sequence

import numpy as np

# (9) is checked with a small relative allowance: V_N is only known to the solver's tolerance.
LYAPUNOV_SLACK = 1e-6


def lyapunov_held(previous: tuple[float, float] | None, V: float, alpha: float) -> bool | None:
    """The one meaning of "(9) held" from step k-1 to k: V_N(x_k) <= V_N(x_{k-1}) - alpha l(x_{k-1},
    u_{k-1}), up to LYAPUNOV_SLACK max(1, |V_N(x_{k-1})|). `previous` is (V_N(x_{k-1}), l(x_{k-1},
    u_{k-1})); None where (9) cannot be told: the first step, or a V_N a fallback left undefined.
    (The runtime's decrease_ok is its monitor's bit, the ratio against qn_options.decrease_alpha.)"""
    if previous is None or not all(np.isfinite([previous[0], previous[1], V])):
        return None
    return bool(V <= previous[0] - alpha * previous[1] + LYAPUNOV_SLACK * max(1.0, abs(previous[0])))


@dataclass(frozen=True)
class RunMetrics:
    steps: int            # #It.: MPC steps (controller calls) of the run
    converged: bool       # the stopping criterion ||x - x_ref|| <= tolerance held
    rms_mm: float         # E: RMS over the steps of the position error norm, mm
    ta_ms: float          # TA: mean solve time per step, ms
    tma_ms: float         # TMA: max solve time per step, ms
    value_monotone: bool  # V_N decreased at every step (Fig. 3(b))

    def as_json(self) -> dict[str, object]:
        return {"steps": self.steps, "converged": self.converged, "rms_mm": self.rms_mm,
                "ta_ms": self.ta_ms, "tma_ms": self.tma_ms, "value_monotone": self.value_monotone}


def monotone_decreasing(values: Sequence[float]) -> bool:
    """Every V_N below the one before (a non-finite value, from a failed solve, breaks it)."""
    v = np.asarray(values, float)
    return bool(np.all(np.isfinite(v)) and np.all(np.diff(v) < 0))


def integral_squared_error(rms_mm: float, steps: int, delta: float) -> float:
    """sum_k |p_k - p_r|^2 delta in m^2 s, from E (an RMS over the steps), the steps and delta."""
    return (rms_mm / 1e3) ** 2 * steps * delta


def window_rms_mm(err_m: Sequence[float], window_steps: int) -> float:
    """RMS of the position error over a fixed window of steps, in mm: the same window for every run,
    so a slow tail is not averaged away. A run that stopped earlier (at the stopping rule) counts
    its last error for the rest of the window."""
    e = np.asarray(err_m, float)
    held = np.concatenate([e[:window_steps], np.full(max(0, window_steps - len(e)), e[-1] if len(e) else np.nan)])
    return float(1e3 * np.sqrt(np.mean(held**2)))


# The window over which a run's steady offset is measured, and over which inputs held on their
# bounds mean the bounds cannot hold the vehicle against the wind (issue 19: the last 2 s).
HOLD_WINDOW_S = 2.0
# An input this close to a bound (relative to the bound's range) is on it: Ipopt's interior point
# stops a solver tolerance inside.
ON_BOUND = 1e-4


def on_bounds(u: np.ndarray, u_min: Sequence[float], u_max: Sequence[float]) -> np.ndarray:
    """Per step (K, 3 inputs): whether any input is on (or beyond) one of its bounds."""
    u = np.asarray(u, float).reshape(-1, len(u_min))
    lo, hi = np.asarray(u_min, float), np.asarray(u_max, float)
    slack = ON_BOUND * (hi - lo)
    return np.any((u <= lo + slack) | (u >= hi - slack), axis=1)


def holding(t: np.ndarray, p_err_m: np.ndarray, p_final_err_m: float, saturated: np.ndarray) -> dict[str, Any]:
    """How a flight ended: final_error_mm (||p_final - p_ref||), offset_mm (the mean of ||p - p_ref||
    over the last HOLD_WINDOW_S of the steps), saturated_steps (steps with an input on a bound) and
    held_at_bounds: every step of that window had an input on a bound, so the bounds could not hold
    the vehicle (the wind is more than they can hold)."""
    t = np.asarray(t, float)
    last = t >= (t[-1] - HOLD_WINDOW_S + 1e-9) if len(t) else np.zeros(0, bool)
    sat = np.asarray(saturated, bool)
    return {"final_error_mm": float(1e3 * p_final_err_m),
            "offset_mm": float(1e3 * np.mean(np.asarray(p_err_m, float)[last])) if last.any() else float("nan"),
            "saturated_steps": int(sat.sum()),
            "held_at_bounds": bool(last.any() and t[-1] - t[0] >= HOLD_WINDOW_S and sat[last].all())}


def bounds_message(h: dict[str, Any]) -> str:
    """The one line a flight prints when its inputs sat on their bounds to the end."""
    return (f"the inputs were on their bounds for the whole last {HOLD_WINDOW_S:g} s "
            f"({h['saturated_steps']} saturated steps): the bounds cannot hold the vehicle against the "
            f"wind or disturbance; it ended {h['offset_mm']:.0f} mm off the target")


def steps_within(x: np.ndarray, x_ref: np.ndarray, tolerance: float) -> int | None:
    """The first step k with ||x_k - x_ref_k|| <= tolerance (all eight states, the norm of the
    stopping rule), or None when no state of x (K, 8) gets there."""
    x = np.asarray(x, float).reshape(-1, 8)
    inside = np.linalg.norm(x - np.broadcast_to(x_ref, x.shape), axis=1) <= tolerance
    return int(np.argmax(inside)) if inside.any() else None


def run_metrics(x: np.ndarray, x_ref: np.ndarray, solve_time_s: Sequence[float],
                value_function: Sequence[float], converged: bool) -> RunMetrics:
    """x: (K, 8) states measured before each of the K solves; x_ref: (K, 8) or (8,)."""
    x = np.asarray(x, float).reshape(-1, 8)
    err = np.linalg.norm(x[:, :3] - np.broadcast_to(x_ref, x.shape)[:, :3], axis=1)
    t = np.asarray(solve_time_s, float)
    return RunMetrics(
        steps=len(x),
        converged=bool(converged),
        rms_mm=float(1e3 * np.sqrt(np.mean(err**2))) if len(x) else float("nan"),
        ta_ms=float(1e3 * t.mean()) if len(t) else float("nan"),
        tma_ms=float(1e3 * t.max()) if len(t) else float("nan"),
        value_monotone=monotone_decreasing(value_function),
    )


def link_metrics(links: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """The HIL link over a run, from its /hil/link records (hil_link.SocketController.steps, or a
    log read back): deadline misses, datagrams lost, steps without a reply, round trips (ms),
    late and malformed replies, and the node's counts of malformed and skipped requests."""
    rtt = np.array([r["rtt_s"] for r in links], float)
    rtt = rtt[np.isfinite(rtt)]
    def node_count(key: str) -> int:  # the node's own running count, from its latest reply
        return max((r[key] for r in links if r[key] is not None), default=0)
    return {"deadline_misses": sum(bool(r["deadline_miss"]) for r in links),
            "lost": sum(int(r["lost"]) for r in links),
            "lost_steps": sum(not r["replied"] for r in links),
            "rtt_ms_median": float(1e3 * np.median(rtt)) if len(rtt) else float("nan"),
            "rtt_ms_max": float(1e3 * rtt.max()) if len(rtt) else float("nan"),
            "late_replies": sum(int(r["late_replies"]) for r in links),
            "malformed_replies": int(links[-1]["malformed_replies"]) if links else 0,
            "malformed": node_count("node_malformed"), "skipped": node_count("node_skipped")}
