"""`quadnmpc paper`: the paper's Section IV in one command (Table I, Fig. 3, the growth bound measured,
the delta study, tracking, robustness), every run logged to MCAP in the output folder."""
from __future__ import annotations

import argparse
import contextlib
import sys
from pathlib import Path
from typing import Iterator

from ..flight.backends import BACKENDS, backend_note, make_controller
from .errors import UsageError, note, output_folder
from ..codegen.config import CONTROLLERS, Config, load
from ..studies.paper import DELTA_CONFIGS, STUDIES, Advance, Study, delta_config, planned_runs, publish, run_studies

TITLES = {"machine": "Machine", "table1": "Table I (Euler plant (11))",
          "growth": "Assumption A1.1: V_N(x0) / ||x0 - x_r||^2_Q",
          "certificate": "The paper's and the numeric certificate", "delta": "The delta study",
          "lookahead": "The look-ahead study: N x delta",
          "tracking": "Trajectory tracking", "robustness": "Robustness: RK4 plant with +-20 % mismatch"}


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("paper", help="reproduce Section IV: Table I, Fig. 3, delta study, tracking, robustness",
                       description="Fly every run of the study, log each to MCAP, and write the tables (CSV, "
                                   "Markdown) and figures (PNG) into --out.")
    p.add_argument("--out", type=Path, default=Path("logs") / "paper", metavar="DIR",
                   help="output folder (default logs/paper/)")
    p.add_argument("--backend", choices=BACKENDS, default="c",
                   help="c: the generated C library (default); casadi: CasADi + Ipopt in Python")
    p.add_argument("--config", help="controller setting of Table I, growth, tracking and robustness "
                                    "(default configs/paper.toml); the delta study always uses "
                                    "configs/delta_*.toml and configs/paper.toml")
    parts = p.add_mutually_exclusive_group()
    parts.add_argument("--study", action="append", choices=STUDIES,
                       help="run only this part (repeatable; default: all, in the order "
                            f"{', '.join(STUDIES)})")
    parts.add_argument("--only-table", dest="study", action="store_const", const=["table1"],
                       help="Table I and Fig. 3 only (= --study table1)")
    p.add_argument("--publish", type=Path, metavar="DOC",
                   help="also copy the figures to DOC's folder/figures/ and refresh the tables between "
                        "<!-- BEGIN name --> and <!-- END name --> in DOC (make paper: docs/results.md)")
    p.set_defaults(func=main)


def check_backend(cfg: Config, backend: str) -> None:
    """Fail in one line before flying anything when the backend cannot fly the config (the C library
    not built, or built without this config's variants)."""
    try:
        for controller in CONTROLLERS:
            make_controller(cfg, controller, backend)
    except (ImportError, RuntimeError) as e:
        raise UsageError(f"the {backend} backend cannot fly {cfg.source}: {e}") from None


@contextlib.contextmanager
def run_bar(enabled: bool, total: int) -> Iterator[Advance]:
    """A progress bar over the runs, on a terminal only."""
    if not enabled:
        yield lambda label: None
        return
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn
    with Progress(TextColumn("runs"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
                  TextColumn("{task.fields[run]}"), transient=True) as bar:
        task = bar.add_task("runs", total=total, run="")
        yield lambda label: bar.update(task, advance=1, run=label)


def main(args: argparse.Namespace) -> int:
    cfg = load(args.config)
    if not cfg.scenario.starts:
        raise UsageError(f"{cfg.source}: [scenario] lists no starts")
    if args.publish is not None and not args.publish.is_file():
        raise UsageError(f"--publish {args.publish}: no such file")
    studies = args.study or list(STUDIES)
    out = output_folder(args.out)
    configs = Path(cfg.source).parent  # the delta study's settings sit beside the config
    for needed in [cfg] + ([delta_config(configs, f) for _, f in DELTA_CONFIGS] if "delta" in studies else []):
        check_backend(needed, args.backend)
    note(backend_note(cfg, args.backend))
    with run_bar(sys.stderr.isatty(), planned_runs(studies, cfg)) as advance:
        parts = run_studies(studies, cfg, Study(out, args.backend, configs, advance))
    for name, md in parts.items():
        print(f"## {TITLES[name]}\n\n{md}")
    print(f"tables, figures and logs in {out}")
    if args.publish is not None:
        print(f"{args.publish}: refreshed {', '.join(publish(out, args.publish)) or 'no blocks'}")
    return 0
