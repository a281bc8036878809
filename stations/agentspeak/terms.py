"""AgentSpeak terms: variables, structures (literals and atoms), lists, expressions, and printing.

Runtime values are plain Python where possible: numbers are ``int``/``float``, strings are
``str``, proper lists are ``tuple``. Atoms and literals are :class:`Struct`; a partial list
``[a,b|T]`` is :class:`Cons`; arithmetic not yet evaluated is :class:`Expr`.
"""

from __future__ import annotations

import itertools
from typing import Any

Term = Any  # int | float | str | tuple | Struct | Var | Cons | Expr | PlanTerm

_fresh_ids = itertools.count(1)


class Var:
    """A logic variable; identity is the object itself (bindings live in a scope dict)."""

    __slots__ = ("name", "fresh")

    def __init__(self, name: str | None = None, fresh: bool = False) -> None:
        self.name = name if name is not None else f"_{next(_fresh_ids)}"
        self.fresh = fresh

    def __repr__(self) -> str:
        return self.name


class Struct:
    """A literal or atom: functor, argument tuple, annotation tuple, strong negation flag."""

    __slots__ = ("functor", "args", "annots", "neg", "ground", "_hash")

    def __init__(self, functor: str, args: tuple = (), annots: tuple = (), neg: bool = False,
                 ground: bool | None = None) -> None:
        self.functor = functor
        self.args = args
        self.annots = annots
        self.neg = neg
        if ground is None:
            ground = True
            for a in args:
                t = type(a)
                if t is int or t is str or t is float or (t is Struct and a.ground):
                    continue
                if not _ground_other(a):
                    ground = False
                    break
            if ground and annots and annots is not ANNOTS_SELF:
                ground = _all_ground(annots)
        self.ground = ground
        self._hash = None

    def __eq__(self, other: object) -> bool:
        if self is other:
            return True
        if type(other) is not Struct:
            return False
        return (self.functor == other.functor and self.neg == other.neg
                and self.args == other.args and self.annots == other.annots)

    def __hash__(self) -> int:
        h = self._hash
        if h is None:
            h = self._hash = hash((self.functor, self.args, self.neg))
        return h

    @property
    def arity(self) -> int:
        return len(self.args)

    @property
    def key(self) -> tuple:
        """(functor, arity, negated): the belief-base and plan-library index."""
        return (self.functor, len(self.args), self.neg)

    def with_annots(self, annots: tuple) -> Struct:
        return Struct(self.functor, self.args, annots, self.neg)

    def without_annots(self) -> Struct:
        if not self.annots:
            return self
        return Struct(self.functor, self.args, (), self.neg)

    def __repr__(self) -> str:
        return to_str(self)


class Cons:
    """A partial list ``[h1, h2 | tail]`` whose tail is not (yet) a proper list."""

    __slots__ = ("items", "tail")

    def __init__(self, items: tuple, tail: Term) -> None:
        self.items = items
        self.tail = tail

    def __eq__(self, other: object) -> bool:
        return type(other) is Cons and self.items == other.items and self.tail is other.tail

    def __hash__(self) -> int:
        return hash(self.items)

    def __repr__(self) -> str:
        return to_str(self)


class Expr:
    """An arithmetic expression ``a op b`` (or unary minus with b None), evaluated on use."""

    __slots__ = ("op", "a", "b")

    def __init__(self, op: str, a: Term, b: Term = None) -> None:
        self.op = op
        self.a = a
        self.b = b

    def __eq__(self, other: object) -> bool:
        return type(other) is Expr and self.op == other.op and self.a == other.a and self.b == other.b

    def __hash__(self) -> int:
        return hash((self.op, self.a, self.b))

    def __repr__(self) -> str:
        return to_str(self)


