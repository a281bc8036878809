"""Handing the cell's geometry over to a standby: the active server publishes its world, a standby follows it.

The active server publishes a GeometryState on `cell/<c>/geometry/state` (BLOCK: a standby must not miss
one) when it starts and after every world-changing request, and confirms it reached the router (one
round trip) before that request's reply goes out, and
answers queries there with the latest one (so a standby started later has it at once). Both ends use
their claim session (geometry_server.election) for it, so states and claims travel in one order. A standby
(`geobdi geometry --standby`) keeps the latest state, declares presence `geometry-standby/<zid>` once it
has one, and when the server's presence `geometry/server` goes it claims the role (geometry_server.election;
several standbys: one wins, the others go on standing by), waiting for the old server's claim to go
(a server that stops finishes its requests in progress first), asks for the state once more (a stopping
server goes on answering until its successor serves: a put can be missed, that answer not), loads it
and only then serves.
A motion in flight when the active server died is lost with it: the standby's world is the one after
the last completed change, and a retry of that act plans again from there.
"""

from __future__ import annotations

import logging
import threading
import time
from typing import Any

import zenoh

from bus import codec, keys
from bus.errors import BusError, DecodeError
from bus.messages import GeometryState
from bus.presence import PresenceWatch, alive, declare_presence
from bus.session import Bus
from geometry_server import state as world_state
from geometry_server.idempotency import CARRIED_IN_STATE, ReplyCache

log = logging.getLogger(__name__)

STATE_WAIT_S = 10.0      # a standby waits this long for the running server's state before it gives up
FLUSH_TIMEOUT_S = 2.0    # the round trip after each state (answered by the router in well under 1 ms)
HANDOVER_WAIT_S = 10.0   # a stopping server answers state queries this long at most, until its successor serves
STANDBY_ROLE = "geometry-standby"
SERVER = ("geometry", "server")


class NoState(BusError):
    """The running geometry server published no state a standby can load."""

    def __init__(self, key: str, why: str) -> None:
        self.key = key
        self.why = why
        super().__init__(f"cannot stand by: {why} (on {key})")


class StatePublisher:
    """The active server's side: publish the world after every change, answer queries with the latest."""

    def __init__(self, bus: Bus, service: Any, cache: ReplyCache, *, name: str = "server", zid: str = "",
                 seq: int = 0, router: bool = False) -> None:
        self._bus = bus
        self._service = service
        self._cache = cache
        self._name = name
        self._zid = zid
        self._seq = seq
        self._router = router
        self._key = keys.geometry_state(bus.cell)
        self._flush_key = keys.geometry_claim(bus.cell, zid or "none")
        self._reply_key = zenoh.KeyExpr(self._key)
        self._latest: bytes | None = None
        self._lock = threading.Lock()
        self._queryable: zenoh.Queryable | None = None

    def setup(self) -> StatePublisher:
        """Publish the state as it is now and start answering state queries."""
        self.publish()
        self._queryable = self._bus.session.declare_queryable(self._key, self._on_query, complete=True)
        return self

    def publish(self) -> GeometryState:
        """Capture the world and the latest replies and publish them (one at a time, so seq follows capture order)."""
        with self._lock:
            self._seq += 1
            msg = GeometryState(server=self._name, zid=self._zid, seq=self._seq, **world_state.capture(self._service),
                                replies=self._cache.recent(CARRIED_IN_STATE), router=self._router)
            self._bus.put(self._key, msg)
            # A query reply carries no _seq of the put stream (seq 0), so the stream's numbering stays gapless.
            self._latest = codec.encode(msg, stamp_ns=time.time_ns(), seq=0)
            self._flush()
        return msg

    def _flush(self) -> None:
        """A round trip through the router on this session (~0.1 ms): when it returns, the router has the state
        and has passed it on to the standbys, so a reply sent after it never tells of a change a standby lacks,
        and a claim released after it goes after the last state. (A liveliness query: this session declares no
        liveliness subscriber, so the router answers it, not the session itself.)"""
        try:
            for _ in self._bus.session.liveliness().get(self._flush_key, timeout=FLUSH_TIMEOUT_S):
                pass
        except zenoh.ZError as exc:
            log.warning("could not confirm the state publication on %s: %s", self._key, exc)

    def _on_query(self, query: zenoh.Query) -> None:
        latest = self._latest
        try:
            if latest is not None:
                query.reply(self._reply_key, latest, encoding=codec.zenoh_encoding(GeometryState))
        except zenoh.ZError as exc:
            log.warning("could not answer a state query on %s: %s", self._key, exc)
        finally:
            query.drop()

    def linger(self, session: zenoh.Session, cell: str, timeout_s: float = HANDOVER_WAIT_S) -> bool:
        """After the claim is released: go on answering state queries until a standby that was there serves
        (presence geometry/server), at most timeout_s; True when one did (or none was there).

        The taking-over standby asks for the state once it holds the claim: that answer is the last state
        for sure, while a put of it can be missed (seen here about once in 40 stops under load)."""
        if not any(role == STANDBY_ROLE for role, _ in alive(session, cell)):
            return True
        watch = PresenceWatch(session, cell).setup()
        try:
            watch.wait_for([SERVER], timeout_s)
            return True
        except BusError:
            log.warning("no standby took over within %g s", timeout_s)
            return False
        finally:
            watch.shutdown()

    def shutdown(self) -> None:
        """Stop answering state queries."""
        if self._queryable is not None:
            self._queryable.undeclare()
            self._queryable = None


