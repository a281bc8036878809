"""Jason's internal actions: ``fn(agent, intention, scope, trail, args)`` -> bool or solutions."""

from __future__ import annotations

from collections.abc import Callable

from stations.agentspeak.errors import AslEvalError, UnknownAgent
from stations.agentspeak.plans import ADD_ACH, TRIGGER_KIND, Fail
from stations.agentspeak.query import all_solutions, to_query
from stations.agentspeak.terms import PlanTerm, Struct, Term, Var, atom, is_ground, to_print_str, to_str
from stations.agentspeak.transport import PERFORMATIVES, Message
from stations.agentspeak.unify import resolve, undo, unify

INTERNAL_ACTIONS: dict[str, Callable] = {}


def internal(name: str):
    def deco(fn):
        INTERNAL_ACTIONS[name] = fn
        return fn
    return deco


def _r(args, s):
    return [resolve(a, s) for a in args]


def _name(t: Term) -> str:
    if type(t) is Struct and not t.args:
        return t.functor
    if type(t) is str:
        return t
    raise Fail("ia_failed", f"{to_str(t)} is not an agent name")


@internal(".print")
def ia_print(ag, it, s, trail, args):
    ag.out(f"[{ag.name}] " + "".join([_print_arg(a, s) for a in args]))
    return True


def _print_arg(a: Term, s: dict) -> str:
    t = resolve(a, s)
    if type(t) is Var:  # as Jason's .print: an argument without a value is named and marked
        return (a.name if type(a) is Var else t.name) + "<no-value>"
    return to_print_str(t)


INTERNAL_ACTIONS[".println"] = ia_print


@internal(".my_name")
def ia_my_name(ag, it, s, trail, args):
    return unify(args[0], atom(ag.name), s, trail)


@internal(".fail")
def ia_fail(ag, it, s, trail, args):
    annots = tuple(_r(args, s))
    error = "ia_failed"
    for a in annots:
        if type(a) is Struct and a.functor == "error" and len(a.args) == 1 and type(a.args[0]) is Struct:
            error = a.args[0].functor
    raise Fail(error, ".fail", None, annots=annots)


@internal(".stopMAS")
def ia_stop(ag, it, s, trail, args):
    ag.stop_requested = True
    return True


@internal(".random")
def ia_random(ag, it, s, trail, args):
    if len(args) == 2:
        lst = resolve(args[0], s)
        if type(lst) is tuple and lst:
            return unify(args[1], lst[ag.rng.randrange(len(lst))], s, trail)
        return False
    return unify(args[0], ag.rng.random(), s, trail)


@internal(".findall")
def ia_findall(ag, it, s, trail, args):
    q = to_query(resolve(args[1], s), ag.internal_actions)
    return unify(args[2], tuple(all_solutions(q, ag, s, args[0])), s, trail)


@internal(".count")
def ia_count(ag, it, s, trail, args):
    q = to_query(resolve(args[0], s), ag.internal_actions)
    n = 0
    t: list = []
    for _ in q.solve(ag, s, t):
        n += 1
    return unify(args[1], n, s, trail)


@internal(".length")
def ia_length(ag, it, s, trail, args):
    x = resolve(args[0], s)
    if type(x) is tuple or type(x) is str:
        return unify(args[1], len(x), s, trail)
    raise AslEvalError(f".length of {to_str(x)}")


@internal(".member")
def ia_member(ag, it, s, trail, args):
    lst = resolve(args[1], s)
    if type(lst) is not tuple:
        return False
    return _members(args[0], lst, s, trail)


def _members(x, lst, s, trail):
    for item in lst:
        mark = len(trail)
        if unify(x, item, s, trail):
            yield None
        undo(s, trail, mark)


@internal(".nth")
def ia_nth(ag, it, s, trail, args):
    i = resolve(args[0], s)
    lst = resolve(args[1], s)
    if type(lst) is not tuple:
        return False
    if type(i) is int or type(i) is float:
        i = int(i)
        return 0 <= i < len(lst) and unify(args[2], lst[i], s, trail)
    return _nths(args[0], args[2], lst, s, trail)


def _nths(iv, x, lst, s, trail):
    for k, item in enumerate(lst):
        mark = len(trail)
        if unify(iv, k, s, trail) and unify(x, item, s, trail):
            yield None
        undo(s, trail, mark)


