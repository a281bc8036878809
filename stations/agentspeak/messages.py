"""Handling one incoming message: Jason's performatives (tell, achieve, askOne, tellHow, ...)."""

from __future__ import annotations

from typing import TYPE_CHECKING

from stations.agentspeak.errors import AslError, UnknownAgent
from stations.agentspeak.intentions import SUSPENDED, Event, Frame
from stations.agentspeak.plans import ADD_ACH, ADD_BEL, ADD_TEST, DEL_BEL, Op, Plan, compile_plan
from stations.agentspeak.query import Pending, first_solution, to_query
from stations.agentspeak.terms import (ANNOT_TAIL, ANNOTS_SELF, FALSE, SOURCE_SELF, PlanTerm, Struct, Var, atom,
                                       has_source, merge_annots, sort_annots, source_annots, to_str)
from stations.agentspeak.transport import Message
from stations.agentspeak.unify import resolve, resolve_fresh, unify

if TYPE_CHECKING:
    from stations.agentspeak.agent import Agent


def nested_source(t, sender: str):
    """Jason's add_nested_source: ``a`` from bob is ``a[source(bob)]``; ``a[source(carl)]``
    from bob is ``a[source(bob)[source(carl)]]``; lists element by element."""
    tt = type(t)
    if tt is Struct:
        src = ANNOTS_SELF if sender == "self" else source_annots(sender)
        annots = t.annots
        if not annots:
            return Struct(t.functor, t.args, src, t.neg)
        srcs = tuple([a for a in annots if type(a) is Struct and a.functor == "source" and len(a.args) == 1])
        if srcs:
            s0 = src[0]
            src = (Struct("source", s0.args, sort_annots(srcs)),)
            annots = tuple([a for a in annots if a not in srcs])
        return Struct(t.functor, t.args, merge_annots(annots, src), t.neg)
    if tt is tuple:
        return tuple([nested_source(x, sender) for x in t])
    return t


def _without_sources(t: Struct) -> Struct:
    if not has_source(t.annots):
        return t
    return Struct(t.functor, t.args, tuple([a for a in t.annots if not (
        type(a) is Struct and a.functor == "source" and len(a.args) == 1)]), t.neg)


def handle(ag: Agent, m: Message) -> None:
    """Handle one message: a reply to a waiting ask, or a performative (see docs/agentspeak.md)."""
    sender = m.sender
    if sender == ag.name:
        sender = "self"  # Jason: a message from oneself is source(self)
    if m.in_reply_to is not None:
        it = ag._reply_waiters.pop(m.in_reply_to, None)
        if it is not None:
            w = it.wait
            ag._cancel_wait(it)
            content = m.content
            if m.performative == "untell" and w.trigger == "askOne":
                content = FALSE  # Jason's kqml plans answer an askOne they cannot answer with untell
            else:
                content = nested_source(content, sender)  # as Jason's applyProcMsg
            unify(w.answer, content, w.scope, None)
            ag._make_runnable(it)
            return
    perf = m.performative
    content = m.content
    if perf == "tell":
        if type(content) is Struct and not content.annots:  # the common case, fast
            if content.args or content.functor != "false":
                added = ag.bb.add(Struct(content.functor, content.args,
                                         ANNOTS_SELF if sender == "self" else source_annots(sender), content.neg))
                if added is not None:
                    ag._bel_event(ADD_BEL, added)
            return
        items = content if type(content) is tuple else (content,)
        for c in items:
            if type(c) is Struct and not (c.functor == "false" and not c.args):
                added = ag.bb.add(nested_source(c, sender))
                if added is not None:
                    ag._bel_event(ADD_BEL, added)
    elif perf == "untell":
        src = ANNOTS_SELF if sender == "self" else source_annots(sender)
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
            if not content.annots:
                g = Struct(content.functor, content.args,
                           ANNOTS_SELF if sender == "self" else source_annots(sender), content.neg)
            else:
                g = nested_source(content, sender)
            ag.events.append(Event(ADD_ACH, g, None))
    elif perf == "unachieve":
        if type(content) is Struct:
            ag.drop_desire(content)
    elif perf == "askOne":
        _answer_ask_one(ag, m, sender)
    elif perf == "askAll":
        _answer_ask_all(ag, m)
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


def _reply(ag: Agent, m: Message, perf: str, content) -> None:
    try:
        ag.send(Message(perf, ag.name, m.sender, content, ag.next_msg_id(), m.msg_id))
    except UnknownAgent:
        ag.warn(f"[{ag.name}] cannot answer unknown agent '{m.sender}'")


