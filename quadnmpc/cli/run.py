"""`quadnmpc run`: one closed-loop flight, logged to MCAP."""
from __future__ import annotations

import argparse
import math
import sys
import time
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from ..codegen.certificate import weight_refusal
from ..flight.backends import BACKENDS, Weights, backend_note
from ..flight.excite import ExcitationPilot
from .errors import UsageError, note
from ..flight.closed_loop import hover_reference
from ..codegen.config import CONTROLLERS, NU, NX, Config, load
from ..flight.fly import Interrupted, fly
from ..logs.writer import part_path
from ..flight.metrics import bounds_message
from .log_report import describe_holding
from ..flight.plants import GUSTS, PLANTS, VEHICLES, PlantOptionError, PlantOptions, default_dt
from ..flight.preflight import check_variants
from ..logs.schema import dumps


def default_log_path(controller: str, backend: str) -> Path:
    """logs/<time>-<controller>-<backend>.mcap in the current folder (README: where runs go)."""
    return Path("logs") / f"{time.strftime('%Y%m%d-%H%M%S')}-{controller}-{backend}.mcap"


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("run", help="fly one closed loop (point stabilisation) and log it to MCAP",
                       description="Fly from a start to a hover reference; stop at the config's tolerance "
                                   "or after --tmax seconds.")
    p.add_argument("--backend", choices=BACKENDS, default="c", help="c: the generated C library (default); "
                   "casadi: CasADi + Ipopt in Python")
    add_flight_arguments(p, "logs/<time>-<controller>-<backend>.mcap")
    p.add_argument("--excite", type=float, metavar="DEG",
                   help="an excitation flight for `quadnmpc identify`: a pilot (not the MPC) flies doublets of "
                        "+-DEG on the roll and pitch commands around a hover at --target, for --tmax seconds")
    p.add_argument("--input-bounds", nargs=6, type=float,
                   metavar=("T_MIN", "T_MAX", "ROLL_MIN", "ROLL_MAX", "PITCH_MIN", "PITCH_MAX"),
                   help="narrower input bounds (12) for this flight, set at run time (C backend, "
                        "qn_set_input_bounds): thrust in m/s^2, roll and pitch commands in degrees")
    p.set_defaults(func=main)


def bounded_controller(cfg: Config, backend: str, bounds: list[float] | None, weights: Weights = None):
    """The flight's controller with the --input-bounds (and --weights) in effect, or None (fly makes its own)."""
    if bounds is None:
        return None
    if backend != "c":
        raise UsageError("--input-bounds: the C backend only (the casadi backend's bounds are the config's)")
    from ..flight.backends import make_controller
    from ..pybind.controller import CSolverError
    lo = [bounds[0], math.radians(bounds[2]), math.radians(bounds[4])]
    hi = [bounds[1], math.radians(bounds[3]), math.radians(bounds[5])]
    ctl = make_controller(cfg, cfg.controller, backend, weights)
    try:
        ctl.set_input_bounds(lo, hi)
    except CSolverError as e:
        raise UsageError(f"--input-bounds {' '.join(f'{b:g}' for b in bounds)}: {e}") from None
    return ctl


def add_flight_arguments(p: argparse.ArgumentParser, default_log: str) -> None:
    """The flags of one point-stabilisation flight (`run`, `hil`): setting, start, target, plant, log."""
    p.add_argument("--config", help="controller setting (default: the shipped configs/paper.toml)")
    p.add_argument("--controller", choices=CONTROLLERS, help="OCP (default: the config's)")
    start = p.add_mutually_exclusive_group()
    start.add_argument("--start", nargs=3, type=float, metavar=("X", "Y", "Z"),
                       help="start position, m, at rest (default: the config's first start)")
    start.add_argument("--x0", nargs=NX, type=float, metavar="V", help="full initial state (8 values)")
    p.add_argument("--target", nargs=3, type=float, metavar=("X", "Y", "Z"), help="hover position, m")
    p.add_argument("--tmax", type=float, help="simulated time limit, s (default: the config's)")
    add_solver_arguments(p)
    add_weights_argument(p)
    add_plant_arguments(p)
    p.add_argument("--log", type=Path, help=f"MCAP file (default {default_log})")
    p.add_argument("--json", action="store_true", help="print one JSON object")


def add_solver_arguments(p: argparse.ArgumentParser) -> None:
    """--observer on|off and --max-cpu-time S (`run`, `hil`, `track`): run-time options of the
    controller, the config overrides of solver_overrides (no codegen: neither shapes the OCP)."""
    p.add_argument("--observer", choices=("on", "off"),
                   help="the disturbance observer (offset-free control, docs/observer.md); default: the "
                        "config's [observer] enabled")
    p.add_argument("--max-cpu-time", type=float, metavar="S",
                   help="CPU budget per solve, s (qn_options.max_cpu_time; default: the config's [solver] "
                        "max_cpu_time); a solve past it applies the plan's next input (a fallback)")


