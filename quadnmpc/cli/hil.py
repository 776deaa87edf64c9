"""`quadnmpc hil`: one flight with the controller in its own process across a UDP link."""
from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

from .errors import UsageError
from .run import Flight, add_flight_arguments, describe_disturbance, observer_state, warn_if_held_at_bounds
from ..flight.fly import Interrupted
from ..flight.preflight import check_variants
from ..pybind.library import own_build
from ..hil.fly import as_json, fly_hil
from ..hil.link import PACES, LinkOptions
from ..hil.node import NODES, NodeError
from .log_report import describe_holding, describe_link
from ..logs.writer import part_path
from ..logs.schema import dumps


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("hil", help="fly one closed loop with the controller as its own process over UDP",
                       description="Hardware in the loop over a socket: the C controller node (qn_hil_node, "
                                   "native or aarch64 under qemu) solves, the Python plant flies, a UDP link "
                                   "on 127.0.0.1 joins them. Logged to MCAP as `run` is, plus /hil/link.")
    p.add_argument("--node", choices=NODES, default="native",
                   help="native (default): $QN_HIL_NODE, the node bundled with the package, else "
                        "./build/bin/qn_hil_node; aarch64: $QN_AARCH64_BUILD (default ./build/aarch64) under qemu")
    p.add_argument("--pace", choices=PACES, default="lockstep",
                   help="lockstep: wait for every reply (default, deterministic); realtime: the plant steps "
                        "every delta on the wall clock with the last input received")
    p.add_argument("--loss", type=float, default=0.0, metavar="P",
                   help="probability that the link drops a datagram, each way (seeded by --seed)")
    p.add_argument("--latency", type=float, default=0.0, metavar="MS", help="delay added to each datagram, each way")
    p.add_argument("--deadline", type=float, metavar="S",
                   help="the node's wall-clock budget per solve, in s, as qn_options.deadline_s and the node's "
                        "--deadline (default: the config's deadline_s, else delta)")
    add_flight_arguments(p, "logs/<time>-<controller>-hil-<node>.mcap")
    p.set_defaults(func=main)


def main(args: argparse.Namespace) -> int:
    f = Flight.from_args(args)
    cfg = f.cfg
    check_variants([(cfg, cfg.controller)])  # the node is built from the same generated code
    if args.deadline is not None and not (math.isfinite(args.deadline) and args.deadline >= 0):
        raise UsageError(f"--deadline must be a number of seconds >= 0 (got {args.deadline})")
    link = LinkOptions(pace=args.pace, loss=args.loss, latency_s=1e-3 * args.latency, seed=args.seed)
    log_path = args.log or Path("logs") / f"{time.strftime('%Y%m%d-%H%M%S')}-{cfg.controller}-hil-{args.node}.mcap"
    try:
        run = fly_hil(cfg, cfg.controller, args.node, link, f.x0, f.x_ref, cfg.scenario.tmax, cfg.scenario.tolerance,
                      f.options, log_path, progress=sys.stderr.isatty() and not args.json,
                      deadline_s=args.deadline, build=own_build() or Path("build"), weights=f.weights)
    except Interrupted:
        print(f"quadnmpc: interrupted; the steps flown are in {part_path(log_path)}", file=sys.stderr)
        raise
    except NodeError as e:
        where = f"; the steps flown are in {part_path(log_path)}" if part_path(log_path).exists() else ""
        print(f"quadnmpc: error: the controller node failed: {e}{where}", file=sys.stderr)
        return 1
    out = {**as_json(run, f.options.kind), "pace": args.pace, "observer": observer_state(cfg)}
    print(dumps(out) if args.json else describe(out))
    warn_if_held_at_bounds(out)
    return 0


def describe(out: dict) -> str:
    verdict = "converged" if out["converged"] else "did not converge"
    return (f"{out['controller']} controller on the {out['node']} node ({out['pace']}), {out['plant']} plant: "
            f"{verdict} in {out['steps']} steps\n"
            f"  E (RMS position error) = {out['rms_mm']:.1f} mm\n"
            f"  controller call (round trip) per step: mean {out['ta_ms']:.3f} ms, max {out['tma_ms']:.3f} ms\n"
            f"{describe_link(out)}\n"
            f"{describe_holding(out)}\n"
            f"{describe_disturbance(out)}\n"
            f"  log: {out['log']}")
