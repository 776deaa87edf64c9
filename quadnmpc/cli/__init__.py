"""`quadnmpc`: one command, a subcommand per job. Each subcommand lives in its own module with a
`register(subparsers)` function; errors a user can fix print one line and exit with code 2 (errors.py)."""
from __future__ import annotations

import argparse
import importlib
import sys
from typing import NoReturn

from .errors import run_command

COMMAND_MODULES = ("certificate", "run", "log", "codegen", "paper", "track", "campaign", "hil", "identify",
                   "build", "configs")


class Parser(argparse.ArgumentParser):
    """argparse, with its errors as one line like every other of the CLI's (the usage is -h's job).
    Subcommands' parsers are of the same class (add_subparsers takes the parent's type)."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} -h)\n")


def parser() -> argparse.ArgumentParser:
    p = Parser(prog="quadnmpc", description="Nonlinear MPC without terminal ingredients for "
               "multi-rotors: one command, a subcommand per job (quadnmpc COMMAND -h).")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name in COMMAND_MODULES:
        importlib.import_module(f"quadnmpc.cli.{name}").register(sub)
    return p


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    return run_command(args.func, args)


if __name__ == "__main__":
    sys.exit(main())
