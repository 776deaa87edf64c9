"""One logged flight: plant, controller, closed loop and MCAP log put together."""
from __future__ import annotations

import contextlib
import json
import signal
import threading
from pathlib import Path
from typing import TYPE_CHECKING, Callable, Iterator, Protocol

import numpy as np

from .backends import Weights, ipopt_version, make_controller, retuned
from .closed_loop import Controller, RunResult, StepRecord, bounds_in_force, run
from ..codegen.certificate import certify, decrease_alpha
from ..codegen.config import Config
from .plant_factory import make_plant
from .plants import PlantOptions

if TYPE_CHECKING:
    from ..logs.writer import RunLog

Reference = np.ndarray | Callable[[float], np.ndarray]


class FlightHooks(Protocol):
    """What a flight adds to the closed loop and its log (the HIL link: its records, its pacing)."""

    def metadata(self) -> dict[str, str]: ...                  # added to the `run` record
    def after_step(self, rec: StepRecord, log: RunLog) -> None: ...  # after the step is logged
    def result(self) -> dict[str, str]: ...                    # added to the `result` record


class Interrupted(SystemExit):
    """A run stopped by SIGINT or SIGTERM (exit code 128 + signal number)."""


@contextlib.contextmanager
def deferred_interrupts() -> Iterator[Callable[[], None]]:
    """Ctrl-C and SIGTERM end the run between steps, never inside a solve: CasADi's Ipopt interface
    would swallow an exception raised there. Yields the check to call after every step. Off the main
    thread (a Dask worker's task) signals are not this thread's to handle: the check is a no-op."""
    if threading.current_thread() is not threading.main_thread():
        yield lambda: None
        return
    caught: list[int] = []
    handler = lambda signum, _frame: caught.append(signum)  # noqa: E731
    previous = {sig: signal.signal(sig, handler) for sig in (signal.SIGINT, signal.SIGTERM)}

    def check() -> None:
        if caught:
            raise Interrupted(128 + caught[0])
    try:
        yield check
    finally:
        for sig, h in previous.items():
            signal.signal(sig, h)


def fly(cfg: Config, controller: str, backend: str, x0: np.ndarray, x_ref: Reference, tmax: float,
        tolerance: float | None, options: PlantOptions, log_path: Path, progress: bool,
        ctl: Controller | None = None, hooks: FlightHooks | None = None,
        weights: Weights = None) -> tuple[RunResult, Path]:
    """One logged closed-loop run, the job behind `run`, `paper`, `track` and campaigns: x_ref is a
    hover reference (8,) or a function of time (tracking; tolerance None flies until tmax). `ctl`:
    a controller of (cfg, controller, backend) to reuse (a campaign worker's), else a new one.
    `hooks`: additions to the log and the loop (`quadnmpc hil`). `weights`: run-time q1..q8, r1..r3
    (a given `ctl` must already fly them)."""
    from ..logs.writer import RunLog
    from ..logs.schema import run_metadata
    ctl = ctl or make_controller(cfg, controller, backend, weights)
    cfg = retuned(cfg, weights)
    plant = make_plant(cfg, x0, options)
    meta = run_metadata(cfg, certify(cfg), controller, backend, options.as_json(),
                        {"ipopt_version": ipopt_version(ctl), "linear_solver": ctl.linear_solver,
                         "x0": json.dumps(x0.tolist()), "input_bounds": input_bounds_record(cfg, ctl),
                         "x_ref": "time-varying" if callable(x_ref) else json.dumps(x_ref.tolist()),
                         "tolerance": repr(tolerance), "tmax": repr(tmax),
                         "decrease_alpha": repr(decrease_alpha(cfg)),  # the bar of the steps' decrease_ok
                         **(hooks.metadata() if hooks else {})})
    with deferred_interrupts() as check, RunLog(log_path, meta) as log, \
            progress_bar(progress, tmax, cfg.delta) as tick:
        def on_step(rec: StepRecord) -> None:
            if hooks:
                hooks.after_step(rec, log)
            tick(rec)
            check()
        result = run(cfg, ctl, plant, x_ref, tmax, tolerance, sink=log, on_step=on_step)
        path = log.finish({**result_record(result), **(hooks.result() if hooks else {})})
    return result, path


def input_bounds_record(cfg: Config, ctl: Controller) -> dict[str, list[float]]:
    """The `run` record's input_bounds: u_min and u_max in force (m/s^2, rad), which --input-bounds
    narrows from the config's."""
    u_min, u_max = bounds_in_force(cfg, ctl)
    return {"u_min": u_min, "u_max": u_max}


def result_record(result: RunResult) -> dict[str, str]:
    """The log's `result` record of a finished run: steps, converged, x_final (JSON)."""
    x_final = None if result.x_final is None else result.x_final.tolist()
    return {"steps": str(len(result.records)), "converged": json.dumps(result.converged),
            "x_final": json.dumps(x_final)}


@contextlib.contextmanager
def progress_bar(enabled: bool, tmax: float, delta: float) -> Iterator[Callable[[StepRecord], None]]:
    """A progress bar in simulated seconds, on a terminal only."""
    if not enabled:
        yield lambda rec: None
        return
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn
    columns = (TextColumn("flying"), BarColumn(), TextColumn("t = {task.completed:.2f} / {task.total:g} s"),
               TextColumn("{task.fields[err]}"), TimeElapsedColumn())
    with Progress(*columns, transient=True) as bar:
        task = bar.add_task("run", total=tmax, err="")
        yield lambda rec: bar.update(task, completed=rec.t + delta,
                                     err=f"|p - p_ref| = {1e3 * np.linalg.norm(rec.x[:3] - rec.x_ref[:3]):.1f} mm")
