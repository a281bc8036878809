"""Unification, substitution and arithmetic over terms with a scope dict and an undo trail.

A scope maps :class:`Var` objects to terms. ``unify`` binds into the scope and, when given a
trail list, records each bound variable so a caller can undo to a mark (``undo``).
"""

from __future__ import annotations

import itertools
import math

from stations.agentspeak.errors import AslEvalError
from stations.agentspeak.terms import ANNOT_TAIL, Cons, Expr, PlanTerm, Struct, Term, Var, sort_annots


def fresh() -> Var:
    """A new unique variable, marked fresh (it belongs to no plan or rule)."""
    return Var(None, True)


def deref(t: Term, s: dict) -> Term:
    while type(t) is Var:
        v = s.get(t)
        if v is None:
            return t
        t = v
    return t


def undo(s: dict, trail: list, mark: int) -> None:
    while len(trail) > mark:
        del s[trail.pop()]


def resolve(t: Term, s: dict) -> Term:
    """``t`` with every bound variable replaced and every computable expression evaluated."""
    tt = type(t)
    if tt is Var:
        v = s.get(t)
        if v is None:
            return t
        return resolve(v, s)
    if tt is Struct:
        if t.ground:
            return t
        args = t.args
        if len(args) == 1:
            nargs = (resolve(args[0], s),)
        else:
            nargs = tuple([resolve(a, s) for a in args])
        annots = t.annots
        if annots:
            annots = _annots_done([resolve(a, s) for a in annots])
        return Struct(t.functor, nargs, annots, t.neg)
    if tt is int or tt is str or tt is float:
        return t
    if tt is tuple:
        return tuple([resolve(a, s) for a in t])
    if tt is Expr:
        a = resolve(t.a, s)
        b = resolve(t.b, s) if t.b is not None else None
        if _numeric(a) and (b is None or _numeric(b)):
            return arith(t.op, a, b)
        return Expr(t.op, a, b)
    if tt is Cons:
        items = tuple([resolve(a, s) for a in t.items])
        tail = resolve(t.tail, s)
        if type(tail) is tuple:
            return items + tail
        if type(tail) is Cons:
            return Cons(items + tail.items, tail.tail)
        return Cons(items, tail)
    return t


def resolve_annots(annots: tuple, s: dict, fresh_vars: bool = False) -> tuple:
    """Annotations resolved (tail spliced, Jason's order); ``fresh_vars`` as resolve_fresh."""
    if fresh_vars:
        return _annots_done([resolve_fresh(a, s) for a in annots])
    return _annots_done([resolve(a, s) for a in annots])


def _annots_done(out: list) -> tuple:
    """Resolved annotations: a bound ``|T`` tail spliced in, then Jason's order."""
    if len(out) == 1:
        a = out[0]
        if type(a) is not Struct or a.functor != ANNOT_TAIL:
            return (a,)
    last = out[-1]
    if type(last) is Struct and last.functor == ANNOT_TAIL:
        tl = last.args[0]
        if type(tl) is tuple:
            out.pop()
            out.extend(tl)
        elif type(tl) is Cons:
            out.pop()
            out.extend(tl.items)
            out.append(Struct(ANNOT_TAIL, (tl.tail,)))
    return sort_annots(tuple(out))


def _numeric(x: Term) -> bool:
    t = type(x)
    return t is int or t is float


def resolve_fresh(t: Term, s: dict, trail: list | None = None) -> Term:
    """Like resolve, but every unbound non-fresh variable is bound (in ``s``) to a new fresh one.

    Event and answer terms leave their scope this way, so two frames of the same plan or rule
    never share a variable object.
    """
    tt = type(t)
    if tt is Var:
        v = s.get(t)
        if v is None:
            if t.fresh:
                return t
            f = fresh()
            s[t] = f
            if trail is not None:
                trail.append(t)
            return f
        return resolve_fresh(v, s, trail)
    if tt is Struct:
        if t.ground:
            return t
        nargs = tuple([resolve_fresh(a, s, trail) for a in t.args])
        annots = t.annots
        if annots:
            annots = _annots_done([resolve_fresh(a, s, trail) for a in annots])
        return Struct(t.functor, nargs, annots, t.neg)
    if tt is int or tt is str or tt is float:
        return t
    if tt is tuple:
        return tuple([resolve_fresh(a, s, trail) for a in t])
    if tt is Expr:
        a = resolve_fresh(t.a, s, trail)
        b = resolve_fresh(t.b, s, trail) if t.b is not None else None
        if _numeric(a) and (b is None or _numeric(b)):
            return arith(t.op, a, b)
        return Expr(t.op, a, b)
    if tt is Cons:
        items = tuple([resolve_fresh(a, s, trail) for a in t.items])
        tail = resolve_fresh(t.tail, s, trail)
        if type(tail) is tuple:
            return items + tail
        if type(tail) is Cons:
            return Cons(items + tail.items, tail.tail)
        return Cons(items, tail)
    return t


