"""Helpers for tests of running stations: an agent in the test process, and a view of a cell's traffic."""

from __future__ import annotations

import threading
from collections import defaultdict

import zenoh

from bus import codec
from bus.presence import wait_for_roles
from bus.session import Bus
from stations.agentspeak import Agent, compile_source
from stations.clock import SimClock
from stations.host import AgentHost
from stations.transport import ROLE

TESTER = """
+!ask(R, Q) <- .send(R, askOne, Q, A); .print("answer ", A).
+!tell(R, G) <- .send(R, achieve, G); .print("sent ", G).
-!tell(R, G)[error_msg(M)] <- .print("failed: ", M).
+!teach(R, P) <- .send(R, tellHow, P); .print("taught ", R).
"""


class TestAgent:
    """An agent called `tester` in the test process, on the same bus as the stations."""

    __test__ = False

    def __init__(self, session: zenoh.Session, cell: str, name: str = "tester") -> None:
        self.name = name
        self.lines: list[str] = []
        self.cond = threading.Condition()
        clock = SimClock()
        self.host = AgentHost(Bus(session, cell), Agent(name, None, clock=clock.sim_ns, out=self._out), clock)
        self.host.setup(compile_source(TESTER, f"{name}.asl"))
        self.host.start()

    def _out(self, line: str) -> None:
        with self.cond:
            self.lines.append(line)
            self.cond.notify_all()

    def achieve(self, goal: str, prefix: str, timeout_s: float = 15) -> str:
        """Post `goal` and return the first line printed from now on that starts with `prefix`."""
        n = len(self.lines)
        self.host.runner.call_soon(lambda: self.host.agent.achieve(goal))
        with self.cond:
            assert self.cond.wait_for(lambda: any(ln.startswith(prefix) for ln in self.lines[n:]), timeout_s), \
                self.lines
            return next(ln for ln in self.lines[n:] if ln.startswith(prefix))

    def shutdown(self) -> None:
        self.host.shutdown()


class Traffic:
    """Every message on some of a cell's keys (`what`: the segments after cell/<c>/), decoded, by key."""

    def __init__(self, session: zenoh.Session, cell: str, what: tuple[str, ...] = ("agent", "plc")) -> None:
        self.cell = cell
        self.by_key: dict[str, list] = defaultdict(list)
        self.cond = threading.Condition()
        self.subs = [session.declare_subscriber(f"cell/{cell}/{w}/**", self._on) for w in what]

    def _on(self, sample: zenoh.Sample) -> None:
        try:
            env = codec.decode(str(sample.key_expr), sample.payload.to_bytes(), str(sample.encoding))
        except Exception:  # noqa: BLE001 - not ours to judge here
            return
        with self.cond:
            self.by_key[str(sample.key_expr)].append(env.message)
            self.cond.notify_all()

    def since(self, key: str) -> int:
        """How many messages `key` has had so far (a mark for wait(after=...))."""
        with self.cond:
            return len(self.by_key[f"cell/{self.cell}/{key}"])

    def wait(self, key: str, test, timeout_s: float = 15, after: int = 0):
        """The first message on cell/<c>/KEY (from the after-th on) for which test(message) holds."""
        full = f"cell/{self.cell}/{key}"
        with self.cond:
            assert self.cond.wait_for(lambda: any(test(m) for m in self.by_key[full][after:]), timeout_s), \
                self.by_key[full][-5:]
            return next(m for m in self.by_key[full][after:] if test(m))


def alive(session: zenoh.Session, cell: str, names: list[str], poll_s: float, role: str = ROLE) -> bool:
    """Whether every named process of `role` is alive, waiting at most poll_s (for ProcessGroup.wait_until)."""
    try:
        wait_for_roles(session, cell, [(role, n) for n in names], poll_s)
        return True
    except Exception:  # noqa: BLE001 - not yet
        return False
