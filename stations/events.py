"""An agent's reasoning on the bus: every belief, goal and intention change as an `AgentEvent/1` on
`cell/<c>/agent/NAME/events`, so that a recording holds what each agent believed and intended.

The agent's observer only queues the change (the literal as it is: terms are immutable); the outbox
thread turns it into text and publishes it, so the agent's cycle never waits on the bus.
"""

from __future__ import annotations

from bus import keys
from bus.messages import AgentEvent
from stations.agentspeak.agent import Agent
from stations.agentspeak.terms import Struct, to_str
from stations.outbox import Outbox


class _Pending:
    """A change not yet turned into text (done on the outbox thread)."""

    __slots__ = ("agent", "kind", "literal", "intention", "detail")

    def __init__(self, agent: str, kind: str, literal: Struct | None, intention: int, detail: str) -> None:
        self.agent = agent
        self.kind = kind
        self.literal = literal
        self.intention = intention
        self.detail = detail

    def __call__(self) -> AgentEvent:
        detail = self.detail if not self.intention else f"intention {self.intention}" + (
            f": {self.detail}" if self.detail else "")
        return AgentEvent(self.agent, self.kind, to_str(self.literal) if self.literal is not None else "", detail)


def publish_events(agent: Agent, outbox: Outbox, cell: str) -> None:
    """Make `agent` report every change of its mind through `outbox` (see Agent.observer)."""
    key = keys.agent_events(cell, agent.name)
    name = agent.name

    def observe(kind: str, literal: Struct | None, intention: int, detail: str) -> None:
        outbox.post(key, _Pending(name, kind, literal, intention, detail))

    agent.observer = observe

