"""Short, marked excerpts of request input for error messages: a reply never echoes unbounded input.

`excerpt(value)` is `repr(value)` for anything short; a long string, list or map is cut and marked with
what was left out, e.g. `'xxxxxxxxxxxxxxxxxxxxxxxx'... (300000 characters)` or `['a', 'b', 'c', ...] (
5000 items)`. `cap(text)` is the last line of defence for a whole message (the service and the server
apply it to every error reply), `listing(names)` for "known: ..." lists that grow with the world.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

__all__ = ["excerpt", "cap", "listing", "MAX_ERROR_CHARS"]

MAX_ERROR_CHARS = 600
"""The longest error message a reply carries."""
_TEXT = 40  # characters of a string shown
_ITEMS = 4  # items of a list or map shown
_TOTAL = 120  # characters of one excerpt at most


def excerpt(value: Any) -> str:
    """repr(value) if short, else a marked excerpt of it (at most ~_TOTAL characters)."""
    text = _short(value, depth=0)
    return text if len(text) <= _TOTAL else text[:_TOTAL] + f"... ({len(text)} characters)"


def _short(value: Any, depth: int) -> str:
    if isinstance(value, (str, bytes, bytearray)):
        if len(value) <= _TEXT:
            return repr(value)
        unit = "characters" if isinstance(value, str) else "bytes"
        return f"{value[:_TEXT]!r}... ({len(value)} {unit})"
    if isinstance(value, (list, tuple, set, frozenset)):
        items = list(value) if not isinstance(value, (set, frozenset)) else sorted(value, key=repr)
        if depth >= 2:
            return f"<{type(value).__name__} of {len(items)} items>"
        open_, close = ("[", "]") if isinstance(value, list) else ("(", ")") if isinstance(value, tuple) else ("{", "}")
        shown = ", ".join(_short(x, depth + 1) for x in items[:_ITEMS])
        if len(items) <= _ITEMS:
            if isinstance(value, tuple) and len(items) == 1:
                shown += ","
            return f"{open_}{shown}{close}"
        return f"{open_}{shown}, ...{close} ({len(items)} items)"
    if isinstance(value, dict):
        if depth >= 2:
            return f"<map of {len(value)} entries>"
        pairs = list(value.items())
        shown = ", ".join(f"{_short(k, depth + 1)}: {_short(v, depth + 1)}" for k, v in pairs[:_ITEMS])
        return "{" + shown + "}" if len(pairs) <= _ITEMS else "{" + shown + f", ...}} ({len(pairs)} entries)"
    text = repr(value)
    return text if len(text) <= _TOTAL else text[:_TOTAL] + f"... ({len(text)} characters)"


def cap(text: str, limit: int = MAX_ERROR_CHARS) -> str:
    """`text`, or its first `limit` characters and a mark of how much was cut."""
    return text if len(text) <= limit else text[:limit] + f"... (cut: {len(text)} characters in all)"


def listing(names: Iterable[str], limit: int = 30) -> str:
    """'a, b, c' for at most `limit` names, then 'and N more'."""
    items = list(names)
    shown = ", ".join(items[:limit])
    return shown if len(items) <= limit else f"{shown} and {len(items) - limit} more"
