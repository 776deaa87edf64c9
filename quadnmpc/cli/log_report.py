"""What a test engineer asks of a run log: its Table I metrics and a plot, from the file alone."""
from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from ..codegen.config import NU, NX, Bounds
from ..logs.reader import RunData, read_run
from ..logs.schema import LogError
from ..flight.excite import ExcitationPilot, fell_back
from ..flight.metrics import HOLD_WINDOW_S, bounds_message, holding, link_metrics, on_bounds, run_metrics


def _json_field(record: dict[str, str] | None, key: str) -> Any:
    """A JSON value of a metadata record, or None when absent or unreadable."""
    try:
        return json.loads(record[key]) if record is not None else None
    except (KeyError, ValueError):
        return None


def status(data: RunData) -> str:
    """finished, interrupted (closed on an exception) or recovered (salvaged by `log recover`)."""
    return data.result.get("status", "unknown") if data.result is not None else "unknown"


def converged(data: RunData) -> bool:
    """The closed loop's verdict from the `result` record; without one (a salvaged run), whether
    the last logged state is within the run's tolerance of its reference."""
    verdict = _json_field(data.result, "converged")
    if isinstance(verdict, bool):
        return verdict
    tolerance = _json_field(data.run, "tolerance")
    if not data.steps or not isinstance(tolerance, (int, float)):
        return False
    last = data.steps[-1]
    return bool(np.linalg.norm(last["x"] - last["x_ref"]) <= tolerance)


def summary(path: str | Path) -> dict[str, Any]:
    """steps, converged, rms_mm, ta_ms, tma_ms, value_monotone, lyapunov_ok, the fallbacks (steps
    and the longest run of them in a row) and the run's status; a HIL run adds metrics.link_metrics."""
    data = read_run(path)
    m = run_metrics(data.array("x").reshape(-1, NX), data.array("x_ref").reshape(-1, NX),
                    [s["solve_time_s"] for s in data.steps], [s["value_function"] for s in data.steps],
                    converged(data))
    return {"path": str(data.path), "status": status(data), "controller": data.run.get("controller"),
            "backend": data.run.get("backend"), **m.as_json(),
            "lyapunov_ok": all(s["lyapunov_ok"] is not False for s in data.steps),
            "fallbacks": sum(fell_back(s["status"]) for s in data.steps),
            "max_consecutive_fallbacks": max((s["consecutive_fallbacks"] for s in data.steps), default=0),
            **decrease_summary([s["decrease_ratio"] for s in data.steps], [s["decrease_ok"] for s in data.steps],
                               _json_field(data.run, "decrease_alpha")),
            **holding_summary(data),
            "disturbance": data.steps[-1]["disturbance"].tolist() if data.steps else [0.0, 0.0, 0.0],
            **(link_metrics(data.links) if data.links else {})}


def holding_summary(data: RunData) -> dict[str, Any]:
    """metrics.holding from the log: the final state of the `result` record (else the last step's)
    against the last step's reference (else, with no step, the `run` record's x_ref), the input
    bounds in force of the `run` record (else, in a log older than that field, the config's)."""
    x, r = data.array("x").reshape(-1, NX), data.array("x_ref").reshape(-1, NX)
    final, ref = _state(_json_field(data.result, "x_final")), _state(_json_field(data.run, "x_ref"))
    final = final if final is not None else (x[-1] if len(x) else None)
    ref = r[-1] if len(r) else ref
    if final is None or ref is None:
        return {"final_error_mm": math.nan, "offset_mm": math.nan, "saturated_steps": 0, "held_at_bounds": False}
    bounds = logged_bounds(data)
    saturated = on_bounds(data.array("u").reshape(-1, NU), *bounds) if bounds else np.zeros(len(x), bool)
    return holding(data.array("t"), np.linalg.norm(x[:, :3] - r[:, :3], axis=1),
                   float(np.linalg.norm(final[:3] - ref[:3])), saturated)


