"""Presence: every process declares a liveliness token; helpers list them and wait for roles."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Iterable

import zenoh

from bus import keys
from bus.errors import BusTimeout


def declare_presence(session: zenoh.Session, cell: str, role: str, name: str) -> zenoh.LivelinessToken:
    """Declare `cell/<c>/@alive/<role>/<name>`; it vanishes when the process ends or the token is undeclared."""
    return session.liveliness().declare_token(keys.alive(cell, role, name))


def alive(session: zenoh.Session, cell: str, timeout_s: float = 1.0) -> list[tuple[str, str]]:
    """The (role, name) of every process alive in the cell now, sorted."""
    found: set[tuple[str, str]] = set()
    for reply in session.liveliness().get(keys.alive_all(cell), timeout=timeout_s):
        if reply.ok is not None:
            parsed = keys.parse_alive(str(reply.ok.key_expr))
            if parsed:
                found.add(parsed)
    return sorted(found)


class PresenceWatch:
    """A live set of the cell's (role, name) pairs, kept by a liveliness subscriber with history."""

    def __init__(self, session: zenoh.Session, cell: str, on_change: Callable[[], None] | None = None) -> None:
        self._session = session
        self._cell = cell
        self._on_change = on_change  # called after every change, on zenoh's thread: keep it short (set an event)
        self._present: set[tuple[str, str]] = set()
        self._cond = threading.Condition()
        self._sub: zenoh.Subscriber | None = None

    def setup(self) -> PresenceWatch:
        """Start watching."""
        self._sub = self._session.liveliness().declare_subscriber(
            keys.alive_all(self._cell), self._on_sample, history=True)
        return self

    def _on_sample(self, sample: zenoh.Sample) -> None:
        parsed = keys.parse_alive(str(sample.key_expr))
        if not parsed:
            return
        with self._cond:
            if sample.kind == zenoh.SampleKind.PUT:
                self._present.add(parsed)
            else:
                self._present.discard(parsed)
            self._cond.notify_all()
        if self._on_change is not None:
            self._on_change()

    def present(self) -> list[tuple[str, str]]:
        """The (role, name) pairs alive now, sorted."""
        with self._cond:
            return sorted(self._present)

    def wait_for(self, wanted: Iterable[tuple[str, str] | str], timeout_s: float) -> list[tuple[str, str]]:
        """Wait until every wanted (role, name) — or bare role, meaning any name — is present."""
        wanted = list(wanted)
        deadline = time.monotonic() + timeout_s
        with self._cond:
            while True:
                missing = [w for w in wanted if not self._has(w)]
                if not missing:
                    return sorted(self._present)
                left = deadline - time.monotonic()
                if left <= 0:
                    raise BusTimeout(f"presence of {', '.join(map(_show, missing))} in cell {self._cell}", timeout_s)
                self._cond.wait(left)

    def wait_gone(self, unwanted: tuple[str, str], timeout_s: float) -> None:
        """Wait until (role, name) is no longer present."""
        deadline = time.monotonic() + timeout_s
        with self._cond:
            while unwanted in self._present:
                left = deadline - time.monotonic()
                if left <= 0:
                    raise BusTimeout(f"{_show(unwanted)} to leave cell {self._cell}", timeout_s)
                self._cond.wait(left)

    def _has(self, w: tuple[str, str] | str) -> bool:
        if isinstance(w, str):
            return any(role == w for role, _ in self._present)
        return w in self._present

    def shutdown(self) -> None:
        """Stop watching."""
        if self._sub is not None:
            self._sub.undeclare()
            self._sub = None


def wait_for_roles(session: zenoh.Session, cell: str, wanted: Iterable[tuple[str, str] | str],
                   timeout_s: float) -> list[tuple[str, str]]:
    """Block until every wanted role (or (role, name)) is alive in the cell, or raise BusTimeout."""
    watch = PresenceWatch(session, cell).setup()
    try:
        return watch.wait_for(wanted, timeout_s)
    finally:
        watch.shutdown()


def _show(w: tuple[str, str] | str) -> str:
    return w if isinstance(w, str) else f"{w[0]}/{w[1]}"
