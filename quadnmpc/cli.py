"""`quadnmpc`: one command, a subcommand per job. Each subcommand lives in its own module with a
`register(subparsers)` function; errors a user can fix print one line and exit with code 2."""
from __future__ import annotations

import argparse
import importlib
import os
import sys

from .codegen.config import ConfigError

COMMAND_MODULES = ("cmd_certificate", "cmd_run", "cmd_log", "cmd_codegen", "cmd_paper", "cmd_track",
                   "cmd_campaign", "cmd_hil")


class UsageError(ValueError):
    """Bad input on the command line; the message is one line."""


def error(message: str) -> "SystemExit":
    """Print the one-line error and give the exit to raise (code 2, like argparse)."""
    print(f"quadnmpc: error: {message}", file=sys.stderr)
    return SystemExit(2)


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="quadnmpc", description=__doc__.split("\n")[0])
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name in COMMAND_MODULES:
        importlib.import_module(f"quadnmpc.{name}").register(sub)
    return p


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except BrokenPipeError:  # `quadnmpc ... | head`: the reader left, nothing to report
        sys.stdout = open(os.devnull, "w")
        return 0
    except (ConfigError, UsageError) as e:
        raise error(str(e)) from None
    except ValueError as e:  # plant options, codegen refusals, log errors: all one-line by design
        if type(e).__module__.startswith("quadnmpc"):
            raise error(str(e)) from None
        raise


if __name__ == "__main__":
    sys.exit(main())
