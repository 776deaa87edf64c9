"""HIL over a socket: round trips and deadline misses of the controller node, native and aarch64
under qemu (when its build is present), in lockstep and on the wall clock (docs/hil.md).

For each node: one lockstep flight with budgets the machine never runs into (max_cpu_time and the
node's deadline 10 s: the round trip as it is, and the trajectory compared with the native node's),
then real-time flights with the config's budgets: the paper setting (max_cpu_time 50 ms, deadline =
delta = 50 ms) and configs/delta_0_1.toml (delta = 0.1 s, deadline 0.1 s), all from the paper's
start S1 with the proposed controller. Prints one line per flight; --json
writes them all.

    .venv/bin/python bench/hil_link.py [--tmax 15] [--json build/hil_link.json]
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import tempfile
from pathlib import Path

import numpy as np

from quadnmpc.flight.closed_loop import hover_reference
from quadnmpc.codegen.config import DEFAULT_CONFIG, Config, load
from quadnmpc.hil.fly import fly_hil
from quadnmpc.hil.link import LinkOptions
from quadnmpc.hil.node import node_command
from quadnmpc.logs.reader import read_run
from quadnmpc.flight.plants import PlantOptions

REPO = Path(__file__).resolve().parent.parent  # the checkout this benchmark runs in


def flight(cfg: Config, node: str, pace: str, tmax: float, out: Path) -> dict:
    x0 = np.zeros(8)
    x0[:3] = cfg.scenario.starts[0]
    run = fly_hil(cfg, "proposed", node, LinkOptions(pace=pace), x0, hover_reference(cfg.scenario.target), tmax,
                  cfg.scenario.tolerance, PlantOptions(), out / f"{node}-{pace}.mcap", progress=False,
                  build=REPO / "build")
    r = run.result
    solve = np.array([s["node_solve_time_s"] for s in read_run(run.path).links], float)
    return {"node": node, "pace": pace, "delta_s": cfg.delta, "steps": len(r.records), "converged": r.converged,
            "rms_mm": r.metrics.rms_mm, "fallbacks": r.fallbacks,
            "node_solve_ms_median": float(1e3 * np.nanmedian(solve)) if np.isfinite(solve).any() else float("nan"),
            **run.link, "x": np.array([rec.x for rec in r.records])}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--tmax", type=float, default=15.0, help="simulated seconds per flight at most")
    ap.add_argument("--json", type=Path, help="write the results here")
    args = ap.parse_args()
    base = load(DEFAULT_CONFIG)
    roomy = base.replace(solver=dataclasses.replace(base.solver, max_cpu_time=10.0, deadline_s=10.0))
    slow = load(REPO / "configs" / "delta_0_1.toml")
    nodes = ["native"]
    try:
        node_command("aarch64", REPO / "build")
        nodes.append("aarch64")
    except ValueError as e:
        print(f"# aarch64 skipped: {e}", file=sys.stderr)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for node in nodes:
            for pace, cfg in (("lockstep", roomy), ("realtime", base), ("realtime", slow)):
                rows.append(flight(cfg, node, pace, args.tmax, Path(tmp)))
    native = next(r["x"] for r in rows if r["node"] == "native" and r["pace"] == "lockstep")
    for row in rows:
        x = row.pop("x")
        n = min(len(x), len(native))
        # lockstep only: a real-time flight depends on its timing, so two of them differ anyway
        row["max_state_diff_vs_native"] = float(np.abs(x[:n] - native[:n]).max()) if row["pace"] == "lockstep" \
            else float("nan")
        print(f"{row['node']:8s} {row['pace']:9s} delta {row['delta_s']:g} s steps {row['steps']:4d} "
              f"converged {row['converged']!s:5s} rtt median {row['rtt_ms_median']:7.3f} ms max "
              f"{row['rtt_ms_max']:8.3f} ms  node solve median {row['node_solve_ms_median']:7.3f} ms  "
              f"misses {row['deadline_misses']:4d} no reply {row['lost_steps']:4d} late {row['late_replies']:4d} "
              f"skipped {row['skipped']:4d} fallbacks {row['fallbacks']:4d}  "
              f"max |x - x_native| {row['max_state_diff_vs_native']:.2e}")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
