"""Logical queries (contexts, rule bodies, test goals, preconditions) solved by backtracking.

``node.solve(agent, scope, trail)`` returns an iterator; while it is suspended after yielding,
the scope holds one solution. Resuming undoes that solution's bindings and looks for the next.
Evaluable predicates whose result is not ready raise :class:`Pending`.
"""

from __future__ import annotations

import asyncio
import inspect
from typing import Any

from stations.agentspeak.errors import AslError, AslEvalError
from stations.agentspeak.terms import FALSE, TRUE, Expr, Struct, Term, Var, _all_ground, atom, sort_annots, term_key, to_str
from stations.agentspeak.unify import annots_solutions, deref, resolve, resolve_fresh, undo, unify

_ONE = (None,)
_NONE = ()


class Pending(Exception):
    """An evaluable predicate's answer is not ready: wait on ``future``, then evaluate again.

    ``key`` names the call with its unbound variables replaced by position markers, so the
    re-evaluation (whose fresh variables are new objects) finds the answer; ``args`` are the
    arguments of the call the answer belongs to.
    """

    def __init__(self, future: Any, key: tuple, args: tuple) -> None:
        self.future = future
        self.key = key
        self.args = args

    def answer(self) -> Answer:
        """The completed future's answer, to keep in an evaluation cache under ``key``."""
        try:
            return Answer(self.args, self.future.result(), None)
        except Exception as exc:  # noqa: BLE001 - reported where the answer is used
            return Answer(self.args, None, exc)


class Answer:
    """A remembered evaluable answer: the call's arguments, and its result or its exception."""

    __slots__ = ("args", "result", "error")

    def __init__(self, args: tuple, result: Any, error: BaseException | None) -> None:
        self.args = args
        self.result = result
        self.error = error


def _call_key(functor: str, args: tuple) -> tuple:
    if all(type(a) is not Var for a in args):
        return (functor, args)
    seen: list = []
    norm = []
    for a in args:
        if type(a) is Var:
            if a not in seen:
                seen.append(a)
            norm.append(("$var", seen.index(a)))
        else:
            norm.append(a)
    return (functor, tuple(norm))


class EvaluableError(AslError):
    """An evaluable predicate raised; the context/precondition counts as failed."""


class Rule:
    __slots__ = ("head", "body", "loc")

    def __init__(self, head: Struct, body: Query, loc=None) -> None:
        self.head = head
        self.body = body
        self.loc = loc


class Query:
    __slots__ = ()

    def solve(self, ag, s: dict, trail: list):  # pragma: no cover - interface
        raise NotImplementedError

    def first(self, ag, s: dict, trail: list) -> bool:
        """Bind the first solution (kept in ``s``); False when there is none."""
        for _ in self.solve(ag, s, trail):
            return True
        return False


class QTrue(Query):
    __slots__ = ()

    def solve(self, ag, s, trail):
        return _ONE


class QFalse(Query):
    __slots__ = ()

    def solve(self, ag, s, trail):
        return _NONE


class QAnd(Query):
    __slots__ = ("a", "b")

    def __init__(self, a: Query, b: Query) -> None:
        self.a = a
        self.b = b

    def solve(self, ag, s, trail):
        b = self.b
        for _ in self.a.solve(ag, s, trail):
            yield from b.solve(ag, s, trail)


class QOr(Query):
    __slots__ = ("a", "b")

    def __init__(self, a: Query, b: Query) -> None:
        self.a = a
        self.b = b

    def solve(self, ag, s, trail):
        yield from self.a.solve(ag, s, trail)
        yield from self.b.solve(ag, s, trail)


class QNot(Query):
    __slots__ = ("a",)

    def __init__(self, a: Query) -> None:
        self.a = a

    def solve(self, ag, s, trail):
        mark = len(trail)
        for _ in self.a.solve(ag, s, trail):
            undo(s, trail, mark)
            return _NONE
        return _ONE


_cmp_key = term_key  # Jason's order of terms (terms.term_key)


