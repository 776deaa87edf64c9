"""`quadnmpc log`: summary, recovery and plots of MCAP run logs, from the file alone."""
from __future__ import annotations

import argparse
from pathlib import Path

from .log_report import describe, plot, summary
from ..logs.recovery import recover
from ..logs.schema import dumps


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("log", help="summarise, salvage or plot an MCAP run log",
                       description="Work on one MCAP file written by `quadnmpc run`.")
    cmds = p.add_subparsers(dest="log_command", required=True, metavar="ACTION")
    s = cmds.add_parser("summary", help="the run's metrics (Table I) from the file",
                        description="steps, converged, E (rms_mm), TA, TMA, monotone V_N, (9) at every step")
    s.add_argument("file", type=Path, metavar="FILE", help="MCAP run log")
    s.add_argument("--json", action="store_true", help="print one JSON object")
    s.set_defaults(func=_summary)
    r = cmds.add_parser("recover", help="salvage a truncated log (killed writer) into a valid MCAP",
                        description="Copy every intact step and the metadata of FILE into a new file.")
    r.add_argument("file", type=Path, metavar="FILE", help="truncated MCAP run log, e.g. logs/<run>.mcap.part")
    r.add_argument("--out", type=Path, metavar="PATH",
                   help="output (default: FILE without .part, with -recovered before .mcap)")
    r.set_defaults(func=_recover)
    pl = cmds.add_parser("plot", help="position, attitude, inputs and V_N as a PNG")
    pl.add_argument("file", type=Path, metavar="FILE", help="MCAP run log")
    pl.add_argument("--out", type=Path, required=True, metavar="PNG", help="image to write")
    pl.set_defaults(func=_plot)


def _summary(args: argparse.Namespace) -> int:
    s = summary(args.file)
    print(dumps(s) if args.json else describe(s))
    return 0


def _recover(args: argparse.Namespace) -> int:
    path, steps = recover(args.file, args.out)
    print(f"{path}: {steps} steps recovered from {args.file}")
    return 0


def _plot(args: argparse.Namespace) -> int:
    print(plot(args.file, args.out))
    return 0
