"""`make bench`: per-step solve times of the C library with each KKT solver (SuiteSparse LDL, the
default, and Debian's MUMPS) against the casadi backend, side by side in one run: every [scenario]
start of the config, both controllers.

The LDL controller flies each start on the Euler plant (11) and its states are recorded; then each
backend in turn solves that same sequence of states from a reset, warm-starting from its own
previous solution, with the machine's caches to itself. Solve time is the wall time of the
controller call (time.perf_counter around .solve), measured the same way for every backend. Then
build/bin/bench_c flies the same runs from C alone (no Python). Not a test: nothing here asserts a
speed; docs/benchmarks.md records the results.
"""
from __future__ import annotations

import argparse
import os
import platform
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from quadnmpc.codegen.config import CONTROLLERS, LINEAR_SOLVERS, Config, load
from quadnmpc.codegen.reference import CasadiController
from quadnmpc.pybind.controller import CController

REPO = Path(__file__).resolve().parent.parent  # the checkout this benchmark runs in

BACKENDS = tuple(f"c {ls}" for ls in LINEAR_SOLVERS) + ("casadi",)


def cpu_model() -> str:
    try:
        out = subprocess.run(["lscpu"], capture_output=True, text=True).stdout
        for line in out.splitlines():
            if line.startswith("Model name:"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


@dataclass
class Column:
    """What one backend did over all the steps of one controller."""
    times: list[float] = field(default_factory=list)
    iterations: list[int] = field(default_factory=list)
    fallbacks: int = 0
    inputs: list[np.ndarray] = field(default_factory=list)


def controllers(cfg: Config, controller: str) -> dict[str, object]:
    out: dict[str, object] = {f"c {ls}": CController(cfg, controller, linear_solver=ls) for ls in LINEAR_SOLVERS}
    out["casadi"] = CasadiController(cfg, controller)
    return out


def states(cfg: Config, controller: str, max_steps: int | None) -> list[list[np.ndarray]]:
    """The states of the LDL controller's flight from every start (until 1 mm or tmax)."""
    ctl = CController(cfg, controller)
    xr = np.concatenate([cfg.scenario.target, np.zeros(5)])
    steps = int(round(cfg.scenario.tmax / cfg.delta))
    if max_steps:
        steps = min(steps, max_steps)
    flights = []
    for start in cfg.scenario.starts:
        ctl.reset()
        x, xs = np.concatenate([start, np.zeros(5)]), []
        while len(xs) < steps and np.linalg.norm(x - xr) >= cfg.scenario.tolerance:
            xs.append(x)
            x = ctl.dynamics(x, ctl.solve(x, xr).u)
        flights.append(xs)
    return flights


def fly(cfg: Config, controller: str, max_steps: int | None) -> dict[str, Column]:
    """Each backend solves the recorded states of every flight, in order, from a reset."""
    flights = states(cfg, controller, max_steps)
    xr = np.concatenate([cfg.scenario.target, np.zeros(5)])
    cols = {}
    for name, ctl in controllers(cfg, controller).items():
        col = cols[name] = Column()
        for xs in flights:
            ctl.reset()  # type: ignore[attr-defined]
            for x in xs:
                t0 = time.perf_counter()
                s = ctl.solve(x, xr)  # type: ignore[attr-defined]
                col.times.append(time.perf_counter() - t0)
                col.iterations.append(s.iterations)
                col.fallbacks += not s.solved
                col.inputs.append(s.u)
    return cols


def percentiles(v: list[float]) -> tuple[float, float, float]:
    a = np.asarray(v) * 1e3
    return float(np.median(a)), float(np.percentile(a, 99)), float(np.max(a))


def row(controller: str, backend: str, steps: int, times_ms: tuple[float, float, float], iters: float,
        fallbacks: int) -> str:
    med, p99, mx = times_ms
    return (f"| {controller} | {backend} | {steps} | {med:.3f} | {p99:.3f} | {mx:.3f} | {iters:.2f} | "
            f"{fallbacks} |")


def bench_c(cfg: Config, controller: str, solver: str) -> str | None:
    """The same runs from C alone (build/bin/bench_c), or None when it is not built for this config."""
    exe = REPO / "build" / "bin" / "bench_c"
    if cfg.name != "paper" or not exe.exists():
        return None
    argv = [str(exe), cfg.variant(controller), solver, *map(str, cfg.scenario.target),
            *(str(v) for s in cfg.scenario.starts for v in s)]
    out = subprocess.run(argv, capture_output=True, text=True, check=True).stdout.split()
    r = dict(zip(out[::2], out[1::2]))
    return row(controller, f"c {solver} (no Python)", int(r["steps"]),
               (float(r["median_ms"]), float(r["p99_ms"]), float(r["max_ms"])), float(r["iterations"]),
               int(r["fallbacks"]))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--config", help="config file (default configs/paper.toml)")
    ap.add_argument("--max-steps", type=int, help="cap the steps of each run (quick look)")
    args = ap.parse_args()
    cfg = load(args.config)
    import casadi
    print(f"machine: {cpu_model()}, {os.cpu_count()} cores; load average {os.getloadavg()[0]:.2f}")
    print(f"config {cfg.name}: N = {cfg.horizon}, delta = {cfg.delta} s, {len(cfg.scenario.starts)} starts; "
          f"C: Ipopt {CController(cfg, 'proposed').ipopt_version} (libquadnmpc); "
          f"casadi {casadi.__version__} (its bundled Ipopt)\n")
    print("| controller | backend | steps | median ms | p99 ms | max ms | Ipopt iterations/step | fallbacks |")
    print("|---|---|---:|---:|---:|---:|---:|---:|")
    notes = []
    for controller in CONTROLLERS:
        cols = fly(cfg, controller, args.max_steps)
        for name in BACKENDS:
            c = cols[name]
            print(row(controller, name, len(c.times), percentiles(c.times), float(np.mean(c.iterations)),
                      c.fallbacks))
        for solver in LINEAR_SOLVERS:
            line = bench_c(cfg, controller, solver)
            if line:
                print(line)
        med = {name: float(np.median(cols[name].times)) for name in BACKENDS}
        du = {other: max(float(np.max(np.abs(a - b))) for a, b in zip(cols["c ldl"].inputs, cols[other].inputs))
              for other in ("c mumps", "casadi")}
        apart = {other: sum(a != b for a, b in zip(cols["c ldl"].iterations, cols[other].iterations))
                 for other in ("c mumps", "casadi")}
        notes.append(f"{controller}: median speed-up of c ldl over casadi {med['casadi'] / med['c ldl']:.1f}x, "
                     f"over c mumps {med['c mumps'] / med['c ldl']:.1f}x; max |u_ldl - u_mumps| = "
                     f"{du['c mumps']:.1e} (iterations differ at {apart['c mumps']} steps), "
                     f"max |u_ldl - u_casadi| = {du['casadi']:.1e} (at {apart['casadi']} steps)")
    print()
    for n in notes:
        print(n)
    return 0


if __name__ == "__main__":
    sys.exit(main())
