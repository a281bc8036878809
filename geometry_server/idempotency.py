"""Idempotent world changes: a world-changing request repeated with the same `request_id` gets the first reply.

A client whose reply was lost (the server or the router restarted) cannot know whether the motion ran,
so it sends the request again with the same id; this layer makes that safe. It wraps the geometry
service (the server calls `handle`, `lane` and `shutdown` as on the service itself):

- a request of a kind in CACHED_KINDS with a non-empty `request_id` runs once; its reply is kept in a
  ReplyCache and a repeat gets that reply again, marked `replayed: true`, without running again;
- a repeat that arrives while the first is still running waits for the first's reply (at most
  REPEAT_WAIT_S);
- an id reused for a different request (another kind, predicate, arguments or parameters) is a bad
  request: an error reply, nothing runs;
- read-only kinds (int, facts, world, describe) and requests without an id pass straight through.

The cache is bounded by MAX_ENTRIES and MAX_AGE_S (oldest first out). The latest CARRIED_IN_STATE
entries (at most CARRIED_MAX_BYTES of them) travel in every GeometryState the server publishes, so a standby that takes over answers a
retry of an act the first server completed with the first server's reply.
"""

from __future__ import annotations

import hashlib
import json
import logging
import threading
import time
from collections import OrderedDict
from collections.abc import Callable
from concurrent.futures import Future
from concurrent.futures import TimeoutError as FutureTimeout
from dataclasses import dataclass
from typing import Any

import msgpack

log = logging.getLogger(__name__)

CACHED_KINDS = frozenset({"act", "attach", "detach", "add_body", "move_body", "set_q"})
MAX_ENTRIES = 256          # replies kept; a client retries within seconds, so this is hundreds of retries' worth
MAX_AGE_S = 600.0          # a reply older than this is forgotten (a retry after it runs again)
CARRIED_IN_STATE = 32      # latest replies carried to a standby in GeometryState (an act reply is ~5 kB) ...
CARRIED_MAX_BYTES = 256 * 1024  # ... and at most this many bytes of them, newest first (a state goes out per change)
REPEAT_WAIT_S = 300.0      # the longest a repeat waits for its first to finish (acts wait up to 120 s, then move)


@dataclass(frozen=True, slots=True)
class Entry:
    """The reply to one served world-changing request."""

    request_id: str
    kind: str
    fingerprint: str
    done_ns: int
    reply: dict[str, Any]
    size_bytes: int = 0  # of the packed reply, for the state's byte budget

    def as_data(self) -> dict[str, Any]:
        """The entry as a plain map (for GeometryState.replies)."""
        return {"id": self.request_id, "kind": self.kind, "fingerprint": self.fingerprint,
                "done_ns": self.done_ns, "reply": self.reply}


def fingerprint(request: dict[str, Any]) -> str:
    """What a request asks, without who asked and its id: a repeat must ask the same."""
    what = {k: v for k, v in request.items() if k not in ("request_id", "requester")}
    text = json.dumps(what, sort_keys=True, default=repr)
    return hashlib.blake2b(text.encode(), digest_size=12).hexdigest()


