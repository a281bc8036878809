"""The station's time: a real monotonic clock that paces the scan, and simulated time running `speed` times faster.

Device models, `.wait` and the geometry server's motions all run on simulated time; the PLC scan period
and the watchdog are real time (a PLC's cycle is the machine's). Injected everywhere, so the scan
logic, interlocks and the watchdog are tested step by step with FakeClock.
"""

from __future__ import annotations

import threading
import time
from typing import Protocol


class Clock(Protocol):
    """What the station needs of time."""

    speed: float

    def monotonic_ns(self) -> int:
        """Real time in ns on a monotonic scale (scan scheduling, watchdog, time-outs)."""

    def sim_ns(self) -> int:
        """Simulated time in ns since the clock started: real elapsed time times `speed`."""

    def sleep_until_ns(self, t_ns: int) -> None:
        """Wait until monotonic_ns() >= t_ns (return at once if it is already past)."""


class SimClock:
    """time.monotonic_ns, and simulated time `speed` times faster, starting at 0."""

    def __init__(self, speed: float = 1.0) -> None:
        if not speed > 0:
            raise ValueError(f"speed must be > 0, got {speed!r}")
        self.speed = float(speed)
        self._origin_ns = time.monotonic_ns()

    def monotonic_ns(self) -> int:
        return time.monotonic_ns()

    def sim_ns(self) -> int:
        return int((time.monotonic_ns() - self._origin_ns) * self.speed)

    def sleep_until_ns(self, t_ns: int) -> None:
        delay = (t_ns - time.monotonic_ns()) / 1e9
        if delay > 0:
            time.sleep(delay)


class FakeClock:
    """A clock that moves only when told to (advance) or slept on (sleep_until_ns jumps there): exact tests."""

    def __init__(self, speed: float = 1.0, start_ns: int = 0) -> None:
        self.speed = float(speed)
        self._now_ns = start_ns
        self._start_ns = start_ns
        self._lock = threading.Lock()

    def monotonic_ns(self) -> int:
        with self._lock:
            return self._now_ns

    def sim_ns(self) -> int:
        with self._lock:
            return int((self._now_ns - self._start_ns) * self.speed)

    def advance(self, ns: int) -> None:
        """Move real time forward by ns."""
        with self._lock:
            self._now_ns += ns

    def sleep_until_ns(self, t_ns: int) -> None:
        with self._lock:
            if t_ns > self._now_ns:
                self._now_ns = t_ns
