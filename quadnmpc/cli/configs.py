"""`quadnmpc configs`: where the shipped configs are, and a copy of them, so that the documented
commands that name configs/... (and configs/campaigns/..., whose specs name their configs relative
to themselves) run as written outside the checkout, and so that a config can be edited."""
from __future__ import annotations

import argparse
import shutil
import tempfile
from pathlib import Path

from ..codegen.config import SHIPPED_CONFIGS
from .errors import UsageError


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("configs", help="list the shipped configs, or copy them into a folder",
                       description="Print the folder of the shipped configs and their files; with --copy DIR, "
                                   "copy them (campaigns included) into DIR, a folder that does not exist yet.")
    p.add_argument("--copy", type=Path, metavar="DIR", help="copy the shipped configs into DIR (e.g. configs)")
    p.set_defaults(func=main)


def shipped() -> list[Path]:
    """The shipped configs, relative to their folder (campaign specs under campaigns/)."""
    return sorted(p.relative_to(SHIPPED_CONFIGS) for p in SHIPPED_CONFIGS.rglob("*.toml"))


def main(args: argparse.Namespace) -> int:
    files = shipped()
    if args.copy is None:
        print(SHIPPED_CONFIGS)
        for f in files:
            print(f"  {f}")
        return 0
    out: Path = args.copy
    if out.exists() or out.is_symlink():
        raise UsageError(f"--copy {out}: exists (nothing is overwritten)")
    tmp: Path | None = None
    try:  # all or nothing: copied beside DIR, then renamed into place
        tmp = Path(tempfile.mkdtemp(dir=out.absolute().parent, prefix=f".{out.name}."))
        for f in files:
            (tmp / f).parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(SHIPPED_CONFIGS / f, tmp / f)
        tmp.rename(out)
    except OSError as e:
        if tmp is not None:
            shutil.rmtree(tmp, ignore_errors=True)
        raise UsageError(f"--copy {out}: cannot create: {e.strerror or e}") from None
    for f in files:
        print(out / f)
    return 0
