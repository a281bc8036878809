"""A PLC's view of the geometry server's world: what is attached to what, where each arm is, which tool it carries.

The geometry server is the one geometric truth, so the PLC's sensors that look at the world (a slot's
occupancy, a fixture's part sensor, a gripper's "over a fixture") are read from it: `WorldView` keeps
the answer of the server's `world` request (its `at` map, its tools, its `att` facts) as one immutable
`WorldFacts`, replaced whole, so device models read it on the scan thread without a lock.

It asks again when something may have changed — `changed()` (the PLC's process calls it for every
world-changing request it sees on the audit key), `refresh()` (a device or an interlock wants a
reading newer than now), and at least every `every_s` — one request at a time, sent from the scan
thread by `tick()`, never waited on. `refresh()` returns a ticket; `fresh(ticket)` tells when a
reading asked for after it has arrived (or the asking failed: then `available` is False).
"""

from __future__ import annotations

import logging
import re
import threading
import time
from collections.abc import Callable, Mapping
from concurrent.futures import Future
from dataclasses import dataclass, field
from typing import Any

from bus.messages import GeometryReply, GeometryRequest

log = logging.getLogger(__name__)

CHANGES = ("act", "attach", "detach", "add_body", "move_body", "set_q")
"""Request kinds that change the world (the others only read it)."""

_ATT = re.compile(r"^att\(([a-z][A-Za-z0-9_]*),([a-z][A-Za-z0-9_]*)\)$")


@dataclass(frozen=True, slots=True)
class WorldFacts:
    """One reading of the world, in symbols: the direct attachments (parent, child), arms' places and tools."""

    version: int = -1
    att: frozenset[tuple[str, str]] = frozenset()
    at: Mapping[str, str | None] = field(default_factory=dict)
    tools: Mapping[str, str | None] = field(default_factory=dict)
    classes: Mapping[str, str] = field(default_factory=dict)      # movable symbol -> class (gripper, part, carrier)

    def children(self, parent: str) -> list[str]:
        """What is directly attached to `parent`, sorted."""
        return sorted(c for p, c in self.att if p == parent)

    def parent(self, child: str) -> str | None:
        for p, c in self.att:
            if c == child:
                return p
        return None

    def subtree(self, root: str) -> list[str]:
        """Everything attached to `root`, directly or through others (root itself excluded), sorted."""
        out: set[str] = set()
        todo = [root]
        while todo:
            for c in self.children(todo.pop()):
                if c not in out:
                    out.add(c)
                    todo.append(c)
        return sorted(out)

    def place_of(self, arm: str) -> str | None:
        """Where the arm is (the target of its last motion, the server's `at`), if anywhere named."""
        return self.at.get(arm)

    def tool_of(self, arm: str) -> str | None:
        """The tool locked on the arm's flange, if any."""
        return self.tools.get(arm)

    def class_of(self, symbol: str) -> str:
        return self.classes.get(symbol, "")


def facts_of(reply: GeometryReply) -> WorldFacts:
    """The WorldFacts of a `world` reply (ValueError when it is not one)."""
    world = reply.extra.get("world") if isinstance(reply.extra, dict) else None
    if not reply.ok or not isinstance(world, dict):
        raise ValueError(reply.error or reply.reason or "the reply has no world")
    bodies: dict[str, Any] = world.get("bodies", {}) or {}

    def symbol(body: str | None) -> str | None:
        if body is None:
            return None
        b = bodies.get(body)
        return (b.get("symbol") or body) if isinstance(b, dict) else body

    att = set()
    for text in reply.facts:
        m = _ATT.match(text)
        if m:
            att.add((m[1], m[2]))
    arms = world.get("arms", {}) or {}
    tools = {a: symbol(v.get("tool")) for a, v in arms.items() if isinstance(v, dict)}
    classes = {b["symbol"]: b.get("class") or "" for b in bodies.values() if isinstance(b, dict) and b.get("symbol")}
    return WorldFacts(int(world.get("version", 0)), frozenset(att), dict(world.get("at", {}) or {}), tools, classes)


class WorldView:
    """The latest WorldFacts, kept by asking the geometry server (see the module doc)."""

    def __init__(self, ask: Callable[[GeometryRequest, float], Future], *, timeout_s: float = 2.0,
                 every_s: float = 2.0, clock_ns: Callable[[], int] = time.monotonic_ns) -> None:
        self._ask = ask
        self._timeout_s = timeout_s
        self._every_ns = int(every_s * 1e9)
        self._clock_ns = clock_ns
        self._lock = threading.Lock()
        self.facts = WorldFacts()
        self.available = False
        self._wanted = True
        self._inflight = False
        self._sent = 0
        self._completed = 0
        self._last_sent_ns: int | None = None
        self.asked = 0

    def changed(self) -> None:
        """Something in the world may have changed: read it again soon (any thread)."""
        with self._lock:
            self._wanted = True

    def refresh(self) -> int:
        """Read the world again; the ticket for fresh()."""
        with self._lock:
            self._wanted = True
            return self._sent + 1

    def fresh(self, ticket: int) -> bool:
        """Whether a reading sent at or after the ticket has come back (or failed)."""
        return self._completed >= ticket

    def tick(self) -> None:
        """Send the next request if one is wanted or due and none is in flight (the scan thread calls this)."""
        now = self._clock_ns()
        with self._lock:
            if self._last_sent_ns is None or now - self._last_sent_ns >= self._every_ns:
                self._wanted = True
            if not self._wanted or self._inflight:
                return
            self._wanted = False
            self._inflight = True
            self._sent += 1
            n = self._sent
            self._last_sent_ns = now
        self.asked += 1
        try:
            fut = self._ask(GeometryRequest("world"), self._timeout_s)
        except Exception as exc:  # noqa: BLE001 - the bus is closing: no reading this time
            self._done(n, None, exc)
            return
        fut.add_done_callback(lambda f: self._done(n, f, None))

    def _done(self, n: int, fut: Future | None, exc: BaseException | None) -> None:
        facts = None
        try:
            if exc is None and fut is not None:
                facts = facts_of(fut.result())
        except Exception as e:  # noqa: BLE001 - no server, a time-out, a bad reply: the view stays as it was
            exc = e
        with self._lock:
            if facts is not None and facts.version >= self.facts.version:
                self.facts = facts
            if facts is not None and not self.available:
                log.info("the geometry server's world is readable (version %d)", facts.version)
            elif facts is None and self.available:
                log.warning("cannot read the geometry server's world: %s", exc)
            self.available = facts is not None
            self._completed = n
            self._inflight = False


class StaticWorld:
    """A WorldView that never asks: fixed facts (tests, a PLC without a geometry server)."""

    def __init__(self, facts: WorldFacts | None = None) -> None:
        self.facts = facts or WorldFacts()
        self.available = facts is not None

    def changed(self) -> None:
        pass

    def refresh(self) -> int:
        return 0

    def fresh(self, ticket: int) -> bool:
        return True

    def tick(self) -> None:
        pass