@internal(".concat")
def ia_concat(ag, it, s, trail, args):
    parts = _r(args[:-1], s)
    if all(type(p) is tuple for p in parts):
        out: tuple = ()
        for p in parts:
            out += p
        return unify(args[-1], out, s, trail)
    return unify(args[-1], "".join(to_print_str(p) for p in parts), s, trail)


@internal(".term2string")
def ia_term2string(ag, it, s, trail, args):
    t = resolve(args[0], s)
    if type(t) is not Var:
        return unify(args[1], to_str(t), s, trail)
    text = resolve(args[1], s)
    if type(text) is str:
        from stations.agentspeak.parser import parse_term
        return unify(args[0], parse_term(text), s, trail)
    return False


@internal(".sort")
def ia_sort(ag, it, s, trail, args):
    from stations.agentspeak.query import _cmp_key
    lst = resolve(args[0], s)
    if type(lst) is not tuple:
        return False
    return unify(args[1], tuple(sorted(lst, key=_cmp_key)), s, trail)


@internal(".wait")
def ia_wait(ag, it, s, trail, args):
    from stations.agentspeak.agent import Wait
    if it is None:
        raise AslEvalError(".wait is not allowed in a context")
    a0 = resolve(args[0], s)
    if type(a0) is int or type(a0) is float:
        ag._wait(it, Wait("timer", None, ag.clock() + int(a0 * 1_000_000)))
        return True
    trig = _trigger_arg(a0, ".wait")
    deadline = None
    now = ag.clock()
    if len(args) > 1:
        t = resolve(args[1], s)
        if type(t) is int or type(t) is float:
            deadline = now + int(t * 1_000_000)
    w = Wait("event", None, deadline)
    w.trigger = TRIGGER_KIND[(trig.op, trig.type)]
    w.pattern = trig.literal
    w.scope = s
    if len(args) > 2:  # Jason: with the elapsed-time argument a timeout is no failure
        w.answer = args[2]
        w.since = now
    ag._wait(it, w)
    if deadline is None:
        del ag._waiting[it.id]  # no timer: only the event wakes it
    ag._event_waiters.append(it)
    return True


@internal(".send")
def ia_send(ag, it, s, trail, args):
    from stations.agentspeak.agent import Wait
    receivers = resolve(args[0], s)
    perf_t = resolve(args[1], s)
    perf = perf_t.functor if type(perf_t) is Struct else str(perf_t)
    if perf not in PERFORMATIVES:
        raise Fail("ia_failed", f"unknown performative {perf}")
    content = resolve(args[2], s)
    if type(receivers) is tuple:
        names = [_name(r) for r in receivers]
        names = [ag.name if n == "self" else n for n in names]  # Jason: self is the agent itself
    else:
        n = _name(receivers)
        names = (ag.name if n == "self" else n,)
    asking = perf in ("askOne", "askAll", "askHow") and len(args) >= 4 and it is not None
    for name in names:
        msg_id = ag.next_msg_id()
        try:
            ag.send(Message(perf, ag.name, name, content, msg_id))
        except UnknownAgent as exc:
            raise Fail("ia_failed", f"cannot send to {exc.name}: unknown agent", None) from None
        if asking:
            deadline = None
            if len(args) >= 5:
                t = resolve(args[4], s)
                if type(t) is int or type(t) is float:
                    deadline = ag.clock() + int(t * 1_000_000)
            w = Wait("reply", None, deadline)
            w.answer = args[3]
            w.scope = s
            w.trigger = perf  # which ask: an untell answers an askOne with false
            w.msg_id = msg_id
            ag._wait(it, w)
            if deadline is None:
                del ag._waiting[it.id]
            ag._reply_waiters[msg_id] = it
            break  # the answer of the first receiver resumes the intention
    return True


@internal(".broadcast")
def ia_broadcast(ag, it, s, trail, args):
    perf_t = resolve(args[0], s)
    perf = perf_t.functor if type(perf_t) is Struct else str(perf_t)
    content = resolve(args[1], s)
    if ag.transport is None:
        return True
    for name in ag.transport.names():
        if name != ag.name:
            ag.send(Message(perf, ag.name, name, content, ag.next_msg_id()))
    return True


def _goal_arg(args, s) -> Struct:
    g = resolve(args[0], s)
    if type(g) is not Struct:
        raise Fail("ia_failed", f"{to_str(g)} is not a goal")
    return g


