"""Request fields of the geometry service: one small validator each, saying what is wrong and where."""

from __future__ import annotations

import math
import re
from typing import Any

from geometry_server.config import CellConfig
from geometry_server.excerpt import excerpt
from geometry_server.smp import QueryError

IDENT_RE = re.compile(r"[a-z][A-Za-z0-9_]*")
NAME_RE = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_./-]*")
MAX_NAME_CHARS = 64  # a body name or a constant a request may introduce (it then appears in every fact about it)


def number(req: dict, field: str, default: float, *, minimum: float | None = None, maximum: float | None = None,
           bound: str = "") -> float:
    """A finite number (at least `minimum`, at most `maximum`: the config key `bound`), or `default` when absent."""
    v = req.get(field, default)
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise QueryError(f"{field!r} must be a finite number, got {excerpt(v)}")
    if minimum is not None and v < minimum:
        raise QueryError(f"{field!r} must be at least {minimum:g}, got {excerpt(v)}")
    if maximum is not None and v > maximum:
        raise QueryError(f"{field!r} must be at most {maximum:g}{f' ({bound})' if bound else ''}, got {excerpt(v)}")
    return float(v)


def count(req: dict, field: str, default: int | None, *, maximum: int | None = None, bound: str = "") -> int | None:
    """A whole number >= 0 (at most `maximum`: the config key `bound`), or `default` when absent."""
    v = req.get(field, default)
    if v is None:
        return None
    if isinstance(v, bool) or not isinstance(v, int) or v < 0:
        raise QueryError(f"{field!r} must be a whole number >= 0, got {excerpt(v)}")
    if maximum is not None and v > maximum:
        raise QueryError(f"{field!r} must be at most {maximum}{f' ({bound})' if bound else ''}, got {v}")
    return v


def flag(req: dict, field: str, default: bool) -> bool:
    """true or false, or `default` when absent."""
    v = req.get(field, default)
    if not isinstance(v, bool):
        raise QueryError(f"{field!r} must be true or false, got {excerpt(v)}")
    return v


def numbers(req: dict, field: str, n: int | None, *, positive: bool = False, what: str = "") -> list[float]:
    """A list of `n` finite numbers (any length when n is None), > 0 with `positive`."""
    v = req.get(field)
    count = f"{n} numbers" if n is not None else "a list of numbers"
    desc = f"{count}: {what}" if what else count
    if not isinstance(v, (list, tuple)) or (n is not None and len(v) != n) or not v:
        raise QueryError(f"{field!r} must be {desc}, got {excerpt(v)}")
    for i, x in enumerate(v):
        if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x):
            raise QueryError(f"{field!r}[{i}] must be a finite number, got {excerpt(x)}")
        if positive and not x > 0:
            raise QueryError(f"{field!r}[{i}] must be > 0, got {excerpt(x)}")
    return [float(x) for x in v]


MAX_ANGLE_DEG = 360.0


def pose(req: dict, field: str, config: CellConfig, *, relative: bool = False) -> list[float]:
    """x, y, z (m), roll, pitch, yaw (deg): 6 finite numbers, the position inside the cell's workspace (a pose
    relative to a parent: no farther than the workspace is wide), the angles within +-360 degrees."""
    v = numbers(req, field, 6, what="x, y, z (m), roll, pitch, yaw (deg)")
    lo, hi = config.workspace_min_m, config.workspace_max_m
    for i, axis in enumerate("xyz"):
        if relative:
            span = hi[i] - lo[i]
            if abs(v[i]) > span:
                raise QueryError(f"{field!r}[{i}] = {v[i]:g} m puts the body farther from its parent than the cell's "
                                 f"workspace is wide ({span:g} m along {axis})")
        elif not lo[i] <= v[i] <= hi[i]:
            raise QueryError(f"{field!r}[{i}] = {v[i]:g} m is outside the cell's workspace ({axis} from {lo[i]:g} to "
                             f"{hi[i]:g} m: cell.workspace_min_m, workspace_max_m)")
    for i in range(3, 6):
        if abs(v[i]) > MAX_ANGLE_DEG:
            raise QueryError(f"{field!r}[{i}] = {v[i]:g} degrees: an angle must be within +-{MAX_ANGLE_DEG:g}")
    return v


def size(req: dict, field: str, config: CellConfig) -> list[float]:
    """The dimensions of a shape (m): positive, none larger than the cell's workspace."""
    v = numbers(req, field, None, positive=True)
    largest = max(h - l for l, h in zip(config.workspace_min_m, config.workspace_max_m))
    for i, x in enumerate(v):
        if x > largest:
            raise QueryError(f"{field!r}[{i}] = {x:g} m is larger than the cell's workspace ({largest:g} m)")
    return v


def identifier(req: dict, field: str, default: str | None) -> str | None:
    """A constant (lowercase first letter), or `default` when absent."""
    v = req.get(field, default)
    if v is None or (v == "" and field == "symbol"):
        return None
    if not isinstance(v, str) or not IDENT_RE.fullmatch(v):
        raise QueryError(f"{field!r} must be a constant: a lowercase letter, then letters, digits or '_', got {excerpt(v)}")
    if len(v) > MAX_NAME_CHARS:
        raise QueryError(f"{field!r} must be at most {MAX_NAME_CHARS} characters, got {excerpt(v)}")
    return v


def name(req: dict, field: str) -> str | None:
    """A body name, or None when absent."""
    v = req.get(field)
    if v is None or v == "":
        return None
    if not isinstance(v, str) or not NAME_RE.fullmatch(v):
        raise QueryError(f"{field!r} must be a body name (letters, digits, '_', '.', '/', '-'), got {excerpt(v)}")
    if len(v) > MAX_NAME_CHARS:
        raise QueryError(f"{field!r} must be at most {MAX_NAME_CHARS} characters, got {excerpt(v)}")
    return v


def normalise(request: Any) -> dict:
    """The request as a plain map, with the bus message's `params` merged in."""
    if not isinstance(request, dict):
        raise QueryError(f"a request is a map with a 'kind', got {type(request).__name__}")
    req = dict(request)
    params = req.pop("params", None)
    if params is not None and not isinstance(params, dict):
        raise QueryError(f"'params' must be a map of extra request fields, got {excerpt(params)}")
    if isinstance(params, dict):  # the bus message carries extra fields under params
        for k, v in params.items():
            req.setdefault(k, v)
    return req


def args_of(req: dict) -> list[str]:
    """The predicate's arguments: a list of constants."""
    args = req.get("args", [])
    if not isinstance(args, (list, tuple)) or not all(isinstance(a, str) for a in args):
        raise QueryError(f"'args' must be a list of constants (strings), got {excerpt(args)}")
    return list(args)
