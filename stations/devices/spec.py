"""Reading a device's table of the cell config: the tags it names, the constants, the times."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from stations.plc.tags import TagSpec
from bus.tomlreader import Reader

_KINDS = {"bool": "digital", "real": "analog", "text": "text"}


def tag_ref(r: Reader, table: Mapping[str, Any], key: str, field: str, tags: Mapping[str, TagSpec], station: str,
            io: str, kind: str, required: bool) -> str | None:
    """The tag a device's `field` names, which must be an `io` tag of type `kind`; None when optional and absent."""
    what = f"{_KINDS[kind]} {'output' if io == 'out' else 'input'}"
    if field not in table:
        if required:
            raise r.fail(f"{key}.{field}", f"missing (the {what} tag)")
        return None
    t = r.string(table[field], f"{key}.{field}")
    spec = tags.get(t)
    if spec is None:
        raise r.fail(f"{key}.{field}", f"no tag {t!r} in stations.{station}.tags")
    if spec.io != io or spec.type != kind:
        raise r.fail(f"{key}.{field}", f"{t} must be a {what} (it is a {_KINDS[spec.type]} {spec.io}put)")
    return t


def symbol(r: Reader, value: Any, key: str) -> str:
    """A constant of the cell (a symbol of the geometry server's world: k1, slot3, fix1, leaf1)."""
    text = r.string(value, key)
    if not (text[:1].islower() and text.replace("_", "").isalnum()):
        raise r.fail(key, f"expected a constant (a lower-case letter, then letters, digits or _), got {text!r}")
    return text


def symbols(r: Reader, value: Any, key: str) -> tuple[str, ...]:
    """A list of constants."""
    return tuple(symbol(r, v, f"{key}[{i}]") for i, v in enumerate(r.strings(value, key)))


def times(r: Reader, table: Mapping[str, Any], key: str, travel_default: float | None, timeout_default: float,
          ) -> tuple[float, float]:
    """travel_ms (simulated; required when travel_default is None) and timeout_ms, longer than the travel."""
    travel = r.number(table.get("travel_ms", travel_default), f"{key}.travel_ms", positive=True)
    timeout = r.number(table.get("timeout_ms", max(timeout_default, 4 * travel)), f"{key}.timeout_ms", positive=True)
    if timeout <= travel:
        raise r.fail(f"{key}.timeout_ms", f"must be longer than travel_ms ({travel:g}), got {timeout:g}")
    return travel, timeout
