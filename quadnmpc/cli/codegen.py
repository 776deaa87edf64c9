"""`quadnmpc codegen`: configs -> generated/ (CasADi C functions and one problem descriptor per variant)."""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..codegen.certificate import verdict_line, verdicts
from ..codegen.config import SHIPPED_CONFIGS, ConfigError, load


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("codegen", help="generate the C problems for the runtime (generated/)",
                       description="Generate CasADi C functions and problem descriptors for configs and both "
                                   "controllers (variants <name>_proposed, <name>_terminal; name: the config's "
                                   "`name` key, else its file name). With --config, that config's variants are "
                                   "added to DIR or replace their old versions, and DIR's other variants stay; "
                                   "without, DIR is rewritten from every configs/*.toml.")
    p.add_argument("--config", action="append", metavar="F",
                   help="a config file, anywhere (repeatable; default: every shipped configs/*.toml, "
                        "replacing DIR)")
    p.add_argument("--out", metavar="DIR", default="generated",
                   help="output directory (default ./generated/); build a library from it with "
                        "`make build GENERATED=DIR`")
    p.add_argument("--allow-unstable", action="store_true",
                   help="generate even when the horizon is below the stabilizing horizon")
    p.set_defaults(func=main)


def main(args: argparse.Namespace) -> int:
    from ..codegen import emit
    configs = [Path(c) for c in args.config] if args.config else sorted(SHIPPED_CONFIGS.glob("*.toml"))
    try:
        files = emit.generate(configs, Path(args.out), allow_unstable=args.allow_unstable,
                              merge=bool(args.config))
    except (ConfigError, emit.CodegenError, OSError) as e:
        print(f"quadnmpc: error: {e}", file=sys.stderr)
        raise SystemExit(2) from None
    for f in files:
        print(f)
    for path in configs:  # both certificates' verdicts, on stderr: stdout lists the files written
        cfg = load(path)
        lines = [verdict_line(v) + (" (the config's method)" if m == cfg.certificate.method else "")
                 for m, v in verdicts(cfg).items()]
        print(f"{path}: " + "; ".join(lines), file=sys.stderr)
    return 0
