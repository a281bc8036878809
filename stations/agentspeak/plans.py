"""Compiling parsed programs: plans become flat tuples of small op objects (jumps for if/while/for).

Each op's ``run(agent, intention, frame)`` executes one body formula. Ops raise :class:`Fail`
for a failing formula; the agent turns it into Jason's goal-failure handling.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

from stations.agentspeak import ast
from stations.agentspeak.errors import Location
from stations.agentspeak.query import Query, QTrue, Rule, to_query
from stations.agentspeak.terms import Struct, Term, Var, atom, to_str

# trigger kinds
ADD_BEL, DEL_BEL, ADD_ACH, DEL_ACH, ADD_TEST, DEL_TEST = "+", "-", "+!", "-!", "+?", "-?"
TRIGGER_KIND = {("+", "bel"): ADD_BEL, ("-", "bel"): DEL_BEL, ("+", "ach"): ADD_ACH,
                ("-", "ach"): DEL_ACH, ("+", "test"): ADD_TEST, ("-", "test"): DEL_TEST}
DELETION_OF = {ADD_BEL: DEL_BEL, DEL_BEL: DEL_BEL, ADD_ACH: DEL_ACH, DEL_ACH: DEL_ACH,
               ADD_TEST: DEL_TEST, DEL_TEST: DEL_TEST}


class Fail(Exception):
    """A body formula failed: Jason's error id, a message, and the formula."""

    def __init__(self, error: str, message: str, op=None, goal_event=None, annots: tuple = ()) -> None:
        super().__init__(message)
        self.error = error
        self.message = message
        self.op = op
        self.goal_event = goal_event
        self.annots = annots


class Plan:
    """A compiled plan: trigger kind and literal, context query, body ops, label and flags."""

    __slots__ = ("label", "kind", "head", "context", "body", "atomic", "loc", "text", "key",
                 "head_annots", "head_vars", "ends", "sig")

    def __init__(self, label, kind, head, context, body, loc, text, ends: frozenset | None = None) -> None:
        self.label = label
        # pcs where only the end jumps of if-blocks remain: the plan is finished there (Jason
        # inserts an if's block in the body, so the plan ends with its block's last formula)
        self.ends = ends
        self.kind = kind
        self.head = head
        self.context = context
        self.body = body
        self.loc = loc
        self.text = text
        self.sig = None  # the plan's text without its label: Jason's plan equality (.add_plan)
        self.key = (kind, head.functor, len(head.args), head.neg)
        self.head_annots = head.annots
        self.atomic = label is not None and any(
            type(a) is Struct and a.functor == "atomic" and not a.args for a in label.annots)
        # distinct variables only: the head unifies by building a dict
        args = head.args
        simple = all(type(a) is Var and a.name != "_" for a in args) and len(set(map(id, args))) == len(args)
        self.head_vars = tuple(args) if simple else None

    @property
    def name(self) -> str:
        """How errors name the plan: its label, else its trigger."""
        if self.label is not None and self.label.functor != ast.ANON_LABEL:
            return "@" + self.label.functor
        return self.kind + to_str(self.head)

    def __repr__(self) -> str:
        return self.text


class ActionRule:
    """``action head : precondition <- steps.``: steps are ('call'|'+'|'-', term, loc)."""

    __slots__ = ("head", "precondition", "steps", "loc", "key")

    def __init__(self, head: Struct, precondition: Query, steps: list, loc: Location) -> None:
        self.head = head
        self.precondition = precondition
        self.steps = steps
        self.loc = loc
        self.key = (head.functor, len(head.args))


@dataclass
class CompiledProgram:
    """Everything an agent starts from; shared by agents built from the same source."""

    file: str
    beliefs: list = field(default_factory=list)
    rules: dict = field(default_factory=dict)
    goals: list = field(default_factory=list)
    plans: list = field(default_factory=list)
    actions: dict = field(default_factory=dict)


# ---------------------------------------------------------------------------------------------
# ops

class Op:
    __slots__ = ("loc", "term")

    def code(self) -> Term:
        return self.term if self.term is not None else atom("true")


def _builder(term):
    from stations.agentspeak.build import args_builder
    return args_builder(term) if type(term) is Struct else None


