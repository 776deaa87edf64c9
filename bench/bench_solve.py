"""`make bench`: per-step solve times of the C library with each KKT solver (SuiteSparse LDL, the
default, and Debian's MUMPS), with the disturbance observer off and on (LDL), against the casadi
backend, side by side in one run: every [scenario] start of the config, both controllers.

The LDL controller flies each start on the Euler plant (11) and its states are recorded; then each
backend in turn solves that same sequence of states from a reset, warm-starting from its own
previous solution, with the machine's caches to itself; the observer's off/on pair instead flies
its own closed loops from the same starts, step by step interleaved (the filter needs the states its
own inputs produced). Solve time is the wall time of the
controller call (time.perf_counter around .solve), measured the same way for every backend. Then
build/bin/bench_c flies the same runs from C alone (no Python), LDL also with glibc's per-thread
cache enlarged (GLIBC_TUNABLES) and with mimalloc preloaded where Debian's libmimalloc2.0 is
installed. Where acados is built
(../shared/acados_bench/, its README), acados SQP and SQP-RTI fly the proposed controller's OCP
from the same starts in the same run (bench_acados.py), with the ratios to C alone; otherwise one
line says they are skipped. Not a test: nothing here asserts a speed; docs/benchmarks.md records
the results.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

# CasADi's bundled OpenBLAS starts worker threads that spin after each call: on 2 cores they took
# the second core from whatever solved next in this process (C through Python from S1: 0.64 ms
# alone, about 1.0 ms right after casadi solves; casadi itself 2.9 against 3.1 ms). These problems
# are far too small for a threaded BLAS, so both backends run with one thread (before casadi loads).
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from quadnmpc.codegen.config import CONTROLLERS, LINEAR_SOLVERS, Config, load
from quadnmpc.codegen.reference import CasadiController
from quadnmpc.pybind.controller import CController

REPO = Path(__file__).resolve().parent.parent  # the checkout this benchmark runs in

OBSERVER = "c ldl observer"  # the C library (LDL) with qn_options.disturbance_observer = 1
PAIRED = "c ldl beside observer"  # c ldl again, step by step with the observer: their on/off ratio
BACKENDS = tuple(f"c {ls}" for ls in LINEAR_SOLVERS) + (PAIRED, OBSERVER, "casadi")
# acados side by side (../shared/acados_bench/build.sh installs these three)
ACADOS_BENCH = Path(os.environ.get("ACADOS_BENCH", REPO.parent / "shared" / "acados_bench"))
ACADOS_PYTHON = Path(os.environ.get("ACADOS_VENV", Path.home() / ".cache" / "acados-venv")) / "bin" / "python"
ACADOS_LIB = Path(os.environ.get("ACADOS_SOURCE_DIR", Path.home() / ".cache" / "acados")) / "lib" / "libacados.so"
# Ipopt 3.11 allocates about 3,500 blocks per solve and frees them in bursts of one size, past
# glibc's per-thread cache (7 blocks a size, up to 1,032 bytes). C alone also runs with that cache
# holding 1,000 blocks a size (a glibc tunable, read at process start), and with mimalloc preloaded
# where Debian's libmimalloc2.0 is installed: the same library and binary; the allocator is the
# process's, a choice of the firmware that links it.
ALLOCATOR = Path(os.environ.get("QN_BENCH_ALLOCATOR",
                                f"/usr/lib/{platform.machine()}-linux-gnu/libmimalloc.so.2"))
TCACHE = "glibc.malloc.tcache_count=1000"
ALLOCATOR_ENV = {"tcache": {"GLIBC_TUNABLES": TCACHE}, "mimalloc": {"LD_PRELOAD": str(ALLOCATOR)}}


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
    out: dict[str, object] = {f"c {ls}": CController(cfg, controller, linear_solver=ls, disturbance_observer=False)
                              for ls in LINEAR_SOLVERS}
    out[PAIRED] = out["c ldl"]  # the same controller, reset before each flight
    out[OBSERVER] = CController(cfg, controller, linear_solver="ldl", disturbance_observer=True)
    out["casadi"] = CasadiController(cfg, controller, disturbance_observer=False)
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
    ctls = controllers(cfg, controller)
    # the observer's pair (c ldl off and on) is interleaved step by step, so that the load of a
    # shared machine, which drifts over seconds, falls on both alike; every backend, c ldl too, also
    # runs alone, with the caches to itself (two solvers taking turns evict each other's: the rows
    # against casadi and acados are the lone ones). The pair flies its own closed loops from each
    # start (c ldl's is the recording, bit for bit): fed the recorded states, which other inputs
    # than its own produced, the observer's filter would see a disturbance that is not there and
    # Ipopt would pay for its moving estimate.
    pair = (PAIRED, OBSERVER)
    for group in [pair] + [(name,) for name in ctls if name not in pair]:
        for name in group:
            cols[name] = Column()
        for xs in flights:
            own = {name: xs[0] for name in group}
            for name in group:
                ctls[name].reset()  # type: ignore[attr-defined]
            for x in xs:
                for name in group:
                    col = cols[name]
                    x_now = own[name] if group is pair else x
                    t0 = time.perf_counter()
                    s = ctls[name].solve(x_now, xr)  # type: ignore[attr-defined]
                    col.times.append(time.perf_counter() - t0)
                    col.iterations.append(s.iterations)
                    col.fallbacks += not s.solved
                    col.inputs.append(s.u)
                    if group is pair:
                        own[name] = ctls[name].dynamics(x_now, s.u)  # type: ignore[attr-defined]
    return cols


def percentiles(v: list[float]) -> tuple[float, float, float]:
    a = np.asarray(v) * 1e3
    return float(np.median(a)), float(np.percentile(a, 99)), float(np.max(a))


def row(controller: str, backend: str, steps: int, times_ms: tuple[float, float, float], iters: float,
        fallbacks: int) -> str:
    med, p99, mx = times_ms
    return (f"| {controller} | {backend} | {steps} | {med:.3f} | {p99:.3f} | {mx:.3f} | {iters:.2f} | "
            f"{fallbacks} |")


def bench_c(cfg: Config, controller: str, solver: str, starts: list | None = None) -> dict[str, str] | None:
    """The same runs from C alone (build/bin/bench_c): its numbers by name, or None when it is not
    built for this config. `solver` "ldl tcache" / "ldl mimalloc" is LDL under ALLOCATOR_ENV's."""
    exe = REPO / "build" / "bin" / "bench_c"
    if cfg.name != "paper" or not exe.exists():
        return None
    kkt, _, allocator = solver.partition(" ")
    env = dict(os.environ, **ALLOCATOR_ENV[allocator]) if allocator else None
    argv = [str(exe), cfg.variant(controller), kkt, *map(str, cfg.scenario.target),
            *(str(v) for s in (starts or cfg.scenario.starts) for v in s)]
    out = subprocess.run(argv, capture_output=True, text=True, check=True, env=env).stdout.split()
    return dict(zip(out[::2], out[1::2]))