class PlanTerm:
    """A plan (or a bare trigger) written as a term: ``{+!g : c <- body}``; holds the parsed AST."""

    __slots__ = ("plan", "text")

    def __init__(self, plan: Any, text: str) -> None:
        self.plan = plan
        self.text = text

    def __eq__(self, other: object) -> bool:
        return type(other) is PlanTerm and self.text == other.text

    def __hash__(self) -> int:
        return hash(self.text)

    def __repr__(self) -> str:
        return self.text


_atoms: dict[str, Struct] = {}


def atom(name: str) -> Struct:
    """The interned atom ``name``."""
    a = _atoms.get(name)
    if a is None:
        a = _atoms[name] = Struct(name, (), (), False, True)
    return a


TRUE = atom("true")
FALSE = atom("false")
SELF = atom("self")
PERCEPT = atom("percept")
SOURCE_SELF = Struct("source", (SELF,), (), False, True)
SOURCE_PERCEPT = Struct("source", (PERCEPT,), (), False, True)
ANNOTS_SELF = (SOURCE_SELF,)
ANNOTS_PERCEPT = (SOURCE_PERCEPT,)

_source_cache: dict[str, tuple] = {}


def source_annots(name: str) -> tuple:
    """``(source(name),)``, cached per agent name."""
    t = _source_cache.get(name)
    if t is None:
        t = _source_cache[name] = (Struct("source", (atom(name),), (), False, True),)
    return t


# ---------------------------------------------------------------------------------------------
# Jason's standard order of terms (Term.compareTo, Jason 3), used for annotation sets (as
# Pred.addAnnot keeps them), .sort, .setof and comparisons: numbers (by value) < strings < lists
# (element by element, a prefix first) < literals (functor, positive before strongly negated,
# arguments one by one, arity, annotations) < variables (by name; the interpreter's unnamed
# ones last). ``p[a|T]`` keeps its tail as a last ``$tail(T)`` annotation.

ANNOT_TAIL = "$tail"


def term_key(t: Term) -> tuple:
    """A sort key giving Jason's compareTo order."""
    tt = type(t)
    if tt is int or tt is float:
        return (0, t)
    if tt is Struct:
        if t.functor == ANNOT_TAIL:
            return (9,)
        return (3, t.functor, t.neg, tuple(map(term_key, t.args)), tuple(map(term_key, t.annots)))
    if tt is str:
        return (1, t)
    if tt is tuple:
        return (2, tuple(map(term_key, t)))
    if tt is Var:
        if t.fresh and t.name[1:].isdigit():
            return (5, int(t.name[1:]), "")
        return (4, 0, t.name)
    if tt is Cons:
        return (2, tuple(map(term_key, t.items)) + (term_key(t.tail),))
    return (6, to_str(t))


def sort_annots(annots: tuple) -> tuple:
    """An annotation set in Jason's order, without duplicates."""
    if len(annots) < 2:
        return annots
    out = []
    for a in sorted(annots, key=term_key):
        if not out or out[-1] != a:
            out.append(a)
    return tuple(out)


def merge_annots(a: tuple, b: tuple) -> tuple:
    """The union of two sorted annotation sets, sorted."""
    if not a:
        return b
    if not b:
        return a
    return sort_annots(a + b)


def annot_tail(annots: tuple) -> Term | None:
    """The tail variable of ``[a, b | T]`` annotations, or None."""
    if annots:
        last = annots[-1]
        if type(last) is Struct and last.functor == ANNOT_TAIL:
            return last.args[0]
    return None


def _ground_other(a) -> bool:
    t = type(a)
    if t is tuple:
        return _all_ground(a)
    return t is PlanTerm


def _all_ground(items: tuple) -> bool:
    for a in items:
        t = type(a)
        if t is int or t is str or t is float:
            continue
        if t is Struct:
            if not a.ground:
                return False
        elif t is tuple:
            if not _all_ground(a):
                return False
        elif t is PlanTerm:
            continue
        else:
            return False
    return True


def is_ground(t: Term) -> bool:
    """True when ``t`` contains no variables and no unevaluated expressions."""
    tt = type(t)
    if tt is int or tt is str or tt is float or tt is PlanTerm:
        return True
    if tt is Struct:
        return t.ground
    if tt is tuple:
        return _all_ground(t)
    return False


