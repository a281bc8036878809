"""The paper's §4 encapsulation: every geometric predicate p of the cell config becomes the goal `!e_p(V)`.

For each predicate `p(V)` declared under `[predicates.p]` the agent gets, exactly as §4 writes them
(DESIGN.md: both plans atomic, the failure plan ends with `.fail` so that `!e_p` still fails):

    @e_p[atomic] +!e_p(V) : true <- actSucc_p(V).
    @e_p_fail[atomic] -!e_p(V) : true <- actFail_p(V); .fail.
    action actSucc_p(V) : INT(p,V) <- exec(); post(); Φ⊤.
    action actFail_p(V) : not INT(p,V) <- post(); Φ⊥.

V are the predicate's `params` as variables (`curr`, the current-pose parameter, becomes `Curr`);
Φ⊤/Φ⊥ are its `phi_true`/`phi_false`, a literal `l` as the effect `+l` and `~l` as `-l` (the STRIPS
reading: a negative literal removes). `INT` is an evaluable predicate answered by the geometry
server (an `int` request); `exec()` executes SOL, the plan the last true INT found (an `act`
request: check, execute and post atomically on the server); `post()` returns the facts of the pose
reached, or FCT, the facts that say why INT was false (obsAll, obsSome, unreachable, ...). Before
the new facts it removes those of the same task from an earlier answer, so the beliefs say what the
latest INT found. When the server does not answer within `geometry_timeout_s`, INT is false and
FCT is `geometryUnavailable`: the goal fails, the agent is never stuck.

This module reads the `[predicates]` table of the cell config itself (names, params, Φ): the agent
needs none of the geometry server's libraries.
"""

from __future__ import annotations

import logging
import re
from collections.abc import Callable, Iterable
from concurrent.futures import Future
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from bus.errors import BusError, ConfigError, GeobdiError
from bus.messages import GeometryReply, GeometryRequest
from stations.agentspeak.agent import Agent
from stations.agentspeak.errors import AslError
from stations.agentspeak.parser import parse_term
from stations.agentspeak.plans import CompiledProgram
from stations.agentspeak.runtime import compile_source
from stations.agentspeak.terms import Struct, Var, atom, to_str
from bus.tomlreader import Reader, read_toml

log = logging.getLogger(__name__)

CURR = "curr"
NULL = "null"
UNAVAILABLE = "geometryUnavailable"
OBS_FACTS = ("obsAll", "obsSome")
_VARIABLE = re.compile(r"^[A-Z][A-Za-z0-9_]*$")


@dataclass(frozen=True, slots=True)
class GeometricPredicate:
    """What the encapsulation needs of a declared geometric predicate."""

    name: str
    params: tuple[str, ...]
    phi_true: tuple[str, ...] = ()
    phi_false: tuple[str, ...] = ()

    @property
    def variables(self) -> tuple[str, ...]:
        """The params as AgentSpeak variables: `curr` becomes `Curr` (or `Curr_` if that is taken)."""
        name = "Curr"
        while name in self.params:
            name += "_"
        return tuple(name if p == CURR else p for p in self.params)


def read_predicates(path: str | Path) -> tuple[GeometricPredicate, ...]:
    """The geometric predicates of a cell config, in file order; ConfigError names the file and key."""
    path = Path(path)
    data = read_toml(path)
    r = Reader(str(path))
    out = []
    for name, t in r.table(data.get("predicates", {}), "predicates").items():
        key = f"predicates.{name}"
        if not re.match(r"^[a-z][A-Za-z0-9_]*$", name):
            raise r.fail(key, "a predicate name is a lower-case letter, then letters, digits or _")
        t = r.table(t, key)
        params = r.strings(t.get("params"), f"{key}.params")
        for i, p in enumerate(params):
            if p != CURR and not _VARIABLE.match(p):
                raise r.fail(f"{key}.params[{i}]", f"{p!r} must be a variable name (upper-case first) or 'curr'")
        if len(set(params)) != len(params):
            raise r.fail(f"{key}.params", f"repeated parameter in {list(params)}")
        phis = []
        for field in ("phi_true", "phi_false"):
            lits = r.strings(t.get(field, []), f"{key}.{field}")
            for i, text in enumerate(lits):
                _check_phi(r, text, params, f"{key}.{field}[{i}]")
            phis.append(lits)
        out.append(GeometricPredicate(name, params, phis[0], phis[1]))
    return tuple(out)