def alone_solvers() -> tuple[str, ...]:
    """What C alone flies: every KKT solver, LDL with glibc's larger per-thread cache, and LDL with
    mimalloc where it is installed."""
    return LINEAR_SOLVERS + ("ldl tcache",) + (("ldl mimalloc",) if ALLOCATOR.exists() else ())


def bench_c_row(controller: str, solver: str, r: dict[str, str]) -> str:
    return row(controller, f"c {solver} (no Python)", int(r["steps"]),
               (float(r["median_ms"]), float(r["p99_ms"]), float(r["max_ms"])), float(r["iterations"]),
               int(r["fallbacks"]))


def acados_missing() -> str | None:
    """Why acados cannot run here, or None."""
    for path, what in ((ACADOS_BENCH / "bench.py", "ACADOS_BENCH"), (ACADOS_PYTHON, "ACADOS_VENV"),
                       (ACADOS_LIB, "ACADOS_SOURCE_DIR")):
        if not path.exists():
            return f"no {path} ({what})"
    return None


def acados(cfg: Config, starts: list | None = None) -> dict[str, dict]:
    """acados SQP and SQP-RTI from every start, or from `starts` (bench_acados.py under acados' Python)."""
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "acados.json"
        argv = [str(ACADOS_PYTHON), str(Path(__file__).with_name("bench_acados.py")), str(ACADOS_BENCH), str(out),
                *(str(v) for s in (starts or cfg.scenario.starts) for v in s)]
        subprocess.run(argv, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        return json.loads(out.read_text())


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
    why_not = acados_missing() if cfg.name == "paper" else "its OCP is the paper setting's"
    for controller in CONTROLLERS:
        cols = fly(cfg, controller, args.max_steps)
        for name in BACKENDS:
            c = cols[name]
            print(row(controller, name, len(c.times), percentiles(c.times), float(np.mean(c.iterations)),
                      c.fallbacks))
        alone = {}
        for solver in alone_solvers():
            r = bench_c(cfg, controller, solver)
            if r:
                alone[solver] = r
                print(bench_c_row(controller, solver, r))
        if controller == "proposed" and not why_not:
            notes += acados_rows(cfg, alone)
        med = {name: float(np.median(cols[name].times)) for name in BACKENDS}
        p99 = {name: float(np.percentile(cols[name].times, 99)) for name in BACKENDS}
        du = {other: max(float(np.max(np.abs(a - b))) for a, b in zip(cols["c ldl"].inputs, cols[other].inputs))
              for other in ("c mumps", "casadi")}
        apart = {other: sum(a != b for a, b in zip(cols["c ldl"].iterations, cols[other].iterations))
                 for other in ("c mumps", "casadi")}
        notes.append(f"{controller}: median speed-up of c ldl over casadi {med['casadi'] / med['c ldl']:.1f}x, "
                     f"over c mumps {med['c mumps'] / med['c ldl']:.1f}x; max |u_ldl - u_mumps| = "
                     f"{du['c mumps']:.1e} (iterations differ at {apart['c mumps']} steps), "
                     f"max |u_ldl - u_casadi| = {du['casadi']:.1e} (at {apart['casadi']} steps); "
                     f"observer on/off (c ldl, step by step): median {med[OBSERVER] / med[PAIRED]:.3f}x, "
                     f"p99 {p99[OBSERVER] / p99[PAIRED]:.3f}x")
    if why_not:
        notes.append(f"acados: skipped, not built ({why_not}; ../shared/acados_bench/README.md)")
    if not ALLOCATOR.exists():
        notes.append(f"c ldl mimalloc: skipped, no {ALLOCATOR} (Debian's libmimalloc2.0; QN_BENCH_ALLOCATOR)")
    print()
    for n in notes:
        print(n)
    return 0


def acados_rows(cfg: Config, alone: dict[str, dict[str, str]]) -> list[str]:
    """Print acados' rows (the proposed controller's OCP); the ratios of C alone to them, over all
    the starts and on the first start alone (C flown again right after acados)."""
    res = acados(cfg)
    n_first = {nlp: r["steps"][0] for nlp, r in res.items()}
    first = {solver: bench_c(cfg, "proposed", solver, cfg.scenario.starts[:1]) or {} for solver in alone
             if solver != "mumps"}
    meds, notes = {}, []
    for nlp, label in (("SQP", "acados SQP"), ("SQP_RTI", "acados SQP-RTI")):
        r = res[nlp]
        meds[nlp] = float(np.median(r["times"])) * 1e3, float(np.median(r["times"][:n_first[nlp]])) * 1e3
        print(row("proposed", f"{label} (SQP iterations)", len(r["times"]), percentiles(r["times"]),
                  float(np.mean(r["iterations"])), r["nonzero_status"]))
    s1 = ", ".join(str(v) for v in cfg.scenario.starts[0])
    for solver, r in alone.items():
        if solver == "mumps":
            continue  # the reference, not a contender
        med, med1 = float(r["median_ms"]), float(first[solver]["median_ms"])
        notes.append(f"proposed, c {solver} alone / acados: {med / meds['SQP'][0]:.2f}x SQP, "
                     f"{med / meds['SQP_RTI'][0]:.2f}x SQP-RTI at the median of all starts; from ({s1}) alone "
                     f"{med1:.3f} ms (p99 {float(first[solver]['p99_ms']):.3f}) against {meds['SQP'][1]:.3f} / "
                     f"{meds['SQP_RTI'][1]:.3f} ms: {med1 / meds['SQP'][1]:.2f}x SQP, "
                     f"{med1 / meds['SQP_RTI'][1]:.2f}x SQP-RTI")
    return notes


if __name__ == "__main__":
    sys.exit(main())
