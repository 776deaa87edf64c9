"""Running a campaign (campaign_spec.py) on Dask: one task per case, one row per flight in
DIR/runs.parquet.

Dask distributed runs the tasks: a LocalCluster of worker processes by default, one thread each
(Ipopt with Debian's sequential MUMPS is not reentrant within a process), or an existing cluster
(`--scheduler tcp://host:port`). A worker process loads the C library once and keeps one controller
per (config, controller, backend), reset before every flight. A flight that raises becomes a row with
its error text; a worker that dies takes its in-flight case with it, which Dask retries once on
another worker (allowed-failures = 1; worker-saturation = 1.0, so no queued case is charged) and
which is then recorded as failed. Rows are written to
DIR/runs.parquet as they come (atomically, every few seconds), so an interrupted campaign keeps
what it flew, and `--resume` flies only the cases whose key is not in the file.
"""
from __future__ import annotations

import contextlib
import math
import os
import socket
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, ContextManager, Iterator

import numpy as np

from .spec import Case, CampaignError, Spec
from ..flight.closed_loop import Controller, RunResult, hover_reference, run
from ..flight.metrics import integral_squared_error, window_rms_mm

RESULTS = "runs.parquet"
CHECKPOINT_S = 5.0

# worker process state: the controllers it has built, by (config, controller, backend, observer, weights)
_CONTROLLERS: dict[tuple[str, str, str, bool | None, tuple[float, ...] | None], Controller] = {}


def _controller(cfg, case: Case) -> Controller:
    from ..flight.backends import make_controller
    key = (case.config, case.controller, case.backend, case.observer, case.weights)
    if key not in _CONTROLLERS:
        _CONTROLLERS[key] = make_controller(cfg, case.controller, case.backend, case.weights)
    return _CONTROLLERS[key]


def _worker_name() -> str:
    try:
        from distributed import get_worker
        return str(get_worker().address)
    except (ImportError, ValueError):
        return f"{socket.gethostname()}:{os.getpid()}"


def outcome(result: RunResult, case: Case, delta: float) -> dict[str, Any]:
    """The flight's columns: Table I's metrics, the fixed-window error, ISE, the fallbacks, the
    decrease ratio (V_N(x_k) - V_N(x_{k+1})) / l(x_k, u_k) (min and median), the final error, the
    offset over the last 2 s and the steps with an input on a bound (metrics.holding)."""
    m, rec = result.metrics, result.records
    err = np.array([np.linalg.norm(r.x[:3] - r.x_ref[:3]) for r in rec])
    ratios = result.decrease_ratios
    final = result.x_final[:3] - rec[-1].x_ref[:3] if rec and result.x_final is not None else [np.nan]
    hold = result.holding
    return {"steps": m.steps, "converged": m.converged, "rms_mm": m.rms_mm,
            "rms_window_mm": window_rms_mm(err, int(round(case.window / delta))),
            "ise_m2s": integral_squared_error(m.rms_mm, m.steps, delta), "ta_ms": m.ta_ms, "tma_ms": m.tma_ms,
            "value_monotone": m.value_monotone, "lyapunov_ok": result.lyapunov_ok, "fallbacks": result.fallbacks,
            "max_consecutive_fallbacks": max((r.consecutive_fallbacks for r in rec), default=0),
            "min_decrease_ratio": result.alpha_achieved,
            "median_decrease_ratio": float(np.median(ratios)) if ratios else math.nan,
            "final_error_mm": float(1e3 * np.linalg.norm(final)),
            "offset_mm": hold["offset_mm"], "saturated_steps": hold["saturated_steps"],
            "held_at_bounds": hold["held_at_bounds"]}


NAN_OUTCOME: dict[str, Any] = {"steps": 0, "converged": False, "rms_mm": math.nan, "rms_window_mm": math.nan,
                               "ise_m2s": math.nan, "ta_ms": math.nan, "tma_ms": math.nan, "value_monotone": False,
                               "lyapunov_ok": False, "fallbacks": 0, "max_consecutive_fallbacks": 0,
                               "min_decrease_ratio": math.nan, "median_decrease_ratio": math.nan,
                               "final_error_mm": math.nan, "offset_mm": math.nan, "saturated_steps": 0,
                               "held_at_bounds": False}


