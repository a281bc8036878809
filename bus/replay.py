"""Replay: republish a recording's messages with their recorded timing, optionally into another cell.

Offsets count from the recording's start as `log info` shows it (the summary's start_ns), whatever
is filtered out. Recorded presence samples (`@alive` keys) are not data: with include_presence they
come back as what they were, liveliness tokens declared (put) and undeclared (delete) on the same
timeline, so `geobdi status` and presence watchers in the target cell see the recorded processes
come and go. Tokens still declared at the end of a pass are undeclared then.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

import zenoh

from bus import keys
from bus.logfile import Record, info, iter_records

log = logging.getLogger(__name__)

SPIN_S = 0.002  # sleep until this close to the deadline, then spin: sleep() alone overshoots by ~0.1-1 ms


@dataclass(frozen=True, slots=True)
class ReplayOptions:
    """How to play a recording back."""

    speed: float = 1.0                 # 2.0 = twice as fast; ignored when max_speed
    max_speed: bool = False
    key_exprs: tuple[str, ...] = ()
    cell: str | None = None            # rewrite cell/<c>/ to this cell id
    loop: bool = False
    start_offset_s: float = 0.0
    include_presence: bool = False     # replay presence samples as liveliness tokens (off: they are not traffic)


@dataclass(slots=True)
class ReplayStats:
    """What a replay did."""

    published: int = 0                 # messages put or deleted, presence samples included
    presence: int = 0                  # of which presence samples (tokens declared or undeclared)
    passes: int = 0
    late_ns_max: int = 0


def selected_records(path: Path, options: ReplayOptions, start_ns: int) -> Iterator[Record]:
    """The records one pass replays: those of the keys, not presence unless asked, from start + offset on."""
    first_ns = start_ns + int(options.start_offset_s * 1e9)
    for rec in iter_records(path, options.key_exprs):
        if rec.internal:  # the recorder's own loss records: not bus traffic
            continue
        if rec.presence and not options.include_presence:
            continue
        if rec.log_ns < first_ns:
            continue
        yield rec


def count_selected(path: Path, options: ReplayOptions) -> int:
    """How many messages one pass of `options` publishes (0: nothing to replay)."""
    summary = info(path)
    if options.key_exprs or options.start_offset_s:
        return sum(1 for _ in selected_records(path, options, summary.start_ns))
    return sum(ch.count for ch in summary.channels if options.include_presence or ch.key.split("/")[2:3] != [keys.ALIVE])


def any_selected(path: Path, options: ReplayOptions) -> bool:
    """Whether one pass of `options` publishes anything (stops reading at the first selected message)."""
    summary = info(path)
    return next(selected_records(path, options, summary.start_ns), None) is not None


class Replayer:
    """Publishes the messages of one recording; `run(stop)` plays until the end (or forever with loop)."""

    def __init__(self, session: zenoh.Session, path: Path, options: ReplayOptions = ReplayOptions(),
                 clock_ns: Callable[[], int] = time.perf_counter_ns,
                 sleep: Callable[[float], None] = time.sleep) -> None:
        self._session = session
        self._path = Path(path)
        self._options = options
        self._clock_ns = clock_ns
        self._sleep = sleep
        self._pubs: dict[tuple[str, str], zenoh.Publisher] = {}
        self._tokens: dict[str, zenoh.LivelinessToken] = {}
        self._start_ns: int | None = None
        self.stats = ReplayStats()

    def total(self) -> int:
        """How many messages one pass publishes (for progress bars)."""
        return count_selected(self._path, self._options)

    def run(self, stop: threading.Event | None = None,
            on_message: Callable[[int], None] | None = None) -> ReplayStats:
        """Play the recording (again and again with loop) until done or `stop` is set."""
        stop = stop or threading.Event()
        try:
            while not stop.is_set():
                self._one_pass(stop, on_message)
                self.stats.passes += 1
                if not self._options.loop:
                    break
        finally:
            self._undeclare_tokens()
            for pub in self._pubs.values():
                try:
                    pub.undeclare()
                except zenoh.ZError:
                    pass
            self._pubs.clear()
        return self.stats

    def _selected(self) -> Iterator[Record]:
        if self._start_ns is None:
            self._start_ns = info(self._path).start_ns
        return selected_records(self._path, self._options, self._start_ns)

    def _one_pass(self, stop: threading.Event, on_message: Callable[[int], None] | None) -> None:
        speed = self._options.speed if self._options.speed > 0 else 1.0
        t0_rec: int | None = None
        t0_wall = 0
        for rec in self._selected():
            if stop.is_set():
                return
            if t0_rec is None:
                t0_rec, t0_wall = rec.log_ns, self._clock_ns()
            if not self._options.max_speed:
                due = t0_wall + int((rec.log_ns - t0_rec) / speed)
                self._wait_until(due, stop)
                late = self._clock_ns() - due
                if late > self.stats.late_ns_max:
                    self.stats.late_ns_max = late
            self._publish(rec)
            self.stats.published += 1
            if on_message:
                on_message(self.stats.published)
        self._undeclare_tokens()  # the recording ends here: so do the processes it saw

    def _wait_until(self, due_ns: int, stop: threading.Event) -> None:
        while True:
            left = (due_ns - self._clock_ns()) / 1e9
            if left <= 0:
                return
            if left > SPIN_S:
                if stop.wait(min(left - SPIN_S, 0.2)):
                    return
            else:
                self._sleep(0)  # the last few ms: spin, but let other threads (zenoh callbacks) run

    def _publish(self, rec: Record) -> None:
        key = keys.recell(rec.key, self._options.cell) if self._options.cell else rec.key
        if rec.presence:
            self._presence(key, rec.kind != "delete")
            return
        pub = self._pubs.get((key, rec.zenoh_encoding))
        if pub is None:
            enc = zenoh.Encoding(rec.zenoh_encoding) if rec.zenoh_encoding else zenoh.Encoding.ZENOH_BYTES
            pub = self._session.declare_publisher(key, encoding=enc, congestion_control=zenoh.CongestionControl.BLOCK)
            self._pubs[(key, rec.zenoh_encoding)] = pub
        if rec.kind == "delete":
            pub.delete()
        else:
            pub.put(rec.payload)

    def _presence(self, key: str, alive: bool) -> None:
        """A recorded presence sample, replayed as the liveliness token it was."""
        self.stats.presence += 1
        if alive:
            if key not in self._tokens:
                self._tokens[key] = self._session.liveliness().declare_token(key)
        else:
            token = self._tokens.pop(key, None)
            if token is not None:
                token.undeclare()

    def _undeclare_tokens(self) -> None:
        tokens, self._tokens = list(self._tokens.values()), {}
        for token in tokens:
            try:
                token.undeclare()
            except zenoh.ZError:
                pass  # the session is closing


__all__: Sequence[str] = ["ReplayOptions", "ReplayStats", "Replayer", "any_selected", "count_selected",
                         "selected_records"]