def _check_phi(r: Reader, text: str, params: tuple[str, ...], key: str) -> None:
    try:
        lit = parse_term(text, key)
    except AslError as exc:
        raise r.fail(key, f"not a literal: {str(exc).splitlines()[0]}") from None
    if type(lit) is not Struct or lit.functor in ("&", "|", "not"):
        raise r.fail(key, f"expected one literal, got {text!r}")
    unknown = sorted({v.name for v in _vars(lit)} - set(params))
    if unknown:
        raise r.fail(key, f"{', '.join(unknown)} is not one of the params {list(params)}")


def _vars(t: Any) -> Iterable[Var]:
    if type(t) is Var:
        yield t
    elif type(t) is Struct:
        for a in t.args + t.annots:
            yield from _vars(a)
    elif type(t) is tuple:
        for a in t:
            yield from _vars(a)


def _effect(text: str) -> str:
    """A Φ literal as an action-rule step: `l` adds l, `~l` removes l."""
    lit = parse_term(text)
    if lit.neg:
        return "-" + to_str(Struct(lit.functor, lit.args, lit.annots, False))
    return "+" + to_str(lit)


def clauses(p: GeometricPredicate) -> list[str]:
    """The four clauses of §4 for one predicate."""
    v = ",".join(p.variables)
    succ = ["exec()", "post()"] + [_effect(t) for t in p.phi_true]
    fail = ["post()"] + [_effect(t) for t in p.phi_false]
    return [
        f"@e_{p.name}[atomic] +!e_{p.name}({v}) : true <- actSucc_{p.name}({v}).",
        f"@e_{p.name}_fail[atomic] -!e_{p.name}({v}) : true <- actFail_{p.name}({v}); .fail.",
        f"action actSucc_{p.name}({v}) : INT({p.name},{v}) <- {'; '.join(succ)}.",
        f"action actFail_{p.name}({v}) : not INT({p.name},{v}) <- {'; '.join(fail)}.",
    ]


def encapsulation_text(predicates: Iterable[GeometricPredicate], source: str = "") -> str:
    """The AgentSpeak text of the encapsulation of every predicate (what `geobdi agents encapsulation` prints)."""
    out = [f"// The paper's §4 encapsulation of the geometric predicates{' of ' + source if source else ''}."]
    for p in predicates:
        out.append("")
        out.append(f"// {p.name}({', '.join(p.params)})")
        out.extend(clauses(p))
    return "\n".join(out) + "\n"


def encapsulation_program(predicates: Iterable[GeometricPredicate], source: str = "<encapsulation>") -> CompiledProgram:
    """The encapsulation compiled, to load into an agent beside its own program."""
    return compile_source(encapsulation_text(predicates), source)


class GeometryRequestRefused(GeobdiError):
    """The geometry server found the request itself wrong (an unknown object, a bad argument)."""

    def __init__(self, what: str, error: str) -> None:
        self.what = what
        self.error = error
        super().__init__(f"the geometry server refused {what}: {error}")


class ExecFailed(GeobdiError):
    """exec(): the motion of SOL was not carried out."""

    def __init__(self, what: str, reason: str) -> None:
        self.what = what
        self.reason = reason
        super().__init__(f"exec() of {what} failed: {reason}")


