"""Publishing on a thread of its own, so that whoever produces messages (a PLC scan, an agent) never waits on the bus.

Two ways to post: `post` queues in order (agent events; bounded, the oldest dropped and counted when
the bus cannot keep up) and `post_latest` keeps only the newest message per key (I/O images: a newer
image supersedes one not yet sent). A message may be posted as a zero-argument callable that builds it:
it is called on the outbox thread, so the producer does not even pay for formatting. Posting takes a lock for a few microseconds and never blocks on
the network; a slow or stalled subscriber only ever holds up the outbox thread.
"""

from __future__ import annotations

import logging
import threading
from collections import deque
from collections.abc import Callable
from typing import Any

log = logging.getLogger(__name__)


class Outbox:
    """A publisher thread fed by `post` / `post_latest`; `put(key, message)` does the actual publishing."""

    def __init__(self, put: Callable[[str, Any], None], name: str, max_queued: int = 10_000) -> None:
        self._put = put
        self.name = name
        self._max_queued = max_queued
        self._queue: deque[tuple[str, Any]] = deque()
        self._latest: dict[str, Any] = {}
        self._cond = threading.Condition()
        self._stop = False
        self._busy = False
        self._thread: threading.Thread | None = None
        self.dropped = 0
        """Messages of `post` dropped because max_queued were waiting."""
        self.superseded = 0
        """Messages of `post_latest` replaced by a newer one before they were sent."""
        self.failed = 0
        """Messages whose put raised (logged)."""
        self.sent = 0

    def setup(self) -> Outbox:
        """Start the thread."""
        self._thread = threading.Thread(target=self._loop, name=f"outbox-{self.name}", daemon=True)
        self._thread.start()
        return self

    def post(self, key: str, message: Any) -> None:
        """Queue `message` for `key`, after the ones already queued."""
        with self._cond:
            if len(self._queue) >= self._max_queued:
                self._queue.popleft()
                self.dropped += 1
            self._queue.append((key, message))
            self._cond.notify()

    def post_latest(self, key: str, message: Any) -> None:
        """Send `message` on `key` soon; a message for `key` still waiting is replaced."""
        with self._cond:
            if key in self._latest:
                self.superseded += 1
            self._latest[key] = message
            self._cond.notify()

    def flush(self, timeout_s: float = 2.0) -> bool:
        """Wait until everything posted so far is sent; False on time-out."""
        with self._cond:
            return self._cond.wait_for(lambda: not (self._queue or self._latest or self._busy), timeout_s)

    def _loop(self) -> None:
        while True:
            with self._cond:
                self._busy = False
                self._cond.notify_all()
                while not (self._queue or self._latest or self._stop):
                    self._cond.wait()
                if self._stop and not (self._queue or self._latest):
                    return
                batch = list(self._queue)
                self._queue.clear()
                batch.extend(self._latest.items())
                self._latest.clear()
                self._busy = True
            for key, message in batch:
                try:
                    if callable(message):
                        message = message()
                    self._put(key, message)
                    self.sent += 1
                except Exception as exc:  # noqa: BLE001 - a failed publish must not end the thread
                    self.failed += 1
                    log.warning("%s: could not publish on %s: %s", self.name, key, exc)

    def shutdown(self, timeout_s: float = 2.0) -> None:
        """Send what is queued (up to timeout_s), then stop the thread."""
        with self._cond:
            self._stop = True
            self._cond.notify_all()
        if self._thread is not None:
            self._thread.join(timeout_s)
            self._thread = None