def solver_overrides(args: argparse.Namespace) -> dict[str, bool | float | None]:
    """The config overrides --observer and --max-cpu-time give (None: the config's own)."""
    return {"observer.enabled": None if args.observer is None else args.observer == "on",
            "solver.max_cpu_time": args.max_cpu_time}


def observer_state(cfg: Config) -> str:
    """The JSON's `observer`: "on" or "off", as the flight's config says after --observer."""
    return "on" if cfg.observer.enabled else "off"


def add_weights_argument(p: argparse.ArgumentParser) -> None:
    p.add_argument("--weights", nargs=NX + NU, type=float, metavar="W",
                   help="Q1..Q8 R1..R3: fly with these weights (qn_set_weights, no codegen), checked as the "
                        "runtime checks them (> 0, and (16) for the proposed controller)")


def checked_weights(cfg: Config, controller: str, weights: list[float] | None) -> Weights:
    """--weights as the runtime would take them, else the runtime's own one line (UsageError)."""
    if weights is None:
        return None
    if (line := weight_refusal(cfg, controller, weights[:NX], weights[NX:])) is not None:
        raise UsageError(f"--weights for {cfg.variant(controller)}: {line}")
    return tuple(weights)


@dataclass(frozen=True)
class Flight:
    """One flight as the flags of add_flight_arguments give it."""
    cfg: Config
    options: PlantOptions
    x0: np.ndarray
    x_ref: np.ndarray
    weights: Weights = None

    @classmethod
    def from_args(cls, args: argparse.Namespace) -> Flight:
        overrides = {"controller": args.controller, "scenario.tmax": args.tmax,
                     "scenario.target": None if args.target is None else list(args.target),
                     **solver_overrides(args)}
        cfg = load(args.config, overrides)
        options = plant_options(args)
        options.validate(cfg.delta)
        return cls(cfg, options, initial_state(cfg, args.start, args.x0), hover_reference(cfg.scenario.target),
                   checked_weights(cfg, cfg.controller, args.weights))


def add_plant_arguments(p: argparse.ArgumentParser) -> None:
    """The plant's flags. Those only some plants use default to None, so that one given to a plant
    that ignores it is refused even at its default value (plant_options)."""
    d = PlantOptions()
    p.add_argument("--plant", choices=PLANTS, default=d.kind,
                   help="euler: model (11); rk4: model (10); rotorpy: RotorPy's multirotor (--vehicle, --wind)")
    p.add_argument("--dt", type=float, help="RK4 step, s (default 0.001), or RotorPy's step, the period of "
                   "its attitude loop (default 0.005)")
    p.add_argument("--tau-scale", type=float, help=f"true/model attitude time constants (default {d.tau_scale})")
    p.add_argument("--gain-scale", type=float, help=f"true/model attitude gains (default {d.gain_scale})")
    p.add_argument("--disturbance", nargs=3, type=float, metavar=("AX", "AY", "AZ"),
                   help="constant world-frame acceleration, m/s^2 (default 0 0 0)")
    p.add_argument("--noise-std", type=float, default=d.noise_std, help="Gaussian state noise std per step")
    p.add_argument("--seed", type=int, default=d.seed, help="noise seed")
    p.add_argument("--delay", action="store_true", help="apply every input one step late")
    p.add_argument("--vehicle", choices=VEHICLES, help="RotorPy's airframe (rotorpy; default hummingbird)")
    p.add_argument("--wind", nargs=3, type=float, metavar=("WX", "WY", "WZ"),
                   help="constant world-frame wind, m/s (rotorpy; default 0 0 0)")
    p.add_argument("--gust", choices=GUSTS,
                   help="sinusoid: add RotorPy's SinusoidWind, A_i sin(2 pi f_i t) on each world axis (rotorpy)")
    p.add_argument("--gust-amplitude", nargs=3, type=float, metavar=("AX", "AY", "AZ"),
                   help="the sinusoid's amplitude per axis, m/s (default 3 2 0)")
    p.add_argument("--gust-frequency", nargs=3, type=float, metavar=("FX", "FY", "FZ"),
                   help="the sinusoid's frequency per axis, Hz (default 0.1 0.2 0)")


# the flags of add_plant_arguments that default to None, by PlantOptions field
PLANT_SPECIFIC = ("dt", "tau_scale", "gain_scale", "disturbance", "vehicle", "wind", "gust", "gust_amplitude",
                  "gust_frequency")


