"""The watchdog: the agent feeds it; if the food stops for longer than the time-out, it trips and stays tripped.

Armed by the first heartbeat (a PLC that starts before its agent does not trip), latched once tripped:
only a reset with a fresh heartbeat clears it, so an agent that comes back knows its PLC went safe.
Times are the real clock's (ns): a frozen agent is a real-time fact, whatever the simulation speed.
"""

from __future__ import annotations


class Watchdog:
    """Heartbeat time-out, checked once per scan."""

    def __init__(self, timeout_ns: int) -> None:
        if timeout_ns <= 0:
            raise ValueError(f"watchdog time-out must be > 0 ns, got {timeout_ns}")
        self.timeout_ns = timeout_ns
        self.last_feed_ns: int | None = None
        self.tripped = False
        self.trips = 0

    def feed(self, now_ns: int) -> None:
        """A heartbeat at now_ns."""
        if self.last_feed_ns is None or now_ns > self.last_feed_ns:
            self.last_feed_ns = now_ns

    @property
    def armed(self) -> bool:
        return self.last_feed_ns is not None

    def starved_ns(self, now_ns: int) -> int:
        """How long since the last heartbeat (0 before the first)."""
        return 0 if self.last_feed_ns is None else max(0, now_ns - self.last_feed_ns)

    def check(self, now_ns: int) -> bool:
        """True on the one check at which it trips."""
        if self.tripped or self.last_feed_ns is None:
            return False
        if now_ns - self.last_feed_ns > self.timeout_ns:
            self.tripped = True
            self.trips += 1
            return True
        return False

    def force_trip(self) -> None:
        """Trip now, whatever the heartbeat (the PLC drives safe for another reason: its agent is gone)."""
        if not self.tripped:
            self.tripped = True
            self.trips += 1

    def reset(self, now_ns: int) -> bool:
        """Clear a trip if the heartbeat is fresh again; False (still tripped) when it is not."""
        if not self.tripped:
            return True
        if self.last_feed_ns is None or now_ns - self.last_feed_ns > self.timeout_ns:
            return False
        self.tripped = False
        return True