def _state(value: Any) -> np.ndarray | None:
    """An 8-state vector of a metadata field, or None when the field holds none."""
    return np.asarray(value, float) if isinstance(value, list) and len(value) == NX else None


def logged_bounds(data: RunData) -> tuple[list[float], list[float]] | None:
    """(u_min, u_max) the run flew under: the `run` record's input_bounds, else its config's bounds;
    None for a log with neither (no bounds to be on)."""
    force = _json_field(data.run, "input_bounds")
    try:
        if force is not None:
            u_min, u_max = [float(v) for v in force["u_min"]], [float(v) for v in force["u_max"]]
            if len(u_min) == len(u_max) == NU:
                return u_min, u_max
        b = Bounds(**(_json_field(data.run, "config") or {})["bounds"])
        return b.u_min, b.u_max
    except (KeyError, TypeError, ValueError, IndexError):
        return None


def describe_holding(s: dict[str, Any]) -> str:
    """The line of a run's end: final error, offset, saturation."""
    return (f"  final error {_number(s['final_error_mm'], 'mm', 2)}, offset (mean over the last {HOLD_WINDOW_S:g} s) "
            f"{_number(s['offset_mm'], 'mm', 2)}; {s['saturated_steps']} steps with an input on a bound")


def decrease_summary(ratios: list[float], ok: list[bool], alpha: Any) -> dict[str, Any]:
    """The controller's (9) monitor over a run: at how many steps it held with the bar decrease_ok
    was tested against, `alpha` (qn_options.decrease_alpha, from the `run` record; None in a log
    from before that field), and the distribution of the ratio where it is defined."""
    r = np.array([x for x in ratios if math.isfinite(x)])
    known = isinstance(alpha, (int, float)) and not isinstance(alpha, bool)
    return {"decrease_alpha": float(alpha) if known else None,
            "decrease_ok_steps": int(sum(ok)), "decrease_defined_steps": int(r.size),
            "decrease_ratio_min": float(r.min()) if r.size else math.nan,
            "decrease_ratio_median": float(np.median(r)) if r.size else math.nan}


def _yes(b: bool) -> str:
    return "yes" if b else "no"


def _number(v: float, unit: str, digits: int) -> str:
    return f"{v:.{digits}f} {unit}".rstrip() if math.isfinite(v) else "n/a"


def describe(s: dict[str, Any]) -> str:
    """The summary for a terminal."""
    verdict = "converged" if s["converged"] else "did not converge"
    return (f"{s['path']} ({s['status']})\n"
            f"{s['controller']} controller, {s['backend']} backend: {verdict} in {s['steps']} steps\n"
            f"  E (RMS position error) = {_number(s['rms_mm'], 'mm', 1)}\n"
            f"  solve time per step: mean {_number(s['ta_ms'], 'ms', 3)}, max {_number(s['tma_ms'], 'ms', 3)}\n"
            f"{'' if s['backend'] == ExcitationPilot.backend else describe_mpc(s)}"
            f"{describe_holding(s)}\n"
            f"  disturbance estimate at the last step: ({', '.join(_number(v, '', 3) for v in s['disturbance'])}) m/s^2"
            + (f"\n  {bounds_message(s)}" if s["held_at_bounds"] else "")
            + (f"\n{describe_link(s)}" if "deadline_misses" in s else ""))


def describe_mpc(s: dict[str, Any]) -> str:
    """The lines of a flight that solved OCPs (not an excitation flight's): V_N, (9), the fallbacks."""
    alpha = s["decrease_alpha"]
    bar = "decrease_alpha" if alpha is None else f"decrease_alpha ({alpha:.3g})"
    return (f"  V_N decreased at every step: {_yes(s['value_monotone'])}; "
            f"(9) held at every step: {_yes(s['lyapunov_ok'])}\n"
            f"  decrease ratio of (9): >= {bar} at {s['decrease_ok_steps']} of {s['decrease_defined_steps']} steps "
            f"where defined; min {_number(s['decrease_ratio_min'], '', 3)}, median {_number(s['decrease_ratio_median'], '', 3)}\n"
            f"  fallbacks: {s['fallbacks']} steps, at most {s['max_consecutive_fallbacks']} in a row\n")