class GeometryBridge:
    """INT, exec() and post() of one agent, answered by the geometry server through `ask`.

    `ask(request, timeout_s)` returns a Future of the GeometryReply (GeometryClient.ask_async); `wake` is
    added to every future made here, so the agent's loop looks at the intention as soon as it can go on.
    The state (SOL, the facts post() returns) is the agent's: the encapsulation's plans are atomic, so no
    other step of the agent comes between INT, exec() and post().
    """

    def __init__(self, ask: Callable[[GeometryRequest, float], Future], *, timeout_s: float = 5.0,
                 act_timeout_s: float = 120.0, wake: Callable[..., None] | None = None) -> None:
        self._ask = ask
        self.timeout_s = timeout_s
        self.act_timeout_s = act_timeout_s
        self._wake = wake
        self._sol: tuple[str, tuple[str, ...]] | None = None
        self._post: list[Struct] = []

    def register(self, agent: Agent, predicates: Iterable[GeometricPredicate]) -> None:
        """Register INT (one arity per predicate arity), exec and post with the agent."""
        for arity in sorted({len(p.params) + 1 for p in predicates}):
            agent.register_evaluable("INT", arity, self.int_)
        agent.register_function("exec", self.exec_)
        agent.register_function("post", self.post_)

    def install(self, agent: Agent, predicates: Iterable[GeometricPredicate]) -> None:
        """register(), then load the generated plans and action-rules."""
        predicates = tuple(predicates)
        self.register(agent, predicates)
        agent.load(encapsulation_program(predicates))

    def _future(self) -> Future:
        fut: Future = Future()
        fut.set_running_or_notify_cancel()
        if self._wake is not None:
            fut.add_done_callback(self._wake)
        return fut

    def int_(self, pred: Any, *args: Any) -> Future:
        """INT(p, o1..on): a Future of True (SOL kept) or False (FCT kept for post())."""
        name, texts = _task(pred, args)
        out = self._future()
        what = f"INT({name},{','.join(texts)})"

        def done(f: Future) -> None:
            try:
                reply: GeometryReply = f.result()
            except BusError as exc:  # no server, or no answer in time: false, and say so
                log.warning("%s: %s", what, exc)
                self._sol = None
                self._post = _forget(name, texts) + [atom(UNAVAILABLE)]
                out.set_result(False)
                return
            except BaseException as exc:  # noqa: BLE001 - handed to the agent: the precondition fails with it
                out.set_exception(exc)
                return
            if reply.error:
                out.set_exception(GeometryRequestRefused(what, reply.error))
                return
            facts = _facts(reply.facts)
            self._post = _forget(name, texts) + [_not(atom(UNAVAILABLE))] + facts
            self._sol = (name, texts) if reply.ok else None
            out.set_result(bool(reply.ok))

        self._ask(GeometryRequest("int", name, texts), self.timeout_s).add_done_callback(done)
        return out

    def exec_(self) -> Future:
        """exec(): carry out SOL (the server's act); its reply's facts are what post() returns next."""
        out = self._future()
        sol = self._sol
        if sol is None:
            out.set_exception(ExecFailed("SOL", "no INT found a plan before exec()"))
            return out
        self._sol = None
        name, texts = sol
        what = f"{name}({','.join(texts)})"

        def done(f: Future) -> None:
            try:
                reply: GeometryReply = f.result()
            except BaseException as exc:  # noqa: BLE001
                out.set_exception(ExecFailed(what, str(exc)))
                return
            if reply.error or not reply.ok:
                out.set_exception(ExecFailed(what, reply.error or reply.reason or "the server found no plan now"))
                return
            self._post = _forget(name, texts) + [_not(atom(UNAVAILABLE))] + _facts(reply.facts)
            out.set_result(())

        self._ask(GeometryRequest("act", name, texts), self.act_timeout_s).add_done_callback(done)
        return out

    def post_(self) -> list[Struct]:
        """post(): the facts of the pose reached by exec(), or FCT of the last false INT."""
        facts, self._post = self._post, []
        return facts


def _task(pred: Any, args: tuple) -> tuple[str, tuple[str, ...]]:
    """The request's predicate name and argument texts; ground constants only."""
    if type(pred) is not Struct or pred.args:
        raise ValueError(f"INT: the predicate must be a name, got {to_str(pred)}")
    texts = []
    for a in args:
        if type(a) is Var:
            raise ValueError(f"INT({pred.functor}, ...): argument {len(texts) + 1} is unbound ({a.name})")
        texts.append(a.functor if type(a) is Struct and not a.args and not a.annots else to_str(a))
    return pred.functor, tuple(texts)


def _facts(texts: Iterable[str]) -> list[Struct]:
    out = []
    for t in texts:
        try:
            lit = parse_term(t, "<geometry fact>")
        except AslError as exc:
            log.warning("geometry fact %r does not parse: %s", t, exc)
            continue
        if type(lit) is Struct:
            out.append(lit)
    return out


def _not(lit: Struct) -> Struct:
    return Struct(lit.functor, lit.args, (), True)


def _forget(name: str, texts: tuple[str, ...]) -> list[Struct]:
    """Removals of the FCT an earlier answer about the same task left (obs facts name it without curr/null)."""
    task = tuple(atom(t) for t in texts if t not in (CURR, NULL))
    out = [Struct(f, (Var("_"), atom(name)) + task, (), True) for f in OBS_FACTS]
    out.append(Struct("unreachable", (atom(name),) + task, (), True))
    return out


def load_encapsulation(config: str | Path) -> tuple[tuple[GeometricPredicate, ...], str]:
    """The predicates of a cell config and the text of their encapsulation."""
    preds = read_predicates(config)
    if not preds:
        raise ConfigError(str(config), "predicates", "declares no geometric predicate")
    return preds, encapsulation_text(preds, str(config))
