"""The stations of a cell config: `[stations]` settings and one `[stations.NAME]` table per station.

    [stations]                        # settings for every station (each may be overridden per station)
    scan_period_ms = 10               # the PLC's fixed scan period (real time)
    watchdog_ms = 1000                # no heartbeat from the agent this long: outputs driven safe
    geometry_timeout_s = 5.0          # INT: no answer from the geometry server this long -> false, geometryUnavailable
    act_timeout_s = 120.0             # exec(): a motion's answer
    [stations.k1]
    program = "agents/k1.asl"         # default agents/<NAME>.asl beside the cell file
    [stations.k1.tags]                # the I/O image
    gripperClose = { io = "out", type = "bool", init = false, safe = "hold" }
    partInGripper = { io = "in", type = "bool" }
    [stations.k1.devices.gripper]     # a device model (stations/devices/)
    model = "actuator"
    ...
    [[stations.k1.interlocks]]
    name = "noDropInAir"
    output = "gripperClose"
    value = false
    when = ["partInGripper", "not overFixture"]

Read with tomllib into frozen dataclasses and validated at load: every error names the file and the
key path. This module reads only the `stations` table (and the file's location): it needs none of the
geometry server's heavy libraries.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from bus.errors import ConfigError
from stations.devices import MODELS
from stations.plc.config import DEFAULT_PUBLISH_EVERY_S, DEFAULT_SCAN_PERIOD_MS, DEFAULT_WATCHDOG_MS, PlcConfig
from stations.plc.interlocks import Interlock, parse_condition
from stations.plc.percepts import TRIPPED
from stations.plc.tags import TagSpec
from bus.tomlreader import Reader, read_toml, show
from stations.transfer import TransferConfig, parse_transfer

TRANSFER = "transfer"
"""`[stations.transfer]` configures the transfer system, equipment without an agent, not a station."""

_NAME = re.compile(r"^[a-z][A-Za-z0-9_]*$")
SETTINGS = {"scan_period_ms": DEFAULT_SCAN_PERIOD_MS, "watchdog_ms": DEFAULT_WATCHDOG_MS,
            "publish_every_s": DEFAULT_PUBLISH_EVERY_S, "geometry_timeout_s": 5.0, "act_timeout_s": 120.0}
STATION_KEYS = ("program", "tags", "devices", "interlocks", *SETTINGS)
TAG_KEYS = ("io", "type", "init", "safe", "deadband", "percept", "unit", "min", "max", "parse")
RESERVED_TAGS = (TRIPPED,)


@dataclass(frozen=True, slots=True)
class StationConfig:
    """One station: its agent's program, its PLC, its time-outs."""

    name: str
    program: Path
    plc: PlcConfig
    geometry_timeout_s: float = 5.0
    act_timeout_s: float = 120.0


@dataclass(frozen=True, slots=True)
class StationsConfig:
    """Every station a cell config declares, and its transfer line (`[stations.transfer]`, no agent)."""

    path: str
    stations: Mapping[str, StationConfig]
    transfer: TransferConfig | None = None

    def station(self, name: str) -> StationConfig:
        """The station called `name`, or a ConfigError naming the file and the stations it has."""
        try:
            return self.stations[name]
        except KeyError:
            raise ConfigError(self.path, f"stations.{name}",
                              f"no such station (declared: {', '.join(self.stations) or 'none'})") from None


def load_stations_config(path: str | Path) -> StationsConfig:
    """Read and validate the `stations` table of a cell config."""
    path = Path(path)
    return parse_stations_config(read_toml(path), str(path), path.parent)


def parse_stations_config(data: dict[str, Any], path: str, base_dir: Path) -> StationsConfig:
    r = Reader(path)
    table = r.table(data.get("stations", {}), "stations")
    defaults = dict(SETTINGS)
    for key, value in table.items():
        if key in SETTINGS:
            defaults[key] = _setting(r, key, value, f"stations.{key}")
    stations: dict[str, StationConfig] = {}
    transfer = None
    for name, value in table.items():
        if name in SETTINGS:
            continue
        if name == TRANSFER:
            transfer = parse_transfer(r, value, f"stations.{name}")
            continue
        key = f"stations.{name}"
        if not isinstance(value, dict):
            raise r.fail(key, f"unknown setting (expected one of: {', '.join(SETTINGS)}) or a station table, "
                              f"got {show(value)}")
        if not _NAME.match(name):
            raise r.fail(key, "a station name is an agent name: a lower-case letter, then letters, digits or _")
        stations[name] = _parse_station(r, name, value, key, defaults, base_dir)
    return StationsConfig(path, stations, transfer)


def _setting(r: Reader, name: str, value: Any, key: str) -> float:
    limits = {"scan_period_ms": (0.1, 10_000.0), "watchdog_ms": (1.0, 3_600_000.0), "publish_every_s": (0.01, 3600.0),
              "geometry_timeout_s": (0.01, 3600.0), "act_timeout_s": (0.01, 3600.0)}
    low, high = limits[name]
    return r.number(value, key, minimum=low, maximum=high)


