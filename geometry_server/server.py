"""The geometry server on Zenoh: a thin adapter that serves GeometryService requests on `cell/<c>/geometry/int`.

Every query and its reply also go out on `cell/<c>/geometry/audit`, and arm joint states during
motions on `cell/<c>/geometry/world`, so recordings hold the whole exchange. A request that does
not decode gets an error reply that says why; the server keeps serving.

Dispatch: zenoh's callback thread only decodes a query and hands it to the queue (lane) the service
names for it (GeometryService.lane): "quick" requests (describe, world, att, vol, near) have threads of
their own, each arm's INT/act one thread, coll `workers` threads and world changes two. So no request
computes on the callback thread, and a long coll or INT delays only requests of its own lane.
"""

from __future__ import annotations

import dataclasses
import logging
import threading
import time
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from concurrent.futures import wait as futures_wait
from typing import Any, Protocol

import zenoh

from bus import codec, keys
from bus.errors import DecodeError
from bus.messages import GeometryAudit, GeometryReply, GeometryRequest, WorldState
from bus.presence import declare_presence
from bus.session import Bus
from geometry_server.excerpt import cap, excerpt

log = logging.getLogger(__name__)

REPLY_FIELDS = {f.name for f in dataclasses.fields(GeometryReply)}


class Service(Protocol):
    """What the server needs of the in-process geometry service."""

    def handle(self, request: dict[str, Any]) -> dict[str, Any]: ...

    def lane(self, request: dict[str, Any]) -> str: ...

    def shutdown(self) -> None: ...


LANE_THREADS = {"quick": 2, "change": 2}
"""Threads per lane; each arm's lane has one (its requests take the arm's lock in turn), coll has `workers`."""
SHUTDOWN_DRAIN_S = 1.0
"""At shutdown, how long queued requests may still be answered (with an error, the service is stopping)."""