class ReplyCache:
    """Replies by request id, bounded in number and age, with the requests still running."""

    def __init__(self, *, max_entries: int = MAX_ENTRIES, max_age_s: float = MAX_AGE_S,
                 clock_ns: Callable[[], int] = time.time_ns) -> None:
        self._max_entries = max_entries
        self._max_age_ns = int(max_age_s * 1e9)
        self._clock_ns = clock_ns
        self._done: OrderedDict[str, Entry] = OrderedDict()  # oldest first
        self._running: dict[str, tuple[str, Future[Entry]]] = {}
        self._lock = threading.Lock()

    def begin(self, request_id: str, kind: str, fp: str) -> Entry | Future[Entry] | None:
        """The entry if the id was served, the first's future if it is running, else None: the caller runs it
        and must call finish() or fail()."""
        with self._lock:
            self._prune()
            entry = self._done.get(request_id)
            if entry is not None:
                return entry
            running = self._running.get(request_id)
            if running is not None:
                return running[1]
            fut: Future[Entry] = Future()
            fut.set_running_or_notify_cancel()
            self._running[request_id] = (fp, fut)
            return None

    def fingerprint_of(self, request_id: str) -> str | None:
        """The fingerprint stored for an id (served or running), if any."""
        with self._lock:
            entry = self._done.get(request_id)
            if entry is not None:
                return entry.fingerprint
            running = self._running.get(request_id)
            return running[0] if running else None

    def finish(self, request_id: str, kind: str, reply: dict[str, Any]) -> Entry:
        """Store the reply of a request begun here and wake the repeats waiting for it."""
        with self._lock:
            fp, fut = self._running.pop(request_id)
            entry = Entry(request_id, kind, fp, self._clock_ns(), reply, _packed_size(reply))
            self._done[request_id] = entry
            self._prune()
        fut.set_result(entry)
        return entry

    def fail(self, request_id: str, exc: BaseException) -> None:
        """A request begun here raised (a bug): forget it, and let its waiting repeats raise too."""
        with self._lock:
            _, fut = self._running.pop(request_id)
        fut.set_exception(exc)

    def recent(self, n: int = CARRIED_IN_STATE, max_bytes: int = CARRIED_MAX_BYTES) -> list[dict[str, Any]]:
        """The latest served entries, at most `n` and `max_bytes` of replies, as plain maps, oldest first."""
        with self._lock:
            self._prune()
            out: list[dict[str, Any]] = []
            total = 0
            for e in reversed(self._done.values()):
                total += e.size_bytes
                if len(out) >= n or total > max_bytes:
                    break
                out.append(e.as_data())
            return out[::-1]

    def load(self, entries: list[dict[str, Any]]) -> int:
        """Take over entries another server published (GeometryState.replies); returns how many were kept."""
        kept = 0
        with self._lock:
            for d in sorted(entries, key=lambda d: d.get("done_ns", 0)):
                try:
                    reply = dict(d["reply"])
                    entry = Entry(str(d["id"]), str(d["kind"]), str(d["fingerprint"]), int(d["done_ns"]), reply,
                                  _packed_size(reply))
                except (KeyError, TypeError, ValueError):
                    log.warning("ignoring a malformed reply entry in the published state: %r", d)
                    continue
                self._done[entry.request_id] = entry
                self._done.move_to_end(entry.request_id)
                kept += 1
            self._prune()
        return kept

    def __len__(self) -> int:
        with self._lock:
            return len(self._done)

    def _prune(self) -> None:
        oldest_ok = self._clock_ns() - self._max_age_ns
        while self._done:
            first = next(iter(self._done.values()))
            if len(self._done) > self._max_entries or first.done_ns < oldest_ok:
                self._done.popitem(last=False)
            else:
                break


class IdempotentService:
    """A geometry service whose world-changing requests with an id run once (see the module docstring).

    `on_change` runs after every world-changing request this layer executed (not after a replay), before
    its reply goes out: the server publishes its state there, so whatever a client was told is in it.
    """

    def __init__(self, service: Any, cache: ReplyCache | None = None,
                 on_change: Callable[[], None] | None = None) -> None:
        self.service = service
        self.cache = cache if cache is not None else ReplyCache()
        self._on_change = on_change
        self.replayed = 0

    def lane(self, request: dict[str, Any]) -> str:
        """As the service's: a repeat waits in the same queue as its first (behind it, for an act)."""
        return self.service.lane(request)

    def shutdown(self) -> None:
        """As the service's: whatever is in progress gives up."""
        self.service.shutdown()

    def handle(self, request: dict[str, Any]) -> dict[str, Any]:
        """Serve a request once per id; a repeat gets the first reply, marked `replayed`."""
        rid = request.get("request_id") or ""
        kind = request.get("kind")
        if not isinstance(rid, str) or not rid or kind not in CACHED_KINDS:
            reply = self.service.handle(request)
            if kind in CACHED_KINDS:
                self._changed()
            return reply
        fp = fingerprint(request)
        first = self.cache.begin(rid, kind, fp)
        if first is None:
            try:
                reply = self.service.handle(request)
            except BaseException as exc:
                self.cache.fail(rid, exc)
                raise
            self.cache.finish(rid, kind, reply)
            self._changed()
            return reply
        if isinstance(first, Future):
            if self.cache.fingerprint_of(rid) not in (fp, None):
                return _reused(rid, kind)
            try:
                first = first.result(REPEAT_WAIT_S)
            except FutureTimeout:
                return {"ok": False, "error": f"request {rid!r} is still running after {REPEAT_WAIT_S:.0f} s; "
                                              f"ask again later with the same id", "facts": [], "plan": None}
        if first.fingerprint != fp:
            return _reused(rid, kind)
        self.replayed += 1
        log.info("request %s (%s) was served already: replaying its reply", rid, kind)
        return dict(first.reply, replayed=True)

    def _changed(self) -> None:
        if self._on_change is not None:
            try:
                self._on_change()
            except Exception:  # a failed publication must not turn a done motion into an error reply
                log.exception("publishing the world state failed")

    def __getattr__(self, name: str) -> Any:
        if name == "service":  # not set yet (copying): no recursion
            raise AttributeError(name)
        return getattr(self.service, name)  # anything else the server may ask of the service


def _packed_size(reply: dict[str, Any]) -> int:
    return len(msgpack.packb(reply, default=lambda v: v.tolist() if hasattr(v, "tolist") else repr(v)))


def _reused(rid: str, kind: str) -> dict[str, Any]:
    msg = f"request_id {rid!r} was already used for a different request; give every {kind} request its own id"
    return {"ok": False, "error": msg, "facts": [], "plan": None, "reason": msg}
