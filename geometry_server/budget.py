"""Time budgets of requests: a deadline (and the server's stop signal) checked inside every long loop.

Why: one request must not stall the others or the server's shutdown. Every request the service serves
computes under a Budget of `limits.request_time_s`; the loops that can run long check it — coll's
sampling, IK restarts, OMPL (solved in short slices), the explanations of a false INT — and the waits
(for an arm's lock, a motion in flight, a world change) watch the stop signal. Whatever a request is
doing, it ends within about one slice (50 ms) once its budget is spent or the server stops.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable

from bus.errors import GeobdiError

__all__ = ["Budget", "BudgetExceeded", "Cancelled", "SLICE_S", "UNLIMITED"]

SLICE_S = 0.05
"""The longest stretch a long computation runs between two looks at its budget (an OMPL solve slice)."""


class BudgetExceeded(GeobdiError):
    """A request spent its time budget before it could be answered."""

    def __init__(self, seconds: float, where: str) -> None:
        self.seconds = seconds
        self.where = where
        super().__init__(f"the request exceeded its time budget of {seconds:g} s (in {where})")


class Cancelled(GeobdiError):
    """The server is stopping: the request was given up."""

    def __init__(self, where: str) -> None:
        self.where = where
        super().__init__(f"the geometry server is shutting down: request given up (in {where})")


class Budget:
    """A deadline `seconds` from now on a monotonic clock, and an optional stop event that ends it early."""

    def __init__(self, seconds: float, stop: threading.Event | None = None,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.seconds = seconds
        self._stop = stop
        self._clock = clock
        self._deadline = clock() + seconds

    @property
    def stopped(self) -> bool:
        return self._stop is not None and self._stop.is_set()

    def remaining_s(self) -> float:
        return 0.0 if self.stopped else max(0.0, self._deadline - self._clock())

    def expired(self) -> bool:
        return self.stopped or self._clock() >= self._deadline

    def check(self, where: str) -> None:
        """Raise Cancelled or BudgetExceeded if the budget is over."""
        if self.stopped:
            raise Cancelled(where)
        if self._clock() >= self._deadline:
            raise BudgetExceeded(self.seconds, where)


UNLIMITED = Budget(float("inf"))
"""For callers outside the service (tests, benchmarks) that set no budget."""