def is_fresh(v: Var) -> bool:
    return v.fresh


def collect_vars(t: Term, out: list) -> list:
    """Append the variables of ``t`` (first occurrence order) to ``out``."""
    tt = type(t)
    if tt is Var:
        if t not in out:
            out.append(t)
    elif tt is Struct:
        if not t.ground:
            for a in t.args:
                collect_vars(a, out)
            for a in t.annots:
                collect_vars(a, out)
    elif tt is tuple:
        for a in t:
            collect_vars(a, out)
    elif tt is Cons:
        for a in t.items:
            collect_vars(a, out)
        collect_vars(t.tail, out)
    elif tt is Expr:
        collect_vars(t.a, out)
        if t.b is not None:
            collect_vars(t.b, out)
    return out


# ---------------------------------------------------------------------------------------------
# Arithmetic

def evaluate(t: Term, s: dict) -> int | float:
    """The number an arithmetic term denotes; AslEvalError when unbound or not a number."""
    tt = type(t)
    if tt is int or tt is float:
        return t
    if tt is Var:
        v = s.get(t)
        if v is None:
            raise AslEvalError(f"unbound variable {t.name} in arithmetic expression")
        return evaluate(v, s)
    if tt is Expr:
        a = evaluate(t.a, s)
        if t.b is None:
            return -a
        return arith(t.op, a, evaluate(t.b, s))
    from stations.agentspeak.terms import to_str
    raise AslEvalError(f"{to_str(t)} is not a number")


def arith(op: str, a, b):
    """``a op b`` as Jason computes it (in doubles, Java's rules), keeping integers integral.

    ``/`` is real division (``1/0`` is Infinity, ``0/0`` NaN), ``mod`` by zero is NaN, ``**``
    never raises (NaN or Infinity instead); only ``div`` by zero (Java's integer division) and
    an overflow raise :class:`AslEvalError`, which fails the formula.
    """
    if b is None:
        return -a
    if op == "+":
        return a + b
    if op == "-":
        return a - b
    if op == "*":
        try:
            return a * b
        except OverflowError:
            raise AslEvalError("arithmetic overflow") from None
    try:
        if op == "/":
            if b == 0:
                if a == 0 or a != a:
                    return math.nan
                return math.inf if (a > 0) == (math.copysign(1.0, b) > 0) else -math.inf
            return a / b
        if op == "div":
            if type(a) is not int:
                a = int(a)
            if type(b) is not int:
                b = int(b)
            if b == 0:
                raise AslEvalError("division by zero (div)")
            q = abs(a) // abs(b)
            return q if (a >= 0) == (b >= 0) else -q
        if op == "mod":
            if b == 0:
                return math.nan
            if type(a) is int and type(b) is int:
                r = abs(a) % abs(b)
                return r if a >= 0 else -r
            return math.fmod(a, b)
        if op == "**":
            try:
                r = a ** b
            except ZeroDivisionError:
                return math.inf
            if type(r) is complex:
                return math.nan
            return r
    except OverflowError:
        raise AslEvalError("arithmetic overflow") from None
    except (ValueError, TypeError) as exc:
        raise AslEvalError(f"cannot compute {a} {op} {b}: {exc}") from None
    raise AslEvalError(f"unknown operator {op}")


# ---------------------------------------------------------------------------------------------
# Unification

