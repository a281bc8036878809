"""A station's PLC on a fake clock with a fake geometry server: device models tested scan by scan."""

from __future__ import annotations

from concurrent.futures import Future
from dataclasses import dataclass, field

from bus.messages import GeometryReply, GeometryRequest
from bus.paths import DEFAULT_CELL_CONFIG
from stations.clock import FakeClock
from stations.config import load_stations_config
from stations.devices import build_devices
from stations.plc.field import Catalog, Field, read_catalog
from stations.plc.scan import Plc
from stations.plc.world import WorldView

MS = 1_000_000
CONFIG = load_stations_config(DEFAULT_CELL_CONFIG)
CATALOG = read_catalog(DEFAULT_CELL_CONFIG)


@dataclass
class FakeGeometry:
    """The few facts of the geometry server's world the devices read, changed by attach/detach as the server does.

    `held = True` keeps the answers to world changes back until `release()` (readings of the world still
    come at once); `refuse[child] = reason` refuses attaching or
    detaching that body; every request is kept in `requests`.
    """

    att: set[tuple[str, str]] = field(default_factory=set)
    at: dict[str, str | None] = field(default_factory=dict)
    classes: dict[str, str] = field(default_factory=dict)
    refuse: dict[str, str] = field(default_factory=dict)
    held: bool = False
    requests: list[GeometryRequest] = field(default_factory=list)
    waiting: list[tuple[Future, GeometryReply]] = field(default_factory=list)
    version: int = 0
    arms: tuple[str, ...] = ("k1", "k2")
    on_change: object = None
    """Called after every change, as the PLC's process hears of one on the audit key."""

    def ask(self, request: GeometryRequest, timeout_s: float) -> Future:
        self.requests.append(request)
        fut: Future = Future()
        fut.set_running_or_notify_cancel()
        reply = self._handle(request.kind, dict(request.params))
        if self.held and request.kind != "world":
            self.waiting.append((fut, reply))
        else:
            fut.set_result(reply)
        return fut

    def release(self) -> None:
        waiting, self.waiting = self.waiting, []
        for fut, reply in waiting:
            fut.set_result(reply)

    def kinds(self) -> list[str]:
        return [r.kind for r in self.requests if r.kind != "world"]

    def last(self) -> GeometryRequest:
        """The last request that was not a reading of the world."""
        return [r for r in self.requests if r.kind != "world"][-1]

    def tool(self, arm: str) -> str | None:
        return next((c for p, c in self.att if p == arm), None)

    def _handle(self, kind: str, p: dict) -> GeometryReply:
        if kind == "world":
            bodies = {s: {"symbol": s, "class": c} for s, c in self.classes.items()}
            world = {"version": self.version, "arms": {a: {"tool": self.tool(a)} for a in self.arms},
                     "bodies": bodies, "at": dict(self.at)}
            return GeometryReply(True, tuple(f"att({a},{b})" for a, b in sorted(self.att)), extra={"world": world})
        child = p.get("child")
        if child in self.refuse:
            return GeometryReply(False, error=self.refuse[child])
        if kind in ("attach", "detach"):
            old = next((a for a, b in self.att if b == child), None)
            self.att.discard((old, child))
            new = p.get("parent") if kind == "attach" else p.get("to")
            if new is not None:
                self.att.add((new, child))
            self.version += 1
            if self.on_change is not None:
                self.on_change()
            return GeometryReply(True, (f"att({new},{child})",) if new else ())
        return GeometryReply(True)


@dataclass
class Rig:
    plc: Plc
    clock: FakeClock
    geometry: FakeGeometry
    field: Field
    published: list[tuple[str, object]]
    subscribers: dict[str, list]
    next_ns: int = 0

    def scan(self, n: int = 1) -> None:
        for _ in range(n):
            self.next_ns = self.plc.cycle(self.next_ns)

    def until(self, fut: Future, max_scans: int = 2000):
        """Scan until `fut` is done; its result (or its exception raised)."""
        for _ in range(max_scans):
            if fut.done():
                return fut.result(0)
            self.scan()
        raise AssertionError(f"not done after {max_scans} scans; running {self.plc.snapshot().running}")

    def inputs(self) -> dict:
        return self.plc.snapshot().inputs

    def outputs(self) -> dict:
        return self.plc.snapshot().outputs

    def deliver(self, key_end: str, message: object) -> None:
        for k, callbacks in self.subscribers.items():
            if k.endswith(key_end):
                for cb in callbacks:
                    cb(message)


def rig(station: str, geometry: FakeGeometry | None = None, *, speed: float = 10.0,
        catalog: Catalog = CATALOG) -> Rig:
    """The station's PLC from the default cell config, its devices on a fake geometry server."""
    cfg = CONFIG.station(station).plc
    clock = FakeClock(speed=speed)
    geo = geometry or FakeGeometry()
    published: list[tuple[str, object]] = []
    subscribers: dict[str, list] = {}
    world = WorldView(geo.ask, clock_ns=clock.monotonic_ns)
    geo.on_change = world.changed
    f = Field(station, "test", world, geo.ask, lambda key, m, latest=True: published.append((key, m)),
              lambda key, cb: subscribers.setdefault(key, []).append(cb), catalog, clock.monotonic_ns)
    plc = Plc(cfg, clock, build_devices(cfg.devices, cfg.tags, f), on_scan=lambda snap: world.tick(), sensors=world)
    for d in plc.devices.values():
        d.setup()
    r = Rig(plc, clock, geo, f, published, subscribers)
    r.scan(2)      # the first reading of the world has come
    return r
