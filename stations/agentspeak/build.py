"""Precompiled term builders: closures that instantiate a body term under a scope, fast.

``args_builder(struct)`` returns ``f(scope) -> tuple`` of resolved arguments, specialised for the
common shapes (a variable, a constant, ``Var + number``), falling back to ``unify.resolve``.
"""

from __future__ import annotations

from collections.abc import Callable

from stations.agentspeak.terms import Expr, Struct, Term, Var, is_ground
from stations.agentspeak.unify import resolve


def _var_builder(v: Var) -> Callable:
    def b(s, v=v):
        x = s.get(v)
        if x is None:
            return v
        tx = type(x)
        if tx is int or tx is str or tx is float or (tx is Struct and x.ground):
            return x
        return resolve(x, s)
    return b


def _arith_var_const(op: str, v: Var, k) -> Callable | None:
    expr = Expr(op, v, k)
    if op == "+":
        def b(s):
            x = s.get(v)
            if type(x) is int or type(x) is float:
                return x + k
            return resolve(expr, s)
    elif op == "-":
        def b(s):
            x = s.get(v)
            if type(x) is int or type(x) is float:
                return x - k
            return resolve(expr, s)
    elif op == "*":
        def b(s):
            x = s.get(v)
            if type(x) is int or type(x) is float:
                return x * k
            return resolve(expr, s)
    else:
        return None
    return b


def arg_builder(t: Term) -> Callable | None:
    """``f(scope) -> term``, or None when ``t`` is a constant (use it as is)."""
    tt = type(t)
    if tt is not Expr and is_ground(t):
        return None
    if tt is Var:
        return _var_builder(t)
    if tt is Expr and t.b is not None and type(t.a) is Var and type(t.b) in (int, float):
        b = _arith_var_const(t.op, t.a, t.b)
        if b is not None:
            return b
    return lambda s, t=t: resolve(t, s)


def args_builder(lit: Struct) -> Callable:
    """``f(scope) -> tuple`` of ``lit``'s arguments instantiated."""
    args = lit.args
    fns = [arg_builder(a) for a in args]
    if all(f is None for f in fns):
        return lambda s, args=args: args
    if len(args) == 1:
        f0 = fns[0]
        a0 = args[0]
        if type(a0) is Var:
            def one_var(s, v=a0):
                x = s.get(v)
                if x is None:
                    return (v,)
                tx = type(x)
                if tx is int or tx is str or tx is float or (tx is Struct and x.ground):
                    return (x,)
                return (resolve(x, s),)
            return one_var
        return lambda s: (f0(s),)
    if len(args) == 2:
        f0 = fns[0] or (lambda s, c=args[0]: c)
        f1 = fns[1] or (lambda s, c=args[1]: c)
        return lambda s: (f0(s), f1(s))
    full = [f or (lambda s, c=a: c) for f, a in zip(fns, args)]
    return lambda s: tuple([f(s) for f in full])
