"""`quadnmpc campaign`: Monte Carlo campaigns on Dask (campaign_spec.py, campaign.py), and their report."""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..flight.fly import Interrupted
from .errors import UsageError, note, output_folder
from .run import add_weights_argument
from ..logs.schema import dumps


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("campaign", help="fly a Monte Carlo campaign on Dask, or report on one",
                       description="quadnmpc campaign SPEC.toml [--out DIR] [--workers N] [--scheduler ADDRESS] "
                                   "[--resume] [--weights Q1..Q8 R1..R3] [--json]; quadnmpc campaign report DIR "
                                   "[--json]. SIGTERM or Ctrl-C stops a campaign cleanly (exit 143 or 130): the "
                                   "flights flown are kept, --resume flies the rest.")
    p.add_argument("spec", metavar="SPEC.toml|report", help="the campaign spec, or `report`")
    p.add_argument("dir", nargs="?", metavar="DIR", help="with `report`: the campaign's output folder")
    p.add_argument("--out", type=Path, help="output folder (default logs/campaigns/<name>)")
    p.add_argument("--workers", type=int, default=2, help="LocalCluster worker processes (default 2)")
    p.add_argument("--scheduler", metavar="ADDRESS", help="an existing Dask scheduler, e.g. tcp://127.0.0.1:8786")
    p.add_argument("--resume", action="store_true", help="fly only the cases not yet in DIR/runs.parquet")
    add_weights_argument(p)
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=main)


def main(args: argparse.Namespace) -> int:
    if args.spec == "report":
        return report(args)
    if args.dir is not None:
        raise UsageError(f"unexpected argument {args.dir!r} (only `campaign report` takes a folder)")
    from ..campaign.runner import progress_bar, run_campaign
    from ..campaign.spec import load_spec
    from ..codegen.config import load
    from ..flight.backends import backend_note
    from ..flight.preflight import check_variants
    if args.workers < 1:
        raise UsageError(f"--workers must be >= 1 (got {args.workers})")
    from ..campaign.stop import StopSignals
    try:
        with StopSignals() as stop:
            spec = load_spec(args.spec, args.weights)
            check_variants(sorted({(load(c.config), c.controller) for c in spec.cases if c.backend == "c"},
                                  key=lambda n: n[0].variant(n[1])))  # every one before the first flight
            flown = {(c.config, c.backend) for c in spec.cases}
            notes = {backend_note(load(config), backend) for config, backend in flown}
            for line in sorted(n for n in notes if n):
                note(line)
            out = args.out or Path("logs") / "campaigns" / spec.name
            output_folder(out, "--out" if args.out else "the campaign's folder")  # before the cluster starts
            stop.check()
            with progress_bar(sys.stderr.isatty() and not args.json, len(spec.cases)) as tick:
                outcome = run_campaign(spec, out, args.workers, args.scheduler, args.resume, tick,
                                       flying=stop.flying)
    except Interrupted as e:  # the cluster is closed and the flights flown are written by now
        print(f"quadnmpc: campaign {args.spec} interrupted (signal {e.code - 128}); the flights flown are kept: "
              "the same command with --resume flies the rest", file=sys.stderr)
        raise SystemExit(e.code) from None
    o = outcome.as_json()
    if args.json:
        print(dumps(o))
    else:
        print(f"campaign {o['name']}: {o['flown']} flights flown ({o['skipped']} already done), "
              f"{o['converged']} of them converged, {o['failed']} errors, on {o['workers']} workers in "
              f"{o['wall_s']:.1f} s; {o['converged_all']} of {o['cases']} cases converged in all\n"
              f"results: {o['results']}\nreport: quadnmpc campaign report {out}")
    return 0


def report(args: argparse.Namespace) -> int:
    from ..campaign.report import describe, figures, results, summary
    if args.dir is None:
        raise UsageError("campaign report needs the campaign's output folder")
    folder = Path(args.dir)
    rows = results(folder)  # first: a folder without results gets no report/ folder
    s, drawn = summary(rows), figures(rows, output_folder(folder / "report", "the report folder"))
    if args.json:
        print(dumps({**s, "figures": [str(f) for f in drawn]}))
    else:
        print(describe(s))
        print("\nfigures: " + ", ".join(str(f) for f in drawn))
    return 0
