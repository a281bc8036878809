"""argparse `type=` checkers for every geobdi flag: a bad value is argparse's one-line `error:` and exit 2.

Each checker takes the flag's text and returns the parsed value or raises ArgumentTypeError with a
message that says what was expected and what was given. Checking at parse time keeps bad values out
of the code that would fail on them much later (a negative Zenoh timeout, a zero-worker pool, a
recording path that is a directory), and before any network or heavy import happens.
"""

from __future__ import annotations

import math
from argparse import ArgumentTypeError
from collections.abc import Callable
from pathlib import Path

from bus.flags import PROTOCOLS_WITH_PORT, cell_id, endpoint, existing_file  # noqa: F401 - re-exported

MAX_WAIT_S = 3600.0                  # a reply, a presence wait, a query: longer is a mistake, not a wish
MAX_RUN_S = 30 * 24 * 3600.0         # a recording or a program run: a month
MAX_OFFSET_S = 10 * 365 * 24 * 3600.0
MAX_SPEED = 1000.0                   # replay time scale and simulated-motion speed-up
MAX_SEED = 2**63 - 1

_SEGMENT_BAD = set("/*$?#@ ")


def _number(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(value):
        raise ArgumentTypeError(f"expected a finite number, got {text!r}")
    return value


def _whole(text: str) -> int:
    try:
        return int(text, 10)
    except ValueError:
        raise ArgumentTypeError(f"expected a whole number, got {text!r}") from None


def seconds(max_s: float = MAX_WAIT_S, *, zero_ok: bool = False) -> Callable[[str], float]:
    """A duration in seconds: finite, > 0 (>= 0 with zero_ok) and at most max_s."""
    low = ">= 0" if zero_ok else "> 0"

    def parse(text: str) -> float:
        value = _number(text)
        if value < 0 or (value == 0 and not zero_ok) or value > max_s:
            raise ArgumentTypeError(f"expected seconds {low} and <= {max_s:g}, got {text!r}")
        return value

    parse.__name__ = "seconds"
    return parse


def positive(max_value: float) -> Callable[[str], float]:
    """A finite number > 0 and at most max_value (a rate, a speed, a factor)."""

    def parse(text: str) -> float:
        value = _number(text)
        if not 0 < value <= max_value:
            raise ArgumentTypeError(f"expected a number > 0 and <= {max_value:g}, got {text!r}")
        return value

    parse.__name__ = "number"
    return parse


def whole(low: int, high: int) -> Callable[[str], int]:
    """A whole number in [low, high]."""

    def parse(text: str) -> int:
        value = _whole(text)
        if not low <= value <= high:
            raise ArgumentTypeError(f"expected a whole number from {low} to {high}, got {text!r}")
        return value

    parse.__name__ = "whole number"
    return parse


seed = whole(0, MAX_SEED)
"""A random seed: a whole number >= 0 (numpy's generators take no negative seed)."""


def port(text: str) -> int:
    """A TCP port, 1..65535."""
    value = _whole(text)
    if not 1 <= value <= 65535:
        raise ArgumentTypeError(f"expected a TCP port from 1 to 65535, got {text!r}")
    return value


def name_segment(text: str) -> str:
    """A process name used as one key segment (presence tokens): no / * $ ? # @ or space, not empty."""
    if not text or any(c in _SEGMENT_BAD for c in text):
        raise ArgumentTypeError(f"bad name {text!r}: it must be one key segment (no / * $ ? # @ or space)")
    return text


def key_expr(text: str) -> str:
    """A Zenoh key expression (canonical form: `a/*/b`, `a/**`, no empty segment, no trailing `/`)."""
    import zenoh

    try:
        zenoh.KeyExpr(text)
    except zenoh.ZError:
        raise ArgumentTypeError(f"bad key expression {text!r}: segments separated by '/', none empty, "
                                f"'*' and '**' only as whole segments") from None
    return text


def output_file(*, make_parents: bool) -> Callable[[str], Path]:
    """A file to write: not a directory; its folder exists (or, with make_parents, can be made)."""

    def parse(text: str) -> Path:
        path = Path(text)
        if not text or path.is_dir() or text.endswith("/"):
            raise ArgumentTypeError(f"{text}: is a directory, expected a file name")
        parent = path.parent
        if make_parents:
            while not parent.exists() and parent != parent.parent:
                parent = parent.parent
        if not parent.exists():
            raise ArgumentTypeError(f"{text}: no such directory {str(path.parent)!r}")
        if not parent.is_dir():
            raise ArgumentTypeError(f"{text}: {str(parent)!r} is not a directory")
        return path

    parse.__name__ = "file name"
    return parse


def key_value(text: str) -> tuple[str, str]:
    """`KEY=VALUE` with a non-empty key."""
    key, sep, value = text.partition("=")
    if not sep or not key:
        raise ArgumentTypeError(f"expected KEY=VALUE, got {text!r}")
    return key, value
