"""Goals and intentions seen from the internal actions: .desire, .intend, .drop_*, .succeed_goal, .fail_goal."""

from __future__ import annotations

from collections import deque
from typing import TYPE_CHECKING

from stations.agentspeak.intentions import DONE, NOT_HANDLER, RUNNABLE, SUSPENDED, Event
from stations.agentspeak.plans import ADD_ACH, DEL_ACH
from stations.agentspeak.terms import Struct, atom, to_str
from stations.agentspeak.unify import unify

if TYPE_CHECKING:
    from stations.agentspeak.agent import Agent, Intention


def frames_for(ag: Agent, goal: Struct):
    """(intention, index) of frames whose goal +!g unifies with ``goal``, bottom first."""
    out = []
    for it in list(ag.intentions.values()):
        if it.state >= DONE:
            continue
        for i, fr in enumerate(it.stack):
            if fr.plan.kind == ADD_ACH and fr.handles is NOT_HANDLER and \
                    unify(goal, fr.event, {}, None):
                out.append((it, i))
                break
    return out


def intends(ag: Agent, goal: Struct) -> bool:
    return bool(frames_for(ag, goal))


def desires(ag: Agent, goal: Struct) -> bool:
    if intends(ag, goal):
        return True
    return any(ev.kind == ADD_ACH and unify(goal, ev.lit, {}, None) for ev in ag.events)


def remove_events_of(ag: Agent, it: Intention) -> None:
    if any(ev.intention is it for ev in ag.events):
        ag.events = deque(ev for ev in ag.events if ev.intention is not it)
    ag._parked = [p for p in ag._parked if p[1].intention is not it]


def drop_intention(ag: Agent, goal: Struct | None, current: Intention | None = None) -> None:
    if goal is None:
        if current is not None:
            remove_events_of(ag, current)
            ag._drop_quiet(current)
        return
    for it, _ in frames_for(ag, goal):
        remove_events_of(ag, it)
        ag._drop_quiet(it)


def drop_desire(ag: Agent, goal: Struct) -> None:
    keep = deque()
    for ev in ag.events:
        if ev.kind == ADD_ACH and unify(goal, ev.lit, {}, None):
            if ev.intention is not None:
                ag._drop_quiet(ev.intention)
            continue
        keep.append(ev)
    ag.events = keep
    drop_intention(ag, goal)


def succeed_goal(ag: Agent, goal: Struct) -> None:
    for it, i in frames_for(ag, goal):
        remove_events_of(ag, it)
        ag._cancel_wait(it)
        stack = it.stack
        while len(stack) > i:
            f2 = stack.pop()
            if f2.plan.atomic:
                ag._atomic_dec(it)
        if not stack:
            ag._finish(it)
            continue
        stack[-1].pc += 1
        if it.state != RUNNABLE:
            ag._make_runnable(it)
    # goals still in the event queue
    keep = deque()
    for ev in ag.events:
        if ev.kind == ADD_ACH and unify(goal, ev.lit, {}, None):
            it = ev.intention
            if it is not None and it.stack:
                it.stack[-1].pc += 1
                ag._make_runnable(it)
            continue
        keep.append(ev)
    ag.events = keep


def fail_goal(ag: Agent, goal: Struct) -> None:
    for it, i in frames_for(ag, goal):
        remove_events_of(ag, it)
        ag._cancel_wait(it)
        fr = it.stack[i]
        lit = fr.event
        was_runnable = it.state == RUNNABLE
        if (DEL_ACH, lit.functor, len(lit.args), lit.neg) in ag.plans:
            annots = (Struct("error", (atom("ia_failed"),)),
                      Struct("error_msg", (f"goal {to_str(lit.without_annots())} failed by .fail_goal",)))
            ag.events.append(Event(DEL_ACH, Struct(lit.functor, lit.args, lit.annots + annots, lit.neg),
                                     it, handles=fr))
            it.state = SUSPENDED
            if was_runnable:
                try:
                    ag.runnable.remove(it)
                except ValueError:
                    pass
        else:
            ag._drop(it, f"[{ag.name}] goal !{to_str(lit.without_annots())} failed by .fail_goal; "
                           f"intention {it.id} dropped")