class GeometryServer:
    """Serves one cell's geometry queries; `setup()` declares, `shutdown()` undeclares."""

    def __init__(self, bus: Bus, service: Service, *, workers: int = 2, name: str = "server",
                 clock_ns: Callable[[], int] = time.time_ns) -> None:
        self._bus = bus
        self._service = service
        self._workers = workers
        self._name = name
        self._clock_ns = clock_ns
        self._key = keys.geometry_int(bus.cell)
        self._reply_key = zenoh.KeyExpr(self._key)  # parsed and checked once, not on every reply
        self._audit_key = keys.geometry_audit(bus.cell)
        self._world_key = keys.geometry_world(bus.cell)
        self._lanes: dict[str, ThreadPoolExecutor] = {}
        self._pending: set[Future] = set()
        self._closed = False
        self._hurry = threading.Event()
        self._queryable: zenoh.Queryable | None = None
        self._token: zenoh.LivelinessToken | None = None
        self._lock = threading.Lock()
        self.served = 0
        self.bad = 0

    def setup(self) -> GeometryServer:
        """Declare the queryable, then presence (the readiness signal)."""
        # indirect (zenoh's default): _on_query runs on a helper thread, so even decoding a large payload
        # keeps off the network thread.
        self._queryable = self._bus.session.declare_queryable(
            self._key, zenoh.handlers.Callback(self._on_query, indirect=True), complete=True)
        self._token = declare_presence(self._bus.session, self._bus.cell, "geometry", self._name)
        self._bus.watch_link(f"geometry {self._name}")  # a lost router is logged, not silent
        return self

    def publish_world(self, state: Any) -> None:
        """Publish a world state (a WorldState or a map with its fields) on the world key."""
        if not isinstance(state, WorldState):
            state = codec.to_message(codec.message_type(WorldState), dict(state), self._world_key)
        self._bus.put(self._world_key, state, reliable=False)  # a stale joint state is worth less than a late one

    def _on_query(self, query: zenoh.Query) -> None:
        received_ns = self._clock_ns()
        try:
            request = self._decode(query)
        except DecodeError as exc:
            with self._lock:
                self.bad += 1
            log.warning("%s", cap(str(exc)))
            self._reply(query, {"ok": False, "error": str(exc)}, {"undecodable": True}, received_ns)
            return
        pool = self._lane(self._service.lane(request))
        if pool is None:
            return  # shutting down: the query is dropped, its client hears no server
        fut = pool.submit(self._serve, query, request, received_ns)
        with self._lock:
            self._pending.add(fut)
        fut.add_done_callback(self._done)

    def _lane(self, name: str) -> ThreadPoolExecutor | None:
        with self._lock:
            if self._closed:
                return None
            pool = self._lanes.get(name)
            if pool is None:
                threads = 1 if name.startswith("arm:") else self._workers if name == "coll" else LANE_THREADS.get(name, 1)
                pool = self._lanes[name] = ThreadPoolExecutor(threads, thread_name_prefix=f"geometry-{name}")
            return pool

    def _done(self, fut: Future) -> None:
        with self._lock:
            self._pending.discard(fut)

    def _decode(self, query: zenoh.Query) -> dict[str, Any]:
        payload = query.payload  # each access builds a new ZBytes object: read it once
        if payload is None:
            raise DecodeError(self._key, "", "the query has no payload (expected a GeometryRequest)")
        env = codec.decode(self._key, payload.to_bytes(), str(query.encoding))
        if not isinstance(env.message, GeometryRequest):
            raise DecodeError(self._key, env.type_name, "expected a GeometryRequest/1")
        return env.data()

    def _serve(self, query: zenoh.Query, request: dict[str, Any], received_ns: int) -> None:
        try:
            reply = self._service.handle(dict(request, args=list(request.get("args", ()))))
        except Exception as exc:  # the server outlives any single bad request
            log.exception("request %s failed", excerpt(request))
            reply = {"ok": False, "error": f"internal error: {type(exc).__name__}: {exc}"}
        self._reply(query, reply, request, received_ns)

    def _reply(self, query: zenoh.Query, reply: dict[str, Any], request: dict[str, Any], received_ns: int) -> None:
        fields = {k: v for k, v in reply.items() if k in REPLY_FIELDS and k != "extra"}
        if fields.get("error"):  # every error path ends here: quote at most a short, marked excerpt of the input
            fields["error"] = cap(str(fields["error"]))
            fields["reason"] = cap(str(fields.get("reason", "")))
        extra = {k: v for k, v in reply.items() if k not in REPLY_FIELDS}
        fields.setdefault("ok", False)
        fields["facts"] = tuple(fields.get("facts", ()))
        message = GeometryReply(**fields, extra=extra)
        try:
            query.reply(self._reply_key, self._bus.encode(self._key, message),
                        encoding=codec.zenoh_encoding(GeometryReply))
        except zenoh.ZError as exc:
            log.warning("could not reply to a query on %s: %s", self._key, exc)
        finally:
            query.drop()
        done_ns = self._clock_ns()
        with self._lock:
            self.served += 1
        # msgpack packs the nested lists and tuples itself; the codec's hook turns numpy values into lists.
        audit = GeometryAudit(request=request, reply=codec_data(message),
                              served_ns=done_ns, duration_ns=done_ns - received_ns)
        self._bus.put(self._audit_key, audit)

    def hurry(self) -> None:
        """End a graceful shutdown's wait now (a second signal, a SIGTERM): give up what is in progress."""
        self._hurry.set()

    def shutdown(self, graceful_s: float = 0.0) -> None:
        """Stop serving. With graceful_s > 0 (a Ctrl-C) no new query is taken and the requests in progress
        (a motion under way) get up to graceful_s to finish and reply; then, and at once without it (a
        SIGTERM), the service gives up what is still in progress (computations and waits end within
        ~50 ms, a motion stops where the arm is), queued requests get SHUTDOWN_DRAIN_S to be answered
        (with an error), the rest are dropped."""
        if self._token is not None:
            self._token.undeclare()
            self._token = None
        if graceful_s > 0:
            if self._queryable is not None:
                self._queryable.undeclare()
                self._queryable = None
            with self._lock:
                pending = list(self._pending)
            deadline = time.monotonic() + graceful_s
            while pending and not self._hurry.is_set() and time.monotonic() < deadline:
                pending = list(futures_wait(pending, timeout=0.05).not_done)
        self._service.shutdown()
        if self._queryable is not None:
            self._queryable.undeclare()
            self._queryable = None
        with self._lock:
            self._closed = True
            pending, lanes = list(self._pending), list(self._lanes.values())
            self._lanes = {}
        futures_wait(pending, timeout=SHUTDOWN_DRAIN_S)
        for pool in lanes:
            pool.shutdown(wait=True, cancel_futures=True)


def codec_data(message: Any) -> dict[str, Any]:
    """A message's fields as a plain map."""
    return {f.name: getattr(message, f.name) for f in dataclasses.fields(message)}
