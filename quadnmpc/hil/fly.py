"""One HIL flight: the node process, the socket controller and the logged closed loop put together.

The closed loop is flight.fly's, the one `quadnmpc run` flies; only the controller object differs
(hil_link.SocketController instead of pybind's CController), so lockstep HIL and the in-process
loop are the same computation by construction."""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np

from ..flight.backends import Weights
from ..flight.closed_loop import RunResult, StepRecord
from ..codegen.config import Config
from ..flight.fly import fly
from .link import LinkOptions, SocketController
from .node import NodeProcess
from ..logs.writer import RunLog
from ..logs.schema import dumps
from ..flight.metrics import link_metrics
from ..flight.plants import PlantOptions


def node_deadline(cfg: Config, deadline_s: float | None) -> float:
    """The node's qn_options.deadline_s: the one given, else the config's, else the control period."""
    if deadline_s is not None:
        return deadline_s
    return cfg.solver.deadline_s if cfg.solver.deadline_s > 0 else cfg.delta


@dataclass(frozen=True)
class HilRun:
    result: RunResult
    path: Path
    link: dict[str, Any]  # metrics.link_metrics of the run
    node: str


class _LinkHooks:
    """flight.FlightHooks of a HIL flight: the link's record after every step, the real-time pacing."""

    def __init__(self, ctl: SocketController, node: str, deadline_s: float,
                 on_step: Callable[[StepRecord, SocketController], None] | None) -> None:
        self.ctl, self.node, self.deadline_s, self.on_step = ctl, node, deadline_s, on_step

    def metadata(self) -> dict[str, str]:
        o = self.ctl.options
        return {"hil": dumps({"node": self.node, "pace": o.pace, "loss": o.loss, "latency_ms": 1e3 * o.latency_s,
                              "link_seed": o.seed, "deadline_s": self.deadline_s,
                              "variant": self.ctl.node.hello.variant})}

    def after_step(self, rec: StepRecord, log: RunLog) -> None:
        log.write_link(rec.t, self.ctl.steps[-1])
        if self.on_step is not None:
            self.on_step(rec, self.ctl)
        self.ctl.wait_tick()

    def result(self) -> dict[str, str]:
        return {"hil": dumps(link_metrics(self.ctl.steps))}


def fly_hil(cfg: Config, controller: str, node: str, link: LinkOptions, x0: np.ndarray, x_ref: np.ndarray,
            tmax: float, tolerance: float | None, options: PlantOptions, log_path: Path, progress: bool,
            deadline_s: float | None = None,
            on_step: Callable[[StepRecord, SocketController], None] | None = None,
            build: Path | None = None, weights: Weights = None) -> HilRun:
    """Start the node, fly, stop the node (always). `on_step` runs after each logged step (tests);
    `build`: a build tree to take the node from when none is bundled (hil.node.node_command);
    `weights`: run-time q1..q8, r1..r3, which the node sets (qn_set_weights)."""
    link.validate()
    deadline = node_deadline(cfg, deadline_s)
    with NodeProcess(node, cfg, controller, deadline, build, weights) as proc:
        ctl = SocketController(cfg, controller, proc, link)
        try:
            result, path = fly(cfg, controller, ctl.backend, x0, x_ref, tmax, tolerance, options, log_path,
                               progress, ctl=ctl, hooks=_LinkHooks(ctl, node, deadline, on_step), weights=weights)
        finally:
            ctl.close()
    return HilRun(result, path, link_metrics(ctl.steps), node)


def as_json(run: HilRun, plant: str) -> dict[str, Any]:
    """`quadnmpc hil --json`: the keys of `run --json`, the link's metrics and the node."""
    return {**run.result.as_json(), "plant": plant, "log": str(run.path), **run.link, "node": run.node}


