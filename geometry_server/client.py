"""Asking the geometry server over Zenoh; imports only the bus (no OMPL, pinocchio or FCL), so agents can use it.

Every request gets a `request_id` (`<requester>-<uuid4 hex>`, unless it has one). A fresh client's
request waits until the querier has a route to a server's queryable, for at most ROUTE_WAIT_S after the
client began (CLIENT_ROUTE_WAIT_S in client mode, where the router tells the route in ~0.5 ms): a
fresh peer-mode session learns that route a few milliseconds after it opens, and a query sent before
goes nowhere. Later, a client that has no route fails at once with GeometryUnavailable. When a query ends with no reply although a route was there (the server or the router went
away with it: Zenoh then ends the query at once), the client waits for the route to come back (a
restarted server, a standby taking over, the router reconnecting) and sends the same request again,
with the same id, at most MAX_ATTEMPTS times in all and within the request's one overall timeout. The
server runs a world-changing request once per id and answers a repeat with its first reply
(`extra.replayed`); the client adds `extra.retries`, the number of re-sends, so a caller knows what
happened.
"""

from __future__ import annotations

import dataclasses
import logging
import threading
import time
import uuid
from collections.abc import Callable
from concurrent.futures import Future
from typing import Any

import zenoh

from bus import codec, keys
from bus.errors import BusError, BusTimeout, DecodeError
from bus.messages import GeometryReply, GeometryRequest
from bus.session import Bus

log = logging.getLogger(__name__)

DEFAULT_TIMEOUT_S = 30.0
ACT_TIMEOUT_S = 120.0
MAX_ATTEMPTS = 4       # one send and up to three re-sends of a request whose reply was lost
ROUTE_WAIT_S = 2.0     # the longest a send waits for a route to a server (a peer needs ~1-5 ms after opening);
CLIENT_ROUTE_WAIT_S = 0.25  # the same in client mode, where the router tells the route in ~0.5 ms;
                       # also how long a re-send waits to see a lost server's route go before it just re-sends


class GeometryUnavailable(BusError):
    """No geometry server answered on the cell's INT key."""

    def __init__(self, key: str, attempts: int = 1) -> None:
        self.key = key
        self.attempts = attempts
        tried = f" after {attempts} attempts with the same request id" if attempts > 1 else ""
        super().__init__(f"no geometry server answers on {key}{tried} (is `geobdi geometry` running in this cell?)")


class _Route:
    """Whether a server's queryable is reachable (the querier's matching status) and how often that changed,
    kept by a matching listener, so a sender waits for a change instead of polling."""

    def __init__(self) -> None:
        self._cond = threading.Condition()
        self.matching = False
        self.changes = 0
        self.listener: zenoh.MatchingListener | None = None
        self.declared_at = time.monotonic()   # when the matching listener was declared

    def on_status(self, status: zenoh.MatchingStatus) -> None:
        with self._cond:
            self.matching = status.matching
            self.changes += 1
            self._cond.notify_all()

    def initial(self, matching: bool) -> None:
        with self._cond:
            if self.changes == 0:  # a notification that came first is newer than what was read
                self.matching = matching
                self._cond.notify_all()

    def wait(self, predicate: Callable[[], bool], timeout_s: float) -> bool:
        """Wait (at most timeout_s) until predicate() holds; returns whether it does."""
        with self._cond:
            return self._cond.wait_for(predicate, timeout=max(0.0, timeout_s))


