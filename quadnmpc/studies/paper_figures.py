"""The figures of the paper study (Fig. 3, the growth bound, the delta study), written as PNG.
matplotlib is imported here only, and only when a figure is drawn."""
from __future__ import annotations

import io
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..codegen.config import CONTROLLERS, Config
from .paper_tables import Flown, write_atomic

if TYPE_CHECKING:  # matplotlib costs ~0.6 s to import: only the figures pay it
    from matplotlib.figure import Figure


def save_figure(fig: Figure, path: Path) -> None:
    buf = io.BytesIO()
    fig.savefig(buf, dpi=100, format="png")
    write_atomic(path, buf.getvalue())


def _style(f: Flown) -> dict[str, Any]:
    i = int(f.row.run[1:]) - 1
    return {"color": f"C{i}", "ls": "-" if f.row.controller == "proposed" else "--", "lw": 1.2}


def fig3a(flown: list[Flown], cfg: Config) -> Figure:
    """The 3D trajectories of all runs: start (o), end (x), target (*)."""
    from matplotlib.figure import Figure
    fig = Figure(figsize=(8, 7), layout="constrained")
    ax = fig.add_subplot(projection="3d")
    for f in flown:
        p = np.array([r.x[:3] for r in f.result.records] + [f.result.x_final[:3]])
        ax.plot(p[:, 0], p[:, 1], p[:, 2], label=f"{f.row.run} {f.row.controller}", **_style(f))
        ax.scatter(*p[0], marker="o", color=_style(f)["color"], s=25)
        ax.scatter(*p[-1], marker="x", color="k", s=25)
    ax.scatter(*cfg.scenario.target, marker="*", color="k", s=120, label="target")
    ax.set(xlabel="x [m]", ylabel="y [m]", zlabel="z [m]")
    ax.legend(fontsize="x-small", ncols=2, loc="upper left")
    fig.suptitle(f"Fig. 3(a): trajectories (solid: proposed, dashed: terminal; o start, x end), "
                 f"{flown[0].result.backend} backend", fontsize="medium")
    return fig


def fig3b(flown: list[Flown]) -> Figure:
    """V_N over simulated time for every run, log scale."""
    from matplotlib.figure import Figure
    fig = Figure(figsize=(9, 5), layout="constrained")
    ax = fig.subplots()
    for f in flown:
        t = np.array([r.t for r in f.result.records])
        V = np.array([r.value_function for r in f.result.records])
        ok = np.isfinite(V) & (V > 0)
        ax.semilogy(t[ok], V[ok], label=f"{f.row.run} {f.row.controller}", **_style(f))
    ax.set(xlabel="t [s] (simulated)", ylabel="$V_N(x_k)$")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize="x-small", ncols=4)
    fig.suptitle("Fig. 3(b): value function along each run (solid: proposed, dashed: terminal)", fontsize="medium")
    return fig


def growth_figure(gamma: list[float], measured: list[float], numeric: list[float]) -> Figure:
    from matplotlib.figure import Figure
    fig = Figure(figsize=(6.5, 4), layout="constrained")
    ax = fig.subplots()
    i = np.arange(1, len(gamma) + 1)
    ax.plot(i, gamma, "o-", label=r"$\gamma_i$ of (25), $\sigma = \delta^2$, $\lambda = N$")
    ax.plot(i, measured, "s-", label=r"max over the cases of $V_i(x_0) / \|x_0 - x_r\|_Q^2$")
    ax.plot(i, numeric, "^-", label=r"numeric: $\lambda_{max}(Q^{-1/2} P_i Q^{-1/2})$ near hover")
    ax.set(xlabel="horizon i", ylabel="growth", title="Assumption A1.1: the growth bound and the growth")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize="small")
    return fig


def delta_figure(summary: list[dict[str, Any]]) -> Figure:
    from matplotlib.figure import Figure
    fig = Figure(figsize=(14, 3.8), layout="constrained")
    axes = fig.subplots(1, 4)
    panels = (("mean_time_s", "time to 1 mm (mean over S1..S6) [s]"), ("mean_rms_mm", "E, mean [mm]"),
              ("mean_ise_m2s", r"ISE, mean [m$^2$ s]"), ("mean_ta_ms", "TA, mean solve time [ms]"))
    for ax, (key, label) in zip(axes, panels):
        for i, c in enumerate(CONTROLLERS):
            rows = [r for r in summary if r["controller"] == c]
            ax.plot([r["delta_s"] for r in rows], [r[key] for r in rows], "o-", color=f"C{i}", label=c)
        ax.set(xscale="log", xlabel="delta [s]", ylabel=label)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize="small")
    fig.suptitle("The delta study (runs that hit 30 s count as 30 s)", fontsize="medium")
    return fig