@internal(".desire")
def ia_desire(ag, it, s, trail, args):
    g = _goal_arg(args, s)
    return _goal_solutions(ag, g, args[0], s, trail, include_events=True)


@internal(".intend")
def ia_intend(ag, it, s, trail, args):
    g = _goal_arg(args, s)
    return _goal_solutions(ag, g, args[0], s, trail, include_events=False)


def _goal_solutions(ag, g, pattern, s, trail, include_events):
    cands = []
    for it in list(ag.intentions.values()):
        for fr in it.stack:
            if fr.plan.kind == ADD_ACH and fr.handles is False:
                cands.append(fr.event.without_annots())
    if include_events:
        for ev in ag.events:
            if ev.kind == ADD_ACH:
                cands.append(ev.lit.without_annots())
    for c in cands:
        mark = len(trail)
        if unify(g, c, s, trail):
            return True
        undo(s, trail, mark)
    return False


@internal(".drop_intention")
def ia_drop_intention(ag, it, s, trail, args):
    if not args:
        ag.drop_intention(None, it)
    else:
        ag.drop_intention(_goal_arg(args, s), it)
    return True


@internal(".drop_desire")
def ia_drop_desire(ag, it, s, trail, args):
    ag.drop_desire(_goal_arg(args, s))
    return True


@internal(".succeed_goal")
def ia_succeed_goal(ag, it, s, trail, args):
    ag.succeed_goal(_goal_arg(args, s))
    return True


@internal(".fail_goal")
def ia_fail_goal(ag, it, s, trail, args):
    ag.fail_goal(_goal_arg(args, s))
    return True


# -- more of Jason's standard library: type tests, list helpers, .abolish ----------------------

def _type_test(pred):
    def ia(ag, it, s, trail, args):
        return pred(resolve(args[0], s))
    return ia


INTERNAL_ACTIONS[".ground"] = _type_test(is_ground)
INTERNAL_ACTIONS[".atom"] = _type_test(lambda t: type(t) is Struct and not t.args and not t.annots and not t.neg)
INTERNAL_ACTIONS[".number"] = _type_test(lambda t: type(t) in (int, float))
INTERNAL_ACTIONS[".string"] = _type_test(lambda t: type(t) is str)
INTERNAL_ACTIONS[".list"] = _type_test(lambda t: type(t) is tuple)
INTERNAL_ACTIONS[".structure"] = _type_test(lambda t: type(t) is Struct or type(t) is tuple)
INTERNAL_ACTIONS[".literal"] = _type_test(lambda t: type(t) is Struct)


@internal(".abolish")
def ia_abolish(ag, it, s, trail, args):
    """Remove every belief that unifies with the argument (all sources), with -b events."""
    from stations.agentspeak.plans import DEL_BEL
    pat = resolve(args[0], s)
    if type(pat) is not Struct:
        return False
    for b in list(ag.bb.candidates(pat.key)):
        if unify(pat, b, {}, None):
            removed = ag.bb.remove_exact(b, None)
            if removed is not None:
                ag._bel_event(DEL_BEL, removed)
    return True


def _list_arg(args, i, s):
    x = resolve(args[i], s)
    if type(x) is not tuple:
        raise AslEvalError(f"{to_str(x)} is not a list")
    return x


@internal(".min")
def ia_min(ag, it, s, trail, args):
    from stations.agentspeak.query import _cmp_key
    lst = _list_arg(args, 0, s)
    return bool(lst) and unify(args[1], min(lst, key=_cmp_key), s, trail)


@internal(".max")
def ia_max(ag, it, s, trail, args):
    from stations.agentspeak.query import _cmp_key
    lst = _list_arg(args, 0, s)
    return bool(lst) and unify(args[1], max(lst, key=_cmp_key), s, trail)


@internal(".reverse")
def ia_reverse(ag, it, s, trail, args):
    x = resolve(args[0], s)
    if type(x) is str:
        return unify(args[1], x[::-1], s, trail)
    return unify(args[1], tuple(reversed(_list_arg(args, 0, s))), s, trail)


_AT_UNITS = (("s", "second", 1000), ("m", "minute", 60_000), ("h", "hour", 3_600_000), ("d", "day", 86_400_000))


