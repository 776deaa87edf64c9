"""`quadnmpc campaign report DIR`: what a campaign found, from DIR/runs.parquet alone.

A summary per controller (runs, converged, errors, steps and E, the worst TMA and fallbacks), the
success rate along every axis the campaign swept, the worst cases, and four figures in DIR/report/:
convergence over the start box, success over tau-scale x gain-scale, and the distributions of steps
and of E. A campaign in wind (RotorPy, more than one wind speed) adds the steady offset by wind
speed for every vehicle x controller (x observer) and its figure, wind.png.
"""
from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from .runner import RESULTS, read_rows
from .spec import CampaignError

AXES = ("tau_scale", "gain_scale", "noise_std", "delay", "disturbance_x", "disturbance_y", "disturbance_z", "observer",
        "vehicle", "wind_speed", "wind_heading_deg", "gust")
# The groups of the wind table and figure, where the rows have them (observer: issue 19's axis).
WIND_GROUPS = ("vehicle", "controller", "observer")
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
        tma = [r["tma_ms"] for r in rs if np.isfinite(r["tma_ms"])]  # a flight that errored has none
        per_controller[c] = {
            "runs": len(rs), "converged": len(ok), "errors": sum(bool(r["error"]) for r in rs),
            "median_steps": float(np.median([r["steps"] for r in ok])) if ok else float("nan"),
            "median_rms_mm": float(np.median([r["rms_mm"] for r in ok])) if ok else float("nan"),
            "max_tma_ms": float(max(tma)) if tma else float("nan"),
            "fallbacks": int(sum(r["fallbacks"] for r in rs)),
            "max_consecutive_fallbacks": int(max(r["max_consecutive_fallbacks"] for r in rs)),
        }
    axes = {}
    for axis in AXES:
        values = sorted({r.get(axis, "config") for r in rows}, key=str)  # rows of older campaigns lack new axes
        if len(values) > 1:
            axes[axis] = {str(v): {c: _rate([r for r in rows if r.get(axis, "config") == v and r["controller"] == c])
                                   for c in controllers} for v in values}
    failures = sorted((r for r in rows if not r["converged"]),
                      key=lambda r: -(r["final_error_mm"] if np.isfinite(r["final_error_mm"]) else np.inf))
    slowest = sorted((r for r in rows if r["converged"]), key=lambda r: -r["steps"])
    pick = ("key", "controller", "start_x", "start_y", "start_z", "tau_scale", "gain_scale", "steps",
            "final_error_mm", "fallbacks", "error")
    return {"runs": len(rows), "controllers": per_controller, "axes": axes, "wind": wind_offsets(rows),
            "failures": [{k: r[k] for k in pick} for r in failures[:WORST]],
            "slowest": [{k: r[k] for k in pick} for r in slowest[:WORST]]}


def wind_groups(rows: list[dict[str, Any]]) -> list[str]:
    return [g for g in WIND_GROUPS if all(g in r for r in rows)]


def wind_offsets(rows: list[dict[str, Any]]) -> dict[str, dict[str, Any]]:
    """Median and worst offset_mm (mean distance to the target over the last 2 s) and the runs held
    at their bounds, by group (vehicle / controller / observer) and wind speed; {} without a wind axis."""
    speeds = sorted({round(r.get("wind_speed", 0.0), 6) for r in rows})
    if len(speeds) < 2 or not all("offset_mm" in r for r in rows):
        return {}
    groups = wind_groups(rows)
    out: dict[str, dict[str, Any]] = {}
    for g in sorted({tuple(str(r[k]) for k in groups) for r in rows}):
        by_speed = {}
        for sp in speeds:
            rs = [r for r in rows if tuple(str(r[k]) for k in groups) == g and round(r["wind_speed"], 6) == sp]
            off = np.array([r["offset_mm"] for r in rs], float)
            if rs:
                by_speed[f"{sp:g}"] = {"runs": len(rs),
                                       "median_offset_mm": float(np.nanmedian(off)) if np.isfinite(off).any() else np.nan,
                                       "max_offset_mm": float(np.nanmax(off)) if np.isfinite(off).any() else np.nan,
                                       "held_at_bounds": int(sum(bool(r.get("held_at_bounds")) for r in rs))}
        out[" / ".join(g)] = by_speed
    return out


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
    if s["wind"]:
        speeds = sorted({sp for d in s["wind"].values() for sp in d}, key=float)
        parts.append("\nmedian offset (mean distance to the target over the last 2 s, mm) by wind speed (m/s); "
                     "[runs held at their bounds]:\n"
                     + table(["group", *speeds],
                             [[g, *(_offset_cell(d.get(sp)) for sp in speeds)] for g, d in s["wind"].items()]))
    for name in ("failures", "slowest"):
        if s[name]:
            head = list(s[name][0])
            parts.append(f"\n{name} (worst {len(s[name])}):\n" + table(head, [[r[k] for k in head] for r in s[name]]))
    return "\n".join(parts)


def _offset_cell(d: dict[str, Any] | None) -> str:
    if d is None:
        return ""
    return _fmt(d["median_offset_mm"]) + (f" [{d['held_at_bounds']}]" if d["held_at_bounds"] else "")


def figures(rows: list[dict[str, Any]], out: Path) -> list[Path]:
    """Convergence over the start box, success over tau x gain scale, steps and E distributions,
    into the folder `out` (made by the caller, which words its errors)."""
    from matplotlib.figure import Figure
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
        if ax.patches:  # a campaign in wind may have no converged run to draw
            ax.legend()
        paths.append(_save(fig, out / name))
    if wind_offsets(rows):
        paths.append(wind_figure(rows, out / "wind.png"))
    return paths


def wind_figure(rows: list[dict[str, Any]], path: Path) -> Path:
    """Offset over wind speed: the median (line) and every flight (dots), one line per group."""
    from matplotlib.figure import Figure
    groups = wind_groups(rows)
    fig = Figure(figsize=(8, 5), layout="constrained")
    ax = fig.subplots()
    for i, g in enumerate(sorted({tuple(str(r[k]) for k in groups) for r in rows})):
        rs = [r for r in rows if tuple(str(r[k]) for k in groups) == g and np.isfinite(r["offset_mm"])]
        sp = np.array([r["wind_speed"] for r in rs])
        off = np.maximum(np.array([r["offset_mm"] for r in rs]), 1e-3)  # a log axis: 1 um floor
        speeds = np.unique(np.round(sp, 6))
        ax.semilogy(speeds, [np.median(off[np.round(sp, 6) == v]) for v in speeds], "-o", color=f"C{i % 10}",
                    label=" / ".join(g))
        ax.semilogy(sp, off, ".", color=f"C{i % 10}", alpha=0.3)
    ax.set(xlabel="wind speed [m/s]", ylabel="offset over the last 2 s [mm]", title="steady offset in wind")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize="small")
    return _save(fig, path)


def _save(fig: Any, path: Path) -> Path:
    fig.savefig(path, dpi=90, format="png")
    return path


def results(folder: Path) -> list[dict[str, Any]]:
    """The rows of a campaign's folder; CampaignError when it has none."""
    rows = read_rows(folder / RESULTS)
    if not rows:
        raise CampaignError(f"{folder / RESULTS}: no results (run `quadnmpc campaign SPEC --out {folder}` first)")
    return rows
