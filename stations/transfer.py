"""The linear transfer system: a conveyor that carries the pallet carrier between the stop gates of the stations.

Equipment without an agent, a process of its own (`geobdi transfer`). Configured in the cell config:

    [stations.transfer]            # the transfer system (not a station: it has no agent)
    carrier = "pc"                 # the body it carries (a symbol of the geometry server)
    axis = "y"                     # the line runs along this axis of the world
    speed_m_s = 0.5                # conveyor speed, simulated time
    update_hz = 10                 # how often the carrier's pose goes to the geometry server while it moves
    [stations.transfer.stops]      # each stop gate's position along the axis, m
    ws1 = -0.70

The stations command it through their PLCs (stations.devices.transfer_stop): each stop publishes a
`TransferStop/1` (`call`: the pallet is wanted here; `release`: its gate lets the pallet go). The
conveyor serves the first call whose stop is not where the pallet stands, once the pallet may leave
— it stands between stops, or the gate of its stop is released — and carries it there at
`speed_m_s`, putting it at its new place in the geometry server's world as it goes (`move_body`,
so arms plan around the pallet where it is, and whatever stands on it moves with it). It publishes
its `TransferState/1` on `cell/<c>/transfer/state` on every change and every second (and answers
queries there with the state now). A move the
geometry server refuses (an arm's motion in the way) holds the pallet where it was and is tried again.
A stop whose station has gone silent for `STALE_S` counts as neither calling nor releasing.

`Conveyor` is the logic (time and the geometry injected, stepped by `tick()`); `TransferProcess`
is the bus adapter.
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable, Mapping
from concurrent.futures import Future
from dataclasses import dataclass, field
from typing import Any

import zenoh

from bus import codec, keys
from bus.errors import DecodeError
from bus.messages import GeometryReply, GeometryRequest, TransferState, TransferStop
from bus.presence import declare_presence
from bus.session import Bus
from stations.clock import Clock
from stations.outbox import Outbox
from stations.plc.field import reply_problem
from bus.tomlreader import Reader

log = logging.getLogger(__name__)

ROLE = "transfer"
AXES = ("x", "y", "z")
STALE_S = 5.0
PUBLISH_EVERY_S = 1.0
TICK_S = 0.02
ARRIVED_M = 1e-4


@dataclass(frozen=True, slots=True)
class TransferConfig:
    """The transfer line of a cell."""

    stops: Mapping[str, float]
    carrier: str = "pc"
    axis: str = "y"
    speed_m_s: float = 0.5
    update_hz: float = 10.0

    def stop_at(self, position: float) -> str:
        """The stop at this position ('' between stops)."""
        for name, p in self.stops.items():
            if abs(p - position) <= 1e-3:
                return name
        return ""


def parse_transfer(r: Reader, table: Any, key: str) -> TransferConfig:
    """`[stations.transfer]` of the cell config."""
    t = r.table(table, key, ["carrier", "axis", "speed_m_s", "update_hz", "stops"])
    stops = {}
    for name, v in r.table(t.get("stops"), f"{key}.stops").items():
        if not (name[:1].islower() and name.replace("_", "").isalnum()):
            raise r.fail(f"{key}.stops.{name}", "a stop is named for its station: a lower-case letter, then letters, "
                                                "digits or _")
        stops[name] = r.number(v, f"{key}.stops.{name}")
    if not stops:
        raise r.fail(f"{key}.stops", "no stops (e.g. ws1 = -0.70)")
    carrier = r.string(t.get("carrier", "pc"), f"{key}.carrier")
    axis = r.choice(t.get("axis", "y"), f"{key}.axis", AXES)
    speed = r.number(t.get("speed_m_s", 0.5), f"{key}.speed_m_s", positive=True)
    hz = r.number(t.get("update_hz", 10.0), f"{key}.update_hz", minimum=1.0, maximum=100.0)
    return TransferConfig(stops, carrier, axis, speed, hz)


@dataclass
class _Level:
    call: bool = False
    release: bool = False
    seen_ns: int = 0
    called_ns: int = 0


@dataclass
class _Trip:
    target: str
    start_m: float
    end_m: float
    start_sim_ns: int


class Conveyor:
    """The transfer line's logic. `move(position_m)` puts the carrier there in the world (a Future of the reply)."""

    def __init__(self, config: TransferConfig, clock: Clock, move: Callable[[float], Future]) -> None:
        self.config = config
        self._clock = clock
        self._move = move
        self.position_m: float | None = None      # None until the world said where the carrier is
        self.at = ""
        self._levels: dict[str, _Level] = {}
        self._trip: _Trip | None = None
        self._pending: Future | None = None
        self._pending_m = 0.0
        self._last_update_ns = 0
        self.blocked = ""
        self.moves = 0

    def place(self, position_m: float) -> None:
        """Where the carrier is at start (from the geometry server's world)."""
        self.position_m = position_m
        self.at = self.config.stop_at(position_m)
        self.blocked = ""

    def on_stop(self, message: TransferStop) -> None:
        """A station's stop levels (any thread; applied at the next tick)."""
        if message.stop not in self.config.stops:
            log.warning("transfer: a stop %r the line does not have (stops: %s)", message.stop,
                        ", ".join(self.config.stops))
            return
        now = self._clock.monotonic_ns()
        lv = self._levels.setdefault(message.stop, _Level())
        if message.call and not lv.call:
            lv.called_ns = now
        lv.call, lv.release, lv.seen_ns = message.call, message.release, now

    def _live(self) -> dict[str, _Level]:
        now = self._clock.monotonic_ns()
        return {s: lv for s, lv in self._levels.items() if now - lv.seen_ns <= STALE_S * 1e9}

    def calls(self) -> list[str]:
        live = self._live()
        return sorted((s for s, lv in live.items() if lv.call), key=lambda s: live[s].called_ns)

    def released(self) -> list[str]:
        return sorted(s for s, lv in self._live().items() if lv.release)

    @property
    def moving(self) -> bool:
        return self._trip is not None

    def tick(self) -> None:
        """One step: take a move's answer, start a trip, advance the one under way."""
        if self.position_m is None:
            return
        sim = self._clock.sim_ns()
        if self._pending is not None:
            if not self._pending.done():
                return
            problem = reply_problem(self._pending)
            self._pending = None
            if problem is None:
                self.position_m = self._pending_m
                self.blocked = ""
            else:
                if self.blocked != problem:
                    log.warning("transfer: the geometry server refused to move %s: %s", self.config.carrier, problem)
                self.blocked = problem
                if self._trip is not None:   # held where it was: the trip goes on from there
                    self._trip = _Trip(self._trip.target, self.position_m, self._trip.end_m, sim)
                return
            trip = self._trip
            if trip is not None and abs(self.position_m - trip.end_m) <= ARRIVED_M:
                self._trip = None
                self.at = trip.target
                log.info("transfer: %s arrived at %s", self.config.carrier, trip.target)
                return
        if self._trip is None:
            self._depart(sim)
            return
        trip = self._trip
        span = trip.end_m - trip.start_m
        travelled = self.config.speed_m_s * (sim - trip.start_sim_ns) / 1e9
        arrived = travelled >= abs(span)
        now = self._clock.monotonic_ns()
        if arrived or now - self._last_update_ns >= 1e9 / self.config.update_hz:
            self._last_update_ns = now
            target = trip.end_m if arrived else trip.start_m + travelled * (1 if span > 0 else -1)
            self._send(target)

    def _depart(self, sim: int) -> None:
        for stop in self.calls():
            if stop == self.at:
                continue
            if self.at and self.at not in self.released():
                return   # its gate holds the pallet
            log.info("transfer: %s leaves %s for %s", self.config.carrier, self.at or "the line", stop)
            self._trip = _Trip(stop, self.position_m, self.config.stops[stop], sim)
            self.at = ""
            self._last_update_ns = 0
            return

    def _send(self, position_m: float) -> None:
        self._pending_m = position_m
        self.moves += 1
        self._pending = self._move(position_m)

    def state(self) -> TransferState:
        trip = self._trip
        return TransferState(self.config.carrier, self.at, round(self.position_m or 0.0, 4), trip is not None,
                             trip.target if trip else "", tuple(self.released()), tuple(self.calls()),
                             self.blocked if self.position_m is not None else "waiting for the geometry server")