def _at_delay_ms(text: str) -> int:
    """Jason's .at time: ``now +N`` with an optional unit (ms, s, m, h, d or their names)."""
    t = text.strip()
    if not t.startswith("now"):
        raise AslEvalError(f".at: the time {text!r} is not 'now +N [unit]'")
    t = t[3:].strip()
    if not t.startswith("+"):
        raise AslEvalError(f".at: the time {text!r} has no '+N'")
    t = t[1:].strip()
    num, _, unit = t.partition(" ")
    try:
        ms = int(num)
    except ValueError:
        raise AslEvalError(f".at: {num!r} in {text!r} is not a whole number") from None
    unit = unit.strip()
    for short, name, factor in _AT_UNITS:
        if unit == short or unit.startswith(name):
            return ms * factor
    return ms


@internal(".at")
def ia_at(ag, it, s, trail, args):
    """``.at("now +500 ms", {+!g})``: the event comes (as an external one) that much later."""
    from stations.agentspeak.intentions import Event
    when = resolve(args[0], s)
    if type(when) is not str:
        raise AslEvalError(f".at: the time must be a string, got {to_str(when)}")
    delay = _at_delay_ms(when)
    trig = _trigger_arg(resolve(args[1], s), ".at")
    kind = TRIGGER_KIND[(trig.op, trig.type)]
    lit = resolve(trig.literal, s)
    if type(lit) is not Struct:
        raise AslEvalError(f".at: {to_str(lit)} is not a literal")
    ag.schedule_event(ag.clock() + delay * 1_000_000, Event(kind, lit, None))
    return True


def _trigger_arg(t, what: str):
    if type(t) is str:
        from stations.agentspeak.parser import parse_term
        t = parse_term("{" + t + "}")
    if type(t) is not PlanTerm:
        raise AslEvalError(f"{what} expects an event such as {{+!g}}, got {to_str(t)}")
    return t.plan.trigger


@internal(".add_plan")
def ia_add_plan(ag, it, s, trail, args):
    """``.add_plan(P[, Source[, begin|end]])``: P a plan term, a plan as a string, or a list of
    them; the label gets source(Source) (self by default); ``begin`` puts it before the others."""
    from stations.agentspeak import ast
    from stations.agentspeak.plans import compile_plan
    from stations.agentspeak.unify import resolve_fresh
    a = _r(args, s)
    source = a[1] if len(a) > 1 else atom("self")
    at_end = not (len(a) > 2 and to_str(a[2]) == "begin")
    items = a[0] if type(a[0]) is tuple else (a[0],)
    for p in items:
        if type(p) is PlanTerm:
            m = dict(s)  # the plan takes the values of this one's variables
            decl = ast.map_plan(p.plan, lambda t: resolve_fresh(t, m))
            ag.add_plan(compile_plan(decl, ag.internal_actions), at_end, source)
        elif type(p) is str:
            ag.add_plan(_unescape(p), at_end, source)
        else:
            raise AslEvalError(f".add_plan: {to_str(p)} is not a plan")
    return True


def _unescape(text: str) -> str:
    # Jason keeps the character after each backslash
    out = []
    i = 0
    while i < len(text):
        c = text[i]
        if c == "\\" and i + 1 < len(text):
            i += 1
            c = text[i]
        out.append(c)
        i += 1
    return "".join(out)


@internal(".union")
def ia_union(ag, it, s, trail, args):
    a, b = _list_arg(args, 0, s), _list_arg(args, 1, s)
    out = list(dict.fromkeys(a + b))
    from stations.agentspeak.query import _cmp_key
    return unify(args[2], tuple(sorted(out, key=_cmp_key)), s, trail)


@internal(".intersection")
def ia_intersection(ag, it, s, trail, args):
    a, b = _list_arg(args, 0, s), _list_arg(args, 1, s)
    from stations.agentspeak.query import _cmp_key
    return unify(args[2], tuple(sorted(dict.fromkeys(e for e in a if e in b), key=_cmp_key)), s, trail)


@internal(".difference")
def ia_difference(ag, it, s, trail, args):
    a, b = _list_arg(args, 0, s), _list_arg(args, 1, s)
    from stations.agentspeak.query import _cmp_key
    return unify(args[2], tuple(sorted(dict.fromkeys(e for e in a if e not in b), key=_cmp_key)), s, trail)


# the list, string and set actions added for Jason's standard library register themselves
from stations.agentspeak import stdlib_lists  # noqa: E402,F401
