"""Request fields of the geometry service: one small validator each, saying what is wrong and where."""

from __future__ import annotations

import math
import re
from typing import Any

from geometry_server.smp import QueryError

IDENT_RE = re.compile(r"[a-z][A-Za-z0-9_]*")
NAME_RE = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_./-]*")


def number(req: dict, field: str, default: float, *, minimum: float | None = None, maximum: float | None = None,
           bound: str = "") -> float:
    """A finite number (at least `minimum`, at most `maximum`: the config key `bound`), or `default` when absent."""
    v = req.get(field, default)
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise QueryError(f"{field!r} must be a finite number, got {v!r}")
    if minimum is not None and v < minimum:
        raise QueryError(f"{field!r} must be at least {minimum:g}, got {v!r}")
    if maximum is not None and v > maximum:
        raise QueryError(f"{field!r} must be at most {maximum:g}{f' ({bound})' if bound else ''}, got {v!r}")
    return float(v)


def count(req: dict, field: str, default: int | None, *, maximum: int | None = None, bound: str = "") -> int | None:
    """A whole number >= 0 (at most `maximum`: the config key `bound`), or `default` when absent."""
    v = req.get(field, default)
    if v is None:
        return None
    if isinstance(v, bool) or not isinstance(v, int) or v < 0:
        raise QueryError(f"{field!r} must be a whole number >= 0, got {v!r}")
    if maximum is not None and v > maximum:
        raise QueryError(f"{field!r} must be at most {maximum}{f' ({bound})' if bound else ''}, got {v}")
    return v


def flag(req: dict, field: str, default: bool) -> bool:
    """true or false, or `default` when absent."""
    v = req.get(field, default)
    if not isinstance(v, bool):
        raise QueryError(f"{field!r} must be true or false, got {v!r}")
    return v


def numbers(req: dict, field: str, n: int | None, *, positive: bool = False, what: str = "") -> list[float]:
    """A list of `n` finite numbers (any length when n is None), > 0 with `positive`."""
    v = req.get(field)
    count = f"{n} numbers" if n is not None else "a list of numbers"
    desc = f"{count}: {what}" if what else count
    if not isinstance(v, (list, tuple)) or (n is not None and len(v) != n) or not v:
        raise QueryError(f"{field!r} must be {desc}, got {v!r}")
    for i, x in enumerate(v):
        if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x):
            raise QueryError(f"{field!r}[{i}] must be a finite number, got {x!r}")
        if positive and not x > 0:
            raise QueryError(f"{field!r}[{i}] must be > 0, got {x!r}")
    return [float(x) for x in v]


def identifier(req: dict, field: str, default: str | None) -> str | None:
    """A constant (lowercase first letter), or `default` when absent."""
    v = req.get(field, default)
    if v is None or (v == "" and field == "symbol"):
        return None
    if not isinstance(v, str) or not IDENT_RE.fullmatch(v):
        raise QueryError(f"{field!r} must be a constant: a lowercase letter, then letters, digits or '_', got {v!r}")
    return v


def name(req: dict, field: str) -> str | None:
    """A body name, or None when absent."""
    v = req.get(field)
    if v is None or v == "":
        return None
    if not isinstance(v, str) or not NAME_RE.fullmatch(v):
        raise QueryError(f"{field!r} must be a body name (letters, digits, '_', '.', '/', '-'), got {v!r}")
    return v


def normalise(request: Any) -> dict:
    """The request as a plain map, with the bus message's `params` merged in."""
    if not isinstance(request, dict):
        raise QueryError(f"a request is a map with a 'kind', got {type(request).__name__}")
    req = dict(request)
    params = req.pop("params", None)
    if params is not None and not isinstance(params, dict):
        raise QueryError(f"'params' must be a map of extra request fields, got {params!r}")
    if isinstance(params, dict):  # the bus message carries extra fields under params
        for k, v in params.items():
            req.setdefault(k, v)
    return req


def args_of(req: dict) -> list[str]:
    """The predicate's arguments: a list of constants."""
    args = req.get("args", [])
    if not isinstance(args, (list, tuple)) or not all(isinstance(a, str) for a in args):
        raise QueryError(f"'args' must be a list of constants (strings), got {args!r}")
    return list(args)
