"""The value checks of the config schema (config.py SCHEMA): each returns a one-line complaint about
a value, or None when it is fine; config.py names the file and the key."""
from __future__ import annotations

import math
import re
from typing import Any, Callable

Check = Callable[[Any], str | None]  # returns a complaint, or None when the value is fine


def _number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def positive(v: Any) -> str | None:
    return None if _number(v) and v > 0 else f"must be a number > 0 (got {v!r})"


def at_most(hi: float) -> Check:
    def check(v: Any) -> str | None:
        return None if _number(v) and v <= hi else f"must be a number <= {hi:g} (got {v!r})"
    return check


def nonnegative(v: Any) -> str | None:
    return None if _number(v) and v >= 0 else f"must be a number >= 0 (got {v!r})"


def finite(v: Any) -> str | None:
    return None if _number(v) else f"must be a finite number (got {v!r})"


def integer(lo: int, hi: int | None = None) -> Check:
    def check(v: Any) -> str | None:
        ok = isinstance(v, int) and not isinstance(v, bool) and v >= lo and (hi is None or v <= hi)
        if ok:
            return None
        return f"must be an integer {'>= ' + str(lo) if hi is None else f'in {lo}..{hi}'} (got {v!r})"
    return check


C_IDENTIFIER = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")


def c_identifier(v: Any) -> str | None:
    ok = isinstance(v, str) and C_IDENTIFIER.fullmatch(v) is not None
    return None if ok else f"must be a C identifier (ASCII letters, digits, _; not starting with a digit) (got {v!r})"


def vector(n: int, item: Check) -> Check:
    def check(v: Any) -> str | None:
        if not isinstance(v, list) or len(v) != n:
            return f"must be a list of {n} numbers (got {v!r})"
        for i, x in enumerate(v):
            if (msg := item(x)) is not None:
                return f"entry {i}: {msg}"
        return None
    return check


def interval(v: Any) -> str | None:
    if (msg := vector(2, finite)(v)) is not None:
        return msg
    return None if v[0] < v[1] else f"lower bound must be below upper bound (got {v!r})"


def boolean(v: Any) -> str | None:
    return None if isinstance(v, bool) else f"must be true or false (got {v!r})"


def one_of(*choices: str) -> Check:
    def check(v: Any) -> str | None:
        return None if v in choices else f"must be one of {', '.join(choices)} (got {v!r})"
    return check


def starts(v: Any) -> str | None:
    if not isinstance(v, list):
        return f"must be a list of [x, y, z] positions (got {v!r})"
    for i, s in enumerate(v):
        if (msg := vector(3, finite)(s)) is not None:
            return f"start {i + 1}: {msg}"
    return None
