"""The CLI's error handling, in one place: an error the user can fix (a bad flag, config, spec or
log file) is one line on stderr and exit code 2, like argparse's own; anything else is a bug and
keeps its traceback."""
from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path
from typing import Callable


class UsageError(ValueError):
    """Bad input on the command line; the message is one line."""


def error(message: str) -> SystemExit:
    """Print the one-line error and give the exit to raise (code 2, like argparse)."""
    print(f"quadnmpc: error: {message}", file=sys.stderr)
    return SystemExit(2)


def note(message: str | None) -> None:
    """One line on stderr for what the user should know and that is not an error (None: nothing)."""
    if message:
        print(f"quadnmpc: note: {message}", file=sys.stderr)


def output_folder(path: Path, name: str = "--out") -> Path:
    """`path` made (if need be) as a folder to write into, before anything is flown or drawn into
    it; else the one-line UsageError naming it as `name` (a flag, or what the folder is for)."""
    if path.exists() and not path.is_dir():
        raise UsageError(f"{name} {path}: exists and is not a folder")
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise UsageError(f"{name} {path}: cannot create: {e.strerror or e}") from None
    if not os.access(path, os.W_OK | os.X_OK):
        raise UsageError(f"{name} {path}: not writable")
    return path


def is_user_error(e: BaseException) -> bool:
    """quadnmpc's own ValueErrors (ConfigError, UsageError, CodegenError, LogError, CampaignError,
    PlantOptionError, ...) are one line by design and name what to fix."""
    return isinstance(e, ValueError) and type(e).__module__.startswith("quadnmpc")


def run_command(func: Callable[[argparse.Namespace], int | None], args: argparse.Namespace) -> int:
    """Run one subcommand: its exit code, or the one-line error for what the user can fix."""
    try:
        return int(func(args) or 0)
    except BrokenPipeError:  # `quadnmpc ... | head`: the reader left, nothing to report
        sys.stdout = open(os.devnull, "w")
        return 0
    except ValueError as e:
        if is_user_error(e):
            raise error(str(e)) from None
        raise
