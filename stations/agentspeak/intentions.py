"""Intentions and what they are made of: events, frames (plan instances), waits."""

from __future__ import annotations

from stations.agentspeak.plans import Plan
from stations.agentspeak.terms import Struct, to_str

# Intention states (plain ints: they are tested on every cycle)
RUNNABLE = 0   # in the round-robin queue (or the atomic intention, run directly)
SUSPENDED = 1  # held by an event it posted (a subgoal, a test goal plan, a failure handler)
WAITING = 2    # waits on a future, a timer, an awaited event or an answer (see Wait)
DONE = 3       # finished: its last frame ended
DROPPED = 4    # dropped: unhandled failure, .drop_intention, .drop_desire
NOT_HANDLER = False  # Frame.handles of an ordinary frame (a -!g frame holds the +!g frame it handles)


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

    __slots__ = ("kind", "future", "deadline", "pending", "trigger", "pattern", "answer", "msg_id", "scope",
                 "since")

    def __init__(self, kind: str, future=None, deadline: int | None = None) -> None:
        self.kind = kind
        self.future = future
        self.deadline = deadline
        self.pending = None  # kind eval: the query.Pending that is waited on
        self.trigger = None
        self.pattern = None
        self.answer = None  # kind reply: the answer's variable; kind event: the elapsed time's
        self.msg_id = None
        self.scope = None
        self.since = 0  # kind event: when the wait began (clock ns)


class Intention:
    """A stack of frames (the bottom one started by an external event) and its scheduling state."""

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
