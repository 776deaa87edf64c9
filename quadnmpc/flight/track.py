"""Trajectory tracking, the paper's second set of simulations: a circle and a figure-eight at 1 m,
fed to the controller as a time-varying x_ref over the horizon (one reference per node)."""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from .closed_loop import RunResult
from ..codegen.config import NX, Config
from .backends import Weights
from .fly import fly
from .plants import PlantOptions

if TYPE_CHECKING:  # matplotlib costs ~0.6 s to import: only the figures pay it
    from matplotlib.figure import Figure

SHAPES = ("circle", "eight")
HEIGHT = 1.0  # m, the height of the curves (the hover target's)


@dataclass(frozen=True)
class Curve:
    """A closed curve at HEIGHT, traversed once per period, through the origin's vertical at t = 0
    for the eight (Gerono's lemniscate) and at (radius, 0) for the circle."""
    shape: str
    radius: float  # m: the circle's radius; the eight's half-width (its half-height is radius / 2)
    period: float  # s, one lap

    def __post_init__(self) -> None:
        if self.shape not in SHAPES:
            raise ValueError(f"shape must be one of {', '.join(SHAPES)} (got {self.shape!r})")
        if not (math.isfinite(self.radius) and self.radius > 0):
            raise ValueError(f"radius must be a number > 0 m (got {self.radius})")
        if not (math.isfinite(self.period) and self.period > 0):
            raise ValueError(f"period must be a number > 0 s (got {self.period})")

    @property
    def omega(self) -> float:
        return 2.0 * math.pi / self.period

    def position(self, t: float) -> np.ndarray:
        w, r = self.omega * t, self.radius
        if self.shape == "circle":
            return np.array([r * math.cos(w), r * math.sin(w), HEIGHT])
        return np.array([r * math.sin(w), 0.5 * r * math.sin(2.0 * w), HEIGHT])

    def velocity(self, t: float) -> np.ndarray:
        """d/dt of position(t)."""
        w, rw = self.omega * t, self.radius * self.omega
        if self.shape == "circle":
            return np.array([-rw * math.sin(w), rw * math.cos(w), 0.0])
        return np.array([rw * math.cos(w), rw * math.cos(2.0 * w), 0.0])

    def reference(self, t: float) -> np.ndarray:
        """x_ref(t): the curve's position and velocity, level attitude."""
        x = np.zeros(NX)
        x[:3], x[3:6] = self.position(t), self.velocity(t)
        return x

    def label(self) -> str:
        return f"{self.shape}, radius {self.radius:g} m, period {self.period:g} s"


@dataclass(frozen=True)
class Tracking:
    """One tracking run: the first lap settles, the laps after it are measured."""
    curve: Curve
    laps: int
    result: RunResult
    log: Path

    def errors_mm(self) -> np.ndarray:
        """|p_k - p_ref(t_k)| at every step, mm."""
        r = self.result.records
        return 1e3 * np.linalg.norm(np.array([s.x[:3] - s.x_ref[:3] for s in r]).reshape(-1, 3), axis=1)

    def times(self) -> np.ndarray:
        return np.array([s.t for s in self.result.records])

    @property
    def rms_mm(self) -> float:
        """RMS position error over the whole run (E of Table I), mm."""
        return self.result.metrics.rms_mm

    def settled_errors_mm(self) -> np.ndarray:
        """The errors after the settling lap (t >= one period), mm."""
        return self.errors_mm()[self.times() >= self.curve.period - 1e-9]

    @property
    def rms_settled_mm(self) -> float:
        return float(np.sqrt(np.mean(self.settled_errors_mm() ** 2)))

    @property
    def max_settled_mm(self) -> float:
        return float(self.settled_errors_mm().max())

    def as_json(self) -> dict[str, object]:
        m = self.result.metrics
        return {"shape": self.curve.shape, "radius_m": self.curve.radius, "period_s": self.curve.period,
                "laps": self.laps, "controller": self.result.controller, "backend": self.result.backend,
                "rms_mm": self.rms_mm, "rms_settled_mm": self.rms_settled_mm,
                "max_settled_mm": self.max_settled_mm, "steps": m.steps, "ta_ms": m.ta_ms, "tma_ms": m.tma_ms,
                "fallbacks": self.result.fallbacks, "log": str(self.log),
                **self.result.last_estimate()}


def fly_curve(cfg: Config, controller: str, backend: str, curve: Curve, laps: int, options: PlantOptions,
              log_path: Path, progress: bool, weights: Weights = None) -> Tracking:
    """Start on the curve at its velocity and fly `laps` laps (no stopping tolerance); `weights`:
    run-time q1..q8, r1..r3 (fly's)."""
    if laps < 2:
        raise ValueError(f"laps must be >= 2: the first lap settles, the others are measured (got {laps})")
    result, path = fly(cfg, controller, backend, curve.reference(0.0), curve.reference, laps * curve.period,
                       None, options, log_path, progress, weights=weights)
    return Tracking(curve, laps, result, path)


def plot_tracking(runs: list[Tracking]) -> Figure:
    """The path in the horizontal plane against the reference, and the error over time."""
    from matplotlib.figure import Figure
    fig = Figure(figsize=(11, 4.5), layout="constrained")
    ax_xy, ax_e = fig.subplots(1, 2, width_ratios=(1, 1.4))
    curve = runs[0].curve
    s = np.linspace(0.0, curve.period, 400)
    ref = np.array([curve.position(t) for t in s])
    ax_xy.plot(ref[:, 0], ref[:, 1], "k--", lw=1, label="reference")
    for i, run in enumerate(runs):
        p = np.array([r.x[:3] for r in run.result.records])
        ax_xy.plot(p[:, 0], p[:, 1], color=f"C{i}", lw=1.2, label=run.result.controller)
        ax_e.plot(run.times(), run.errors_mm(), color=f"C{i}",
                  label=f"{run.result.controller}: E after lap 1 = {run.rms_settled_mm:.1f} mm")
    ax_e.axvline(curve.period, color="0.5", lw=0.8, ls=":")
    ax_xy.set(xlabel="x [m]", ylabel="y [m]", aspect="equal")
    ax_e.set(xlabel="t [s] (simulated; dotted: end of the settling lap)", ylabel="|p - p_ref| [mm]")
    for ax in (ax_xy, ax_e):
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize="small")
    fig.suptitle(f"Tracking: {curve.label()}, {runs[0].result.backend} backend")
    return fig
