"""The look-ahead study (issue 10): what the comparison owes to N x delta.

N in {20, 40, 60} x delta in {0.02, 0.05, 0.1} s, both controllers, a few starts of the paper
setting, on the Euler plant (11). Each delta takes its config of the delta study (R rescaled so that
(16) holds with sigma = delta^2) with N and lambda = N changed. Flown with the casadi backend: the C
library holds only the variants in generated/, and compiling 18 more into it (and into the cffi
module) would take longer than flying them. Ipopt's CPU limit is raised to SOLVER_CPU_S because
this study is about the closed loop, not real time (solve times are reported, not enforced).
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable

import numpy as np

from ..flight.closed_loop import RunResult, hover_reference
from ..codegen.certificate import METHODS, certify
from ..codegen.config import CONTROLLERS, NX, Config, load
from ..flight.fly import fly
from ..flight.metrics import integral_squared_error, window_rms_mm
from ..flight.plants import PlantOptions

if TYPE_CHECKING:
    from matplotlib.figure import Figure

HORIZONS = (20, 40, 60)
DELTAS: tuple[tuple[float, str], ...] = ((0.02, "delta_0_02.toml"), (0.05, "paper.toml"), (0.1, "delta_0_1.toml"))
STARTS = (1, 4, 5)    # S1, S4, S5 of the paper setting: 2.4 m, 1.6 m and 3 m away, in 3D
SOLVER_CPU_S = 1.0    # per solve; no fallback from a cold N = 60 solve on a loaded machine
NEAR_M = 0.1          # "steps to 10 cm"
BACKEND = "casadi"


def setting(configs: Path, delta_file: str, horizon: int) -> Config:
    """The delta study's config (from the folder of configs) at this horizon, lambda = N (the
    paper's claim needs lambda >= N)."""
    cfg = load(configs / delta_file)
    c, s = cfg.certificate, cfg.solver
    return cfg.replace(name=f"{cfg.name}_N{horizon}", horizon=horizon,
                       certificate=dataclasses.replace(c, lambda_=horizon),
                       solver=dataclasses.replace(s, max_cpu_time=max(s.max_cpu_time, SOLVER_CPU_S)))


@dataclass(frozen=True)
class LookaheadRun:
    """One flight of the study, reduced to its columns and its decrease ratios."""
    horizon: int
    delta: float
    controller: str
    start: str
    converged: bool
    time_1mm_s: float     # nan when 1 mm was not reached within tmax
    time_10cm_s: float
    rms_window_mm: float  # over the same tmax (30 s) for every run
    ise_m2s: float
    ratios: tuple[float, ...]  # (V_N(x_k) - V_N(x_{k+1})) / l(x_k, u_k) along the run
    holds_numeric: bool        # (9) at every step with the numeric certificate's alpha_N
    ta_ms: float
    tma_ms: float
    fallbacks: int
    log: str


def reduce(result: RunResult, cfg: Config, start: str, log: str) -> LookaheadRun:
    m, d = result.metrics, cfg.delta
    near = result.steps_within(NEAR_M)
    return LookaheadRun(cfg.horizon, d, result.controller, start, m.converged,
                        m.steps * d if m.converged else float("nan"),
                        near * d if near is not None else float("nan"),
                        window_rms_mm(result.position_errors, int(round(cfg.scenario.tmax / d))),
                        integral_squared_error(m.rms_mm, m.steps, d), tuple(result.decrease_ratios),
                        result.lyapunov_holds(certify(cfg, "numeric").alpha_N),
                        m.ta_ms, m.tma_ms, result.fallbacks, log)


def fly_all(out: Path, configs: Path, advance: Callable[[str], None], horizons: tuple[int, ...] = HORIZONS,
            deltas: tuple[tuple[float, str], ...] = DELTAS, starts: tuple[int, ...] = STARTS,
            tmax: float | None = None) -> list[LookaheadRun]:
    """Every (N, delta, controller, start), logged as lookahead/N<N>-d<delta>/<controller>-S<i>.mcap.
    tmax: override the scenario's (tests fly a few steps)."""
    runs = []
    for _, file in deltas:
        for n in horizons:
            cfg = setting(configs, file, n)
            if tmax is not None:
                cfg = cfg.replace(scenario=dataclasses.replace(cfg.scenario, tmax=tmax))
            x_ref = hover_reference(cfg.scenario.target)
            for i in starts:
                x0 = np.zeros(NX)
                x0[:3] = cfg.scenario.starts[i - 1]
                for controller in CONTROLLERS:
                    log = f"lookahead/N{n}-d{cfg.delta:g}/{controller}-S{i}.mcap"
                    result, _ = fly(cfg, controller, BACKEND, x0, x_ref, cfg.scenario.tmax, cfg.scenario.tolerance,
                                    PlantOptions(), out / log, progress=False)
                    advance(log)
                    runs.append(reduce(result, cfg, f"S{i}", log))
    return runs


