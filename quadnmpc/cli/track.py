"""`quadnmpc track`: fly a circle or a figure-eight with a time-varying reference over the horizon."""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from ..flight.backends import BACKENDS, backend_note
from .errors import UsageError, note
from .run import (add_plant_arguments, add_solver_arguments, add_weights_argument, checked_weights,
                  describe_disturbance, observer_state, plant_options, solver_overrides)
from ..codegen.config import CONTROLLERS, load
from ..flight.preflight import check_variants
from ..flight.track import SHAPES, Curve, fly_curve, plot_tracking
from ..logs.schema import dumps

DEFAULT = Curve("circle", 1.0, 10.0)
DEFAULT_LAPS = 3


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("track", help="track a circle or a figure-eight at 1 m and log it to MCAP",
                       description="Fly LAPS laps of a curve at 1 m height, starting on it at its velocity. "
                                   "The controller gets x_ref(t + j delta) at every node j (positions and "
                                   "velocities of the curve, level attitude). The first lap settles; the "
                                   "error is reported over the whole run and over the laps after the first.")
    p.add_argument("--shape", choices=SHAPES, default=DEFAULT.shape, help="circle, or eight (Gerono's lemniscate)")
    p.add_argument("--radius", type=float, default=DEFAULT.radius,
                   help="m: the circle's radius, the eight's half-width (default 1)")
    p.add_argument("--period", type=float, default=DEFAULT.period, help="s per lap (default 10)")
    p.add_argument("--laps", type=int, default=DEFAULT_LAPS, help="laps, >= 2 (default 3)")
    p.add_argument("--config", help="controller setting (default configs/paper.toml)")
    p.add_argument("--controller", choices=CONTROLLERS, help="OCP (default: the config's)")
    p.add_argument("--backend", choices=BACKENDS, default="c", help="c: the generated C library (default); "
                   "casadi: CasADi + Ipopt in Python")
    add_solver_arguments(p)
    add_plant_arguments(p)
    add_weights_argument(p)
    p.add_argument("--log", type=Path, help="MCAP file (default logs/<time>-track-<shape>-<controller>-<backend>.mcap)")
    p.add_argument("--plot", type=Path, metavar="PNG", help="also write the path and the error over time")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=main)


def main(args: argparse.Namespace) -> int:
    cfg = load(args.config, {"controller": args.controller, **solver_overrides(args)})
    try:
        curve = Curve(args.shape, args.radius, args.period)
    except ValueError as e:
        raise UsageError(str(e)) from None
    if args.laps < 2:
        raise UsageError(f"--laps must be >= 2: the first lap settles (got {args.laps})")
    if curve.period < 2 * cfg.delta:  # a lap must hold MPC steps for the settled laps to be measured
        raise UsageError(f"--period must be at least two sampling intervals, {2 * cfg.delta:g} s "
                         f"(got {curve.period:g})")
    options = plant_options(args)
    options.validate(cfg.delta)
    weights = checked_weights(cfg, cfg.controller, args.weights)
    if args.backend == "c":
        check_variants([(cfg, cfg.controller)])
    log = args.log or Path("logs") / (f"{time.strftime('%Y%m%d-%H%M%S')}-track-{curve.shape}-"
                                       f"{cfg.controller}-{args.backend}.mcap")
    note(backend_note(cfg, args.backend))
    run = fly_curve(cfg, cfg.controller, args.backend, curve, args.laps, options, log,
                    progress=sys.stderr.isatty() and not args.json, weights=weights)
    if args.plot is not None:
        try:
            plot_tracking([run]).savefig(args.plot, dpi=100, format="png")
        except OSError as e:
            raise UsageError(f"cannot write {args.plot}: {e.strerror or e}") from None
    out = {**run.as_json(), "plant": options.kind, "observer": observer_state(cfg)}
    print(dumps(out) if args.json else describe(out))
    return 0


def describe(out: dict) -> str:
    return (f"{out['controller']} controller, {out['backend']} backend, {out['plant']} plant: {out['shape']}, "
            f"radius {out['radius_m']:g} m, period {out['period_s']:g} s, {out['laps']} laps ({out['steps']} steps)\n"
            f"  E (RMS position error): {out['rms_mm']:.1f} mm over the whole run, "
            f"{out['rms_settled_mm']:.1f} mm after the first lap (max {out['max_settled_mm']:.1f} mm)\n"
            f"  solve time per step: mean {out['ta_ms']:.3f} ms, max {out['tma_ms']:.3f} ms; "
            f"fallbacks: {out['fallbacks']}\n"
            f"{describe_disturbance(out)}\n"
            f"  log: {out['log']}")
