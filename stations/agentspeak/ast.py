"""The parsed form of an AgentSpeak program: declarations and body formulas, each with a location.

Terms inside the tree are runtime terms (``stations.agentspeak.terms``); formulas (contexts, rule
bodies) are terms whose functors are the operators ``& | not < <= > >= == \\== = =..``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from stations.agentspeak.errors import Location
from stations.agentspeak.terms import Struct, Term, Var, to_str


@dataclass(slots=True, eq=False)
class Formula:
    """One body formula. kind: ! !! ? + +> - -+ action ia expr."""

    kind: str
    term: Term
    loc: Location


@dataclass(slots=True, eq=False)
class If:
    """``if (c) {..} elif (c) {..} else {..}``: branches are (condition, body) pairs."""

    branches: list
    else_body: list | None
    loc: Location
    kind: str = "if"


@dataclass(slots=True, eq=False)
class While:
    cond: Term
    body: list
    loc: Location
    kind: str = "while"


@dataclass(slots=True, eq=False)
class For:
    cond: Term
    body: list
    loc: Location
    kind: str = "for"


@dataclass(slots=True, eq=False)
class Trigger:
    """op is '+' or '-'; type is 'bel', 'ach' (achievement goal) or 'test'."""

    op: str
    type: str
    literal: Term
    loc: Location


@dataclass(slots=True, eq=False)
class PlanDecl:
    label: Struct | None
    trigger: Trigger
    context: Term | None
    body: list
    loc: Location
    text: str = ""


@dataclass(slots=True, eq=False)
class RuleDecl:
    head: Struct
    body: Term
    loc: Location


@dataclass(slots=True, eq=False)
class BeliefDecl:
    literal: Struct
    loc: Location


@dataclass(slots=True, eq=False)
class GoalDecl:
    literal: Struct
    loc: Location


@dataclass(slots=True, eq=False)
class ActionStep:
    """One step of an action-rule body: kind 'call' (a registered function), '+' or '-' (a literal)."""

    kind: str
    term: Struct
    loc: Location


@dataclass(slots=True, eq=False)
class ActionDecl:
    """``action name(Args) : precondition <- f1(..); f2(..); +lit; -lit.``"""

    head: Struct
    precondition: Term | None
    steps: list
    loc: Location


@dataclass(slots=True, eq=False)
class Program:
    file: str
    beliefs: list = field(default_factory=list)
    rules: list = field(default_factory=list)
    goals: list = field(default_factory=list)
    plans: list = field(default_factory=list)
    actions: list = field(default_factory=list)


# ---------------------------------------------------------------------------------------------
# Printing (parse -> print -> parse gives the same program)

# The functor of an anonymous label, @[atomic] (Jason names it l__N; nothing shows ours)
ANON_LABEL = ""

TRIGGER_PREFIX = {("+", "bel"): "+", ("-", "bel"): "-", ("+", "ach"): "+!", ("-", "ach"): "-!",
                  ("+", "test"): "+?", ("-", "test"): "-?"}


def term_text(t: Term) -> str:
    if type(t) is Var:
        return t.name
    return to_str(t)


def formula_text(f) -> str:
    k = f.kind
    if k == "if":
        parts = []
        for i, (c, b) in enumerate(f.branches):
            parts.append(("if" if i == 0 else "elif") + " (" + term_text(c) + ") " + block_text(b))
        if f.else_body is not None:
            parts.append("else " + block_text(f.else_body))
        return " ".join(parts)
    if k == "while":
        return "while (" + term_text(f.cond) + ") " + block_text(f.body)
    if k == "for":
        return "for (" + term_text(f.cond) + ") " + block_text(f.body)
    if k in ("action", "ia", "expr"):
        return term_text(f.term)
    return k + term_text(f.term)


def block_text(body: list) -> str:
    return "{ " + "; ".join(formula_text(f) for f in body) + " }"


def trigger_text(t: Trigger) -> str:
    return TRIGGER_PREFIX[(t.op, t.type)] + term_text(t.literal)


def label_text(label: Struct) -> str:
    if label.functor == ANON_LABEL:
        return "@[" + ",".join(term_text(a) for a in label.annots) + "]"
    return "@" + term_text(label)


def plan_text(p: PlanDecl) -> str:
    s = ""
    if p.label is not None:
        s += label_text(p.label) + " "
    s += trigger_text(p.trigger)
    if p.context is not None:
        s += " : " + term_text(p.context)
    if p.body:
        s += " <- " + "; ".join(formula_text(f) for f in p.body)
    return s + "."


def map_plan(p: PlanDecl, fn) -> PlanDecl:
    """A copy of ``p`` with every term replaced by ``fn(term)`` (a plan term taking the values
    of the plan it is written in)."""

    def body(items: list) -> list:
        out = []
        for f in items:
            k = f.kind
            if k == "if":
                out.append(If([(fn(c), body(b)) for c, b in f.branches],
                              body(f.else_body) if f.else_body is not None else None, f.loc))
            elif k == "while":
                out.append(While(fn(f.cond), body(f.body), f.loc))
            elif k == "for":
                out.append(For(fn(f.cond), body(f.body), f.loc))
            else:
                out.append(Formula(k, fn(f.term), f.loc))
        return out

    t = p.trigger
    return PlanDecl(fn(p.label) if p.label is not None else None, Trigger(t.op, t.type, fn(t.literal), t.loc),
                    fn(p.context) if p.context is not None else None, body(p.body), p.loc)


def program_text(prog: Program) -> str:
    """The whole program as text, one declaration per line."""
    out = []
    for b in prog.beliefs:
        out.append(term_text(b.literal) + ".")
    for r in prog.rules:
        out.append(term_text(r.head) + " :- " + term_text(r.body) + ".")
    for g in prog.goals:
        out.append("!" + term_text(g.literal) + ".")
    for a in prog.actions:
        s = "action " + term_text(a.head)
        if a.precondition is not None:
            s += " : " + term_text(a.precondition)
        if a.steps:
            s += " <- " + "; ".join(("" if st.kind == "call" else st.kind) + term_text(st.term) for st in a.steps)
        out.append(s + ".")
    for p in prog.plans:
        out.append(plan_text(p))
    return "\n".join(out) + "\n"
