"""Executing actions: action-rules (precondition, functions, STRIPS effects) and environment actions."""

from __future__ import annotations

from typing import TYPE_CHECKING

from stations.agentspeak.errors import AslEvalError
from stations.agentspeak.intentions import Wait
from stations.agentspeak.plans import ADD_BEL, DEL_BEL, Fail
from stations.agentspeak.query import EvaluableError, first_solution
from stations.agentspeak.terms import ANNOTS_SELF, Struct, has_source, merge_annots, to_str
from stations.agentspeak.unify import resolve, unify

if TYPE_CHECKING:
    from stations.agentspeak.agent import Agent, Frame, Intention


def _is_future(x) -> bool:
    return hasattr(x, "done") and hasattr(x, "result") and callable(x.done)


def execute(ag: Agent, it: Intention, fr: Frame, op) -> None:
    """Run the action of ``op``: an action-rule of the agent, else the environment's action.
    Resumes a suspended action when ``fr.act`` holds its state."""
    st = fr.act
    if st is not None and st[0] == "env":
        fut = st[1]
        fr.act = None
        try:
            r = fut.result()
        except Exception as exc:  # noqa: BLE001 - environment code
            raise Fail("action_failed", f"action {to_str(st[2])} failed: {type(exc).__name__}: {exc}", op) from exc
        if r is False:
            raise Fail("action_failed", f"action {to_str(st[2])} failed", op)
        fr.pc += 1
        return
    if st is not None:
        _run_rule(ag, it, fr, op, None)
        return
    lit = resolve(op.term, fr.scope)
    if type(lit) is not Struct:
        raise Fail("action_failed", f"{to_str(lit)} is not an action", op)
    rules = ag.action_rules.get((lit.functor, len(lit.args)))
    if rules:
        _run_rule(ag, it, fr, op, lit)
        return
    env = ag.environment
    if env is None:
        raise Fail("action_failed", f"no environment to execute action {to_str(lit)}", op)
    try:
        r = env.execute(ag.name, lit)
    except Exception as exc:  # noqa: BLE001
        raise Fail("action_failed", f"action {to_str(lit)} raised {type(exc).__name__}: {exc}", op) from exc
    if _is_future(r):
        if r.done():
            try:
                r = r.result()
            except Exception as exc:  # noqa: BLE001
                raise Fail("action_failed", f"action {to_str(lit)} failed: {exc}", op) from exc
        else:
            fr.act = ("env", r, lit)
            ag._wait(it, Wait("act", r))
            return
    if r is False:
        raise Fail("action_failed", f"action {to_str(lit)} failed", op)
    fr.pc += 1


def _run_rule(ag: Agent, it: Intention, fr: Frame, op, lit: Struct | None) -> None:
    st = fr.act
    if st is None:
        rules = ag.action_rules[(lit.functor, len(lit.args))]
        chosen = None
        for rule in rules:
            s: dict = {}
            trail: list = []
            if not all(unify(x, y, s, trail) for x, y in zip(rule.head.args, lit.args)):
                continue
            pre = rule.precondition
            try:
                if pre is None or first_solution(pre, ag, s, trail):
                    chosen = rule
                    break
            except (EvaluableError, AslEvalError) as exc:
                raise Fail("action_failed", f"precondition of action {lit.functor}/{len(lit.args)} "
                           f"({rule.loc.file}:{rule.loc.line}) could not be evaluated: {exc}", op) from exc
        if chosen is None:
            raise Fail("action_failed", f"precondition of action {to_str(lit)} does not hold", op)
        st = fr.act = [chosen, s, 0, None, lit]
    rule, s, i, fut, lit = st
    name = f"{lit.functor}/{len(lit.args)}"
    if fut is not None:
        st[3] = None
        try:
            res = fut.result()
        except Exception as exc:  # noqa: BLE001
            fr.act = None
            fn = rule.steps[i][1].functor
            raise Fail("action_failed", f"function {fn} of action {name} failed: "
                       f"{type(exc).__name__}: {exc}", op) from exc
        apply_effects(ag, res, rule, i, op)
        i += 1
    steps = rule.steps
    while i < len(steps):
        kind, term, loc = steps[i]
        if kind == "+":
            apply_effects(ag, (resolve(term, s),), rule, i, op)
            i += 1
            continue
        if kind == "-":
            t = resolve(term, s)
            apply_effects(ag, (Struct(t.functor, t.args, (), True),), rule, i, op)
            i += 1
            continue
        t = resolve(term, s)
        fn = ag.functions.get(t.functor)
        if fn is None:
            fr.act = None
            raise Fail("action_failed", f"unknown function {t.functor} in action {name} "
                       f"({loc.file}:{loc.line})", op)
        try:
            res = fn(*t.args)
        except Exception as exc:  # noqa: BLE001 - user code; reported with agent, action, line
            fr.act = None
            raise Fail("action_failed", f"function {t.functor} of action {name} raised "
                       f"{type(exc).__name__}: {exc} ({loc.file}:{loc.line})", op) from exc
        if _is_future(res):
            if not res.done():
                st[2] = i
                st[3] = res
                ag._wait(it, Wait("act", res))
                return
            try:
                res = res.result()
            except Exception as exc:  # noqa: BLE001
                fr.act = None
                raise Fail("action_failed", f"function {t.functor} of action {name} failed: "
                           f"{type(exc).__name__}: {exc} ({loc.file}:{loc.line})", op) from exc
        apply_effects(ag, res, rule, i, op)
        i += 1
    fr.act = None
    fr.pc += 1


def apply_effects(ag: Agent, res, rule, i, op) -> None:
    """STRIPS-style: positive literals are added (source(ag)), negated ones removed."""
    if res is None or res is True:
        return
    if isinstance(res, (Struct, str)):
        res = (res,)
    for lit in res:
        if isinstance(lit, str):
            from stations.agentspeak.parser import parse_term
            lit = parse_term(lit)
        if type(lit) is not Struct:
            raise Fail("action_failed", f"function returned {to_str(lit)}, not a literal", op)
        if lit.neg:
            pos = Struct(lit.functor, lit.args, (), False)
            key = pos.key
            if pos.ground:
                b = ag.bb.get_ground(key, pos.args)
                cands = [b] if b is not None else []
            else:
                cands = []
                for c in ag.bb.candidates(key):
                    if unify(pos, c.without_annots(), {}, None):
                        cands.append(c)
            for b in cands:
                removed = ag.bb.remove_exact(b, None)
                if removed is not None:
                    ag._bel_event(DEL_BEL, removed)
        else:
            if not has_source(lit.annots):
                lit = Struct(lit.functor, lit.args, merge_annots(lit.annots, ANNOTS_SELF), lit.neg)
            added = ag.bb.add(lit)
            if added is not None:
                ag._bel_event(ADD_BEL, added)
