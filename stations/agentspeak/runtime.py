"""Several agents in one process: load programs, step them round-robin, stop when all are idle."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from enum import Enum
from pathlib import Path

from stations.agentspeak.agent import Agent
from stations.agentspeak.parser import parse_program
from stations.agentspeak.plans import CompiledProgram, compile_program
from stations.agentspeak.stdlib import INTERNAL_ACTIONS
from stations.agentspeak.transport import InProcessTransport


def compile_source(text: str, file: str = "<string>") -> CompiledProgram:
    """Parse and compile one .asl source (AslSyntaxError lists every error)."""
    return compile_program(parse_program(text, file), INTERNAL_ACTIONS)


def load_program(path: str | Path) -> CompiledProgram:
    """Parse and compile an .asl file."""
    p = Path(path)
    return compile_source(p.read_text(encoding="utf-8"), str(path))


class VirtualClock:
    """Simulated time in ns: it only moves when every agent waits on a timer (exact runs)."""

    def __init__(self, start_ns: int = 0) -> None:
        self.now_ns = start_ns

    def __call__(self) -> int:
        return self.now_ns

    def advance_to(self, t_ns: int) -> None:
        if t_ns > self.now_ns:
            self.now_ns = t_ns


class RunStatus(str, Enum):
    IDLE = "idle"
    """Every agent is idle: no events, no runnable intention, no message in flight."""
    STOPPED = "stopped"
    """An agent ran .stopMAS."""
    CYCLE_LIMIT = "cycle_limit"
    """max_cycles rounds were run."""
    TIMEOUT = "timeout"
    """timeout_s of wall-clock time passed."""


@dataclass(frozen=True, slots=True)
class RunResult:
    status: RunStatus
    cycles: int


class MultiAgentSystem:
    """Agents sharing an in-process transport; one ``step()`` gives each agent one cycle."""

    def __init__(self, *, seed: int = 0, out: Callable[[str], None] | None = None,
                 warn: Callable[[str], None] | None = None, clock: Callable[[], int] | None = None) -> None:
        self.seed = seed
        self.out = out
        self.warn = warn
        self.clock = clock if clock is not None else VirtualClock()
        self.transport = InProcessTransport()
        self.agents: dict[str, Agent] = {}

    def add_agent(self, name: str, program: CompiledProgram | None, environment=None) -> Agent:
        ag = Agent(name, program, transport=self.transport, environment=environment, out=self.out,
                   warn=self.warn, clock=self.clock, seed=self.seed)
        self.agents[name] = ag
        self.transport.register(name, ag.deliver)
        return ag

    def step(self) -> bool:
        work = False
        for ag in self.agents.values():
            if ag.step():
                work = True
        return work

    def is_idle(self) -> bool:
        return all(ag.is_idle() for ag in self.agents.values())

    def run(self, max_cycles: int | None = None, timeout_s: float | None = None) -> RunResult:
        """Run until idle, .stopMAS, ``max_cycles`` rounds or ``timeout_s`` seconds."""
        start = time.monotonic()
        agents = list(self.agents.values())
        n = 0
        while True:
            if max_cycles is not None and n >= max_cycles:
                return RunResult(RunStatus.CYCLE_LIMIT, n)
            work = False
            stop = False
            for ag in agents:
                if ag.step():
                    work = True
                    if ag.stop_requested:
                        stop = True
            n += 1
            if stop:
                return RunResult(RunStatus.STOPPED, n)
            if timeout_s is not None and (n & 1023) == 0 and time.monotonic() - start > timeout_s:
                return RunResult(RunStatus.TIMEOUT, n)
            if work:
                continue
            if any(ag.has_pending_futures() for ag in agents):
                if timeout_s is not None and time.monotonic() - start > timeout_s:
                    return RunResult(RunStatus.TIMEOUT, n)
                time.sleep(0.0005)
                continue
            deadlines = [d for d in (ag.next_deadline() for ag in agents) if d is not None]
            if deadlines:
                d = min(deadlines)
                clock = self.clock
                if isinstance(clock, VirtualClock):
                    clock.advance_to(d)
                else:
                    delay = (d - clock()) / 1e9
                    if timeout_s is not None and time.monotonic() - start + max(delay, 0) > timeout_s:
                        return RunResult(RunStatus.TIMEOUT, n)
                    if delay > 0:
                        time.sleep(delay)
                continue
            if self.is_idle():
                return RunResult(RunStatus.IDLE, n)