def plant_options(args: argparse.Namespace) -> PlantOptions:
    """The plant's options from its flags; a flag the plant would ignore is an error, at any value."""
    d = PlantOptions(kind=args.plant)
    given = {name: getattr(args, name) for name in PLANT_SPECIFIC if getattr(args, name) is not None}
    given = {name: tuple(v) if isinstance(v, list) else v for name, v in given.items()}
    o = replace(d, dt=given.pop("dt", default_dt(args.plant)),
                vehicle=given.pop("vehicle", "hummingbird" if args.plant == "rotorpy" else ""),
                noise_std=args.noise_std, seed=args.seed, delay=args.delay, **given)
    for name, why in o.ignored().items():
        if getattr(args, name) is not None:
            raise PlantOptionError(f"plant option {name}: {why}")
    return o


def initial_state(cfg: Config, start: list[float] | None, x0: list[float] | None) -> np.ndarray:
    if x0 is not None:
        x = np.array(x0, float)
    else:
        x = np.zeros(NX)
        if start is None and not cfg.scenario.starts:
            raise UsageError("no --start given and the config lists no [scenario] starts")
        x[:3] = start if start is not None else cfg.scenario.starts[0]
    if not np.all(np.isfinite(x)):
        raise UsageError(f"the initial state must be finite (got {x.tolist()})")
    return x


def main(args: argparse.Namespace) -> int:
    f = Flight.from_args(args)
    cfg = f.cfg
    log_path = args.log or default_log_path(cfg.controller, args.backend)
    pilot, tolerance = None, cfg.scenario.tolerance
    if args.excite is not None:
        if not (np.isfinite(args.excite) and 0 < args.excite <= 45):
            raise UsageError(f"--excite must be an amplitude in (0, 45] deg (got {args.excite})")
        pilot = ExcitationPilot(cfg, args.excite, cfg.scenario.tmax, args.seed)
        tolerance = None  # the point is to keep moving
    if args.backend == "c" and pilot is None:  # a pilot solves no OCP: it needs no variant of the library
        check_variants([(cfg, cfg.controller)])
    try:
        weights = None if pilot else f.weights  # a pilot flies no MPC
        ctl = pilot or bounded_controller(cfg, args.backend, args.input_bounds, weights)
        note(None if pilot else backend_note(cfg, args.backend))  # after a refusal's one line, none
        result, path = fly(cfg, cfg.controller, pilot.backend if pilot else args.backend, f.x0, f.x_ref,
                           cfg.scenario.tmax, tolerance, f.options, log_path,
                           progress=sys.stderr.isatty() and not args.json, ctl=ctl, hooks=pilot, weights=weights)
    except Interrupted:
        print(f"quadnmpc: interrupted; the steps flown are in {part_path(log_path)}", file=sys.stderr)
        raise
    out = {**result.as_json(), "plant": f.options.kind, "observer": observer_state(cfg), "log": str(path)}
    print(dumps(out) if args.json else describe(out))
    warn_if_held_at_bounds(out)
    return 0


def warn_if_held_at_bounds(out: dict) -> None:
    """One line on stderr when the inputs sat on their bounds to the end (the wind won)."""
    if out["held_at_bounds"]:
        print(f"quadnmpc: warning: {bounds_message(out)}", file=sys.stderr)


def describe(out: dict) -> str:
    verdict = "converged" if out["converged"] else "did not converge"
    # an excitation flight solves no OCP: no V_N, no (9) to speak of
    lyapunov = "" if out["backend"] == ExcitationPilot.backend else (
        f"  V_N decreased at every step: {'yes' if out['value_monotone'] else 'no'}; "
        f"(9) held at every step: {'yes' if out['lyapunov_ok'] else 'no'}\n")
    return (f"{out['controller']} controller, {out['backend']} backend, {out['plant']} plant: {verdict} "
            f"in {out['steps']} steps\n"
            f"  E (RMS position error) = {out['rms_mm']:.1f} mm\n"
            f"  solve time per step: mean {out['ta_ms']:.3f} ms, max {out['tma_ms']:.3f} ms\n"
            f"{lyapunov}"
            f"{describe_holding(out)}\n"
            f"{describe_disturbance(out)}\n"
            f"  log: {out['log']}")


def describe_disturbance(out: dict) -> str:
    """The observer line of run, hil and track: on or off, and the last estimate."""
    d = ", ".join(f"{v:.3f}" for v in out["disturbance"])
    b = ", ".join(f"{1e3 * v:.2f}" for v in out["attitude_bias"])
    return f"  disturbance observer {out['observer']}: last estimate d = ({d}) m/s^2, attitude bias b = ({b}) mrad"
