"""`quadnmpc build`: a library of one's own from a generated folder, with the C runtime this package carries."""
from __future__ import annotations

import argparse
from pathlib import Path

from .errors import UsageError
from ..logs.schema import dumps


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("build", help="build the C library of a generated folder (quadnmpc codegen --out DIR)",
                       description="Build libquadnmpc, its cffi extension and qn_hil_node from a folder of "
                                   "`quadnmpc codegen --out DIR` with the C runtime's make rules (make build "
                                   "GENERATED=DIR QN_BUILD=OUT in a checkout); fly it with QUADNMPC_BUILD=OUT. "
                                   "Needs make, cc, c++, Debian's coinor-libipopt-dev and libsuitesparse-dev.")
    p.add_argument("--generated", type=Path, required=True, metavar="DIR", help="the folder codegen wrote")
    p.add_argument("--out", type=Path, required=True, metavar="OUT",
                   help="the build folder: lib/, include/, bin/qn_hil_node, python/ (the extension)")
    p.add_argument("--jobs", "-j", type=int, default=2, help="parallel compiles (default 2)")
    p.add_argument("--allow-unstable", action="store_true",
                   help="when a config changed since DIR was generated, regenerate it as codegen --allow-unstable")
    p.add_argument("--json", action="store_true", help="print the build as JSON")
    p.set_defaults(func=main)


def main(args: argparse.Namespace) -> int:
    from ..pybind.own_build import build  # its BuildError is one line, exit 2 (errors.py)
    if args.jobs < 1:
        raise UsageError(f"--jobs must be >= 1 (got {args.jobs})")
    built = build(args.generated, args.out, args.jobs, args.allow_unstable)
    out = args.out.resolve()
    result = {"build": str(out), "variants": built, "library": str(out / "lib" / "libquadnmpc.so"),
              "hil_node": str(out / "bin" / "qn_hil_node")}
    if args.json:
        print(dumps(result))
    else:
        print(f"{len(built)} variants ({', '.join(built)}) in {out}: fly them with QUADNMPC_BUILD={out} "
              f"quadnmpc run --config <your config>")
    return 0
