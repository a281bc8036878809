"""Goals and intentions seen from the internal actions: .desire, .intend, .drop_*, .succeed_goal, .fail_goal."""

from __future__ import annotations

from collections import deque
from typing import TYPE_CHECKING

from stations.agentspeak.intentions import DONE, NOT_HANDLER, RUNNABLE, SUSPENDED, Event
from stations.agentspeak.plans import ADD_ACH, ADD_TEST, DEL_ACH, DELETION_OF
from stations.agentspeak.terms import Struct, to_str
from stations.agentspeak.unify import resolve, unify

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
    """Jason's .fail_goal: drop the frames of ``goal`` (and those above), then post ``-!goal``
    (the argument alone, no annotations) when a plan is relevant for it; else, as Jason's
    findEventForFailure, the first frame below with a relevant deletion plan gets its ``-!``
    event if it is a goal addition; else the intention is dropped."""
    for it, i in frames_for(ag, goal):
        remove_events_of(ag, it)
        ag._cancel_wait(it)
        stack = it.stack
        lit = stack[i].event
        while len(stack) > i:
            f2 = stack.pop()
            if f2.plan.atomic:
                ag._atomic_dec(it)
        if it.state == RUNNABLE:
            try:
                ag.runnable.remove(it)
            except ValueError:
                pass
        ev = None
        if (DEL_ACH, goal.functor, len(goal.args), goal.neg) in ag.plans:
            u: dict = {}
            unify(goal, lit, u, None)  # Jason: the argument, with what matching the goal bound
            ev = Event(DEL_ACH, resolve(goal, u), it, handles=None)
        else:
            for j in range(len(stack) - 1, -1, -1):
                fr = stack[j]
                fe = fr.event
                k = fr.plan.kind
                if (DELETION_OF[k], fe.functor, len(fe.args), fe.neg) in ag.plans:
                    if k == ADD_ACH or k == ADD_TEST:
                        ev = Event(DELETION_OF[k], fe, it, handles=fr)
                    break
        if ev is not None:
            ag.events.append(ev)
            it.state = SUSPENDED
        else:
            ag._drop(it, f"[{ag.name}] goal !{to_str(lit.without_annots())} failed by .fail_goal "
                         f"and no plan handles it; intention {it.id} dropped")
    # a +!g still in the event queue becomes -!g (Jason's dropInEvent)
    if any(ev.kind == ADD_ACH for ev in ag.events):
        keep = deque()
        for ev in ag.events:
            if ev.kind == ADD_ACH and unify(goal, ev.lit, {}, None):
                ev = Event(DEL_ACH, ev.lit, ev.intention, handles=None)
            keep.append(ev)
        ag.events = keep