class StateFollower:
    """A standby's side: the latest GeometryState seen (by seq), from the stream and from one query at start."""

    def __init__(self, session: zenoh.Session, cell: str, on_state: Any = None) -> None:
        self._session = session
        self._key = keys.geometry_state(cell)
        self._on_state = on_state
        self._latest: GeometryState | None = None
        self._lock = threading.Lock()
        self._sub: zenoh.Subscriber | None = None

    def setup(self) -> StateFollower:
        """Subscribe, then ask the running server for its latest state (whichever is newer is kept)."""
        # indirect=False: taken on the network thread, in order with what else comes in on the session, so a
        # state that arrived before the stopping server's claim went is in latest() once that is seen (a
        # helper thread, zenoh's default, could still hold it).
        self._sub = self._session.declare_subscriber(self._key, zenoh.handlers.Callback(self._on_sample, indirect=False))
        self._session.get(self._key, zenoh.handlers.Callback(self._on_reply, indirect=False), timeout=STATE_WAIT_S)
        return self

    def latest(self) -> GeometryState | None:
        """The newest state seen, or None."""
        with self._lock:
            return self._latest

    def refresh(self, timeout_s: float = STATE_WAIT_S) -> GeometryState | None:
        """Ask the state queryable (a stopping server answers until its successor serves); the newest state."""
        for reply in self._session.get(self._key, timeout=timeout_s):
            self._on_reply(reply)
        return self.latest()

    def _on_sample(self, sample: zenoh.Sample) -> None:
        self._take(sample)

    def _on_reply(self, reply: zenoh.Reply) -> None:
        sample = reply.ok
        if sample is not None:
            self._take(sample)

    def _take(self, sample: zenoh.Sample) -> None:
        try:
            env = codec.decode(self._key, sample.payload.to_bytes(), str(sample.encoding))
        except DecodeError as exc:
            log.warning("%s", exc)
            return
        if not isinstance(env.message, GeometryState):
            log.warning("%s: expected a GeometryState/1, got %s", self._key, env.type_name)
            return
        with self._lock:
            if self._latest is not None and env.message.seq <= self._latest.seq:
                return
            self._latest = env.message
        if self._on_state is not None:
            self._on_state()

    def shutdown(self) -> None:
        """Stop following."""
        if self._sub is not None:
            self._sub.undeclare()
            self._sub = None