def has_source(annots: tuple) -> bool:
    """Is there a ``source(_)`` among these annotations?"""
    for a in annots:
        if type(a) is Struct and a.functor == "source" and len(a.args) == 1:
            return True
    return False


def is_true(t: Term) -> bool:
    return t is TRUE or (type(t) is Struct and t.functor == "true" and not t.args and not t.neg)


# ---------------------------------------------------------------------------------------------
# Printing, as Jason prints terms.

INFIX_OPS = frozenset(["&", "|", "<", "<=", ">", ">=", "==", "\\==", "=", "=.."])


_INF = float("inf")


def format_number(n: int | float) -> str:
    """Jason prints integral numbers without a decimal point: ``2``, not ``2.0``."""
    if type(n) is float:
        if n != n:
            return "NaN"  # Java's Double.toString, as Jason prints
        if n == _INF:
            return "Infinity"
        if n == -_INF:
            return "-Infinity"
        if n == int(n) and abs(n) < 1e16:
            return str(int(n))
        return repr(n)
    return str(n)


def quote_string(s: str) -> str:
    return '"' + s.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n").replace("\t", "\\t") + '"'


def to_str(t: Term) -> str:
    """The Jason text of a term (strings quoted)."""
    tt = type(t)
    if tt is str:
        return quote_string(t)
    if tt is int or tt is float:
        return format_number(t)
    if tt is bool:
        return "true" if t else "false"
    if tt is Struct:
        f = t.functor
        if f in INFIX_OPS and len(t.args) == 2 and not t.annots:
            return "(" + to_str(t.args[0]) + " " + f + " " + to_str(t.args[1]) + ")"
        if f == "not" and len(t.args) == 1 and not t.annots:
            return "not (" + to_str(t.args[0]) + ")"
        if not _plain_functor(f) or (not t.args and not f[0].islower() and f[0] != "."):
            f = "'" + f.replace("\\", "\\\\").replace("'", "\\'") + "'"
        s = ("~" + f) if t.neg else f
        if t.args:
            s += "(" + ",".join(map(to_str, t.args)) + ")"
        if t.annots:
            an = t.annots
            tail = annot_tail(an)
            if tail is None:
                s += "[" + ",".join(map(to_str, an)) + "]"
            else:
                s += "[" + ",".join(map(to_str, an[:-1])) + "|" + to_str(tail) + "]"
        return s
    if tt is tuple:
        return "[" + ",".join(map(to_str, t)) + "]"
    if tt is Var:
        return t.name
    if tt is Cons:
        return "[" + ",".join(map(to_str, t.items)) + "|" + to_str(t.tail) + "]"
    if tt is Expr:
        if t.b is None:
            # "(- 3)" keeps the space: "(-3)" would read back as the number -3
            return ("(- " if type(t.a) in (int, float) else "(-") + to_str(t.a) + ")"
        return "(" + to_str(t.a) + _op_text(t.op) + to_str(t.b) + ")"
    if tt is PlanTerm:
        return t.text
    return str(t)


_plain: dict[str, bool] = {}


def _plain_functor(f: str) -> bool:
    """Does ``f`` read back as a functor without quotes (an identifier, or a .internal action)?"""
    r = _plain.get(f)
    if r is None:
        g = f[1:] if f.startswith(".") else f
        r = bool(g) and g.replace(".", "_").isidentifier() and g.isascii() and (g[0].islower() or f[0] != "." and g[0].isupper())
        if len(_plain) < 10000:
            _plain[f] = r
    return r


def _op_text(op: str) -> str:
    return f" {op} " if op in ("div", "mod") else op


def to_print_str(t: Term) -> str:
    """How ``.print`` shows one argument: strings without quotes, everything else as to_str."""
    if type(t) is str:
        return t
    return to_str(t)