class AchieveOp(Op):
    """``!g``: post +!g for this intention (tail call when it is the plan's last formula)."""

    __slots__ = ("last", "build")

    def __init__(self, term, loc, last: bool) -> None:
        self.term = term
        self.loc = loc
        self.last = last
        self.build = _builder(term)

    def run(self, ag, it, fr):
        ag._achieve(it, fr, self)


class AchieveNewOp(Op):
    """``!!g``: post +!g as a new intention; this one goes on."""

    __slots__ = ("build",)

    def __init__(self, term, loc) -> None:
        self.term = term
        self.loc = loc
        self.build = _builder(term)

    def run(self, ag, it, fr):
        ag._achieve_new(fr, self)
        fr.pc += 1


class TestOp(Op):
    __slots__ = ("query", "build")

    def __init__(self, term, loc) -> None:
        self.term = term
        self.loc = loc
        self.query = to_query(term) if type(term) is Struct else None
        self.build = _builder(term)

    def run(self, ag, it, fr):
        ag._test(it, fr, self)


class AddBelOp(Op):
    """``+b``, ``+<b``, ``+>b`` (at the end) and ``++b`` (its event a new intention).

    As Jason's default ``intBels=sameFocus``: the ``+b`` event belongs to this intention, which
    waits until the event is handled (its plan, when one applies, runs on top of this one) and
    then goes on with the next formula."""

    __slots__ = ("at_end", "build", "new_focus")

    def __init__(self, term, loc, at_end: bool, new_focus: bool = False) -> None:
        self.term = term
        self.loc = loc
        self.at_end = at_end
        self.build = _builder(term)
        self.new_focus = new_focus

    def run(self, ag, it, fr):
        added = ag.bb.add(ag._bel_literal(self, fr.scope), self.at_end)
        if added is None:
            fr.pc += 1
        elif self.new_focus:
            ag._bel_event(ADD_BEL, added)
            fr.pc += 1
        else:
            ag._focus_event(ADD_BEL, added, it)


class DelBelOp(Op):
    """``-b`` and ``--b`` (its event a new intention); the event's focus as for ``+b``."""

    __slots__ = ("build", "new_focus")

    def __init__(self, term, loc, new_focus: bool = False) -> None:
        self.term = term
        self.loc = loc
        self.build = _builder(term)
        self.new_focus = new_focus

    def run(self, ag, it, fr):
        removed = ag._del_bel_op(fr, self)
        if removed is None:
            fr.pc += 1
        elif self.new_focus:
            ag._bel_event(DEL_BEL, removed)
            fr.pc += 1
        else:
            ag._focus_event(DEL_BEL, removed, it)


class UpdBelOp(Op):
    """``-+b``: the ``-b`` event is a new intention's, the ``+b`` event this intention's."""

    __slots__ = ("build",)

    def __init__(self, term, loc) -> None:
        self.term = term
        self.loc = loc
        self.build = _builder(term)

    def run(self, ag, it, fr):
        removed, added = ag.bb.replace_self(ag._bel_literal(self, fr.scope))
        if removed is not None:
            ag._bel_event(DEL_BEL, removed)  # Jason: the removal's event is external
        if added is not None:
            ag._focus_event(ADD_BEL, added, it)
        else:
            fr.pc += 1


class ActionOp(Op):
    """An environment action or an action-rule."""

    __slots__ = ()

    def __init__(self, term, loc) -> None:
        self.term = term
        self.loc = loc

    def run(self, ag, it, fr):
        ag._action(it, fr, self)


class IAOp(Op):
    __slots__ = ("name", "args", "fn")

    def __init__(self, term, loc, fn) -> None:
        self.term = term
        self.loc = loc
        self.name = term.functor
        self.args = term.args
        self.fn = fn

    def run(self, ag, it, fr):
        fn = self.fn
        if fn is None:
            fn = ag.internal_actions.get(self.name)
            if fn is None:
                raise Fail("ia_failed", f"unknown internal action {self.name}", self)
        r = fn(ag, it, fr.scope, [], self.args)
        if r is True:
            fr.pc += 1
            return
        if r is False or r is None:
            raise Fail("ia_failed", f"internal action {self.name} failed", self)
        for _ in r:
            fr.pc += 1
            return
        raise Fail("ia_failed", f"internal action {self.name} failed", self)


