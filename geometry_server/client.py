"""Asking the geometry server over Zenoh; imports only the bus (no OMPL, pinocchio or FCL), so agents can use it."""

from __future__ import annotations

import logging
import threading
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


class GeometryUnavailable(BusError):
    """No geometry server answered on the cell's INT key."""

    def __init__(self, key: str) -> None:
        self.key = key
        super().__init__(f"no geometry server answers on {key} (is `geobdi geometry` running in this cell?)")


class GeometryClient:
    """Sends GeometryRequests to `cell/<c>/geometry/int` and returns GeometryReplies, blocking or as futures."""

    def __init__(self, bus: Bus, requester: str = "") -> None:
        self._bus = bus
        self._key = keys.geometry_int(bus.cell)
        self._requester = requester
        self._queriers: dict[float, zenoh.Querier] = {}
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
                    q = self._bus.session.declare_querier(self._key, target=zenoh.QueryTarget.BEST_MATCHING,
                                                          timeout=timeout_s)
                    self._queriers[timeout_s] = q
        return q

    def close(self) -> None:
        """Undeclare the queriers (closing the session does it too)."""
        with self._lock:
            queriers, self._queriers = list(self._queriers.values()), {}
        for q in queriers:
            try:
                q.undeclare()
            except zenoh.ZError:
                pass  # the session is already closed

    def __enter__(self) -> GeometryClient:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def ask_async(self, request: GeometryRequest, timeout_s: float | None = None) -> Future[GeometryReply]:
        """Send `request`; the future resolves to the reply, or fails with GeometryUnavailable/BusTimeout.

        The future is completed on zenoh's network thread, so callbacks added to it run there: keep
        them short (wake the agent's loop, set an event) and never block in them on another query.
        """
        if timeout_s is None:
            timeout_s = ACT_TIMEOUT_S if request.kind == "act" else DEFAULT_TIMEOUT_S
        if self._requester and not request.requester:
            request = GeometryRequest(request.kind, request.pred, request.args, self._requester, request.params)
        fut: Future[GeometryReply] = Future()
        fut.set_running_or_notify_cancel()
        lock = threading.Lock()
        key = self._key

        def on_reply(reply: zenoh.Reply) -> None:
            with lock:
                if fut.done():
                    return
                try:
                    fut.set_result(_reply_message(key, reply, timeout_s))
                except BusError as exc:
                    fut.set_exception(exc)

        def on_done() -> None:
            with lock:
                if not fut.done():
                    fut.set_exception(GeometryUnavailable(key))

        payload = self._bus.encode(key, request)
        # indirect=False: run on zenoh's network thread; the default hop through a helper thread costs
        # ~1.5 ms per reply. on_reply only decodes and resolves the future, so it never blocks that thread.
        self._querier(timeout_s).get(zenoh.handlers.Callback(on_reply, on_done, indirect=False), payload=payload,
                                     encoding=codec.zenoh_encoding(request))
        return fut

    def ask(self, request: GeometryRequest, timeout_s: float | None = None) -> GeometryReply:
        """Send `request` and wait for the reply on this thread (no callback hop: ~0.2 ms less than a future)."""
        if timeout_s is None:
            timeout_s = ACT_TIMEOUT_S if request.kind == "act" else DEFAULT_TIMEOUT_S
        if self._requester and not request.requester:
            request = GeometryRequest(request.kind, request.pred, request.args, self._requester, request.params)
        key = self._key
        replies = self._querier(timeout_s).get(payload=self._bus.encode(key, request),
                                               encoding=codec.zenoh_encoding(request))
        for reply in replies:
            return _reply_message(key, reply, timeout_s)
        raise GeometryUnavailable(key)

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