class QCompare(Query):
    """``< <= > >=`` on numbers (strings and other terms compare by text)."""

    __slots__ = ("op", "a", "b")

    def __init__(self, op: str, a: Term, b: Term) -> None:
        self.op = op
        self.a = a
        self.b = b

    def solve(self, ag, s, trail):
        a = self.a
        ta = type(a)
        if ta is Var:
            a = s.get(a, a)
            if type(a) is not int and type(a) is not float:
                a = resolve(a, s)
        elif ta is not int and ta is not float:
            a = resolve(a, s)
        b = self.b
        tb = type(b)
        if tb is Var:
            b = s.get(b, b)
            if type(b) is not int and type(b) is not float:
                b = resolve(b, s)
        elif tb is not int and tb is not float:
            b = resolve(b, s)
        ta = type(a)
        tb = type(b)
        if (ta is int or ta is float) and (tb is int or tb is float):
            pass
        elif ta is Var or tb is Var or ta is Expr or tb is Expr:
            return _NONE
        else:
            a = _cmp_key(a)
            b = _cmp_key(b)
        op = self.op
        if op == "<":
            r = a < b
        elif op == ">":
            r = a > b
        elif op == "<=":
            r = a <= b
        else:
            r = a >= b
        return _ONE if r else _NONE

    def first(self, ag, s, trail) -> bool:
        return bool(self.solve(ag, s, trail))


class QUnify(Query):
    """``A = B``; an arithmetic side is computed first, as Jason does (an error fails it)."""

    __slots__ = ("a", "b", "arith")

    def __init__(self, a: Term, b: Term) -> None:
        self.a = a
        self.b = b
        self.arith = type(a) is Expr or type(b) is Expr

    def solve(self, ag, s, trail):
        a = self.a
        b = self.b
        if self.arith:
            if type(a) is Expr:
                a = resolve(a, s)
            if type(b) is Expr:
                b = resolve(b, s)
        mark = len(trail)
        if unify(a, b, s, trail):
            yield None
        undo(s, trail, mark)


class QEqual(Query):
    __slots__ = ("a", "b", "negate")

    def __init__(self, a: Term, b: Term, negate: bool) -> None:
        self.a = a
        self.b = b
        self.negate = negate

    def solve(self, ag, s, trail):
        eq = resolve(self.a, s) == resolve(self.b, s)
        return _ONE if eq != self.negate else _NONE


class QUniv(Query):
    """``T =.. [Namespace, Functor, [Args], [Annots]]`` both ways, as Jason 3 (the namespace is
    always ``default``; a three-element list leaves it out; the functor of ``~p`` is ``~p``)."""

    __slots__ = ("a", "b")

    def __init__(self, a: Term, b: Term) -> None:
        self.a = a
        self.b = b

    def solve(self, ag, s, trail):
        a = deref(self.a, s)
        mark = len(trail)
        if type(a) is Struct:
            a = resolve(a, s)
            parts = (Struct(a.functor, (), (), True) if a.neg else atom(a.functor), a.args, a.annots)
            lst = deref(self.b, s)
            if not (type(lst) is tuple and len(lst) == 3):
                parts = (_DEFAULT_NS,) + parts
            if unify(self.b, parts, s, trail):
                yield None
            undo(s, trail, mark)
            return
        if type(a) is not Var:
            return  # a number, string or list is no literal
        lst = resolve(self.b, s)
        if type(lst) is not tuple or not 2 <= len(lst) <= 4:
            return
        if len(lst) == 4:
            lst = lst[1:]
        f = lst[0]
        if type(f) is str:
            t = atom(f)
        elif type(f) is Struct and not f.args:
            t = f
        else:
            return
        args = lst[1] if len(lst) > 1 else ()
        annots = lst[2] if len(lst) > 2 else ()
        if type(args) is not tuple or type(annots) is not tuple:
            return
        if unify(self.a, Struct(t.functor, args, sort_annots(annots) if annots else (), t.neg), s, trail):
            yield None
        undo(s, trail, mark)


_DEFAULT_NS = atom("default")


