"""The tables of the paper study: one row per run (RunRow), the per-setting summaries, and every
table written twice, CSV at full precision and Markdown rounded for reading, atomically."""
from __future__ import annotations

import csv
import io
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..flight.closed_loop import RunResult
from ..codegen.config import CONTROLLERS, Config
from ..flight.metrics import integral_squared_error, window_rms_mm


@dataclass(frozen=True)
class RunRow:
    """One run of a table: the columns naming its setting (context), then Table I's metrics."""
    context: tuple[tuple[str, Any], ...]
    run: str
    controller: str
    rms_mm: float         # E
    rms_window_mm: float  # RMS over the same window (tmax) for every run: unlike E, a slow tail does not lower it
    ise_m2s: float        # sum_k |p_k - p_r|^2 delta: unlike E, a slow tail does not lower it
    steps: int            # #It.
    steps_10cm: int | None  # steps until ||x - x_r|| <= 10 cm (None: never)
    ta_ms: float          # TA
    tma_ms: float         # TMA
    converged: bool
    value_monotone: bool  # V_N decreased at every step
    lyapunov_ok: bool     # (9) held at every step with the flight's decrease_alpha
    alpha_achieved: float  # min_k (V_k - V_{k+1}) / l_k
    fallbacks: int        # steps without a solved OCP
    log: str              # the MCAP, relative to the output folder

    def as_dict(self) -> dict[str, Any]:
        d = {k: v for k, v in vars(self).items() if k != "context"}
        return {**dict(self.context), **d}


@dataclass(frozen=True)
class Flown:
    row: RunRow
    result: RunResult


WINDOW_10CM = 0.1  # m: "steps to 10 cm", the coarse convergence next to the stopping rule's 1 mm


def row_of(result: RunResult, cfg: Config, context: tuple[tuple[str, Any], ...], run: str, log: str) -> RunRow:
    m, delta = result.metrics, cfg.delta
    window = window_rms_mm(result.position_errors, int(round(cfg.scenario.tmax / delta)))
    return RunRow(context, run, result.controller, m.rms_mm, window,
                  integral_squared_error(m.rms_mm, m.steps, delta), m.steps, result.steps_within(WINDOW_10CM),
                  m.ta_ms, m.tma_ms, m.converged, m.value_monotone, result.lyapunov_ok,
                  result.alpha_achieved, result.fallbacks, log)


def write_atomic(path: Path, data: str | bytes) -> None:
    """Write next to `path` and rename over it: a reader never sees half a file."""
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_bytes(data.encode() if isinstance(data, str) else data)
    os.replace(tmp, path)


def csv_text(rows: list[dict[str, Any]]) -> str:
    """Full precision (repr of floats), so that a number read back equals the one computed."""
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(rows[0]), lineterminator="\n")
    w.writeheader()
    w.writerows([{k: repr(v) if isinstance(v, float) else v for k, v in r.items()} for r in rows])
    return buf.getvalue()


def cell(v: Any, digits: int) -> str:
    if v is None:
        return "n/a"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return "n/a" if not np.isfinite(v) else f"{v:.{digits}f}"
    return str(v)


# Decimals of each column in the Markdown tables (3 unless listed).
DIGITS = {"rms_mm": 1, "rms_window_mm": 1, "rms30_mm": 1, "time_10cm_s": 2, "time_1mm_s": 2, "lookahead_s": 2,
          "V_N ipopt": 4, "V_N riccati": 4, "ratio ipopt": 2, "ratio riccati": 2, "gap_%": 2,
          "mean_rms_mm": 1, "rms_settled_mm": 1, "max_settled_mm": 1, "mean_steps": 1,
          "ta_ms": 2, "tma_ms": 2, "mean_ta_ms": 2, "max_tma_ms": 2, "mean_time_s": 2, "ratio": 2, "V_N": 4,
          "Q_norm": 4}


def markdown(rows: list[dict[str, Any]]) -> str:
    head = list(rows[0])
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    lines += ["| " + " | ".join(cell(r[k], DIGITS.get(k, 3)) for k in head) + " |" for r in rows]
    return "\n".join(lines) + "\n"


def without_log(row: dict[str, Any]) -> dict[str, Any]:
    """A row for reading: the log's file name is in the CSV."""
    return {k: v for k, v in row.items() if k not in ("log", "backend")}


def write_table(out: Path, name: str, rows: list[dict[str, Any]], md_rows: list[dict[str, Any]] | None = None,
                note: str = "") -> str:
    """<name>.csv (rows) and <name>.md (md_rows, default rows, then the note); returns the Markdown."""
    write_atomic(out / f"{name}.csv", csv_text(rows))
    md = markdown(md_rows or rows) + (f"\n{note}\n" if note else "")
    write_atomic(out / f"{name}.md", md)
    return md


def summarise(flown: list[Flown], context: tuple[tuple[str, Any], ...], delta: float) -> list[dict[str, Any]]:
    """One line per controller over the six runs of a setting: means of steps, time, E and TA, max TMA."""
    out = []
    for controller in CONTROLLERS:
        rows = [f.row for f in flown if f.row.controller == controller]
        n = len(rows)
        out.append({**dict(context), "controller": controller,
                    "converged": f"{sum(r.converged for r in rows)}/{n}",
                    "mean_steps": float(np.mean([r.steps for r in rows])),
                    "mean_time_s": float(np.mean([r.steps for r in rows]) * delta),
                    "mean_rms_mm": float(np.mean([r.rms_mm for r in rows])),
                    "mean_ise_m2s": float(np.mean([r.ise_m2s for r in rows])),
                    "mean_ta_ms": float(np.mean([r.ta_ms for r in rows])),
                    "max_tma_ms": float(np.max([r.tma_ms for r in rows])),
                    "monotone": f"{sum(r.value_monotone for r in rows)}/{n}",
                    "lyapunov_ok": f"{sum(r.lyapunov_ok for r in rows)}/{n}",
                    "min_alpha_achieved": float(np.nanmin([r.alpha_achieved for r in rows])),
                    "fallbacks": sum(r.fallbacks for r in rows)})
    return out