def fly_case(case: Case, log_dir: str, log_mode: str) -> dict[str, Any]:
    """One flight, on a worker: the row of the results file. Never raises: an error is a row."""
    from ..codegen.config import load
    from ..flight.backends import retuned
    from ..flight.fly import fly
    from ..flight.plant_factory import make_plant
    t0 = time.perf_counter()
    row: dict[str, Any] = {**case.columns(), **NAN_OUTCOME, "error": "", "log": ""}
    try:
        cfg = load(case.config, {"observer.enabled": case.observer})
        ctl = _controller(cfg, case)
        x0 = np.zeros(8)
        x0[:3] = case.start
        x_ref = hover_reference(cfg.scenario.target)
        if log_mode == "none":
            flown = retuned(cfg, case.weights)
            result = run(flown, ctl, make_plant(cfg, x0, case.plant), x_ref, case.tmax, case.tolerance)
        else:
            path = Path(log_dir) / f"{case.key}.mcap"
            result, path = fly(cfg, case.controller, case.backend, x0, x_ref, case.tmax, case.tolerance, case.plant,
                               path, progress=False, ctl=ctl, weights=case.weights)
            keep = log_mode == "all" or not result.converged
            if keep:
                row["log"] = str(path)
            else:
                path.unlink(missing_ok=True)
        row.update(outcome(result, case, cfg.delta))
    except Exception as e:  # noqa: BLE001 (the row says what went wrong; the campaign goes on)
        row["error"] = f"{type(e).__name__}: {e}".splitlines()[0]
    row["wall_s"] = time.perf_counter() - t0
    row["worker"] = _worker_name()
    return row


def failed_row(case: Case, error: str) -> dict[str, Any]:
    """The row of a case whose task never returned (its worker died twice)."""
    return {**case.columns(), **NAN_OUTCOME, "error": error, "log": "", "wall_s": math.nan, "worker": ""}


# ---- the results file -------------------------------------------------------------------------

def read_rows(path: Path) -> list[dict[str, Any]]:
    import pyarrow.parquet as pq
    try:
        return pq.read_table(path).to_pylist()
    except FileNotFoundError:
        return []
    except Exception as e:  # noqa: BLE001 (pyarrow raises several kinds for a damaged file)
        raise CampaignError(f"{path}: not a readable results file: {e}") from None


def write_rows(path: Path, rows: list[dict[str, Any]]) -> None:
    """All rows, atomically: a reader (or a crash) never sees half a file."""
    import pyarrow as pa
    import pyarrow.parquet as pq
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        pq.write_table(pa.Table.from_pylist(rows), tmp)
        os.replace(tmp, path)
    finally:  # an interrupted write leaves the previous file, and no temporary beside it
        tmp.unlink(missing_ok=True)


# ---- the driver -------------------------------------------------------------------------------

@dataclass
class Outcome:
    name: str
    results: Path
    cases: int
    skipped: int       # already in the file (--resume)
    flown: int
    failed: int        # rows with an error
    converged: int     # of the flown
    workers: int
    wall_s: float
    converged_all: int = 0  # of every row in the results file (the flown and those done before)

    def as_json(self) -> dict[str, Any]:
        return {"name": self.name, "results": str(self.results), "cases": self.cases, "skipped": self.skipped,
                "flown": self.flown, "failed": self.failed, "converged": self.converged, "workers": self.workers,
                "wall_s": self.wall_s, "converged_all": self.converged_all}


