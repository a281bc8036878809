"""One AgentSpeak agent and Jason's reasoning cycle.

``Agent.step()`` runs one cycle: perceive, wake waiting intentions, read one message, handle one
event (FIFO), run one body formula of one intention (round-robin), clear finished frames.
Intentions are stacks of frames; failing formulas raise ``-!g`` as Jason does.
"""

from __future__ import annotations

import heapq
import itertools
import logging
import random
import threading
import time
from collections import deque
from collections.abc import Callable, Iterable
from typing import Any

from stations.agentspeak import actions, goals, messages
from stations.agentspeak.ast import ANON_LABEL
from stations.agentspeak.beliefs import BeliefBase
from stations.agentspeak.errors import AslError, AslEvalError, AslRuntimeError, Location, UnknownAgent
from stations.agentspeak.intentions import (DONE, DROPPED, NOT_HANDLER, RUNNABLE, SUSPENDED, WAITING, Event,
                                            Frame, Intention, Wait)
from stations.agentspeak.plans import (ADD_ACH, ADD_BEL, ADD_TEST, DEL_ACH, DEL_BEL, DEL_TEST, DELETION_OF,
                                       CompiledProgram, Fail, Plan, compile_plan, with_label)
from stations.agentspeak.query import EvaluableError, Pending, to_query
from stations.agentspeak.terms import (ANNOTS_PERCEPT, ANNOTS_SELF, SOURCE_SELF, Struct, Term, Var, atom,
                                       has_source, merge_annots, sort_annots, source_annots, to_str)
from stations.agentspeak.transport import Message
from stations.agentspeak.unify import (collect_vars, resolve, resolve_annots, resolve_fresh, undo, unify,
                                      unify_annots)

LOG = logging.getLogger(__name__)

OBSERVED_KINDS = ("+belief", "-belief", "+intention", "+goal", "goal_achieved", "goal_failed",
                  "intention_done", "intention_dropped")
"""What ``Agent.observer`` is told: a belief added or removed; an intention started (by its event's
literal and the plan chosen); an achievement goal adopted (plan chosen), achieved or failed (its
``-!g`` posted, detail the error); an intention finished or dropped (detail why)."""