def _parse_station(r: Reader, name: str, t: dict[str, Any], key: str, defaults: dict[str, float],
                   base_dir: Path) -> StationConfig:
    r.table(t, key, STATION_KEYS)
    s = dict(defaults)
    for k in SETTINGS:
        if k in t:
            s[k] = _setting(r, k, t[k], f"{key}.{k}")
    if s["watchdog_ms"] <= 2 * s["scan_period_ms"]:
        raise r.fail(f"{key}.watchdog_ms", f"must be more than two scan periods ({2 * s['scan_period_ms']:g} ms), "
                                           f"got {s['watchdog_ms']:g}")
    program = base_dir / r.string(t.get("program", f"agents/{name}.asl"), f"{key}.program")
    tags = _parse_tags(r, t.get("tags", {}), f"{key}.tags")
    devices = {}
    for dname, d in r.table(t.get("devices", {}), f"{key}.devices").items():
        dkey = f"{key}.devices.{dname}"
        if not _NAME.match(dname):
            raise r.fail(dkey, "a device name is a lower-case letter, then letters, digits or _")
        d = r.table(d, dkey)
        model = d.get("model")
        if model not in MODELS:
            raise r.fail(f"{dkey}.model", f"unknown device model {show(model)} (known: {', '.join(MODELS)})")
        devices[dname] = MODELS[model][0](r, d, dkey, name, dname, tags)
    interlocks = _parse_interlocks(r, t.get("interlocks", []), f"{key}.interlocks", tags)
    plc = PlcConfig(name, tags, devices, interlocks, s["scan_period_ms"], s["watchdog_ms"], s["publish_every_s"])
    return StationConfig(name, program, plc, s["geometry_timeout_s"], s["act_timeout_s"])


def _parse_tags(r: Reader, value: Any, key: str) -> dict[str, TagSpec]:
    tags: dict[str, TagSpec] = {}
    for name, t in r.table(value, key).items():
        tkey = f"{key}.{name}"
        if not _NAME.match(name):
            raise r.fail(tkey, "a tag name becomes a percept: a lower-case letter, then letters, digits or _")
        if name in RESERVED_TAGS:
            raise r.fail(tkey, f"{name} is reserved (the PLC's own percept)")
        t = r.table(t, tkey, TAG_KEYS)
        io = r.choice(t.get("io"), f"{tkey}.io", ("in", "out"))
        kind = r.choice(t.get("type", "bool"), f"{tkey}.type", ("bool", "real", "text"))
        lo = r.number(t.get("min", -math.inf), f"{tkey}.min") if "min" in t else -math.inf
        hi = r.number(t.get("max", math.inf), f"{tkey}.max") if "max" in t else math.inf
        if kind != "real" and ("min" in t or "max" in t or "deadband" in t or "unit" in t):
            raise r.fail(tkey, "min, max, deadband and unit are for analog (type = \"real\") tags")
        if kind != "text" and "parse" in t:
            raise r.fail(f"{tkey}.parse", "parse is for text (type = \"text\") tags")
        if lo > hi:
            raise r.fail(f"{tkey}.min", f"min {lo:g} is above max {hi:g}")

        def value_of(field: str, default: Any) -> Any:
            v = t.get(field, default)
            fkey = f"{tkey}.{field}"
            if kind == "bool":
                return r.boolean(v, fkey)
            if kind == "text":
                if not isinstance(v, str):
                    raise r.fail(fkey, f"expected a string, got {show(v)}")
                return v
            v = r.number(v, fkey)
            if not lo <= v <= hi:
                raise r.fail(fkey, f"{v:g} is outside min .. max ({lo:g} .. {hi:g})")
            return v

        init = value_of("init", False if kind == "bool" else "" if kind == "text" else max(lo, min(0.0, hi)))
        safe = None
        if "safe" in t:
            if io != "out":
                raise r.fail(f"{tkey}.safe", "only outputs have a safe value (inputs are the field's)")
            safe = None if t["safe"] == "hold" else value_of("safe", None)
        deadband = r.number(t.get("deadband", 0.0), f"{tkey}.deadband", minimum=0.0)
        percept = r.boolean(t.get("percept", io == "in"), f"{tkey}.percept")
        if percept and io == "out":
            raise r.fail(f"{tkey}.percept", "outputs are not perceived (the agent sets them)")
        unit = r.string(t["unit"], f"{tkey}.unit") if "unit" in t else ""
        parse = r.boolean(t.get("parse", False), f"{tkey}.parse")
        tags[name] = TagSpec(name, io, kind, init, safe, deadband, percept, unit, lo, hi, parse)
    return tags


def _parse_interlocks(r: Reader, value: Any, key: str, tags: Mapping[str, TagSpec]) -> tuple[Interlock, ...]:
    if not isinstance(value, list):
        raise r.fail(key, "expected an array of tables ([[stations.NAME.interlocks]])")
    out: list[Interlock] = []
    names: set[str] = set()
    for i, t in enumerate(value):
        ikey = f"{key}[{i}]"
        t = r.table(t, ikey, ["name", "output", "value", "when"])
        name = r.string(t.get("name"), f"{ikey}.name")
        if name in names:
            raise r.fail(f"{ikey}.name", f"a second interlock called {name!r}")
        names.add(name)
        output = r.string(t.get("output"), f"{ikey}.output")
        spec = tags.get(output)
        if spec is None or spec.io != "out":
            raise r.fail(f"{ikey}.output", f"{output!r} is not an output tag of this station")
        refused = None
        if "value" in t:
            refused = (r.boolean(t["value"], f"{ikey}.value") if spec.type == "bool"
                       else r.number(t["value"], f"{ikey}.value") if spec.type == "real"
                       else _text(r, t["value"], f"{ikey}.value"))
        conditions = []
        for j, text in enumerate(r.strings(t.get("when", []), f"{ikey}.when")):
            try:
                conditions.append(parse_condition(text, tags))
            except ValueError as exc:
                raise r.fail(f"{ikey}.when[{j}]", str(exc)) from None
        out.append(Interlock(name, output, refused, tuple(conditions)))
    return tuple(out)


def _text(r: Reader, value: Any, key: str) -> str:
    if not isinstance(value, str):
        raise r.fail(key, f"expected a string, got {show(value)}")
    return value
