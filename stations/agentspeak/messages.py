"""Handling one incoming message: Jason's performatives (tell, achieve, askOne, tellHow, ...)."""

from __future__ import annotations

from typing import TYPE_CHECKING

from stations.agentspeak.errors import AslError, UnknownAgent
from stations.agentspeak.intentions import Event
from stations.agentspeak.plans import ADD_ACH, ADD_BEL, DEL_BEL, compile_plan
from stations.agentspeak.query import Pending, all_solutions, first_solution, to_query
from stations.agentspeak.terms import FALSE, PlanTerm, Struct, merge_annots, source_annots, to_str
from stations.agentspeak.transport import Message
from stations.agentspeak.unify import resolve, unify

if TYPE_CHECKING:
    from stations.agentspeak.agent import Agent


def handle(ag: Agent, m: Message) -> None:
    """Handle one message: a reply to a waiting ask, or a performative (see docs/agentspeak.md)."""
    if m.in_reply_to is not None:
        it = ag._reply_waiters.pop(m.in_reply_to, None)
        if it is not None:
            w = it.wait
            ag._cancel_wait(it)
            content = m.content
            unify(w.answer, content, w.scope, None)
            ag._make_runnable(it)
            return
    perf = m.performative
    src = source_annots(m.sender)
    content = m.content
    if perf == "tell":
        items = content if type(content) is tuple else (content,)
        for c in items:
            if type(c) is Struct and c is not FALSE and not (c.functor == "false" and not c.args):
                added = ag.bb.add(Struct(c.functor, c.args, merge_annots(c.annots, src), c.neg))
                if added is not None:
                    ag._bel_event(ADD_BEL, added)
    elif perf == "untell":
        items = content if type(content) is tuple else (content,)
        for c in items:
            if type(c) is not Struct:
                continue
            key = c.key
            targets = []
            if c.ground:
                b = ag.bb.get_ground(key, c.args)
                if b is not None:
                    targets.append(b)
            else:
                for b in ag.bb.candidates(key):
                    if unify(c.without_annots(), b.without_annots(), {}, None):
                        targets.append(b)
                        break
            for b in targets:
                removed = ag.bb.remove_exact(b, src)
                if removed is not None:
                    ag._bel_event(DEL_BEL, removed)
    elif perf == "achieve":
        if type(content) is Struct:
            ag.events.append(Event(ADD_ACH, Struct(content.functor, content.args,
                                                      merge_annots(content.annots, src), content.neg), None))
    elif perf == "unachieve":
        if type(content) is Struct:
            ag.drop_desire(content)
    elif perf in ("askOne", "askAll"):
        try:
            q = to_query(content, ag.internal_actions)
            if perf == "askOne":
                s: dict = {}
                ans = resolve(content, s) if first_solution(q, ag, s, []) else FALSE
            else:
                ans = tuple(all_solutions(q, ag, {}, content))
        except (Pending, AslError) as exc:
            ag.warn(f"[{ag.name}] could not answer {perf} {to_str(content)} from {m.sender}: {exc}")
            ans = FALSE if perf == "askOne" else ()
        try:
            ag.send(Message("tell", ag.name, m.sender, ans, ag.next_msg_id(), m.msg_id))
        except UnknownAgent:
            ag.warn(f"[{ag.name}] cannot answer unknown agent '{m.sender}'")
    elif perf == "tellHow":
        try:
            if type(content) is PlanTerm:
                ag.add_plan(compile_plan(content.plan, ag.internal_actions))
            elif type(content) is str:
                ag.add_plan(content)
            elif type(content) is tuple:
                for c in content:
                    ag.add_plan(c if type(c) is str else c.text[1:-1] + ".")
        except AslError as exc:
            ag.warn(f"[{ag.name}] bad tellHow from {m.sender}: {exc}")
    elif perf == "untellHow":
        label = content.functor if type(content) is Struct else str(content).lstrip("@")
        ag.remove_plan(label)
    elif perf == "askHow":
        texts = []
        if type(content) is PlanTerm:
            trig = content.plan.trigger
            from stations.agentspeak.plans import TRIGGER_KIND
            kind = TRIGGER_KIND[(trig.op, trig.type)]
            for p in ag.plan_list:
                if p.kind == kind and unify(trig.literal, p.head, {}, None):
                    texts.append(p.text)
        try:
            ag.send(Message("tell", ag.name, m.sender, tuple(texts), ag.next_msg_id(), m.msg_id))
        except UnknownAgent:
            pass
    else:
        ag.warn(f"[{ag.name}] unknown performative {perf} from {m.sender}")