class Agent:
    """An AgentSpeak agent. Build it (no I/O), then call ``step()`` from any loop.

    ``out`` receives every ``.print`` line, ``warn`` every warning (intention dropped, ...).
    ``clock`` returns nanoseconds (for ``.wait``); ``seed`` seeds ``.random``.
    ``observer``, when set, is called ``observer(kind, literal, intention_id, detail)`` on every change
    of the mind (see OBSERVED_KINDS); it runs on the agent's thread, so it must be quick.
    """

    def __init__(self, name: str, program: CompiledProgram | None = None, *,
                 transport=None, environment=None, out: Callable[[str], None] | None = None,
                 warn: Callable[[str], None] | None = None, clock: Callable[[], int] | None = None,
                 seed: int | str | None = 0, event_loop=None) -> None:
        from stations.agentspeak.stdlib import INTERNAL_ACTIONS
        self.name = name
        self.file = program.file if program is not None else "<none>"
        self.transport = transport
        self.environment = environment
        self.out = out if out is not None else (lambda line: print(line, flush=True))
        self.warn = warn if warn is not None else (lambda line: LOG.warning("%s", line))
        self.clock = clock if clock is not None else time.monotonic_ns
        self.rng = random.Random(f"{seed}:{name}")
        self.event_loop = event_loop
        self.internal_actions: dict[str, Callable] = dict(INTERNAL_ACTIONS)
        self.functions: dict[str, Callable] = {}
        self.evaluables: dict[tuple, Callable] = {}
        self.bb = BeliefBase()
        self.rules: dict[tuple, list] = {}
        self.plans: dict[tuple, list[Plan]] = {}
        self.plan_list: list[Plan] = []
        self.action_rules: dict[tuple, list] = {}
        self.events: deque[Event] = deque()
        self.runnable: deque[Intention] = deque()
        self.intentions: dict[int, Intention] = {}
        self.mailbox: deque[Message] = deque()
        self._ids = itertools.count(1)
        self._msg_ids = itertools.count(1)
        self._waiting: dict[int, Intention] = {}
        self._event_waiters: list[Intention] = []
        self._reply_waiters: dict[str, Intention] = {}
        self._parked: list[tuple] = []
        self._timed: list[tuple[int, int, Event]] = []  # (deadline ns, order, event) of .at, a heap
        self._timed_seq = itertools.count()
        self._atomic: Intention | None = None
        self._percepts_new: list | None = None
        self._percepts_lock = threading.Lock()  # set_percepts may come from another thread
        self._percepts: dict = {}
        self._eval_cache = None
        self.stop_requested = False
        self.cycles = 0
        self.errors: deque[AslRuntimeError] = deque(maxlen=100)  # the latest failures that dropped an intention
        self.observer: Callable[[str, Struct | None, int, str], None] | None = None
        if program is not None:
            self.load(program)

    # ------------------------------------------------------------------------------------------
    # building
    def load(self, program: CompiledProgram) -> None:
        """Add a compiled program's rules, action-rules, plans, initial beliefs and goals."""
        for key, rules in program.rules.items():
            self.rules.setdefault(key, []).extend(rules)
        for key, rules in program.actions.items():
            self.action_rules.setdefault(key, []).extend(rules)
        for p in program.plans:
            self.add_plan(p)
        # Jason's addInitialBelsInBB: from the last to the first, each added at the front, so
        # the belief base keeps source order and the +b events come last belief first
        for b in reversed(program.beliefs):
            lit = b if has_source(b.annots) else Struct(b.functor, b.args, merge_annots(b.annots, ANNOTS_SELF), b.neg)
            added = self.bb.add(lit)
            if added is not None:
                self._bel_event(ADD_BEL, added)
        for g in program.goals:
            self.events.append(Event(ADD_ACH, Struct(g.functor, g.args, merge_annots(g.annots, ANNOTS_SELF), g.neg), None))

    def add_plan(self, plan: Plan | str, at_end: bool = True, source: Term | None = None) -> None:
        """Add a compiled plan, or plans given as text, to the library. With ``source`` (Jason's
        .add_plan) the label gets ``source(S)``, and a plan equal to one in the library (same
        trigger, context and body) only adds that source to it."""
        if isinstance(plan, str):
            from stations.agentspeak.parser import parse_plans
            for p in parse_plans(plan, f"<{self.name} plan>"):
                self.add_plan(compile_plan(p, self.internal_actions), at_end, source)
            return
        if source is not None:
            src = Struct("source", (source,))
            for i, old in enumerate(self.plan_list):
                if old.sig is not None and old.sig == plan.sig and old.key == plan.key:
                    lab = old.label
                    if lab is None or src not in lab.annots:
                        lab = Struct(ANON_LABEL, (), (src,)) if lab is None else \
                            Struct(lab.functor, lab.args, merge_annots(lab.annots, (src,)), lab.neg)
                        new = with_label(old, lab)
                        self.plan_list[i] = new
                        group = self.plans[old.key]
                        group[group.index(old)] = new
                    return
            lab = plan.label
            if lab is None or lab.functor.startswith("l__"):  # Jason drops its made-up labels
                lab = Struct(ANON_LABEL)
            plan = with_label(plan, Struct(lab.functor, lab.args, merge_annots(lab.annots, (src,)), lab.neg))
        lst = self.plans.setdefault(plan.key, [])
        if at_end:
            lst.append(plan)
            self.plan_list.append(plan)
        else:
            lst.insert(0, plan)
            self.plan_list.insert(0, plan)

    def remove_plan(self, label: str) -> bool:
        """Remove the plans labelled ``label``; True when one was removed."""
        found = False
        for p in list(self.plan_list):
            if p.label is not None and p.label.functor == label:
                self.plan_list.remove(p)
                self.plans[p.key].remove(p)
                if not self.plans[p.key]:
                    del self.plans[p.key]
                found = True
        return found

    def register_function(self, name: str, fn: Callable[..., Any]) -> None:
        """A function of action-rule bodies: ``fn(*args)`` returns literals (or a future of them)."""
        self.functions[name] = fn

    def register_evaluable(self, name: str, arity: int, fn: Callable[..., Any]) -> None:
        """Bind predicate ``name/arity`` to ``fn(*args)``: bool, solutions, or a future of those."""
        self.evaluables[(name, arity)] = fn

    def register_internal_action(self, name: str, fn: Callable) -> None:
        """``fn(agent, intention, scope, trail, args)`` -> bool or an iterator of solutions."""
        self.internal_actions[name if name.startswith(".") else "." + name] = fn

    # ------------------------------------------------------------------------------------------
    # outside world
    def set_percepts(self, literals: Iterable[Struct | str]) -> None:
        """Replace the agent's percepts; applied (as +/- percept events) at the next step."""
        lits = []
        for lit in literals:
            if isinstance(lit, str):
                from stations.agentspeak.parser import parse_term
                lit = parse_term(lit)
            lits.append(lit)
        with self._percepts_lock:
            self._percepts_new = lits

    def deliver(self, message: Message) -> None:
        """Put an incoming message in the mailbox (transports call this)."""
        self.mailbox.append(message)

    def achieve(self, goal: Struct | str, source: str = "self") -> None:
        """Post the external goal ``+!goal`` (a new intention), as a message or a user would."""
        if isinstance(goal, str):
            from stations.agentspeak.parser import parse_term
            goal = parse_term(goal)
        annots = ANNOTS_SELF if source == "self" else source_annots(source)
        self.events.append(Event(ADD_ACH, Struct(goal.functor, goal.args, merge_annots(goal.annots, annots), goal.neg), None))

    def add_belief(self, lit: Struct | str, source: str = "self") -> bool:
        """Add a belief from outside (events follow as for ``+b``); True when it was new."""
        if isinstance(lit, str):
            from stations.agentspeak.parser import parse_term
            lit = parse_term(lit)
        annots = ANNOTS_SELF if source == "self" else source_annots(source)
        added = self.bb.add(Struct(lit.functor, lit.args, merge_annots(lit.annots, annots), lit.neg))
        if added is not None:
            self._bel_event(ADD_BEL, added)
            return True
        return False

    def query(self, formula: Term | str) -> list[dict[str, Term]]:
        """Every solution of a formula against beliefs and rules, as {variable name: value}."""
        if isinstance(formula, str):
            from stations.agentspeak.parser import parse_term
            formula = parse_term(formula)
        vs = [v for v in collect_vars(formula, []) if v.name != "_"]
        q = to_query(formula, self.internal_actions)
        s: dict = {}
        out = []
        for _ in q.solve(self, s, []):
            out.append({v.name: resolve(v, s) for v in vs})
        return out

    def beliefs(self) -> list[Struct]:
        return list(self.bb)

    # ------------------------------------------------------------------------------------------
    # the reasoning cycle
    def step(self) -> bool:
        """One reasoning cycle; True when it did any work."""
        work = False
        if self._percepts_new is not None:
            self._perceive()
            work = True
        if self._waiting or self._parked or self._timed:
            if self._poll_waiting():
                work = True
        if self._atomic is None:
            if self.mailbox:
                self._handle_message(self.mailbox.popleft())
                work = True
            while self.events:
                work = True
                if self._handle_event(self.events.popleft()):
                    break
        elif self.events:
            ev = self._atomic_event()
            if ev is not None:
                self._handle_event(ev)
                work = True
        a = self._atomic
        if a is None:
            runnable = self.runnable
            while runnable:
                it = runnable.popleft()
                if it.state == RUNNABLE:
                    self._execute(it)
                    work = True
                    break
        elif a.state == RUNNABLE:
            self._execute(a)
            work = True
        if work:
            self.cycles += 1
        return work

    run_cycle = step

    def is_idle(self) -> bool:
        """Nothing to do now and nothing will happen without a message, percept or timer."""
        if self.events or self.mailbox or self._percepts_new is not None or self._parked or self._timed:
            return False
        if self._waiting:
            return False
        if self._atomic is not None:
            return self._atomic.state != RUNNABLE and not self._waiting
        for it in self.runnable:
            if it.state == RUNNABLE:
                return False
        return True

    def next_deadline(self) -> int | None:
        """The earliest timer (ns on ``clock``) an intention waits for, if any."""
        best = self._timed[0][0] if self._timed else None
        for it in self._waiting.values():
            w = it.wait
            if w is not None and w.deadline is not None and w.future is None:
                if best is None or w.deadline < best:
                    best = w.deadline
        return best

    def has_pending_futures(self) -> bool:
        return bool(self._parked) or any(it.wait is not None and it.wait.future is not None
                                         for it in self._waiting.values())

    # ------------------------------------------------------------------------------------------
    def _atomic_event(self) -> Event | None:
        a = self._atomic
        for i, ev in enumerate(self.events):
            if ev.intention is a:
                del self.events[i]
                return ev
        return None

    def _perceive(self) -> None:
        with self._percepts_lock:
            new = self._percepts_new
            self._percepts_new = None
        cur = self._percepts
        nd: dict = {}
        for lit in new:
            if lit.annots:
                lit = lit.without_annots()
            nd[(lit.functor, lit.args, lit.neg)] = lit
        for k, lit in cur.items():
            if k not in nd:
                removed = self.bb.remove_exact(lit, ANNOTS_PERCEPT)
                if removed is not None:
                    self._bel_event(DEL_BEL, removed)
        for k, lit in nd.items():
            if k not in cur:
                added = self.bb.add(Struct(lit.functor, lit.args, ANNOTS_PERCEPT, lit.neg))
                if added is not None:
                    self._bel_event(ADD_BEL, added)
        self._percepts = nd

    def _bel_event(self, kind: str, lit: Struct) -> None:
        obs = self.observer
        if obs is not None:
            obs("+belief" if kind == ADD_BEL else "-belief", lit, 0, "")
        # Like Jason, an event nothing could handle is not queued.
        key = (kind, lit.functor, len(lit.args), lit.neg)
        if key in self.plans:
            self.events.append(Event(kind, lit, None, NOT_HANDLER, key))
        if self._event_waiters:
            self._check_event_waiters(kind, lit)

    def _focus_event(self, kind: str, lit: Struct, it: Intention) -> None:
        """A belief change of a body formula (Jason's ``intBels=sameFocus``): its event belongs
        to ``it``, which waits for it. Queued even when no plan is relevant: as in Jason, the
        intention goes on only once the event has had its turn."""
        obs = self.observer
        if obs is not None:
            obs("+belief" if kind == ADD_BEL else "-belief", lit, it.id, "")
        self.events.append(Event(kind, lit, it, NOT_HANDLER, (kind, lit.functor, len(lit.args), lit.neg)))
        it.state = SUSPENDED
        if self._event_waiters:
            self._check_event_waiters(kind, lit)

    def _check_event_waiters(self, kind: str, lit: Struct) -> None:
        for it in list(self._event_waiters):
            w = it.wait
            if w is None or w.trigger != kind:
                continue
            s = w.scope
            mark_trail: list = []
            if unify(w.pattern, lit, s, mark_trail):
                self._event_waiters.remove(it)
                self._waiting.pop(it.id, None)
                it.wait = None
                if w.answer is not None:
                    unify(w.answer, (self.clock() - w.since) // 1_000_000, s, None)
                self._make_runnable(it)
            else:
                undo(s, mark_trail, 0)

    def _make_runnable(self, it: Intention) -> None:
        it.state = RUNNABLE
        if it is not self._atomic:
            self.runnable.append(it)

    def _new_intention(self) -> Intention:
        it = Intention(next(self._ids))
        self.intentions[it.id] = it
        return it

    # -- events -> plans -----------------------------------------------------------------------
    def _handle_event(self, ev: Event) -> bool:
        """Select a plan for ``ev`` and push it. False when Jason would discard the event and
        select the next one in the same cycle (an external belief event no plan applies to)."""
        it = ev.intention
        if it is not None and it.state >= DONE:
            return True
        lit = ev.lit
        key = ev.key
        plans = self.plans.get(key if key is not None else (ev.kind, lit.functor, len(lit.args), lit.neg))
        if not plans:
            if ev.kind != ADD_BEL and ev.kind != DEL_BEL:
                self._fail_event(ev, "no_relevant", f"no relevant plan for {ev.kind}{to_str(lit.without_annots())}")
            elif it is not None:
                self._resume_after_bel(it)
            else:
                return False
            return True
        self._eval_cache = ev.cache
        chosen = None
        try:
            for plan in plans:
                hv = plan.head_vars
                if hv is not None:
                    s = dict(zip(hv, lit.args))
                else:
                    s = {}
                    ok = True
                    for x, y in zip(plan.head.args, lit.args):
                        if type(x) is Var and x not in s:
                            s[x] = y
                        elif not unify(x, y, s, None):
                            ok = False
                            break
                    if not ok:
                        continue
                if plan.head_annots:
                    from stations.agentspeak.unify import unify_annots
                    if not unify_annots(plan.head_annots, lit.annots, s, None):
                        continue
                ctx = plan.context
                if ctx is None:
                    chosen = plan
                    break
                try:
                    if ctx.first(self, s, []):
                        chosen = plan
                except (EvaluableError, AslEvalError) as exc:
                    self.warn(f"[{self.name}] context of {plan.name} ({plan.loc.file}:{plan.loc.line}) "
                              f"not evaluated: {exc}")
                    continue
                if chosen is not None:
                    break
        except Pending as p:
            self._eval_cache = None
            if ev.cache is None:
                ev.cache = {}
            self._parked.append((p, ev))
            return True
        self._eval_cache = None
        if chosen is None:
            if ev.kind == ADD_BEL or ev.kind == DEL_BEL:
                # as Jason: a belief event without an applicable plan is dropped quietly; the
                # intention that raised it goes on
                if it is None:
                    return False
                self._resume_after_bel(it)
                return True
            self._fail_event(ev, "no_applicable", f"no applicable plan for {ev.kind}{to_str(lit.without_annots())}")
            return True
        if it is None:
            it = Intention(next(self._ids))
            self.intentions[it.id] = it
            it.stack.append(Frame(chosen, s, lit, ev.handles))
            if self.observer is not None:
                self.observer("+intention", lit, it.id, chosen.name)
        elif ev.tco:
            fr = it.stack[-1]
            if fr.plan.atomic:
                self._atomic_dec(it)
            fr.plan = chosen
            fr.scope = s
            fr.pc = 0
            fr.body = chosen.body
            fr.event = lit
        else:
            fr = Frame(chosen, s, lit, ev.handles)
            it.stack.append(fr)
        if ev.kind == ADD_ACH and self.observer is not None:
            self.observer("+goal", lit, it.id, chosen.name)
        if chosen.atomic:
            it.atomic += 1
            self._atomic = it
        else:
            it.state = RUNNABLE
            if it is not self._atomic:
                self.runnable.append(it)
            return True
        self._make_runnable(it)
        return True

    def _resume_after_bel(self, it: Intention) -> None:
        """The belief formula ``it`` waited on is done: on to the next formula (a finished
        plan is cleared when the intention next runs, as Jason's ClrInt does)."""
        if it.stack:
            it.stack[-1].pc += 1
        self._make_runnable(it)

    def _fail_event(self, ev: Event, error: str, msg: str) -> None:
        it = ev.intention
        op = None
        if it is not None and it.stack:
            top = it.stack[-1]
            if top.pc < len(top.body):
                op = top.body[top.pc]
        if ev.kind == DEL_ACH or ev.kind == DEL_TEST:
            # a failure event no plan can handle: Jason drops the intention ("could not finish")
            if it is not None:
                plan = it.stack[-1].plan.name if it.stack else None
                err = AslRuntimeError(self.name, msg, plan, op.loc if op is not None else None,
                                      f"intention {it.id} dropped")
                self.errors.append(err)
                self._drop(it, str(err))
            return
        self._fail(it, Fail(error, msg, op, goal_event=ev))

    # -- executing one formula -----------------------------------------------------------------
    def _execute(self, it: Intention) -> None:
        stack = it.stack
        fr = stack[-1]
        body = fr.body
        if fr.pc < len(body):
            op = body[fr.pc]
            if it.cache is not None:
                self._eval_cache = it.cache
            try:
                op.run(self, it, fr)
            except Pending as p:
                self._eval_cache = None
                if it.cache is None:
                    it.cache = {}
                w = Wait("eval", p.future)
                w.pending = p
                self._wait(it, w)
                return
            except Fail as f:
                self._eval_cache = None
                it.cache = None
                if f.op is None:
                    f.op = op
                fr.act = None
                self._fail(it, f)
                return
            except (EvaluableError, AslEvalError, UnknownAgent) as exc:
                self._eval_cache = None
                it.cache = None
                fr.act = None
                err = "action_failed" if type(op).__name__ == "ActionOp" else "ia_failed"
                self._fail(it, Fail(err, str(exc), op))
                return
            except AslError as exc:
                self._eval_cache = None
                it.cache = None
                fr.act = None
                self._fail(it, Fail("ia_failed", str(exc), op))
                return
            except Exception as exc:  # noqa: BLE001 - Python code in an action: a failure, reported
                self._eval_cache = None
                it.cache = None
                fr.act = None
                err = "action_failed" if type(op).__name__ == "ActionOp" else "ia_failed"
                self._fail(it, Fail(err, f"{type(exc).__name__}: {exc}", op))
                return
            if it.cache is not None:
                it.cache = None
                self._eval_cache = None
            if it.state != RUNNABLE:
                return
            if not stack:
                self._finish(it)
                return
        top = stack[-1]
        while top.pc >= len(top.body) or (top.plan.ends is not None and top.pc in top.plan.ends):
            self._pop_frame(it)
            if not stack:
                self._finish(it)
                return
            top = stack[-1]
        if it is not self._atomic:
            self.runnable.append(it)

    def _pop_frame(self, it: Intention) -> None:
        stack = it.stack
        fr = stack.pop()
        if fr.plan.atomic:
            self._atomic_dec(it)
        h = fr.handles
        if h is not NOT_HANDLER:
            if h is not None:
                while stack:
                    f2 = stack.pop()
                    if f2.plan.atomic:
                        self._atomic_dec(it)
                    if f2 is h:
                        break
            if stack:
                # a -!g plan that ends returns from g: what its trigger and body bound reaches
                # the caller of g (Jason's ClrInt joins the failure plan's unifier back)
                caller = stack[-1]
                ev = fr.event
                if not ev.ground:
                    ans = resolve_fresh(fr.plan.head, fr.scope)
                    cs = caller.scope
                    for x, y in zip(ev.args, ans.args):
                        unify(x, y, cs, None)
                caller.pc += 1
            return
        if fr.plan.kind == ADD_ACH and self.observer is not None:
            self.observer("goal_achieved", fr.event, it.id, fr.plan.name)
        if stack:
            caller = stack[-1]
            ev = fr.event
            if not ev.ground:
                k = fr.plan.kind
                if k == ADD_ACH or k == ADD_TEST:
                    ans = resolve(fr.plan.head, fr.scope)
                    cs = caller.scope
                    for x, y in zip(ev.args, ans.args):
                        unify(x, y, cs, None)
            caller.pc += 1

    def _atomic_dec(self, it: Intention) -> None:
        it.atomic -= 1
        if it.atomic <= 0:
            it.atomic = 0
            if self._atomic is it:
                self._atomic = None

    def _finish(self, it: Intention) -> None:
        it.state = DONE
        self.intentions.pop(it.id, None)
        if self.observer is not None:
            self.observer("intention_done", None, it.id, "")
        if self._atomic is it:
            self._atomic = None

    def _wait(self, it: Intention, w: Wait) -> None:
        it.state = WAITING
        it.wait = w
        self._waiting[it.id] = it

    def _cancel_wait(self, it: Intention) -> None:
        w = it.wait
        if w is None:
            return
        it.wait = None
        self._waiting.pop(it.id, None)
        if it in self._event_waiters:
            self._event_waiters.remove(it)
        if w.msg_id is not None:
            self._reply_waiters.pop(w.msg_id, None)

    def schedule_event(self, deadline: int, ev: Event) -> None:
        """Post ``ev`` once the clock reaches ``deadline`` (ns), as Jason's .at does."""
        heapq.heappush(self._timed, (deadline, next(self._timed_seq), ev))

    def _poll_waiting(self) -> bool:
        did = False
        timed = self._timed
        if timed:
            now = self.clock()
            while timed and timed[0][0] <= now:
                self.events.append(heapq.heappop(timed)[2])
                did = True
        if self._parked:
            still = []
            for p, ev in self._parked:
                if p.future.done():
                    ev.cache[p.key] = p.answer()
                    self.events.appendleft(ev)
                    did = True
                else:
                    still.append((p, ev))
            self._parked = still
        if not self._waiting:
            return did
        now = None
        ready = []
        for it in self._waiting.values():
            w = it.wait
            fut = w.future
            if fut is not None:
                if fut.done():
                    ready.append(it)
            elif w.deadline is not None:
                if now is None:
                    now = self.clock()
                if now >= w.deadline:
                    ready.append(it)
        for it in ready:
            self._complete_wait(it)
        return did or bool(ready)

    def _complete_wait(self, it: Intention) -> None:
        w = it.wait
        self._cancel_wait(it)
        k = w.kind
        if k == "eval":
            if it.cache is None:
                it.cache = {}
            it.cache[w.pending.key] = w.pending.answer()
            self._make_runnable(it)
        elif k == "act" or k == "timer":
            self._make_runnable(it)
        elif k == "event":
            if w.answer is not None:
                unify(w.answer, (self.clock() - w.since) // 1_000_000, w.scope, None)
                self._make_runnable(it)
                return
            it.state = RUNNABLE
            fr = it.stack[-1]
            op = fr.body[fr.pc - 1] if 0 < fr.pc <= len(fr.body) else None  # the .wait
            self._fail(it, Fail("wait_timeout", "timeout in .wait", op))
        elif k == "reply":
            unify(w.answer, atom("timeout"), w.scope, None)
            self._make_runnable(it)

    # -- failure ---------------------------------------------------------------------------------
    def _error_annots(self, f: Fail, it: Intention | None = None) -> tuple:
        op = f.op
        loc: Location | None = op.loc if op is not None else None
        annots = [Struct("error", (atom(f.error),)), Struct("error_msg", (f.message,))]
        ge = f.goal_event
        if ge is not None:  # no relevant/applicable plan: Jason's code is the event's literal
            annots.append(Struct("code", (ge.lit,)))
        elif op is not None and op.term is not None:
            code = op.term
            if it is not None and it.stack:
                try:
                    code = resolve(code, it.stack[-1].scope)
                except AslEvalError:  # the formula failed computing it: show it as written
                    pass
            annots.append(Struct("code", (code,)))
        if loc is not None:
            annots.append(Struct("code_src", (loc.file,)))
            annots.append(Struct("code_line", (loc.line,)))
        if f.annots:
            user = list(f.annots)
            if any(type(a) is Struct and a.functor == "error" for a in user):
                annots = [a for a in annots if a.functor != "error"]
            annots.extend(user)
        return sort_annots(tuple(annots))

    def _fail(self, it: Intention | None, f: Fail) -> None:
        """Jason's goal-failure handling for a failed formula of ``it``."""
        ge = f.goal_event
        if ge is not None and ge.kind == ADD_ACH:
            lit = ge.lit
            if (DEL_ACH, lit.functor, len(lit.args), lit.neg) in self.plans:
                fl = Struct(lit.functor, lit.args, merge_annots(lit.annots, self._error_annots(f, it)), lit.neg)
                self.events.append(Event(DEL_ACH, fl, it, handles=None))
                if self.observer is not None:
                    self.observer("goal_failed", lit, it.id if it is not None else 0, f.message)
                if it is not None:
                    it.state = SUSPENDED
                return
        if it is None:
            self.warn(self._failure_text(f, None))
            return
        stack = it.stack
        # Jason 3's Intention.findEventForFailure: from the top, the first frame whose trigger
        # has a relevant deletion plan gets its -! event. A failure inside a -!g plan (the top
        # frame) first skips down past g's frames: the goal that called g may handle it.
        start = len(stack) - 1
        if ge is None and start >= 0 and stack[start].plan.kind in (DEL_ACH, DEL_TEST):
            g = stack[start].event
            pos = im = start
            found = False
            while pos > 0 and not found:
                pos -= 1
                im = pos
                while pos > 0 and unify(stack[im].event, g, {}, None):
                    pos -= 1
                    im = pos
                    found = True
            start = im if (found or not unify(stack[im].event, g, {}, None)) else -1
            # (start -1: g is the bottom goal; Jason 3 would post the same -!g again, forever)
        for i in range(start, -1, -1):
            fr = stack[i]
            k = fr.plan.kind
            lit = fr.event
            dk = DELETION_OF[k]
            if (dk, lit.functor, len(lit.args), lit.neg) in self.plans:
                if k == ADD_ACH or k == ADD_TEST:  # a goal addition (achieve or test)
                    fl = Struct(lit.functor, lit.args, merge_annots(lit.annots, self._error_annots(f, it)), lit.neg)
                    self.events.append(Event(dk, fl, it, handles=fr))
                    if self.observer is not None:
                        self.observer("goal_failed", lit, it.id, f.message)
                    it.state = SUSPENDED
                    return
                # a failure plan's frame, reached from a subgoal it called: Jason 3 would run
                # that failure plan again (and loop if the subgoal fails again); we stop here
                break
        if it.stack and it.stack[0].plan.label is None and messages.ask_failed(self, it, f):
            return
        self._drop(it, self._failure_text(f, it))

    def _failure_text(self, f: Fail, it: Intention | None) -> str:
        op = f.op
        plan = it.stack[-1].plan.name if it is not None and it.stack else None
        goal = ""
        if it is not None and it.stack:
            top = it.stack[-1]
            if top.plan.kind == DEL_ACH:
                goal = f"failure plan -!{to_str(top.event.without_annots())} failed: "
            else:
                for fr in reversed(it.stack):
                    if fr.plan.kind == ADD_ACH:
                        goal = f"goal !{to_str(fr.event.without_annots())} failed: "
                        break
        if f.goal_event is not None and f.goal_event.kind == ADD_ACH:
            goal = f"goal !{to_str(f.goal_event.lit.without_annots())} failed: "
        err = AslRuntimeError(self.name, f"{goal}{f.message} ({f.error})", plan,
                              op.loc if op is not None else None,
                              f"intention {it.id} dropped" if it is not None else "")
        self.errors.append(err)
        return str(err)

    def _drop(self, it: Intention, why: str | None) -> None:
        if why:
            self.warn(why)
        self._drop_quiet(it, why or "")

    def _drop_quiet(self, it: Intention, why: str = "") -> None:
        self._cancel_wait(it)
        it.state = DROPPED
        self.intentions.pop(it.id, None)
        if self.observer is not None:
            self.observer("intention_dropped", None, it.id, why)
        if self._atomic is it:
            self._atomic = None
        it.atomic = 0

    # -- body formulas ---------------------------------------------------------------------------
    def _goal_literal(self, term: Term, s: dict, op) -> Struct:
        t = term
        if type(t) is Var:
            t = resolve(t, s)
            if type(t) is not Struct:
                raise Fail("ia_failed", f"{to_str(t)} is not a goal", op)
        elif not t.annots:
            build = op.build
            if build is not None:
                g = Struct(t.functor, build(s), ANNOTS_SELF, t.neg)
                if g.ground:
                    return g
        if t.ground:
            if t.annots:
                return t if has_source(t.annots) else Struct(t.functor, t.args, merge_annots(t.annots, ANNOTS_SELF), t.neg)
            return Struct(t.functor, t.args, ANNOTS_SELF, t.neg, True)
        nargs = tuple([resolve_fresh(a, s) for a in t.args])
        annots = t.annots
        if annots:
            annots = resolve_annots(annots, s, True)
            if not has_source(annots):
                annots = merge_annots(annots, ANNOTS_SELF)
        else:
            annots = ANNOTS_SELF
        return Struct(t.functor, nargs, annots, t.neg)

    def _achieve(self, it: Intention, fr: Frame, op) -> None:
        lit = self._goal_literal(op.term, fr.scope, op)
        ev = Event(ADD_ACH, lit, it)
        if op.last and fr.handles is NOT_HANDLER and fr.loops is None and fr.plan.kind == ADD_ACH:
            head = fr.plan.head
            if head.functor == lit.functor and len(head.args) == len(lit.args):
                fe = fr.event
                if fe.ground or not any(v in fr.scope for v in collect_vars(fe, [])):
                    ev.tco = True
        it.state = SUSPENDED
        self.events.append(ev)
        if self._event_waiters:
            self._check_event_waiters(ADD_ACH, lit)

    def _achieve_new(self, fr: Frame, op) -> None:
        lit = self._goal_literal(op.term, fr.scope, op)
        self.events.append(Event(ADD_ACH, lit, None))
        if self._event_waiters:
            self._check_event_waiters(ADD_ACH, lit)

    def _test(self, it: Intention, fr: Frame, op) -> None:
        q = op.query
        if q is None:
            t = resolve(op.term, fr.scope)
            if type(t) is not Struct:
                raise Fail("test_goal_failed", f"{to_str(t)} is not a literal", op)
            q = to_query(t, self.internal_actions)
        for _ in q.solve(self, fr.scope, []):
            fr.pc += 1
            return
        t = resolve(op.term, fr.scope)
        if type(t) is Struct and (ADD_TEST, t.functor, len(t.args), t.neg) in self.plans:
            lit = self._goal_literal(t, fr.scope, op)
            it.state = SUSPENDED
            self.events.append(Event(ADD_TEST, lit, it))
            return
        raise Fail("test_goal_failed", f"test goal ?{to_str(t)} failed", op)

    def _bel_literal(self, op, s: dict) -> Struct:
        t = op.term
        build = op.build
        if build is None:
            t = resolve(t, s)
            if type(t) is not Struct:
                raise Fail("ia_failed", f"{to_str(t)} is not a belief", op)
            args = t.args
        else:
            args = build(s)
        annots = t.annots
        if not annots:
            return Struct(t.functor, args, ANNOTS_SELF, t.neg)
        annots = resolve_annots(annots, s)
        for a in annots:
            if type(a) is Struct and a.functor == "source":
                return Struct(t.functor, args, annots, t.neg)
        return Struct(t.functor, args, merge_annots(annots, ANNOTS_SELF), t.neg)

    def _del_bel_op(self, fr: Frame, op) -> Struct | None:
        """Jason's ``-b``: the literal as written, with source(self) unless it names a source,
        must be believed (its annotations a subset); those annotations are removed (the belief
        goes when no source is left). Returns the literal to announce as ``-b`` (None when
        nothing was removed). The plan's variables keep the values matching the belief gave
        them, as Jason's same-focus ``-b`` joins them back once its event is handled; ``--b``
        (a new focus) leaves them unbound."""
        s = fr.scope
        t = op.term
        if op.build is None:
            t = resolve(t, s)
            if type(t) is not Struct:
                raise Fail("ia_failed", f"{to_str(t)} is not a belief", op)
            args = t.args
        else:
            args = op.build(s)
        annots = t.annots
        if annots:
            annots = resolve_annots(annots, s)
            if not has_source(annots):
                annots = merge_annots(annots, ANNOTS_SELF)
        key = (t.functor, len(args), t.neg)
        b = self.bb.get_ground(key, args)
        trail: list = []
        if b is not None:
            if not annots:
                if SOURCE_SELF not in b.annots:
                    return None
                remove = ANNOTS_SELF
            elif unify_annots(annots, b.annots, s, trail):
                remove = resolve_annots(annots, s) if trail else annots
            else:
                undo(s, trail, 0)
                return None
        else:
            pattern = annots if annots else ANNOTS_SELF
            for cand in self.bb.candidates(key, args[0] if args else None):
                ok = True
                for x, y in zip(args, cand.args):
                    if not unify(x, y, s, trail):
                        ok = False
                        break
                if ok and unify_annots(pattern, cand.annots, s, trail):
                    b = cand
                    break
                undo(s, trail, 0)
            if b is None:
                return None
            remove = resolve_annots(pattern, s)
        # all of ``remove`` is in the belief: what remove_exact gives back is the literal as written
        removed = self.bb.remove_exact(b, remove)
        if removed is None or op.new_focus:
            undo(s, trail, 0)
        return removed

    # -- actions, messages, goals: see actions.py, messages.py, goals.py --------------------------
    def _action(self, it: Intention, fr: Frame, op) -> None:
        actions.execute(self, it, fr, op)

    def next_msg_id(self) -> str:
        return f"{self.name}.{next(self._msg_ids)}"

    def send(self, message: Message) -> None:
        if self.transport is None:
            raise UnknownAgent(message.receiver)
        self.transport.send(message)

    def _handle_message(self, m: Message) -> None:
        messages.handle(self, m)

    def intends(self, goal: Struct) -> bool:
        return goals.intends(self, goal)

    def desires(self, goal: Struct) -> bool:
        return goals.desires(self, goal)

    def drop_intention(self, goal: Struct | None, current: Intention | None = None) -> None:
        goals.drop_intention(self, goal, current)

    def drop_desire(self, goal: Struct) -> None:
        goals.drop_desire(self, goal)

    def succeed_goal(self, goal: Struct) -> None:
        goals.succeed_goal(self, goal)

    def fail_goal(self, goal: Struct) -> None:
        goals.fail_goal(self, goal)
