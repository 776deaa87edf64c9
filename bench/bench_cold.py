"""`make bench-cold`: Ipopt iterations of cold solves over the state space, C library, both KKT solvers.

A cold solve is the first of a flight, or the first after qn_reset_warm_start: no plan to start
from. The states are a scrambled Sobol sample (seeded, so every run solves the same ones) of the
box the controller must handle: positions within 4 m of the target on each axis, velocities within
2 m/s, roll and pitch within the attitude bounds of the config. Each is solved cold with the config's
max_iter and a CPU budget out of reach (iterations are what is counted here, not time), both
controllers. Prints median, p99 and max iterations, the wall time of the solves, and how many did not
solve (by status). Not a test: nothing is asserted.
"""
from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from collections import Counter

import numpy as np
from scipy.stats import qmc

from quadnmpc.codegen.config import CONTROLLERS, LINEAR_SOLVERS, NX, Config, load
from quadnmpc.pybind.controller import CController

SAMPLES = 1024  # a power of 2, as Sobol sequences want
SEED = 9


def states(cfg: Config, n: int) -> np.ndarray:
    """(n, 8) states: p in target +- 4 m, v in +- 2 m/s, phi and theta within their bounds."""
    lo_att = np.radians([cfg.bounds.roll_deg[0], cfg.bounds.pitch_deg[0]])
    hi_att = np.radians([cfg.bounds.roll_deg[1], cfg.bounds.pitch_deg[1]])
    target = np.asarray(cfg.scenario.target, float)
    lo = np.concatenate([target - 4.0, -2.0 * np.ones(3), lo_att])
    hi = np.concatenate([target + 4.0, 2.0 * np.ones(3), hi_att])
    unit = qmc.Sobol(d=NX, scramble=True, seed=SEED).random(n)
    return qmc.scale(unit, lo, hi)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--config", help="config file (default configs/paper.toml)")
    ap.add_argument("--samples", type=int, default=SAMPLES)
    args = ap.parse_args()
    cfg = load(args.config)
    cfg = cfg.replace(solver=dataclasses.replace(cfg.solver, max_cpu_time=60.0))
    xs = states(cfg, args.samples)
    xr = np.concatenate([cfg.scenario.target, np.zeros(5)])
    print(f"config {cfg.name}: {len(xs)} cold solves per row, max_iter {cfg.solver.max_iter}")
    print("| controller | KKT solver | median iterations | p99 | max | median ms | p99 ms | max ms | not solved |")
    print("|---|---|---:|---:|---:|---:|---:|---:|---|")
    for controller in CONTROLLERS:
        for solver in LINEAR_SOLVERS:
            c = CController(cfg, controller, linear_solver=solver)
            its, times, failed = [], [], Counter()
            for x in xs:
                c.reset()
                t0 = time.perf_counter()
                s = c.solve(x, xr)
                times.append(time.perf_counter() - t0)
                its.append(s.iterations)
                if not s.solved:
                    failed[s.status] += 1
            it, ms = np.asarray(its), 1e3 * np.asarray(times)
            fails = ", ".join(f"{n} {st}" for st, n in sorted(failed.items())) or "0"
            print(f"| {controller} | {solver} | {np.median(it):.0f} | {np.percentile(it, 99):.0f} | {it.max()} | "
                  f"{np.median(ms):.2f} | {np.percentile(ms, 99):.2f} | {ms.max():.2f} | {fails} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