def describe_link(s: dict[str, Any]) -> str:
    """The HIL link's line of a summary (metrics.link_metrics keys)."""
    return (f"  link: round trip median {_number(s['rtt_ms_median'], 'ms', 3)}, max {_number(s['rtt_ms_max'], 'ms', 3)}; "
            f"{s['deadline_misses']} deadline misses, {s['lost']} datagrams lost ({s['lost_steps']} steps "
            f"without a reply), {s['late_replies']} late replies, malformed: {s['malformed']} requests, "
            f"{s['malformed_replies']} replies")


def plot(path: str | Path, out_png: str | Path) -> Path:
    """Position vs reference, attitude, inputs and V_N (log axis) over simulated time, as a PNG."""
    from matplotlib.figure import Figure  # here: every CLI command imports this module, few plot

    data = read_run(path)
    if not data.steps:
        raise LogError(f"{data.path}: no steps to plot")
    t, x, r = data.array("t"), data.array("x").reshape(-1, NX), data.array("x_ref").reshape(-1, NX)
    u, V = data.array("u").reshape(-1, NU), data.array("value_function")
    fig = Figure(figsize=(9, 10), layout="constrained")
    ax_p, ax_a, ax_u, ax_v = fig.subplots(4, 1, sharex=True)
    for i, name in enumerate("xyz"):
        ax_p.plot(t, x[:, i], color=f"C{i}", label=f"$p_{name}$")
        ax_p.plot(t, r[:, i], color=f"C{i}", ls="--", lw=1, label=f"$p_{{{name},ref}}$")
    ax_p.set_ylabel("position [m]")
    ax_a.plot(t, np.degrees(x[:, 6]), label=r"$\phi$")
    ax_a.plot(t, np.degrees(x[:, 7]), label=r"$\theta$")
    ax_a.set_ylabel("attitude [deg]")
    _inputs(ax_u, t, u)
    ok = np.isfinite(V) & (V > 0)  # a log axis shows positive values only
    ax_v.semilogy(t[ok], V[ok], color="C0", label="$V_N$")
    bad = np.array([s["lyapunov_ok"] is False for s in data.steps]) & ok
    if bad.any():
        ax_v.semilogy(t[bad], V[bad], "x", color="C3", label="(9) violated")
    ax_v.set_ylabel("$V_N$ [-]")
    ax_v.set_xlabel("t [s] (simulated)")
    for ax in (ax_p, ax_a, ax_v):
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper right", ncols=3, fontsize="small")
    run = data.run
    fig.suptitle(f"{run.get('controller', '?')} controller, {run.get('backend', '?')} backend "
                 f"({status(data)}, {len(t)} steps)")
    out = Path(out_png)
    try:
        fig.savefig(out, dpi=100, format="png")
    except OSError as e:
        raise LogError(f"cannot write {out}: {e.strerror or e}") from None
    return out


def _inputs(ax: Any, t: np.ndarray, u: np.ndarray) -> None:
    """Thrust on the left axis, attitude commands on the right; inputs are held over a step."""
    ax.step(t, u[:, 0], where="post", color="C0", label="$T$")
    ax.set_ylabel("thrust T [m/s$^2$]")
    ax.grid(True, alpha=0.3)
    right = ax.twinx()
    right.step(t, np.degrees(u[:, 1]), where="post", color="C1", label=r"$\phi_{cmd}$")
    right.step(t, np.degrees(u[:, 2]), where="post", color="C2", label=r"$\theta_{cmd}$")
    right.set_ylabel("attitude command [deg]")
    lines = ax.get_lines() + right.get_lines()
    ax.legend(lines, [ln.get_label() for ln in lines], loc="upper right", ncols=3, fontsize="small")