@dataclass
class TransferProcess:
    """The transfer system on the bus: stop levels in, the carrier's moves to the geometry server, its state out."""

    bus: Bus
    config: TransferConfig
    clock: Clock
    ask: Callable[[GeometryRequest, float], Future]
    name: str = "transfer"
    conveyor: Conveyor = field(init=False)

    def __post_init__(self) -> None:
        self.conveyor = Conveyor(self.config, self.clock, self._move)
        self._outbox = Outbox(self.bus.put, "transfer")
        self._sub: zenoh.Subscriber | None = None
        self._queryable: zenoh.Queryable | None = None
        self._token: zenoh.LivelinessToken | None = None
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._pose: list[float] | None = None       # the carrier's world pose: x, y, z, roll, pitch, yaw
        self._asking: Future | None = None
        self._last: TransferState | None = None
        self._last_pub_ns = 0

    def _move(self, position_m: float) -> Future:
        assert self._pose is not None
        pose = list(self._pose)
        pose[AXES.index(self.config.axis)] = position_m
        return self.ask(GeometryRequest("move_body", requester=self.name,
                                        params={"body": self.config.carrier, "pose": pose}), 10.0)

    def _on_stop(self, sample: zenoh.Sample) -> None:
        try:
            env = codec.decode(str(sample.key_expr), sample.payload.to_bytes(), str(sample.encoding))
        except DecodeError as exc:
            log.warning("transfer: %s", exc)
            return
        if isinstance(env.message, TransferStop):
            self.conveyor.on_stop(env.message)

    def _locate(self) -> None:
        """Ask the geometry server where the carrier is (until it answers)."""
        fut = self._asking
        if fut is None:
            self._asking = self.ask(GeometryRequest("world", requester=self.name), 2.0)
            return
        if not fut.done():
            return
        self._asking = None
        try:
            reply: GeometryReply = fut.result()
            body = reply.extra["world"]["bodies"][self._body_name(reply)]
            x, y, z = body["xyz"]
        except Exception as exc:  # noqa: BLE001 - no server yet, or a world without the carrier: ask again
            log.debug("transfer: cannot locate %s yet: %s", self.config.carrier, exc)
            return
        self._pose = [float(x), float(y), float(z), 0.0, 0.0, 0.0]
        self.conveyor.place(self._pose[AXES.index(self.config.axis)])
        log.info("transfer: %s is at %s on the line (%s)", self.config.carrier,
                 f"{self.conveyor.position_m:.3f} m", self.conveyor.at or "between stops")

    def _body_name(self, reply: GeometryReply) -> str:
        bodies = reply.extra["world"]["bodies"]
        if self.config.carrier in bodies:
            return self.config.carrier
        return next(n for n, b in bodies.items() if b.get("symbol") == self.config.carrier)

    def _run(self) -> None:
        key = keys.transfer_state(self.bus.cell)
        while not self._stop.wait(TICK_S):
            try:
                if self._pose is None:
                    self._locate()
                self.conveyor.tick()
                state = self.conveyor.state()
                now = self.clock.monotonic_ns()
                if state != self._last or now - self._last_pub_ns >= PUBLISH_EVERY_S * 1e9:
                    self._last, self._last_pub_ns = state, now
                    self._outbox.post(key, state)
            except Exception:  # noqa: BLE001 - the line keeps running; the bug is logged loudly
                log.exception("transfer: a tick failed")

    def setup(self) -> TransferProcess:
        """Subscribe to the stops, start the line, declare presence (role `transfer`)."""
        self._outbox.setup()
        self._sub = self.bus.session.declare_subscriber(keys.transfer(self.bus.cell, "stop/*"), self._on_stop)
        self._queryable = self.bus.session.declare_queryable(keys.transfer_state(self.bus.cell), self._on_query)
        self._thread = threading.Thread(target=self._run, name="transfer", daemon=True)
        self._thread.start()
        self._token = declare_presence(self.bus.session, self.bus.cell, ROLE, self.name)
        return self

    def _on_query(self, query: zenoh.Query) -> None:
        """`geobdi status` asks for the state now (between two publications)."""
        key = keys.transfer_state(self.bus.cell)
        state = self._last or self.conveyor.state()
        try:
            query.reply(key, self.bus.encode(key, state), encoding=codec.zenoh_encoding(state))
        except zenoh.ZError as exc:
            log.warning("transfer: could not answer a state query: %s", exc)
        finally:
            query.drop()

    def shutdown(self) -> None:
        for q in (self._queryable,):
            if q is not None:
                try:
                    q.undeclare()
                except zenoh.ZError:
                    pass
        if self._token is not None:
            try:
                self._token.undeclare()
            except zenoh.ZError:
                pass
        self._stop.set()
        if self._thread is not None:
            self._thread.join(2.0)
        if self._sub is not None:
            try:
                self._sub.undeclare()
            except zenoh.ZError:
                pass
        self._outbox.shutdown()
