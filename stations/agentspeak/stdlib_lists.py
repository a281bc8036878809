"""Jason's internal actions on lists, strings and sets: .delete, .setof, .substring, .range."""

from __future__ import annotations

import re

from stations.agentspeak.errors import AslEvalError
from stations.agentspeak.query import _cmp_key, all_solutions, to_query
from stations.agentspeak.stdlib import internal
from stations.agentspeak.terms import Term, Var, to_str
from stations.agentspeak.unify import resolve, undo, unify


def _r(args, s) -> list[Term]:
    return [resolve(a, s) for a in args]


def _num(t) -> bool:
    return type(t) is int or type(t) is float


@internal(".delete")
def ia_delete(ag, it, s, trail, args):
    """Jason's .delete: ``.delete(I, L, R)`` / ``.delete(I, J, L, R)`` remove the positions
    I (to J) of a list or string; ``.delete(S1, S2, R)`` removes the matches of S1 (a Java
    regular expression) from S2; ``.delete(X, L, R)`` removes the elements unifying with X."""
    a = _r(args, s)
    if _num(a[0]):
        start = int(a[0])
        end = start + 1
        nxt = 1
        if len(a) == 4 and _num(a[1]):
            nxt = 2
            end = int(a[1])
        target = a[nxt]
        if type(target) is str:
            if 0 <= start <= end <= len(target):
                return unify(args[nxt + 1], target[:start] + target[end:], s, trail)
            return unify(args[nxt + 1], target, s, trail)  # Java's index error keeps the string
        if type(target) is tuple:
            keep = tuple(e for i, e in enumerate(target) if i < start or i >= end)
            return unify(args[nxt + 1], keep, s, trail)
    if type(a[0]) is str:
        text = a[1] if type(a[1]) is str else to_str(a[1])
        try:
            return unify(args[2], re.sub(a[0], "", text), s, trail)
        except re.error as exc:
            raise AslEvalError(f".delete: bad pattern {a[0]!r}: {exc}") from None
    if type(a[1]) is tuple:
        # as Jason, one unifier for the whole list: the first match binds X for the later ones
        u: dict = {}
        t: list = []
        keep = []
        for e in a[1]:
            mark = len(t)
            if not unify(a[0], e, u, t):
                undo(u, t, mark)
                keep.append(e)
        return unify(args[2], tuple(keep), s, trail)
    raise AslEvalError(f".delete({', '.join(to_str(x) for x in a)}): expected a position, string or list")


@internal(".setof")
def ia_setof(ag, it, s, trail, args):
    """``.setof(T, Query, L)``: every distinct T that solves Query, in Jason's order of terms."""
    q = to_query(resolve(args[1], s), ag.internal_actions)
    found: dict = {}
    for t in all_solutions(q, ag, s, args[0]):
        found.setdefault(_cmp_key(t), t)
    return unify(args[2], tuple([found[k] for k in sorted(found)]), s, trail)


@internal(".substring")
def ia_substring(ag, it, s, trail, args):
    """Jason's .substring: ``(S, T)`` S occurs in T; ``(S, T, P[, E])`` at P (solutions for
    every occurrence, E the position of its last character); with S (or T) free and P (and E)
    numbers, S is T's part from P (to E). Terms count as their text."""
    a = _r(args, s)
    if len(a) < 2 or len(a) > 4:
        raise AslEvalError(f".substring takes 2 to 4 arguments, got {len(a)}")
    s0 = a[0] if type(a[0]) is str else to_str(a[0])
    s1 = a[1] if type(a[1]) is str else to_str(a[1])
    if len(a) == 2:
        return s0 in s1
    if _num(a[2]) and (type(a[0]) is Var or type(a[1]) is Var):
        out, src = (0, s1) if type(a[0]) is Var else (1, s0)
        start = int(a[2])
        end = int(a[3]) if len(a) == 4 and _num(a[3]) else len(src)
        if not 0 <= start <= end <= len(src):
            raise AslEvalError(f".substring: positions {start}..{end} outside {src!r}")
        return unify(args[out], src[start:end], s, trail)
    return _occurrences(s0, s1, args, s, trail)


def _occurrences(s0, s1, args, s, trail):
    pos = 0
    while pos < len(s1):
        pos = s1.find(s0, pos)
        if pos < 0:
            return
        mark = len(trail)
        if unify(args[2], pos, s, trail) and (len(args) < 4 or unify(args[3], pos - 1 + len(s0), s, trail)):
            yield None
        undo(s, trail, mark)
        pos += 1


@internal(".range")
def ia_range(ag, it, s, trail, args):
    """``.range(X, From, To[, Step])``: X from From to To (inclusive) by Step; with X bound,
    whether From =< X =< To (the step is not checked, as in Jason)."""
    a = _r(args, s)
    if len(a) not in (3, 4) or not all(_num(x) for x in a[1:]):
        raise AslEvalError(f".range: expected (X, From, To[, Step]) with numbers, got "
                           f"({', '.join(to_str(x) for x in a)})")
    start, end = int(a[1]), int(a[2])
    step = int(a[3]) if len(a) == 4 else 1
    if type(a[0]) is not Var:
        if not _num(a[0]):
            raise AslEvalError(f".range: {to_str(a[0])} is not a number")
        return start <= int(a[0]) <= end
    if step == 0:
        raise AslEvalError(".range: the step is 0")  # Jason would count forever
    return _range_values(args[0], start, end, step, s, trail)


def _range_values(x, start, end, step, s, trail):
    v = start
    while (v <= end) if step > 0 else (v >= end):
        mark = len(trail)
        if unify(x, v, s, trail):
            yield None
        undo(s, trail, mark)
        v += step
