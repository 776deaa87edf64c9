"""`quadnmpc identify LOG.mcap`: the attitude loop's tau and K of (10) from a run or hil log."""
from __future__ import annotations

import argparse

from ..flight.identify import FIT_SPLIT, identify
from ..logs.schema import dumps


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("identify", help="fit tau_phi, K_phi, tau_theta, K_theta of (10) to a flight log",
                       description="Fit the first-order attitude loop of (10) to the commanded and measured "
                                   "attitude of a log written by `run` or `hil` (commands held over each step): "
                                   "output error (the simulated attitude), initialised by the one-step "
                                   f"equation-error fit, reported on the held-out last {100 * (1 - FIT_SPLIT):.0f} %. "
                                   "Fly `quadnmpc run --excite DEG` for a log to identify from.")
    p.add_argument("log", help="MCAP run log")
    out = p.add_mutually_exclusive_group()
    out.add_argument("--json", action="store_true",
                     help="one JSON object: tau_phi K_phi tau_theta K_theta fit_phi fit_theta samples")
    out.add_argument("--toml", action="store_true", help="the [airframe] table's attitude loop, for a config")
    p.set_defaults(func=main)


def main(args: argparse.Namespace) -> int:
    ident = identify(args.log)
    if args.json:
        print(dumps(ident.as_json()))
    elif args.toml:
        print(ident.toml(), end="")
    else:
        print(describe(ident))
    return 0


def describe(ident) -> str:
    lines = [f"{ident.source}: {ident.samples} steps of {ident.delta:g} s "
             f"(fit on the first {100 * FIT_SPLIT:.0f} %, checked on the last {100 * (1 - FIT_SPLIT):.0f} %)"]
    for name, f in (("roll ", ident.phi), ("pitch", ident.theta)):
        lines.append(f"  {name}: tau = {f.tau:.4f} s, K = {f.K:.4f}, fit {f.fit_percent:.1f} % (held out); "
                     f"one-step equation error gave tau = {f.equation_error[0]:.4f} s, K = {f.equation_error[1]:.4f}")
    return "\n".join(lines)