def planned(horizons: tuple[int, ...] = HORIZONS, deltas: tuple[tuple[float, str], ...] = DELTAS,
            starts: tuple[int, ...] = STARTS) -> int:
    return len(horizons) * len(deltas) * len(starts) * len(CONTROLLERS)


def summary(runs: list[LookaheadRun], configs: Path) -> list[dict[str, Any]]:
    """One row per (N, delta, controller): means over the starts, the decrease ratios pooled."""
    rows = []
    keys = sorted({(r.horizon, r.delta) for r in runs}, key=lambda k: (k[1], k[0]))
    for n, d in keys:
        cfg_alpha = {m: certify(setting(configs, dict(DELTAS)[d], n), m).alpha_N for m in METHODS}
        for controller in CONTROLLERS:
            sub = [r for r in runs if (r.horizon, r.delta, r.controller) == (n, d, controller)]
            pooled = np.concatenate([r.ratios for r in sub]) if sub else np.array([])
            a_num = cfg_alpha["numeric"]
            rows.append({
                "N": n, "delta_s": d, "lookahead_s": n * d, "controller": controller,
                "converged": f"{sum(r.converged for r in sub)}/{len(sub)}",
                "time_10cm_s": float(np.mean([r.time_10cm_s for r in sub])),
                "time_1mm_s": float(np.mean([r.time_1mm_s if r.converged else np.inf for r in sub])),
                "rms30_mm": float(np.mean([r.rms_window_mm for r in sub])),
                "ise_m2s": float(np.mean([r.ise_m2s for r in sub])),
                "alpha_paper": cfg_alpha["paper"], "alpha_numeric": a_num,
                "9_numeric": f"{sum(r.holds_numeric for r in sub)}/{len(sub)}" if a_num > 0 else "no cert.",
                "ratio_min": float(np.min(pooled)) if pooled.size else float("nan"),
                "ratio_p5": float(np.percentile(pooled, 5)) if pooled.size else float("nan"),
                "ratio_median": float(np.median(pooled)) if pooled.size else float("nan"),
                "ratio_p95": float(np.percentile(pooled, 95)) if pooled.size else float("nan"),
                "ta_ms": float(np.mean([r.ta_ms for r in sub])), "tma_ms": float(np.max([r.tma_ms for r in sub])),
                "fallbacks": sum(r.fallbacks for r in sub),
            })
    return rows


def per_run(runs: list[LookaheadRun]) -> list[dict[str, Any]]:
    """The CSV's rows: one per flight, the ratio distribution summarised."""
    out = []
    for r in runs:
        a = np.array(r.ratios)
        d = {k: v for k, v in vars(r).items() if k != "ratios"}
        d.update({"ratio_min": float(a.min()) if a.size else float("nan"),
                  "ratio_median": float(np.median(a)) if a.size else float("nan")})
        out.append(d)
    return out


NOTE = ("Means over the starts {starts} (casadi backend, Euler plant (11)); time_1mm_s is inf when a run did not "
        "reach 1 mm within 30 s; rms30_mm: RMS position error over the same 30 s for every run (a run that "
        "stopped at 1 mm counts its last error for the rest); alpha_paper / alpha_numeric: alpha_N of (8) from the "
        "growth bound (25) (lambda = N) / from the Riccati growth near hover; 9_numeric: runs in which (9) held at "
        "every step with alpha_numeric (no cert.: alpha_numeric <= 0 certifies nothing); ratio_*: the decrease "
        "ratio (V_N(x_k) - V_N(x_k+1)) / l(x_k, u_k) pooled over the steps of the runs (min, 5th percentile, "
        "median, 95th percentile).")


def figure(rows: list[dict[str, Any]]) -> Figure:
    from matplotlib.figure import Figure
    fig = Figure(figsize=(15, 3.8), layout="constrained")
    axes = fig.subplots(1, 4)
    panels = (("time_10cm_s", "time to 10 cm [s]"), ("time_1mm_s", "time to 1 mm [s] (30: not reached)"),
              ("rms30_mm", "RMS error over 30 s [mm]"), ("ratio_median", "median decrease ratio"))
    markers = {d: m for (d, _), m in zip(DELTAS, "os^")}
    for ax, (key, label) in zip(axes, panels):
        for i, c in enumerate(CONTROLLERS):
            for d, marker in markers.items():
                sub = [r for r in rows if r["controller"] == c and r["delta_s"] == d]
                if not sub:
                    continue
                y = [min(r[key], 30.0) if key == "time_1mm_s" else r[key] for r in sub]
                ax.plot([r["lookahead_s"] for r in sub], y, marker=marker, ls="-" if c == "proposed" else "--",
                        color=f"C{i}", label=f"{c}, delta = {d:g} s")
        ax.set(xlabel="look-ahead N delta [s]", ylabel=label)
        ax.grid(True, alpha=0.3)
    axes[0].legend(fontsize="x-small")
    fig.suptitle("The look-ahead study: N in {20, 40, 60} x delta in {0.02, 0.05, 0.1} s "
                 "(solid: proposed, dashed: terminal)", fontsize="medium")
    return fig
