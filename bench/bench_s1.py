"""`make bench-s1`: C alone against acados from S1, interleaved in rounds, for a noisy shared VM.

One `make bench` run gives one median per row, and on a shared VM the medians of identical runs
minutes apart differ by up to 2x. Here each round flies the paper setting's first start S1 with
acados SQP and SQP-RTI (bench_acados.py under acados' Python), then build/bin/bench_c (the proposed
controller, LDL), then bench_c again with glibc's per-thread cache at 1,000 blocks a size
(GLIBC_TUNABLES) and with mimalloc preloaded where Debian's libmimalloc2.0 is installed, then,
through Python, the C library (LDL) and the casadi backend, each over the states
of the C flight from S1 (as `make bench` does); the machine's slow phases fall on all of them alike.
Printed: the median over the rounds of each run's median and p99, the spread of the medians, and
the ratios of C to acados and of casadi to C. Needs acados built (../shared/acados_bench/, see
bench_solve.py); without it, the rest. Not a test.

    .venv/bin/python bench/bench_s1.py [--rounds 5]
"""
from __future__ import annotations

import argparse
import dataclasses
import os
import statistics
import sys
import time

import numpy as np

from bench_solve import acados, acados_missing, alone_solvers, bench_c, cpu_model, percentiles, states

from quadnmpc.codegen.config import Config, load
from quadnmpc.codegen.reference import CasadiController
from quadnmpc.pybind.controller import CController


def through_python(cfg: Config, ctl: object, xs: list[np.ndarray]) -> tuple[float, float]:
    """One controller over the recorded states from a reset: median and p99 of the call, ms."""
    xr = np.concatenate([cfg.scenario.target, np.zeros(5)])
    ctl.reset()  # type: ignore[attr-defined]
    times = []
    for x in xs:
        t0 = time.perf_counter()
        ctl.solve(x, xr)  # type: ignore[attr-defined]
        times.append(time.perf_counter() - t0)
    med, p99, _ = percentiles(times)
    return med, p99


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--rounds", type=int, default=5)
    args = ap.parse_args()
    if args.rounds < 1:
        ap.error("--rounds must be at least 1")
    cfg = load(None)
    start = list(cfg.scenario.starts[0])
    why_not = acados_missing()
    s1 = dataclasses.replace(cfg, scenario=dataclasses.replace(cfg.scenario, starts=(cfg.scenario.starts[0],)))
    xs = states(s1, "proposed", None)[0]
    python = {"c ldl (Python)": CController(cfg, "proposed", disturbance_observer=False),
              "casadi (Python)": CasadiController(cfg, "proposed", disturbance_observer=False)}
    runs: dict[str, list[tuple[float, float]]] = {}
    for _ in range(args.rounds):
        if not why_not:
            for nlp, r in acados(cfg, [start]).items():
                med, p99, _ = percentiles(r["times"])
                runs.setdefault(f"acados {nlp.replace('_', '-')}", []).append((med, p99))
        for solver in (s for s in alone_solvers() if s.startswith("ldl")):
            r = bench_c(cfg, "proposed", solver, [start])
            runs.setdefault(f"c {solver}", []).append((float(r["median_ms"]), float(r["p99_ms"])))
        for name, ctl in python.items():
            runs.setdefault(name, []).append(through_python(cfg, ctl, xs))
    print(f"machine: {cpu_model()}, {os.cpu_count()} cores; load average {os.getloadavg()[0]:.2f}; "
          f"S1 = {tuple(start)}, proposed, {args.rounds} rounds\n")
    print("| run | median of medians ms | medians from .. to | median p99 ms |")
    print("|---|---:|---:|---:|")
    med = {}
    for name, rs in runs.items():
        meds = [m for m, _ in rs]
        med[name] = statistics.median(meds)
        print(f"| {name} | {med[name]:.3f} | {min(meds):.3f} .. {max(meds):.3f} | "
              f"{statistics.median(p for _, p in rs):.3f} |")
    print()
    print(f"casadi / c ldl through Python: {med['casadi (Python)'] / med['c ldl (Python)']:.2f}x")
    if why_not:
        print(f"acados: skipped, not built ({why_not}; ../shared/acados_bench/README.md)")
        return 0
    for name in (n for n in med if n.startswith("c ") and "Python" not in n):
        print(f"{name} / acados: {med[name] / med['acados SQP']:.2f}x SQP, "
              f"{med[name] / med['acados SQP-RTI']:.2f}x SQP-RTI")
    return 0


if __name__ == "__main__":
    sys.exit(main())
