"""An agent's mind, queryable: its beliefs, pending events, intentions and its PLC's I/O image.

The queryable `cell/<c>/agent/NAME/mind` answers with an `AgentMind/1`. The snapshot is taken on the
agent's own thread, between two cycles (the query waits for it, never the agent), so it is
consistent: what the agent believed and intended at one cycle. Literals are Jason text. Each
intention lists its stack from the bottom (the goal that started it) to the top (the plan it runs
now), each frame with its plan's name and the formula it is at.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from typing import Any

import zenoh

from bus import codec, keys
from bus.messages import AgentMind
from bus.session import Bus
from stations.agentspeak.agent import Agent
from stations.agentspeak.errors import AslError
from stations.agentspeak.intentions import DONE, DROPPED, RUNNABLE, SUSPENDED, WAITING, Intention
from stations.agentspeak.terms import to_str
from stations.agentspeak.unify import resolve
from stations.plc.scan import PlcSnapshot
from stations.runner import AgentRunner

log = logging.getLogger(__name__)

STATES = {RUNNABLE: "runnable", SUSPENDED: "suspended", WAITING: "waiting", DONE: "done", DROPPED: "dropped"}
_PREFIX = {"AchieveOp": "!", "AchieveNewOp": "!!", "TestOp": "?", "AddBelOp": "+", "DelBelOp": "-",
           "UpdBelOp": "-+"}


def mind_of(agent: Agent, plc: PlcSnapshot | None = None) -> AgentMind:
    """The agent's mind now (call on the agent's thread)."""
    beliefs = tuple(to_str(b) for b in agent.bb)
    events = tuple(ev.kind + to_str(ev.lit) for ev in agent.events)
    intentions = tuple(_intention(it) for it in sorted(agent.intentions.values(), key=lambda i: i.id))
    return AgentMind(agent.name, agent.cycles, beliefs, events, intentions, plc_dict(plc) if plc else {})


def _intention(it: Intention) -> dict[str, Any]:
    stack = []
    top = it.stack[-1] if it.stack else None
    for fr in it.stack:
        pc = fr.pc
        # an internal action that waits (.wait, an ask's answer) has already moved past itself
        if fr is top and it.wait is not None and it.wait.kind in ("event", "timer", "reply") and pc > 0:
            pc -= 1
        op = fr.body[pc] if pc < len(fr.body) else None
        at = ""
        line = 0
        if op is not None and getattr(op, "term", None) is not None:
            try:
                code = resolve(op.term, fr.scope)
            except AslError:
                code = op.term
            at = _PREFIX.get(type(op).__name__, "") + to_str(code)
            line = op.loc.line if op.loc is not None else 0
        stack.append({"plan": fr.plan.name, "trigger": fr.plan.kind + to_str(fr.event), "at": at, "line": line})
    return {"id": it.id, "state": STATES.get(it.state, str(it.state)),
            "waiting": it.wait.kind if it.wait is not None else "", "stack": stack}


def plc_dict(snap: PlcSnapshot) -> dict[str, Any]:
    """A PLC snapshot as a plain map."""
    return snap.as_dict()


class MindServer:
    """Answers the agent's `mind` queryable from the agent's thread."""

    def __init__(self, bus: Bus, agent: Agent, runner: AgentRunner,
                 plc: Callable[[], PlcSnapshot] | None = None) -> None:
        self._bus = bus
        self._agent = agent
        self._runner = runner
        self._plc = plc
        self.key = keys.agent_mind(bus.cell, agent.name)
        self._queryable: zenoh.Queryable | None = None

    def setup(self) -> MindServer:
        self._queryable = self._bus.session.declare_queryable(self.key, self._on_query)
        return self

    def _on_query(self, query: zenoh.Query) -> None:
        self._runner.call_soon(lambda: self._answer(query))

    def _answer(self, query: zenoh.Query) -> None:
        try:
            mind = mind_of(self._agent, self._plc() if self._plc is not None else None)
            query.reply(self.key, self._bus.encode(self.key, mind), encoding=codec.zenoh_encoding(mind))
        except Exception as exc:  # noqa: BLE001 - an inspector's question must never stop the agent
            log.warning("%s: could not answer the mind query: %s", self._agent.name, exc)
        finally:
            query.drop()

    def shutdown(self) -> None:
        if self._queryable is not None:
            try:
                self._queryable.undeclare()
            except zenoh.ZError:
                pass
            self._queryable = None