class QLit(Query):
    """A belief (or rule, or evaluable predicate) look-up."""

    __slots__ = ("lit", "key", "ekey", "build")

    def __init__(self, lit: Struct) -> None:
        from stations.agentspeak.build import args_builder
        self.lit = lit
        self.key = (lit.functor, len(lit.args), lit.neg)
        self.ekey = (lit.functor, len(lit.args))
        self.build = args_builder(lit)

    def solve(self, ag, s, trail):
        lit = self.lit
        if ag.evaluables:
            fn = ag.evaluables.get(self.ekey)
            if fn is not None and not lit.neg:
                return _solve_evaluable(ag, fn, lit, s, trail)
        bb = ag.bb
        if lit.ground:
            args = lit.args
            ground = True
        else:
            args = self.build(s)
            ground = _all_ground(args)
        rules = ag.rules.get(self.key) if ag.rules else None
        if ground and not rules:
            b = bb.get_ground(self.key, args)
            if b is None:
                return _NONE
            pa = lit.annots
            if not pa:
                return _ONE
            return _match_annots(pa, b, s, trail)
        return self._search(ag, args, rules, s, trail)

    def first(self, ag, s, trail) -> bool:
        lit = self.lit
        if not lit.ground and not lit.annots and not ag.evaluables and not ag.rules and len(lit.args) == 1:
            args = self.build(s)
            x = args[0]
            if type(x) is Var:
                cands = ag.bb.candidates(self.key)
                if not cands:
                    return False
                y = cands[0].args[0]
                if y is not x:
                    s[x] = y
                    trail.append(x)
                return True
        for _ in self.solve(ag, s, trail):
            return True
        return False

    def _search(self, ag, args, rules, s, trail):
        lit = self.lit
        pa = lit.annots
        if pa:
            pa = tuple([resolve(a, s) for a in pa])
        cands = ag.bb.candidates(self.key, args[0] if args else None)
        if len(args) == 1 and not pa and type(args[0]) is Var:
            x = args[0]
            for b in cands:
                y = b.args[0]
                if y is x:
                    yield None
                    continue
                s[x] = y
                trail.append(x)
                yield None
                del s[x]
                trail.pop()
            cands = ()
        for b in cands:
            mark = len(trail)
            ok = True
            for x, y in zip(args, b.args):
                if not unify(x, y, s, trail):
                    ok = False
                    break
            if ok:
                if not pa:
                    yield None
                else:
                    yield from annots_solutions(pa, b.annots, s, trail)
            undo(s, trail, mark)
        if rules:
            mark0 = len(trail)
            goal = resolve_fresh(Struct(lit.functor, args, (), lit.neg), s, trail)
            for rule in rules:
                rs: dict = {}
                rtrail: list = []
                if not unify(rule.head, goal, rs, rtrail):
                    continue
                for _ in rule.body.solve(ag, rs, rtrail):
                    ans = resolve_fresh(rule.head, rs, rtrail)
                    mark = len(trail)
                    if unify(goal, ans, s, trail):
                        yield None
                    undo(s, trail, mark)
            undo(s, trail, mark0)


def _tuple_ground(t: tuple) -> bool:
    from stations.agentspeak.terms import is_ground
    return is_ground(t)


def _match_annots(pa, b, s, trail):
    return annots_solutions(tuple([resolve(a, s) for a in pa]), b.annots, s, trail)


def _solve_evaluable(ag, fn, lit: Struct, s, trail):
    args = tuple([resolve(a, s) for a in lit.args])
    key = _call_key(lit.functor, args)
    cache = ag._eval_cache
    name = f"{lit.functor}/{len(args)}"
    base = args
    if cache is not None and key in cache:
        ans = cache[key]
        if ans.error is not None:
            exc = ans.error
            raise EvaluableError(f"evaluable predicate {name} failed: {type(exc).__name__}: {exc}") from exc
        res = ans.result
        base = ans.args
    else:
        try:
            res = fn(*args)
        except Exception as exc:  # noqa: BLE001 - user code; reported with agent and line
            raise EvaluableError(f"evaluable predicate {name} raised {type(exc).__name__}: {exc}") from exc
        if inspect.isawaitable(res) and not hasattr(res, "done"):
            loop = ag.event_loop
            if loop is None:
                raise EvaluableError(f"evaluable predicate {name} returned a coroutine but the agent "
                                     "has no event_loop")
            res = asyncio.run_coroutine_threadsafe(res, loop)
        if hasattr(res, "done") and hasattr(res, "result") and callable(res.done):
            if not res.done():
                raise Pending(res, key, args)
            try:
                res = res.result()
            except Exception as exc:  # noqa: BLE001
                raise EvaluableError(f"evaluable predicate {name} failed: {type(exc).__name__}: {exc}") from exc
    return _evaluable_solutions(res, args, base, s, trail)