def run_campaign(spec: Spec, out: Path, workers: int, scheduler: str | None, resume: bool,
                 progress: Callable[[int, int, int], None] | None = None,
                 task: Callable[[Case, str, str], dict[str, Any]] = fly_case,
                 flying: Callable[[], ContextManager[None]] = contextlib.nullcontext) -> Outcome:
    """Fly the spec's cases that are not in out/runs.parquet yet (all, without resume); `out` is a
    folder that exists (the CLI makes it before the cluster starts, cli.errors.output_folder). `task` is
    what a worker runs per case (fly_case; a module-level function the workers can import).
    `flying`: the context of the flights, entered once the cluster is up (stop.StopSignals)."""
    results = out / RESULTS
    if results.exists() and not resume:
        raise CampaignError(f"{results} exists: --resume to fly only the missing cases, or another --out")
    rows = read_rows(results) if resume else []
    done = {r["key"] for r in rows}
    todo = [c for c in spec.cases if c.key not in done]
    log_dir = out / "logs"
    t0 = time.perf_counter()
    before = len(rows)
    try:
        n_workers = _fly(spec, todo, rows, results, log_dir, workers, scheduler, progress, task, flying)
    finally:  # also when interrupted: what was flown is kept, --resume flies the rest
        if rows:
            write_rows(results, rows)
    new = rows[before:]
    flown, failed, converged = len(new), sum(bool(r["error"]) for r in new), sum(bool(r["converged"]) for r in new)
    return Outcome(spec.name, results, len(spec.cases), len(spec.cases) - len(todo), flown, failed, converged,
                   n_workers, time.perf_counter() - t0, sum(bool(r["converged"]) for r in rows))


def _fly(spec: Spec, todo: list[Case], rows: list[dict[str, Any]], results: Path, log_dir: Path, workers: int,
         scheduler: str | None, progress: Callable[[int, int, int], None] | None,
         task: Callable[[Case, str, str], dict[str, Any]], flying: Callable[[], ContextManager[None]]) -> int:
    """Fly `todo` on the cluster, appending each row to `rows` (checkpointed to `results`); returns
    the number of workers."""
    flown = failed = 0
    with _client(workers, scheduler) as client, flying():
        if spec.log_mode != "none":
            log_dir.mkdir(exist_ok=True)
        n_workers = len(client.scheduler_info()["workers"])
        futures = {client.submit(task, c, str(log_dir), spec.log_mode, key=f"case-{c.key}", pure=False): c
                   for c in todo}
        from distributed import as_completed
        last = time.monotonic()
        for fut in as_completed(futures):
            case = futures[fut]
            try:
                row = fut.result()
            except Exception as e:  # noqa: BLE001 (KilledWorker: the worker died on it twice)
                row = failed_row(case, f"{type(e).__name__}: {e}".splitlines()[0])
            rows.append(row)
            flown += 1
            failed += bool(row["error"])
            if progress:
                progress(flown, len(todo), failed)
            if time.monotonic() - last > CHECKPOINT_S:
                write_rows(results, rows)
                last = time.monotonic()
    return n_workers


class _client:
    """A Dask client: on an existing scheduler, or on a LocalCluster of `workers` single-threaded
    processes that lives as long as the campaign."""

    def __init__(self, workers: int, scheduler: str | None):
        self.workers, self.scheduler = workers, scheduler

    def __enter__(self):
        import dask
        from distributed import Client, LocalCluster
        self.cluster = None
        # A task whose worker dies is retried once, then the campaign records it as failed; a worker
        # holds one task at a time (saturation 1.0), so its death charges the in-flight task only.
        with dask.config.set({"distributed.scheduler.allowed-failures": 1,
                              "distributed.scheduler.worker-saturation": 1.0}):
            if self.scheduler:
                try:
                    self.client = Client(self.scheduler, timeout="20s")
                except (OSError, TimeoutError, ValueError) as e:
                    raise CampaignError(f"--scheduler {self.scheduler}: cannot connect: {e}".splitlines()[0]) from None
            else:
                self.cluster = LocalCluster(n_workers=self.workers, threads_per_worker=1, processes=True,
                                            dashboard_address=":0", silence_logs=40)
                self.client = Client(self.cluster)
        return self.client

    def __exit__(self, *exc: Any) -> None:
        self.client.close()
        if self.cluster is not None:
            self.cluster.close()


@contextlib.contextmanager
def progress_bar(enabled: bool, total: int) -> Iterator[Callable[[int, int, int], None] | None]:
    """A rich progress bar on a terminal: runs done, failures, ETA."""
    if not enabled:
        yield None
        return
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn
    with Progress(TextColumn("flying"), BarColumn(), MofNCompleteColumn(), TextColumn("{task.fields[failed]} failed"),
                  TextColumn("ETA"), TimeRemainingColumn(), transient=True) as bar:
        task = bar.add_task("campaign", total=total, failed=0)
        yield lambda done, _total, failed: bar.update(task, completed=done, failed=failed)