def _bel_no_source_self(ag: Agent, content: Struct):
    """Jason 3's ``kqml::bel_no_source_self``: each belief (or rule) matching
    ``Content[|LA]``, answered as ``F(Args)[LA without source(self)]``."""
    la = Var("LA")
    pattern = Struct(content.functor, content.args, content.annots + (Struct(ANNOT_TAIL, (la,)),), content.neg)
    s: dict = {}
    for _ in to_query(pattern, ag.internal_actions).solve(ag, s, []):
        annots = resolve(la, s)
        if type(annots) is not tuple:  # a rule's answer has no annotations of its own
            annots = ()
        args = tuple([resolve(a, s) for a in content.args])
        yield Struct(content.functor, args, tuple([a for a in annots if a != SOURCE_SELF]), content.neg)


def _answer_ask_one(ag: Agent, m: Message, sender: str) -> None:
    """Jason 3's kqmlPlans.asl askOne: a matching belief (or rule) is answered with its own
    annotations but source(self); else the test goal ``?Content[source(Sender)]`` is tried with
    the agent's +?g plans; untell when there is no answer."""
    content = m.content
    if type(content) is not Struct:
        _reply(ag, m, "untell", content)
        return
    content = resolve_fresh(content, {})  # the asker's variables are not ours
    try:
        for ans in _bel_no_source_self(ag, content):
            _reply(ag, m, "tell", ans)
            return
    except (Pending, AslError) as exc:
        ag.warn(f"[{ag.name}] could not answer askOne {to_str(content)} from {m.sender}: {exc}")
        _reply(ag, m, "untell", content)
        return
    ca = nested_source(content, sender)
    if (ADD_TEST, ca.functor, len(ca.args), ca.neg) not in ag.plans:
        _reply(ag, m, "untell", content)
        return
    # the test goal goes to the +?g plans in an intention of its own, as the kqml plan's ?CA
    it = ag._new_intention()
    fr = Frame(_ask_plan(), {}, Struct("kqml_received", (atom(sender), atom("askOne"), content)))
    fr.act = (m, ca)
    it.stack.append(fr)
    it.state = SUSPENDED
    ag.events.append(Event(ADD_TEST, ca, it))


def _answer_ask_all(ag: Agent, m: Message) -> None:
    """Jason 3's kqmlPlans.asl askAll: the list of every answer of ``bel_no_source_self``."""
    content = m.content
    out = []
    if type(content) is Struct:
        content = resolve_fresh(content, {})
        try:
            out = list(_bel_no_source_self(ag, content))
        except (Pending, AslError) as exc:
            ag.warn(f"[{ag.name}] could not answer askAll {to_str(content)} from {m.sender}: {exc}")
            out = []
    _reply(ag, m, "tell", tuple(out))


class AskReplyOp(Op):
    """The end of an askOne answered by a +?g plan: send the instantiated question back."""

    __slots__ = ()

    def __init__(self) -> None:
        self.term = None
        self.loc = None

    def run(self, ag, it, fr):
        m, ca = fr.act
        fr.act = None
        _reply(ag, m, "tell", _without_sources(resolve(ca, fr.scope)))
        fr.pc += 1


def ask_failed(ag: Agent, it, f) -> bool:
    """An intention answering an askOne failed: untell (test_goal_failed), else Jason's
    kqmlError plan prints the error and the asker gets no answer. True when ``it`` was one."""
    if not it.stack or it.stack[0].plan is not _ASK[0]:
        return False
    fr = it.stack[0]
    m, ca = fr.act if fr.act is not None else (None, None)
    if m is not None:
        if f.error == "test_goal_failed":
            _reply(ag, m, "untell", m.content)
        else:
            ag.out(f"[{ag.name}] Communication error -- {f.error}: {f.message}")
    ag._drop_quiet(it)
    return True


_ASK: list = [None]


def _ask_plan() -> Plan:
    p = _ASK[0]
    if p is None:
        head = Struct("kqml_received", (Var("S"), atom("askOne"), Var("C")))
        p = _ASK[0] = Plan(None, ADD_ACH, head, None, (_TestPlaceholder(), AskReplyOp()), None,
                           "+!kqml_received(S, askOne, C) <- ?C; (answer)")
    return p


class _TestPlaceholder(Op):
    """Stands for the ``?CA`` the intention is suspended on (never run)."""

    __slots__ = ()

    def __init__(self) -> None:
        self.term = None
        self.loc = None

    def run(self, ag, it, fr):  # pragma: no cover - the frame starts suspended on the test goal
        fr.pc += 1
