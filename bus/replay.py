"""Replay: republish a recording's messages with their recorded timing, optionally into another cell."""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable, Sequence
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
    include_presence: bool = False     # presence tokens are the recorder's view, not traffic to replay


@dataclass(slots=True)
class ReplayStats:
    """What a replay did."""

    published: int = 0
    passes: int = 0
    late_ns_max: int = 0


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
        self.stats = ReplayStats()

    def total(self) -> int:
        """How many messages one pass publishes (for progress bars)."""
        summary = info(self._path)
        return sum(1 for _ in self._selected()) if (self._options.key_exprs or self._options.start_offset_s) \
            else sum(ch.count for ch in summary.channels if self._options.include_presence or "@alive" not in ch.key)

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
            for pub in self._pubs.values():
                try:
                    pub.undeclare()
                except zenoh.ZError:
                    pass
            self._pubs.clear()
        return self.stats

    def _selected(self):
        offset_ns = int(self._options.start_offset_s * 1e9)
        first = None
        for rec in iter_records(self._path, self._options.key_exprs):
            if rec.presence and not self._options.include_presence:
                continue
            if first is None:
                first = rec.log_ns
            if rec.log_ns - first < offset_ns:
                continue
            yield rec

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
        pub = self._pubs.get((key, rec.zenoh_encoding))
        if pub is None:
            enc = zenoh.Encoding(rec.zenoh_encoding) if rec.zenoh_encoding else zenoh.Encoding.ZENOH_BYTES
            pub = self._session.declare_publisher(key, encoding=enc, congestion_control=zenoh.CongestionControl.BLOCK)
            self._pubs[(key, rec.zenoh_encoding)] = pub
        if rec.kind == "delete":
            pub.delete()
        else:
            pub.put(rec.payload)


__all__: Sequence[str] = ["ReplayOptions", "ReplayStats", "Replayer"]
