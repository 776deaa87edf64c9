"""Bounded time: how long a solve takes against its budget, the CPU time (max_cpu_time) or the
wall-clock deadline (deadline_s).

For each budget (CPU time: 2 ms, 5 ms and the config's 50 ms; deadline: 1, 2, 5 and 50 ms) and both
variants, closed-loop flights from the paper's starts S1..S6 through the C library
(quadnmpc.pybind), timing every call the way the closed loop does (wall time of the call,
perf_counter) and the CPU time of the calling thread (thread_time; the runtime enforces max_cpu_time
on that clock). Prints, per budget: median, p99 and max of the wall time, the overrun ratio
wall/limit (median, p99, max), the share of calls whose wall time exceeds the limit by more than
20 %, the same for CPU time, and how many calls ran out of budget (fallback_cpu_time or
fallback_deadline) and whether each of those applied the previous plan's next input. A deadline is
checked between Ipopt iterations, so a solve that runs out ends at most one iteration past it.

Then the same with a second thread spinning on the CPU in the same process: a busy thread elsewhere
does not eat a solve's CPU budget (it only stretches wall time when cores are short), and the
deadline bounds the wall time either way.

    .venv/bin/python bench/bounded_time.py [--steps 40] [--json build/bounded_time.json]

The wall-time figures depend on the machine and its load (on a shared two-core box, wall time is
CPU time plus waiting for a core); the CPU-time figures are what the budget controls.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import threading
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from quadnmpc.codegen.config import DEFAULT_CONFIG, load  # noqa: E402

CPU_BUDGETS = (0.002, 0.005)  # and the config's max_cpu_time
DEADLINES = (0.001, 0.002, 0.005, 0.05)
OUT_OF = {"cpu": "fallback_cpu_time", "deadline": "fallback_deadline"}


def fly(c, start, x_ref, steps: int, rows: list, out_of_budget: str) -> None:
    """One flight after a reset; a row per call: wall s, CPU s, status, and for a call out of budget
    whether it applied the previous plan's next input (None for the first call, whose plan is hover)."""
    x = np.zeros(8)
    x[:3] = start
    plan = None  # the plan in memory before the call: what the previous call reported
    for _ in range(steps):
        w0, c0 = time.perf_counter(), time.thread_time()
        s = c.solve(x, x_ref)
        wall, cpu = time.perf_counter() - w0, time.thread_time() - c0
        applied_plan = None
        if s.status == out_of_budget and plan is not None:
            applied_plan = bool(np.array_equal(s.u, plan[1]))
        rows.append((wall, cpu, s.status, applied_plan))
        plan = s.inputs
        x = c.dynamics(x, s.u)


def spin(stop: threading.Event) -> None:
    """A busy thread: numpy work that releases the GIL, so it really runs next to the solves."""
    a = np.random.default_rng(0).standard_normal((200, 200))
    while not stop.is_set():
        a = np.tanh(a @ a.T / 200.0)


def summary(rows: list, limit: float, out_of_budget: str) -> dict:
    wall = np.array([r[0] for r in rows])
    cpu = np.array([r[1] for r in rows])
    statuses = [r[2] for r in rows]
    hit = [r for r in rows if r[2] == out_of_budget]
    return dict(
        limit_ms=1e3 * limit, solves=len(rows),
        wall_ms=dict(median=1e3 * np.median(wall), p99=1e3 * np.quantile(wall, 0.99), max=1e3 * wall.max()),
        cpu_ms=dict(median=1e3 * np.median(cpu), p99=1e3 * np.quantile(cpu, 0.99), max=1e3 * cpu.max()),
        wall_over_limit=dict(median=np.median(wall) / limit, p99=np.quantile(wall, 0.99) / limit,
                             max=wall.max() / limit, share_above_1_2=float(np.mean(wall > 1.2 * limit))),
        cpu_over_limit=dict(median=np.median(cpu) / limit, p99=np.quantile(cpu, 0.99) / limit,
                            max=cpu.max() / limit, share_above_1_2=float(np.mean(cpu > 1.2 * limit))),
        statuses={k: statuses.count(k) for k in sorted(set(statuses))},
        out_of_budget=len(hit),
        out_of_budget_applied_the_plan=sum(1 for r in hit if r[3]),
        out_of_budget_first_call=sum(1 for r in hit if r[3] is None),
    )


def show(name: str, s: dict) -> None:
    w, c, wr, cr = s["wall_ms"], s["cpu_ms"], s["wall_over_limit"], s["cpu_over_limit"]
    print(f"{name}: {s['solves']} solves, statuses {s['statuses']}")
    print(f"  wall ms: median {w['median']:.2f}  p99 {w['p99']:.2f}  max {w['max']:.2f}   "
          f"wall/limit: median {wr['median']:.2f}  p99 {wr['p99']:.2f}  max {wr['max']:.2f}  "
          f"> 1.2x: {100 * wr['share_above_1_2']:.1f} %")
    print(f"  cpu  ms: median {c['median']:.2f}  p99 {c['p99']:.2f}  max {c['max']:.2f}   "
          f"cpu/limit:  median {cr['median']:.2f}  p99 {cr['p99']:.2f}  max {cr['max']:.2f}  "
          f"> 1.2x: {100 * cr['share_above_1_2']:.1f} %")
    print(f"  out of budget: {s['out_of_budget']}, of which applied the previous plan's next input: "
          f"{s['out_of_budget_applied_the_plan']} (first calls after a reset, hover plan: "
          f"{s['out_of_budget_first_call']})")
    sys.stdout.flush()


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--steps", type=int, default=40, help="closed-loop steps per flight (default 40)")
    ap.add_argument("--json", type=Path, help="also write the numbers as JSON")
    args = ap.parse_args()
    from quadnmpc.pybind.controller import CController  # `make bench-bounded` builds it first
    cfg = load(DEFAULT_CONFIG)
    x_ref = np.array([*cfg.scenario.target, 0, 0, 0, 0, 0])
    print(f"bounded time: {len(cfg.scenario.starts)} starts x {args.steps} steps x 2 variants per budget; "
          f"{os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.1f}")
    out = {}
    budgets = [("cpu", b) for b in (*CPU_BUDGETS, cfg.solver.max_cpu_time)] + [("deadline", d) for d in DEADLINES]
    for busy in (False, True):
        for kind, limit in budgets:
            stop = threading.Event()
            spinner = threading.Thread(target=spin, args=(stop,), daemon=True) if busy else None
            if spinner:
                spinner.start()
            rows: list = []
            try:
                for controller in ("proposed", "terminal"):
                    c = (CController(cfg, controller, max_cpu_time=limit) if kind == "cpu" else
                         CController(cfg, controller, max_cpu_time=60.0, deadline_s=limit))
                    for start in cfg.scenario.starts:
                        c.reset()
                        fly(c, start, x_ref, args.steps, rows, OUT_OF[kind])
            finally:
                stop.set()
                if spinner:
                    spinner.join()
            name = f"{kind} {limit * 1e3:g} ms" + (" + busy thread" if busy else "")
            out[name] = summary(rows, limit, OUT_OF[kind])
            show(name, out[name])
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(out, indent=1, default=float))
        print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