def _evaluable_solutions(res, args, base, s, trail):
    """Unify each solution with ``args``; dict solutions are keyed by the variables of ``base``
    (the arguments of the call that produced them)."""
    if res is True or res is TRUE:
        yield None
        return
    if res is False or res is None or res is FALSE:
        return
    for sol in res:
        mark = len(trail)
        if isinstance(sol, dict):
            sol = tuple([resolve(a, sol) for a in base])
        ok = len(sol) == len(args)
        if ok:
            for x, y in zip(args, sol):
                if not unify(x, y, s, trail):
                    ok = False
                    break
        if ok:
            yield None
        undo(s, trail, mark)


class QIA(Query):
    """An internal action used as a condition, e.g. ``.member(X, L)`` in a context."""

    __slots__ = ("name", "args", "fn")

    def __init__(self, name: str, args: tuple, fn) -> None:
        self.name = name
        self.args = args
        self.fn = fn

    def solve(self, ag, s, trail):
        fn = self.fn or ag.internal_actions.get(self.name)
        if fn is None:
            raise AslEvalError(f"unknown internal action {self.name}")
        r = fn(ag, None, s, trail, self.args)
        if r is True:
            return _ONE
        if r is False or r is None:
            return _NONE
        return r


class QDynamic(Query):
    """A variable used as a formula: converted when it is bound (``.findall(X, Q, L)``)."""

    __slots__ = ("var",)

    def __init__(self, var: Term) -> None:
        self.var = var

    def solve(self, ag, s, trail):
        t = resolve(self.var, s)
        if type(t) is Var:
            raise AslEvalError(f"unbound variable {t.name} used as a formula")
        return to_query(t, ag.internal_actions).solve(ag, s, trail)


def to_query(t: Term, ias: dict | None = None) -> Query:
    """The query node for a formula term."""
    tt = type(t)
    if tt is Var or tt is Expr:
        return QDynamic(t)
    if tt is not Struct:
        if tt is bool:
            return QTrue() if t else QFalse()
        raise AslEvalError(f"{to_str(t)} is not a formula")
    f = t.functor
    n = len(t.args)
    if n == 2 and not t.annots and not t.neg:
        a, b = t.args
        if f == "&":
            qa, qb = to_query(a, ias), to_query(b, ias)
            if type(qa) is QTrue:
                return qb
            if type(qb) is QTrue:
                return qa
            return QAnd(qa, qb)
        if f == "|":
            return QOr(to_query(a, ias), to_query(b, ias))
        if f in ("<", "<=", ">", ">="):
            return QCompare(f, a, b)
        if f == "=":
            return QUnify(a, b)
        if f == "==":
            return QEqual(a, b, False)
        if f == "\\==":
            return QEqual(a, b, True)
        if f == "=..":
            return QUniv(a, b)
    if f == "not" and n == 1 and not t.neg:
        return QNot(to_query(t.args[0], ias))
    if n == 0 and not t.neg and not t.annots:
        if f == "true":
            return QTrue()
        if f == "false":
            return QFalse()
    if f.startswith("."):
        return QIA(f, t.args, (ias or {}).get(f))
    return QLit(t)


def first_solution(q: Query, ag, s: dict, trail: list) -> bool:
    """Bind the first solution of ``q`` into ``s``; False (and nothing bound) when there is none."""
    for _ in q.solve(ag, s, trail):
        return True
    return False


def all_solutions(q: Query, ag, s: dict, template: Term) -> list:
    """``template`` resolved under every solution of ``q`` (for .findall, for-loops)."""
    trail: list = []
    out = []
    for _ in q.solve(ag, s, trail):
        out.append(resolve(template, s))
    return out


__all__ = ["Pending", "Answer", "EvaluableError", "Query", "Rule", "to_query", "first_solution", "all_solutions",
           "QLit", "QAnd", "QOr", "QNot", "QCompare", "QUnify", "QEqual", "QUniv", "QIA", "QDynamic"]
