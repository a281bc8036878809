"""What a PLC's device models may use beyond their own signals: the world, the geometry server, the bus, time.

The PLC's process builds one `Field` on its bus session (stations.plc.process); tests build one on
fakes. Everything here returns at once: a geometry request is a Future (completed on the bus's thread:
a device looks at it in a later scan), publishing only queues, a subscription's callback only stores.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping
from concurrent.futures import Future
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from bus.messages import GeometryReply, GeometryRequest
from stations.plc.world import StaticWorld, WorldView
from bus.tomlreader import read_toml

GEOMETRY_TIMEOUT_S = 10.0
"""A device's world change (attach, detach) that the server has not answered in this long fails the command."""


@dataclass(frozen=True, slots=True)
class Catalog:
    """What the cell config says of its bodies, by symbol: their catalog type (ball, spring, pneumatic) and EPC."""

    types: Mapping[str, str] = field(default_factory=dict)
    epcs: Mapping[str, str] = field(default_factory=dict)


def read_catalog(path: str | Path) -> Catalog:
    """The types and EPCs of the bodies of a cell config (`[bodies.NAME]` with `type`, `symbol`, `epc`)."""
    data = read_toml(Path(path))
    types, epcs = {}, {}
    bodies = data.get("bodies", {})
    for name, b in bodies.items() if isinstance(bodies, dict) else ():
        if not isinstance(b, dict):
            continue
        sym = b.get("symbol", name)
        if isinstance(b.get("type"), str):
            types[sym] = b["type"]
        if isinstance(b.get("epc"), str):
            epcs[sym] = b["epc"]
    return Catalog(types, epcs)


def _no_geometry(request: GeometryRequest, timeout_s: float) -> Future:
    fut: Future = Future()
    fut.set_running_or_notify_cancel()
    fut.set_exception(RuntimeError("this PLC has no geometry server"))
    return fut


@dataclass
class Field:
    """The device models' world beyond the I/O image."""

    station: str
    cell: str = "test"
    world: WorldView | StaticWorld = field(default_factory=StaticWorld)
    ask: Callable[[GeometryRequest, float], Future] = _no_geometry
    publish: Callable[[str, Any, bool], None] = lambda key, message, latest=True: None
    """publish(key, message, latest): queue a message for the bus; `latest` keeps only the newest per key."""
    subscribe: Callable[[str, Callable[[Any], None]], None] = lambda key, callback: None
    """subscribe(key, callback): callback(message) for every decoded message on key (on the bus's thread)."""
    catalog: Catalog = field(default_factory=Catalog)
    now_ns: Callable[[], int] = time.monotonic_ns
    """Real time (republishing levels now and then); simulated time comes with each scan."""

    def geometry(self, kind: str, **params: Any) -> Future:
        """A world-change request to the geometry server (attach, detach, ...); a Future of its GeometryReply."""
        return self.ask(GeometryRequest(kind, requester=f"{self.station}-plc", params=params), GEOMETRY_TIMEOUT_S)


def reply_problem(fut: Future) -> str | None:
    """None when a geometry request's future holds a good reply; else what went wrong, in one line."""
    try:
        reply: GeometryReply = fut.result()
    except Exception as exc:  # noqa: BLE001 - no server, a time-out: the device reports it as its fault
        return str(exc) or type(exc).__name__
    if reply.error:
        return reply.error
    if not reply.ok:
        return reply.reason or "refused"
    return None