class ExprOp(Op):
    """A relational formula in a body (``X = Y + 1``, ``X > 3``): fails without a solution."""

    __slots__ = ("query",)

    def __init__(self, term, loc) -> None:
        self.term = term
        self.loc = loc
        self.query = to_query(term)

    def run(self, ag, it, fr):
        for _ in self.query.solve(ag, fr.scope, []):
            fr.pc += 1
            return
        raise Fail("constraint_failed", f"{to_str(self.term)} is false", self)


class CondJumpOp(Op):
    """``if``/``elif`` test: on to the block when it holds, else to ``target``."""

    __slots__ = ("query", "target")

    def __init__(self, term, loc) -> None:
        self.term = term
        self.loc = loc
        self.query = to_query(term)
        self.target = -1

    def run(self, ag, it, fr):
        for _ in self.query.solve(ag, fr.scope, []):
            fr.pc += 1
            return
        fr.pc = self.target


class JumpOp(Op):
    """Structural jump (end of a block); runs its target at once, costing no cycle."""

    __slots__ = ("target", "forward")

    def __init__(self, loc, forward: bool = False) -> None:
        self.term = None
        self.loc = loc
        self.target = -1
        self.forward = forward  # the end of an if-block (loops jump back)

    def run(self, ag, it, fr):
        fr.pc = t = self.target
        if t < len(fr.body):
            fr.body[t].run(ag, it, fr)


class WhileOp(Op):
    """``while`` test: bindings made by the previous test and iteration are undone first."""

    __slots__ = ("query", "target", "slot")

    def __init__(self, term, loc, slot: int) -> None:
        self.term = term
        self.loc = loc
        self.query = to_query(term)
        self.target = -1
        self.slot = slot

    def run(self, ag, it, fr):
        loops = fr.loops
        if loops is None:
            loops = fr.loops = {}
        saved = loops.get(self.slot)
        s = fr.scope
        if saved is None:
            loops[self.slot] = saved = dict(s)
        else:
            _restore(s, saved)
        for _ in self.query.solve(ag, s, []):
            fr.pc += 1
            return
        _restore(s, saved)
        del loops[self.slot]
        fr.pc = self.target


class ForOp(Op):
    """``for``: all solutions are computed on entry; each iteration starts from them."""

    __slots__ = ("query", "target", "slot", "vars")

    def __init__(self, term, loc, slot: int) -> None:
        from stations.agentspeak.unify import collect_vars
        self.term = term
        self.loc = loc
        self.query = to_query(term)
        self.target = -1
        self.slot = slot
        self.vars = tuple(v for v in collect_vars(term, []) if v.name != "_")

    def run(self, ag, it, fr):
        from stations.agentspeak.unify import resolve
        loops = fr.loops
        if loops is None:
            loops = fr.loops = {}
        state = loops.get(self.slot)
        s = fr.scope
        if state is None:
            saved = dict(s)
            sols = []
            trail: list = []
            for _ in self.query.solve(ag, s, trail):
                sols.append({v: resolve(v, s) for v in self.vars if v not in saved})
            state = loops[self.slot] = [saved, sols, 0]
        saved, sols, i = state
        _restore(s, saved)
        if i < len(sols):
            s.update(sols[i])
            state[2] = i + 1
            fr.pc += 1
            return
        del loops[self.slot]
        fr.pc = self.target


def _restore(s: dict, saved: dict) -> None:
    if len(s) != len(saved):
        s.clear()
        s.update(saved)


# ---------------------------------------------------------------------------------------------
# compiler

def compile_plan(p: ast.PlanDecl, ias: dict) -> Plan:
    kind = TRIGGER_KIND[(p.trigger.op, p.trigger.type)]
    ops: list = []
    slots = [0]
    _compile_body(p.body, ops, ias, slots)
    if ops and type(ops[-1]) is AchieveOp:
        ops[-1].last = True
    context = to_query(p.context, ias) if p.context is not None else None
    if type(context) is QTrue:
        context = None
    text = p.text or ast.plan_text(p)
    plan = Plan(p.label, kind, p.trigger.literal, context, tuple(ops), p.loc, text, _end_pcs(ops))
    plan.sig = ast.plan_text(replace(p, label=None)) if p.label is not None else ast.plan_text(p)
    return plan


