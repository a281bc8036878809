"""Running one agent's reasoning cycles on a thread of its own, asleep when there is nothing to do.

The loop steps the agent while it has work; when it is idle it sleeps until something wakes it — a
message (the transport calls `wake`), a percept, a future that completes (whoever makes one adds
`wake` as its done-callback), the next `.wait` timer, or the idle tick (the watchdog heartbeat goes
out at least that often). Work for the agent's thread (mind snapshots, percepts) is handed over
with `call_soon` and runs between two cycles, never during one: the agent's state is only ever
touched by this thread.
"""

from __future__ import annotations

import logging
import threading
from collections import deque
from collections.abc import Callable

from stations.agentspeak.agent import Agent
from stations.clock import Clock

log = logging.getLogger(__name__)

PENDING_POLL_S = 0.02
"""How often an agent that waits on futures looks at them when nothing woke it (a safety net: the
futures made here wake the loop themselves)."""


class AgentRunner:
    """One agent, its loop thread, and the ways to wake it. Build, `setup()` starts, `shutdown()` stops."""

    def __init__(self, agent: Agent, clock: Clock, *, idle_tick_s: float = 0.25,
                 on_cycle: Callable[[], None] | None = None, on_stop: Callable[[], None] | None = None) -> None:
        self.agent = agent
        self._clock = clock
        self._idle_tick_s = idle_tick_s
        self._on_cycle = on_cycle
        self._on_stop = on_stop
        self._wake = threading.Event()
        self._calls: deque[Callable[[], None]] = deque()
        self._stop = False
        self._thread: threading.Thread | None = None
        self.stopped = threading.Event()
        """Set when the loop has ended (shutdown, `.stopMAS`, or an error in the loop)."""
        self.error: BaseException | None = None

    def setup(self) -> AgentRunner:
        """Start the loop thread."""
        self._thread = threading.Thread(target=self._run, name=f"agent-{self.agent.name}", daemon=True)
        self._thread.start()
        return self

    def wake(self, *_: object) -> None:
        """Make the loop look at the agent now (safe from any thread; usable as a future's done-callback)."""
        self._wake.set()

    def call_soon(self, fn: Callable[[], None]) -> None:
        """Run `fn()` on the agent's thread before its next cycle."""
        self._calls.append(fn)
        self._wake.set()

    def _run(self) -> None:
        agent = self.agent
        clock = self._clock
        calls = self._calls
        try:
            while not self._stop:
                self._wake.clear()
                while calls:
                    calls.popleft()()
                if self._on_cycle is not None:
                    self._on_cycle()
                if agent.step():
                    if agent.stop_requested:
                        log.info("%s: .stopMAS", agent.name)
                        break
                    continue
                timeout = self._idle_tick_s
                deadline = agent.next_deadline()
                if deadline is not None:
                    timeout = min(timeout, max(0.0, (deadline - clock.sim_ns()) / clock.speed / 1e9))
                if agent.has_pending_futures():
                    timeout = min(timeout, PENDING_POLL_S)
                if timeout > 0:
                    self._wake.wait(timeout)
        except BaseException as exc:  # noqa: BLE001 - reported by the owner (the station exits non-zero)
            self.error = exc
            log.exception("%s: the agent's loop failed", agent.name)
        finally:
            self.stopped.set()
            if self._on_stop is not None:
                self._on_stop()

    def shutdown(self, timeout_s: float = 2.0) -> None:
        """Stop the loop after the current cycle."""
        self._stop = True
        self._wake.set()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout_s)
        self._thread = None