class Standby:
    """Waits, following the active server's state, until it is gone; `run()` returns the state to load."""

    def __init__(self, session: zenoh.Session, state_session: zenoh.Session, cell: str, zid: str) -> None:
        """`state_session`: the claim session (geometry_server.election.open_claim_session). The states come in on
        it, in order with the claim tokens' changes, so the last state of a stopping server is here before
        its claim is seen to go."""
        self._session = session
        self._cell = cell
        self._zid = zid
        self._wake = threading.Event()
        self._stop = threading.Event()
        self._follower = StateFollower(state_session, cell, on_state=self._wake.set)
        self._watch = PresenceWatch(session, cell, on_change=self._wake.set)
        self._token: zenoh.LivelinessToken | None = None
        self._server_at_start = False

    def setup(self) -> Standby:
        """Start following the state and the presence."""
        # Asked before the watch exists: a session with a liveliness subscriber answers liveliness
        # queries from its own, lagging view (see geometry_server.election).
        self._server_at_start = SERVER in alive(self._session, self._cell)
        self._watch.setup()
        self._follower.setup()
        return self

    def stop(self) -> None:
        """Make run() return None (from a signal handler)."""
        self._stop.set()
        self._wake.set()

    def run(self) -> GeometryState | None:
        """Block until the active server is gone and a state of it is here: that state; None when stopped.

        The standby presence is declared once a state is here (a readiness signal for whoever started it)."""
        key = keys.geometry_state(self._cell)
        if self._server_at_start:
            # The watch's history comes in on its own time: wait until it shows the server, or
            # "gone" below would be read from a watch that has not caught up yet.
            try:
                self._watch.wait_for([SERVER], STATE_WAIT_S)
            except BusError:
                pass  # it went in the meantime
        announced = False
        state_deadline: float | None = None
        while not self._stop.is_set():
            state = self._follower.latest()
            server_here = SERVER in self._watch.present()
            if state is not None and state.router:
                raise NoState(key, f"the running geometry server ({state.zid}) is also the cell's router, so nothing "
                                   f"could reach a standby once it stops; start `geobdi router` and connect both to it")
            if state is not None and not announced:
                self._token = declare_presence(self._session, self._cell, STANDBY_ROLE, self._zid)
                announced = True
                log.info("standing by for the geometry server %s (state %d)", state.zid, state.seq)
            if state is not None and not server_here:
                return state
            timeout_s = None
            if state is None and server_here:
                # The running server answers state queries at once: STATE_WAIT_S is plenty.
                if state_deadline is None:
                    state_deadline = time.monotonic() + STATE_WAIT_S
                timeout_s = state_deadline - time.monotonic()
                if timeout_s <= 0:
                    raise NoState(key, f"the running geometry server published no state within {STATE_WAIT_S:g} s")
            self._wait_wake(timeout_s)
        return None

    def latest(self) -> GeometryState | None:
        """The newest state of the active server seen so far."""
        return self._follower.latest()

    def final_state(self) -> GeometryState | None:
        """Once this standby holds the claim: the stopping server's last state (asked of it), else the newest seen."""
        return self._follower.refresh()

    def wait_for_server(self, timeout_s: float) -> bool:
        """After a lost claim: wait until the winner serves (its presence is up); False if it never came."""
        deadline = time.monotonic() + timeout_s
        while not self._stop.is_set():
            if SERVER in self._watch.present():
                return True
            left = deadline - time.monotonic()
            if left <= 0:
                return False
            self._wait_wake(left)
        return False

    def _wait_wake(self, timeout_s: float | None) -> bool:
        woke = self._wake.wait(timeout_s)
        self._wake.clear()
        return woke

    def withdraw(self) -> None:
        """Undeclare the standby presence (taking over, or stopping)."""
        if self._token is not None:
            self._token.undeclare()
            self._token = None

    def shutdown(self) -> None:
        """Stop following."""
        self.withdraw()
        self._watch.shutdown()
        self._follower.shutdown()