def with_label(plan: Plan, label: Struct | None) -> Plan:
    """The same plan under another label (plans are shared by the agents of one program)."""
    p = Plan(label, plan.kind, plan.head, plan.context, plan.body, plan.loc, plan.text, plan.ends)
    p.sig = plan.sig
    return p


def _end_pcs(ops: list) -> frozenset | None:
    """The pcs of if-block end jumps that lead (through other such jumps) to the plan's end."""
    n = len(ops)
    ends = set()
    for i, op in enumerate(ops):
        t = i
        while t < n and type(ops[t]) is JumpOp and ops[t].forward:
            t = ops[t].target
        if t >= n and t != i:
            ends.add(i)
    return frozenset(ends) if ends else None


def _compile_body(body: list, ops: list, ias: dict, slots: list) -> None:
    for f in body:
        k = f.kind
        if k == "!":
            ops.append(AchieveOp(f.term, f.loc, False))
        elif k == "!!":
            ops.append(AchieveNewOp(f.term, f.loc))
        elif k == "?":
            ops.append(TestOp(f.term, f.loc))
        elif k == "+" or k == "+<":
            ops.append(AddBelOp(f.term, f.loc, False))
        elif k == "+>":
            ops.append(AddBelOp(f.term, f.loc, True))
        elif k == "++":
            ops.append(AddBelOp(f.term, f.loc, False, new_focus=True))
        elif k == "-":
            ops.append(DelBelOp(f.term, f.loc))
        elif k == "--":
            ops.append(DelBelOp(f.term, f.loc, new_focus=True))
        elif k == "-+":
            ops.append(UpdBelOp(f.term, f.loc))
        elif k == "action":
            ops.append(ActionOp(f.term, f.loc))
        elif k == "ia":
            ops.append(IAOp(f.term, f.loc, ias.get(f.term.functor)))
        elif k == "expr":
            ops.append(ExprOp(f.term, f.loc))
        elif k == "if":
            end_jumps = []
            for cond, block in f.branches:
                cj = CondJumpOp(cond, f.loc)
                ops.append(cj)
                _compile_body(block, ops, ias, slots)
                j = JumpOp(f.loc, forward=True)
                ops.append(j)
                end_jumps.append(j)
                cj.target = len(ops)
            if f.else_body is not None:
                _compile_body(f.else_body, ops, ias, slots)
            for j in end_jumps:
                j.target = len(ops)
        elif k == "while":
            slots[0] += 1
            w = WhileOp(f.cond, f.loc, slots[0])
            start = len(ops)
            ops.append(w)
            _compile_body(f.body, ops, ias, slots)
            j = JumpOp(f.loc)
            j.target = start
            ops.append(j)
            w.target = len(ops)
        elif k == "for":
            slots[0] += 1
            fo = ForOp(f.cond, f.loc, slots[0])
            start = len(ops)
            ops.append(fo)
            _compile_body(f.body, ops, ias, slots)
            j = JumpOp(f.loc)
            j.target = start
            ops.append(j)
            fo.target = len(ops)
        else:  # pragma: no cover - the parser makes no other kind
            raise ValueError(k)


def compile_action(a: ast.ActionDecl, ias: dict) -> ActionRule:
    pre = to_query(a.precondition, ias) if a.precondition is not None else None
    steps = [(st.kind, st.term, st.loc) for st in a.steps]
    return ActionRule(a.head, pre, steps, a.loc)


def compile_program(prog: ast.Program, ias: dict) -> CompiledProgram:
    """Plans, rules, action-rules, initial beliefs and goals of a parsed program."""
    out = CompiledProgram(prog.file)
    for b in prog.beliefs:
        out.beliefs.append(b.literal)
    for r in prog.rules:
        key = (r.head.functor, len(r.head.args), r.head.neg)
        out.rules.setdefault(key, []).append(Rule(r.head, to_query(r.body, ias), r.loc))
    for g in prog.goals:
        out.goals.append(g.literal)
    for p in prog.plans:
        out.plans.append(compile_plan(p, ias))
    for a in prog.actions:
        rule = compile_action(a, ias)
        out.actions.setdefault(rule.key, []).append(rule)
    return out


__all__ = ["Plan", "ActionRule", "CompiledProgram", "compile_program", "compile_plan", "Fail",
           "ADD_BEL", "DEL_BEL", "ADD_ACH", "DEL_ACH", "ADD_TEST", "DEL_TEST", "Var"]
