"""Intentions and what they are made of: events, frames (plan instances), waits."""

from __future__ import annotations

from stations.agentspeak.plans import Plan
from stations.agentspeak.terms import Struct, to_str

RUNNABLE, SUSPENDED, WAITING, DONE, DROPPED = 0, 1, 2, 3, 4
NOT_HANDLER = False  # Frame.handles of an ordinary frame


class Event:
    """A triggering event; ``intention`` is None for external events (a new intention)."""

    __slots__ = ("kind", "lit", "intention", "tco", "handles", "cache", "key")

    def __init__(self, kind: str, lit: Struct, intention, handles=NOT_HANDLER, key=None) -> None:
        self.kind = kind
        self.lit = lit
        self.intention = intention
        self.tco = False
        self.handles = handles
        self.cache = None
        self.key = key

    def __repr__(self) -> str:
        return self.kind + to_str(self.lit)


class Frame:
    """One plan instance on an intention's stack: plan, bindings, program counter."""

    __slots__ = ("plan", "scope", "pc", "body", "event", "handles", "loops", "act")

    def __init__(self, plan: Plan, scope: dict, event: Struct, handles=NOT_HANDLER) -> None:
        self.plan = plan
        self.scope = scope
        self.pc = 0
        self.body = plan.body
        self.event = event
        self.handles = handles
        self.loops = None
        self.act = None


class Wait:
    """Why an intention waits: kind eval|act|timer|event|reply, and what it waits on."""

    __slots__ = ("kind", "future", "deadline", "key", "trigger", "pattern", "answer", "msg_id", "scope")

    def __init__(self, kind: str, future=None, deadline: int | None = None) -> None:
        self.kind = kind
        self.future = future
        self.deadline = deadline
        self.key = None
        self.trigger = None
        self.pattern = None
        self.answer = None
        self.msg_id = None
        self.scope = None


class Intention:
    __slots__ = ("id", "stack", "state", "atomic", "wait", "cache")

    def __init__(self, iid: int) -> None:
        self.id = iid
        self.stack: list[Frame] = []
        self.state = RUNNABLE
        self.atomic = 0
        self.wait: Wait | None = None
        self.cache = None

    def __repr__(self) -> str:
        return f"<intention {self.id} " + " / ".join(f.plan.name for f in self.stack) + ">"
