"""`quadnmpc campaign report DIR`: what a campaign found, from DIR/runs.parquet alone.

A summary per controller (runs, converged, errors, steps and E, the worst TMA and fallbacks), the
success rate along every axis the campaign swept, the worst cases, and four figures in DIR/report/:
convergence over the start box, success over tau-scale x gain-scale, and the distributions of steps
and of E.
"""
from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from .runner import RESULTS, read_rows
from .spec import CampaignError

AXES = ("tau_scale", "gain_scale", "noise_std", "delay", "disturbance_x", "disturbance_y", "disturbance_z", "observer")
WORST = 5


def _fmt(v: Any) -> str:
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return "n/a" if not np.isfinite(v) else f"{v:.3g}"
    return str(v)


def table(head: list[str], rows: list[list[Any]]) -> str:
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    lines += ["| " + " | ".join(_fmt(v) for v in r) + " |" for r in rows]
    return "\n".join(lines)


def summary(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """Per controller, per swept axis value, and the worst runs; JSON-ready."""
    controllers = sorted({r["controller"] for r in rows})
    per_controller = {}
    for c in controllers:
        rs = [r for r in rows if r["controller"] == c]
        ok = [r for r in rs if r["converged"]]
        per_controller[c] = {
            "runs": len(rs), "converged": len(ok), "errors": sum(bool(r["error"]) for r in rs),
            "median_steps": float(np.median([r["steps"] for r in ok])) if ok else float("nan"),
            "median_rms_mm": float(np.median([r["rms_mm"] for r in ok])) if ok else float("nan"),
            "max_tma_ms": float(np.nanmax([r["tma_ms"] for r in rs])) if rs else float("nan"),
            "fallbacks": int(sum(r["fallbacks"] for r in rs)),
            "max_consecutive_fallbacks": int(max(r["max_consecutive_fallbacks"] for r in rs)),
        }
    axes = {}
    for axis in AXES:
        values = sorted({r.get(axis, "config") for r in rows})  # rows of older campaigns lack new axes
        if len(values) > 1:
            axes[axis] = {str(v): {c: _rate([r for r in rows if r.get(axis, "config") == v and r["controller"] == c])
                                   for c in controllers} for v in values}
    failures = sorted((r for r in rows if not r["converged"]),
                      key=lambda r: -(r["final_error_mm"] if np.isfinite(r["final_error_mm"]) else np.inf))
    slowest = sorted((r for r in rows if r["converged"]), key=lambda r: -r["steps"])
    pick = ("key", "controller", "start_x", "start_y", "start_z", "tau_scale", "gain_scale", "steps",
            "final_error_mm", "fallbacks", "error")
    return {"runs": len(rows), "controllers": per_controller, "axes": axes,
            "failures": [{k: r[k] for k in pick} for r in failures[:WORST]],
            "slowest": [{k: r[k] for k in pick} for r in slowest[:WORST]]}


def _rate(rs: list[dict[str, Any]]) -> str:
    return f"{sum(r['converged'] for r in rs)}/{len(rs)}"


def describe(s: dict[str, Any]) -> str:
    parts = [f"{s['runs']} runs\n",
             table(["controller", "runs", "converged", "errors", "median steps", "median E mm", "max TMA ms",
                    "fallbacks", "most in a row"],
                   [[c, v["runs"], v["converged"], v["errors"], v["median_steps"], v["median_rms_mm"],
                     v["max_tma_ms"], v["fallbacks"], v["max_consecutive_fallbacks"]]
                    for c, v in s["controllers"].items()])]
    for axis, by_value in s["axes"].items():
        controllers = list(s["controllers"])
        parts.append(f"\nconverged by {axis}:\n" + table([axis, *controllers],
                                                            [[v, *(d[c] for c in controllers)]
                                                             for v, d in by_value.items()]))
    for name in ("failures", "slowest"):
        if s[name]:
            head = list(s[name][0])
            parts.append(f"\n{name} (worst {len(s[name])}):\n" + table(head, [[r[k] for k in head] for r in s[name]]))
    return "\n".join(parts)


def figures(rows: list[dict[str, Any]], out: Path) -> list[Path]:
    """Convergence over the start box, success over tau x gain scale, steps and E distributions."""
    from matplotlib.figure import Figure
    out.mkdir(parents=True, exist_ok=True)
    controllers = sorted({r["controller"] for r in rows})
    paths = []

    fig = Figure(figsize=(5 * len(controllers), 4.5), layout="constrained")
    for ax, c in zip(np.atleast_1d(fig.subplots(1, len(controllers))), controllers):
        rs = [r for r in rows if r["controller"] == c]
        for conv, color, label in ((True, "C2", "converged"), (False, "C3", "not converged")):
            pts = [(r["start_x"], r["start_y"]) for r in rs if bool(r["converged"]) == conv]
            if pts:
                ax.scatter(*zip(*pts), s=12, color=color, label=label)
        ax.set(title=f"{c}: start positions", xlabel="start x [m]", ylabel="start y [m]")
        ax.legend(fontsize="small")
    paths.append(_save(fig, out / "starts.png"))

    taus, gains = sorted({r["tau_scale"] for r in rows}), sorted({r["gain_scale"] for r in rows})
    fig = Figure(figsize=(5 * len(controllers), 4.5), layout="constrained")
    for ax, c in zip(np.atleast_1d(fig.subplots(1, len(controllers))), controllers):
        grid = np.full((len(gains), len(taus)), np.nan)
        for i, g in enumerate(gains):
            for j, t in enumerate(taus):
                rs = [r for r in rows if r["controller"] == c and r["tau_scale"] == t and r["gain_scale"] == g]
                if rs:
                    grid[i, j] = np.mean([r["converged"] for r in rs])
        im = ax.imshow(grid, origin="lower", vmin=0, vmax=1, cmap="RdYlGn", aspect="auto")
        ax.set_xticks(range(len(taus)), [f"{t:.2g}" for t in taus], rotation=45)
        ax.set_yticks(range(len(gains)), [f"{g:.2g}" for g in gains])
        ax.set(title=f"{c}: success rate", xlabel="tau scale", ylabel="gain scale")
        fig.colorbar(im, ax=ax)
    paths.append(_save(fig, out / "mismatch.png"))

    for key, label, name in (("steps", "steps to 1 mm (converged runs)", "steps.png"),
                             ("rms_mm", "E, RMS position error [mm] (converged runs)", "error.png")):
        fig = Figure(figsize=(6, 4), layout="constrained")
        ax = fig.subplots()
        for c in controllers:
            v = [r[key] for r in rows if r["controller"] == c and r["converged"]]
            if v:
                ax.hist(v, bins=30, alpha=0.6, label=c)
        ax.set(xlabel=label, ylabel="runs")
        ax.legend()
        paths.append(_save(fig, out / name))
    return paths


def _save(fig: Any, path: Path) -> Path:
    fig.savefig(path, dpi=90, format="png")
    return path


def report(folder: Path) -> tuple[dict[str, Any], list[Path]]:
    rows = read_rows(folder / RESULTS)
    if not rows:
        raise CampaignError(f"{folder / RESULTS}: no results (run `quadnmpc campaign SPEC --out {folder}` first)")
    return summary(rows), figures(rows, folder / "report")