def unify(a: Term, b: Term, s: dict, trail: list | None) -> bool:
    """Unify ``a`` with ``b`` in scope ``s``; annotations of ``a`` must be a subset of ``b``'s.

    On failure some bindings may remain: callers undo to their trail mark.
    """
    # deref a
    while type(a) is Var:
        v = s.get(a)
        if v is None:
            break
        a = v
    while type(b) is Var:
        v = s.get(b)
        if v is None:
            break
        b = v
    if a is b:
        return True
    ta = type(a)
    tb = type(b)
    if ta is Var:
        s[a] = b
        if trail is not None:
            trail.append(a)
        return True
    if tb is Var:
        s[b] = a
        if trail is not None:
            trail.append(b)
        return True
    if ta is Struct:
        if tb is not Struct:
            return False
        if a.functor != b.functor or a.neg != b.neg:
            return False
        aargs = a.args
        bargs = b.args
        if len(aargs) != len(bargs):
            return False
        if a.ground and b.ground:
            if aargs != bargs:
                return False
        else:
            for x, y in zip(aargs, bargs):
                if not unify(x, y, s, trail):
                    return False
        if a.annots:
            return unify_annots(a.annots, b.annots, s, trail)
        return True
    if ta is int or ta is float:
        if tb is int or tb is float:
            return a == b
        if tb is Expr:
            return _eval_eq(a, b, s)
        return False
    if ta is str:
        return tb is str and a == b
    if ta is tuple:
        if tb is tuple:
            if len(a) != len(b):
                return False
            for x, y in zip(a, b):
                if not unify(x, y, s, trail):
                    return False
            return True
        if tb is Cons:
            return _unify_cons(b, a, s, trail)
        return False
    if ta is Cons:
        if tb is tuple:
            return _unify_cons(a, b, s, trail)
        if tb is Cons:
            n = min(len(a.items), len(b.items))
            for x, y in zip(a.items[:n], b.items[:n]):
                if not unify(x, y, s, trail):
                    return False
            ra = a.items[n:]
            rb = b.items[n:]
            at = Cons(ra, a.tail) if ra else a.tail
            bt = Cons(rb, b.tail) if rb else b.tail
            return unify(at, bt, s, trail)
        return False
    if ta is Expr:
        v = _eval_or_self(a, s)
        if v is a:
            return tb is Expr and a == b
        return unify(v, b, s, trail)
    if ta is PlanTerm:
        return tb is PlanTerm and a.text == b.text
    return a == b


def _eval_or_self(e: Expr, s: dict) -> Term:
    try:
        return evaluate(e, s)
    except AslEvalError:
        return e


def _eval_eq(n, e: Expr, s: dict) -> bool:
    v = _eval_or_self(e, s)
    return v is not e and v == n


def _unify_cons(c: Cons, lst: tuple, s: dict, trail) -> bool:
    n = len(c.items)
    if len(lst) < n:
        # the tail may itself be a partial list bound later; only proper lists reach here
        return False
    for x, y in zip(c.items, lst):
        if not unify(x, y, s, trail):
            return False
    return unify(c.tail, lst[n:], s, trail)


def unify_annots(pa: tuple, ba: tuple, s: dict, trail: list | None) -> bool:
    """Each annotation of ``pa`` unifies with some annotation of ``ba`` (greedy, first match);
    a ``|T`` tail of ``pa`` gets the annotations of ``ba`` that were not matched."""
    last = pa[-1]
    if type(last) is Struct and last.functor == ANNOT_TAIL:
        return _unify_annots_tail(pa, ba, s, trail)
    if not ba:
        return False
    local = trail if trail is not None else []
    for x in pa:
        for y in ba:
            mark = len(local)
            if unify(x, y, s, local):
                break
            undo(s, local, mark)
        else:
            return False
    return True


def _unify_annots_tail(pa: tuple, ba: tuple, s: dict, trail: list | None) -> bool:
    local = trail if trail is not None else []
    used = set()
    for x in pa[:-1]:
        for j, y in enumerate(ba):
            if j in used:
                continue
            mark = len(local)
            if unify(x, y, s, local):
                used.add(j)
                break
            undo(s, local, mark)
        else:
            return False
    rest = tuple([y for j, y in enumerate(ba) if j not in used])
    return unify(pa[-1].args[0], rest, s, local)


def annots_solutions(pa: tuple, ba: tuple, s: dict, trail: list, i: int = 0):
    """Every way the annotations ``pa`` map into ``ba`` (subset matching with backtracking).
    With a ``|T`` tail there is one way, as in Jason: the first match, the rest in ``T``."""
    if i == 0 and pa:
        last = pa[-1]
        if type(last) is Struct and last.functor == ANNOT_TAIL:
            mark = len(trail)
            if _unify_annots_tail(pa, ba, s, trail):
                yield None
            undo(s, trail, mark)
            return
    yield from _annots_solutions(pa, ba, s, trail, i)


def _annots_solutions(pa: tuple, ba: tuple, s: dict, trail: list, i: int):
    if len(pa) == 1:
        x = pa[0]
        for y in ba:
            mark = len(trail)
            if unify(x, y, s, trail):
                yield None
            undo(s, trail, mark)
        return
    # Jason's Literal.logicalConsequence: each subset of as many annotations (distinct ones, in
    # order) is tried, each pattern annotation taking the first unused one it unifies with
    for sub in itertools.combinations(ba, len(pa)):
        mark = len(trail)
        used = [False] * len(sub)
        ok = True
        for x in pa:
            for j, y in enumerate(sub):
                if used[j]:
                    continue
                m2 = len(trail)
                if unify(x, y, s, trail):
                    used[j] = True
                    break
                undo(s, trail, m2)
            else:
                ok = False
                break
        if ok:
            yield None
        undo(s, trail, mark)