class GeometryClient:
    """Sends GeometryRequests to `cell/<c>/geometry/int` and returns GeometryReplies, blocking or as futures."""

    def __init__(self, bus: Bus, requester: str = "") -> None:
        self._bus = bus
        self._key = keys.geometry_int(bus.cell)
        self._requester = requester
        self._queriers: dict[float, zenoh.Querier] = {}
        self._route = _Route()
        self._lock = threading.Lock()

    def _querier(self, timeout_s: float) -> zenoh.Querier:
        """The querier for one timeout (a querier fixes its timeout), declared on first use.

        A declared querier resolves the key once; `session.get` does it on every call (measured here:
        37 us a call instead of 50 us in a loop, 105-115 us instead of 125 us right after idling)."""
        q = self._queriers.get(timeout_s)
        if q is None:
            with self._lock:
                q = self._queriers.get(timeout_s)
                if q is None:
                    if not self._queriers:  # the first use: from now on a lost router is logged
                        self._bus.watch_link(f"geometry client {self._requester or 'anonymous'}")
                    q = self._bus.session.declare_querier(self._key, target=zenoh.QueryTarget.BEST_MATCHING,
                                                          timeout=timeout_s)
                    if self._route.listener is None:  # every querier of the key has the same matching status
                        self._route.declared_at = time.monotonic()
                        self._route.listener = q.declare_matching_listener(self._route.on_status)
                        self._route.initial(q.matching_status.matching)
                    self._queriers[timeout_s] = q
        return q

    def close(self) -> None:
        """Undeclare the queriers (closing the session does it too)."""
        with self._lock:
            queriers, self._queriers = list(self._queriers.values()), {}
            listener, self._route.listener = self._route.listener, None
        for entity in ([listener] if listener is not None else []) + queriers:
            try:
                entity.undeclare()
            except zenoh.ZError:
                pass  # the session is already closed

    def __enter__(self) -> GeometryClient:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _stamp(self, request: GeometryRequest) -> GeometryRequest:
        """The request with this client's requester and a fresh request id where it has none."""
        requester = request.requester or self._requester
        if requester == request.requester and request.request_id:
            return request
        return dataclasses.replace(request, requester=requester,
                                   request_id=request.request_id or f"{requester or 'client'}-{uuid.uuid4().hex}")

    def ask_async(self, request: GeometryRequest, timeout_s: float | None = None) -> Future[GeometryReply]:
        """Send `request`; the future resolves to the reply, or fails with GeometryUnavailable/BusTimeout.

        The future is completed on zenoh's network thread (or, after a lost reply, on a helper thread),
        so callbacks added to it run there: keep them short (wake the agent's loop, set an event) and
        never block in them on another query. This call itself never waits.
        """
        if timeout_s is None:
            timeout_s = ACT_TIMEOUT_S if request.kind == "act" else DEFAULT_TIMEOUT_S
        request = self._stamp(request)
        deadline = time.monotonic() + timeout_s
        fut: Future[GeometryReply] = Future()
        fut.set_running_or_notify_cancel()
        querier = self._querier(timeout_s)
        if not self._route.matching:
            # No route known yet (a fresh peer, or no server): wait for one off the caller's thread.
            threading.Thread(target=self._resolve, args=(fut, request, deadline, timeout_s, 0, None), daemon=True,
                             name="geometry-route").start()
            return fut
        lock = threading.Lock()
        key = self._key
        seen = self._route.changes
        answered = [False]

        def on_reply(reply: zenoh.Reply) -> None:
            with lock:
                if fut.done():
                    return
                answered[0] = True
                try:
                    fut.set_result(_reply_message(key, reply, timeout_s))
                except BusError as exc:
                    fut.set_exception(exc)

        def on_done() -> None:
            with lock:
                if fut.done() or answered[0]:
                    return
            # Lost with the server or the router: re-send from a helper thread (never block zenoh's).
            threading.Thread(target=self._resolve, args=(fut, request, deadline, timeout_s, 1, seen), daemon=True,
                             name="geometry-retry").start()

        payload = self._bus.encode(key, request)
        # indirect=False: run on zenoh's network thread; the default hop through a helper thread costs
        # ~1.5 ms per reply. on_reply only decodes and resolves the future, so it never blocks that thread.
        querier.get(zenoh.handlers.Callback(on_reply, on_done, indirect=False), payload=payload,
                    encoding=codec.zenoh_encoding(request))
        return fut

    def _resolve(self, fut: Future[GeometryReply], request: GeometryRequest, deadline: float, timeout_s: float,
                 attempt: int, seen: int | None) -> None:
        try:
            fut.set_result(self._attempts(request, deadline, timeout_s, attempt, seen, querier=False))
        except BaseException as exc:  # the future's owner gets every failure
            fut.set_exception(exc)

    def ask(self, request: GeometryRequest, timeout_s: float | None = None) -> GeometryReply:
        """Send `request` and wait for the reply on this thread (no callback hop: ~0.2 ms less than a future)."""
        if timeout_s is None:
            timeout_s = ACT_TIMEOUT_S if request.kind == "act" else DEFAULT_TIMEOUT_S
        request = self._stamp(request)
        deadline = time.monotonic() + timeout_s
        self._querier(timeout_s)  # declares the route listener on first use
        return self._attempts(request, deadline, timeout_s, 0, None, querier=True)

    def _attempts(self, request: GeometryRequest, deadline: float, timeout_s: float, attempt: int,
                  seen: int | None, *, querier: bool) -> GeometryReply:
        """Send until a reply comes, a lost reply has been re-sent MAX_ATTEMPTS times, or time runs out.

        `seen`: the route's change count when the previous (lost) send went out, None before the first
        send; `querier`: the first send may use the declared querier of `timeout_s`."""
        route = self._route
        key = self._key
        while True:
            if seen is not None:
                # Re-sending: give the lost route ROUTE_WAIT_S to show that it went, then wait for it to be back.
                changes = seen
                route.wait(lambda: route.changes > changes, min(ROUTE_WAIT_S, deadline - time.monotonic()))
                if not route.wait(lambda: route.matching, deadline - time.monotonic()):
                    raise GeometryUnavailable(key, attempt)
                log.info("re-sending request %s (%s) after a lost reply, attempt %d", request.request_id,
                         request.kind, attempt + 1)
            elif not route.matching:
                # Zenoh routes a query only to queryables it knows: with none known, nothing would answer.
                # Only a fresh client waits (its session learns routes just after it opens): one that has
                # had no route for ROUTE_WAIT_S knows there is no server now, and fails at once.
                fresh_s = ROUTE_WAIT_S if getattr(self._bus, "mode", "client") == "peer" else CLIENT_ROUTE_WAIT_S
                window = route.declared_at + fresh_s - time.monotonic()
                if not route.wait(lambda: route.matching, min(window, deadline - time.monotonic())):
                    raise GeometryUnavailable(key, attempt + 1)
                querier = False  # time went by: the querier's fixed timeout would overrun the deadline
            matched = route.matching
            seen = route.changes
            left = deadline - time.monotonic()
            if left <= 0:
                raise BusTimeout(f"the geometry server's reply on {key}", timeout_s)
            payload = self._bus.encode(key, request)
            encoding = codec.zenoh_encoding(request)
            if attempt == 0 and querier:
                replies = self._querier(timeout_s).get(payload=payload, encoding=encoding)
            else:  # a one-off timeout: not worth a declared querier each
                replies = self._bus.session.get(key, payload=payload, encoding=encoding, timeout=left,
                                                target=zenoh.QueryTarget.BEST_MATCHING)
            for reply in replies:
                message = _reply_message(key, reply, timeout_s)
                if attempt:
                    message = dataclasses.replace(message, extra={**message.extra, "retries": attempt})
                return message
            attempt += 1
            if not matched or attempt >= MAX_ATTEMPTS:
                raise GeometryUnavailable(key, attempt)

    def query(self, pred: str, *args: str, act: bool = False, **params: Any) -> GeometryReply:
        """INT(pred, args) (or act, with act=True)."""
        return self.ask(GeometryRequest("act" if act else "int", pred, tuple(args), self._requester, params))


def _reply_message(key: str, reply: zenoh.Reply, timeout_s: float) -> GeometryReply:
    """The GeometryReply in a zenoh reply, or the BusError that says why there is none."""
    sample = reply.ok  # each access builds a new Sample object: read it once
    if sample is None:
        err = reply.err.payload.to_bytes().decode(errors="replace") if reply.err else "error"
        if "timeout" in err.lower():
            raise BusTimeout(f"the geometry server's reply on {key}", timeout_s)
        raise BusError(f"{key}: {err}")
    env = codec.decode(key, sample.payload.to_bytes(), str(sample.encoding))
    if not isinstance(env.message, GeometryReply):
        raise DecodeError(key, env.type_name, "expected a GeometryReply")
    return env.message
