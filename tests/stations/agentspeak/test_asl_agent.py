"""The Python side: evaluable predicates, action-rule functions, environment, percepts,
transport, atomic intentions, stepping from an outer loop, runtime error reports."""

from __future__ import annotations

from concurrent.futures import Future

from stations.agentspeak import Agent, InProcessTransport, Message, Struct, atom, compile_source, parse_term


def make(src: str, name: str = "ag", **kw) -> tuple[Agent, list[str], list[str]]:
    out: list[str] = []
    warns: list[str] = []
    ag = Agent(name, compile_source(src, f"{name}.asl"), out=out.append, warn=warns.append, **kw)
    return ag, out, warns


def run_idle(ag: Agent, limit: int = 10_000) -> int:
    n = 0
    while ag.step():
        n += 1
        assert n < limit
    return n


def test_step_reports_work_and_idle() -> None:
    ag, out, _ = make("!g. +!g <- .print(hi).")
    assert ag.step() is True
    run_idle(ag)
    assert out == ["[ag] hi"]
    assert ag.step() is False and ag.is_idle()


def test_evaluable_predicate_sync_bool_and_solutions() -> None:
    src = """
    !start.
    +!start : free(a) & not free(b) <- .findall(X-Y, near(X, Y), L); .print(L); ?near(gr1, Z); .print(Z).
    """
    ag, out, _ = make(src)
    ag.register_evaluable("free", 1, lambda x: x == atom("a"))
    pairs = [(atom("gr1"), atom("gr7")), (atom("gr2"), atom("gr1"))]
    ag.register_evaluable("near", 2, lambda x, y: [p for p in pairs
                                                   if (not isinstance(x, Struct) or x == p[0])])
    run_idle(ag)
    assert out == ["[ag] [(gr1-gr7),(gr2-gr1)]", "[ag] gr7"]


def test_evaluable_future_suspends_only_that_intention() -> None:
    src = """
    !ask.
    !other.
    +!ask : reach(k1, T) <- .print("reach ", T).
    +!other <- .print(o1); .print(o2); .print(o3).
    """
    ag, out, _ = make(src)
    fut: Future = Future()
    calls = []

    def reach(k, t):
        calls.append((k, t))
        return fut
    ag.register_evaluable("reach", 2, reach)
    for _ in range(10):
        ag.step()
    assert out == ["[ag] o1", "[ag] o2", "[ag] o3"]  # the agent did not freeze
    assert not ag.is_idle()  # it still waits on the future
    fut.set_result([(atom("k1"), atom("pc"))])
    run_idle(ag)
    assert out[-1] == "[ag] reach pc"
    assert len(calls) == 1  # the re-evaluation used the answer, it did not ask again


def test_pending_precondition_in_atomic_plan_blocks_the_agent() -> None:
    src = """
    !move.
    !other.
    action go(T) : canGo(T) <- +at(T).
    @m[atomic] +!move <- .print(start); go(rack); .print(moved).
    +!other <- .print(o1); .print(o2).
    """
    ag, out, _ = make(src)
    fut: Future = Future()
    ag.register_evaluable("canGo", 1, lambda t: fut)
    for _ in range(20):
        ag.step()
    assert out == ["[ag] start"]  # atomic: the other intention waits too
    fut.set_result(True)
    run_idle(ag)
    assert out == ["[ag] start", "[ag] moved", "[ag] o1", "[ag] o2"]
    assert ag.query("at(X)") == [{"X": atom("rack")}]


def test_action_rule_functions_strips_effects() -> None:
    src = """
    at(k1, home).
    action nav(R, T) : at(R, F) <- mvExec(R, T); mvEff(R, T).
    !start.
    +!start <- nav(k1, rack); ?at(k1, P); .print(P); .findall(X, seen(X), L); .print(L).
    """
    ag, out, _ = make(src)
    moves = []
    ag.register_function("mvExec", lambda r, t: moves.append((r, t)))
    ag.register_function("mvEff", lambda r, t: [Struct("at", (r, t)), Struct("at", (r, atom("home")), neg=True),
                                                "seen(gr7)", Struct("seen", (atom("gr1"),))])
    run_idle(ag)
    assert moves == [(atom("k1"), atom("rack"))]
    assert out == ["[ag] rack", "[ag] [gr1,gr7]"]
    assert ag.query("at(k1, home)") == []


def test_action_rule_function_exception_is_an_action_failure() -> None:
    src = """
    action boom : true <- explode().
    !start.
    +!start <- boom.
    -!start[error(E), error_msg(M), code_line(L)] <- .print(E, " | ", M, " | ", L).
    """
    ag, out, _ = make(src, "k1")
    def explode():
        raise ValueError("no air")
    ag.register_function("explode", explode)
    run_idle(ag)
    assert out == ["[k1] action_failed | function explode of action boom/0 raised ValueError: no air (k1.asl:2) | 4"]


def test_unhandled_action_failure_warning_names_agent_plan_line() -> None:
    ag, out, warns = make("!start.\n+!start <- nav(a).\naction nav(X) : at(X) <- +there.", "k2")
    run_idle(ag)
    assert len(warns) == 1
    w = warns[0]
    assert w.startswith("[k2] goal !start failed: precondition of action nav(a) does not hold")
    assert "in plan +!start" in w and "at k2.asl:2" in w and "intention 1 dropped" in w


def test_action_rule_function_future_waits() -> None:
    src = """
    !go.
    !other.
    action exec(T) : true <- run(T); post(T).
    +!go <- exec(pc); .print(done).
    +!other <- .print(o1); .print(o2).
    """
    ag, out, _ = make(src)
    fut: Future = Future()
    ag.register_function("run", lambda t: fut)
    ag.register_function("post", lambda t: [Struct("reached", (t,))])
    for _ in range(10):
        ag.step()
    assert out == ["[ag] o1", "[ag] o2"]
    fut.set_result(None)
    run_idle(ag)
    assert out[-1] == "[ag] done" and ag.query("reached(pc)") == [{}]


class FakeEnv:
    def __init__(self) -> None:
        self.actions: list[tuple[str, Struct]] = []
        self.futures: list[Future] = []

    def execute(self, agent: str, action: Struct):
        self.actions.append((agent, action))
        if action.functor == "slow":
            f: Future = Future()
            self.futures.append(f)
            return f
        return action.functor != "broken"


def test_environment_actions_feedback_later() -> None:
    src = """
    !a.
    !b.
    +!a <- slow(1); .print(a_done); broken.
    +!b <- .print(b1); .print(b2).
    -!a[error(E), code(C)] <- .print("a failed: ", E, " ", C).
    """
    env = FakeEnv()
    ag, out, _ = make(src, environment=env)
    for _ in range(10):
        ag.step()
    assert out == ["[ag] b1", "[ag] b2"]
    env.futures[0].set_result(True)
    run_idle(ag)
    assert out[2:] == ["[ag] a_done", "[ag] a failed: action_failed broken"]
    assert [a.functor for _, a in env.actions] == ["slow", "broken"]


def test_no_environment_fails_the_action() -> None:
    ag, out, _ = make("!a. +!a <- move. -!a[error_msg(M)] <- .print(M).")
    run_idle(ag)
    assert out == ["[ag] no environment to execute action move"]


def test_percepts_are_replaced_each_cycle() -> None:
    src = """
    +light(C)[source(percept)] <- .print("+light ", C).
    -light(C)[source(percept)] <- .print("-light ", C).
    """
    ag, out, _ = make(src)
    ag.set_percepts(["light(red)", Struct("door", (atom("open"),))])
    run_idle(ag)
    assert ag.query("door(X)[source(percept)]") == [{"X": atom("open")}]
    ag.set_percepts([parse_term("light(green)"), parse_term("door(open)")])
    run_idle(ag)
    assert out == ["[ag] +light red", "[ag] -light red", "[ag] +light green"]


def test_transport_messages_carry_ids() -> None:
    class Recording(InProcessTransport):
        def __init__(self) -> None:
            super().__init__()
            self.log: list[Message] = []

        def send(self, message: Message) -> None:
            self.log.append(message)
            super().send(message)

    tr = Recording()
    a, out, _ = make("!s. +!s <- .send(b, askOne, v(X), A); .print(A).", "a", transport=tr)
    b, _, _ = make("v(7).", "b", transport=tr)
    tr.register("a", a.deliver)
    tr.register("b", b.deliver)
    for _ in range(20):
        a.step()
        b.step()
    assert out == ["[a] v(7)[source(b)]"]  # Jason adds the source to the answer
    ask, reply = tr.log
    assert (ask.performative, ask.sender, ask.receiver, ask.in_reply_to) == ("askOne", "a", "b", None)
    assert (reply.performative, reply.sender, reply.receiver) == ("tell", "b", "a")
    assert reply.in_reply_to == ask.msg_id and reply.msg_id != ask.msg_id


def test_tail_recursion_keeps_one_frame() -> None:
    ag, out, _ = make("!c(0). +!c(N) : N < 30000 <- !c(N+1). +!c(N) <- .print(N).")
    deepest = 0
    while ag.step():
        for it in ag.intentions.values():
            deepest = max(deepest, len(it.stack))
    assert out == ["[ag] 30000"] and deepest == 1


def test_non_ground_tail_recursion_returns_its_result() -> None:
    src = """
    !start.
    +!start <- !sum(1000, 0, R); .print(R).
    +!sum(0, Acc, Acc).
    +!sum(N, Acc, R) : N > 0 <- !sum(N - 1, Acc + N, R).
    """
    ag, out, _ = make(src)
    deepest = 0
    while ag.step():
        for it in ag.intentions.values():
            deepest = max(deepest, len(it.stack))
    assert out == ["[ag] 500500"] and deepest <= 3


def test_python_exception_in_internal_action_is_reported_with_location() -> None:
    ag, out, warns = make("!s.\n+!s <- .crash(1).", "k1")

    def crash(agent, it, scope, trail, args):
        raise RuntimeError("bug")
    ag.register_internal_action("crash", crash)
    run_idle(ag)
    assert len(warns) == 1 and "[k1]" in warns[0] and "RuntimeError: bug" in warns[0]
    assert "in plan +!s" in warns[0] and "k1.asl:2" in warns[0]


def test_query_and_add_belief_api() -> None:
    ag, out, _ = make("+seen(X) <- .print(seen, X).")
    assert ag.add_belief("seen(gr7)") is True
    assert ag.add_belief("seen(gr7)") is False
    run_idle(ag)
    assert out == ["[ag] seengr7"]
    ag.achieve("hello")
    run_idle(ag)  # no plan for +!hello: a warning, no crash


def test_tell_how_plan_term_and_ask_how() -> None:
    tr = InProcessTransport()
    a, out_a, _ = make('!s. +!s <- .send(b, tellHow, {+!hi <- .print("hi")}); .send(b, achieve, hi).', "a", transport=tr)
    b, out_b, _ = make("", "b", transport=tr)
    tr.register("a", a.deliver)
    tr.register("b", b.deliver)
    for _ in range(20):
        a.step()
        b.step()
    assert out_b == ["[b] hi"]


def test_evaluable_coroutine_runs_on_the_given_event_loop() -> None:
    import asyncio
    import threading

    loop = asyncio.new_event_loop()
    t = threading.Thread(target=loop.run_forever, daemon=True)
    t.start()
    try:
        ag, out, _ = make("!g. +!g : dist(a, D) <- .print(D).", event_loop=loop)

        async def dist(x, d):
            await asyncio.sleep(0.01)
            return [(x, 4.5)]
        ag.register_evaluable("dist", 2, dist)
        for _ in range(2000):
            ag.step()
            if out:
                break
            import time
            time.sleep(0.001)
        assert out == ["[ag] 4.5"]
    finally:
        loop.call_soon_threadsafe(loop.stop)
        t.join(2)


def test_evaluable_that_raises_makes_the_plan_not_applicable() -> None:
    ag, out, warns = make("!g. +!g : bad(1) <- .print(no). +!g <- .print(fallback).")

    def bad(x):
        raise KeyError("gone")
    ag.register_evaluable("bad", 1, bad)
    run_idle(ag)
    assert out == ["[ag] fallback"]
    assert len(warns) == 1 and "bad/1 raised KeyError" in warns[0]


def test_ask_timeout_ask_how_and_drop_current_intention() -> None:
    tr = InProcessTransport()
    a, out, _ = make("""
    !s.
    +!s <- .send(b, askOne, v(X), A, 20); .print(A);
           .send(b, askHow, {+!job}, H); .print(H);
           !!quit; .print(after).
    +!quit <- .print(quitting); .drop_intention; .print(never).
    """, "a", transport=tr)
    b, _, _ = make("+!job <- .print(working).", "b", transport=tr)
    tr.register("a", a.deliver)
    tr.register("b", b.deliver)
    clock = [0]
    a.clock = lambda: clock[0]
    for _ in range(5):
        a.step()          # b never answers the askOne
    clock[0] = 30_000_000  # 30 ms later
    for _ in range(30):
        a.step()
        if "[a] timeout" in out:
            b.step()
    for _ in range(30):
        a.step()
        b.step()
    assert out[0] == "[a] timeout"
    assert out[1] == "[a] [\"+!job <- .print(working).\"]"
    assert "[a] never" not in out and "[a] quitting" in out and "[a] after" in out


def test_dropped_intentions_are_kept_as_runtime_errors() -> None:
    from stations.agentspeak import AslRuntimeError
    ag, _, warns = make("!s.\n+!s <- !t.\n+!t <- ?nothing.", "k1")
    run_idle(ag)
    (err,) = ag.errors
    assert isinstance(err, AslRuntimeError)
    assert (err.agent, err.plan, err.loc.file, err.loc.line) == ("k1", "+!t", "k1.asl", 3)
    assert str(err) == warns[0]


def test_pending_evaluable_inside_a_rule_with_free_variables() -> None:
    # the rule renames its variables at each evaluation: the answer must still be found
    src = """
    reachable(T) :- canMov(k1, curr, T) & T \\== rack.
    !go.
    +!go : reachable(Where) <- .print("go to ", Where).
    """
    ag, out, _ = make(src)
    fut: Future = Future()
    calls = []

    def can_mov(k, c, t):
        calls.append(t)
        return fut
    ag.register_evaluable("canMov", 3, can_mov)
    for _ in range(5):
        ag.step()
    assert out == [] and len(calls) == 1
    t_var = calls[0]
    fut.set_result([{t_var: atom("rack")}, {t_var: atom("pc")}])  # dict solutions keyed by the call's Var
    run_idle(ag)
    assert out == ["[ag] go to pc"] and len(calls) == 1


def test_failed_evaluable_future_makes_the_plan_not_applicable() -> None:
    ag, out, warns = make("!g. +!g : remote(1) <- .print(yes). +!g <- .print(no).")
    fut: Future = Future()
    ag.register_evaluable("remote", 1, lambda x: fut)
    for _ in range(3):
        ag.step()
    fut.set_exception(TimeoutError("geometry server did not answer"))
    run_idle(ag)
    assert out == ["[ag] no"]
    assert len(warns) == 1 and "TimeoutError: geometry server did not answer" in warns[0]


def test_atomic_plan_holds_the_agent_while_an_action_awaits_feedback() -> None:
    src = """
    !move.
    !other.
    @m[atomic] +!move <- slow(1); .print(moved).
    +!other <- .print(o1).
    """
    env = FakeEnv()
    ag, out, _ = make(src, environment=env)
    for _ in range(3):
        ag.step()
    assert env.futures  # the atomic plan is waiting on slow(1)
    ag.deliver(Message("tell", "x", "ag", parse_term("hello"), "x.1"))
    for _ in range(20):
        ag.step()
    assert out == [] and ag.query("hello") == []  # no other intention, no message while atomic
    env.futures[0].set_result(True)
    run_idle(ag)
    assert out == ["[ag] moved", "[ag] o1"] and ag.query("hello[source(x)]") == [{}]


def test_importing_the_interpreter_stays_light() -> None:
    import subprocess
    import sys
    code = ("import sys, stations.agentspeak; "
            "print(sorted(m for m in ('zenoh', 'ompl', 'pinocchio', 'fcl', 'coal', 'numpy') if m in sys.modules))")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                       cwd=str(__import__("pathlib").Path(__file__).resolve().parents[3]))
    assert r.stdout.strip() == "[]"


class _ManualClock:
    def __init__(self) -> None:
        self.t = 0

    def __call__(self) -> int:
        return self.t


def test_at_event_waits_for_its_time_on_the_clock() -> None:
    clock = _ManualClock()
    ag, out, _ = make('!s. +!s <- .at("now +2 m", {+!g(late)}); .at("now +1 h", {+!g(later)}). '
                      '+!g(X) <- .print(X).', clock=clock)
    run_idle(ag)
    assert out == [] and not ag.is_idle()  # the timers keep it busy
    assert ag.next_deadline() == 120_000_000_000
    clock.t = 120_000_000_000
    run_idle(ag)
    assert out == ["[ag] late"] and ag.next_deadline() == 3_600_000_000_000
    clock.t = 3_600_000_000_000
    run_idle(ag)
    assert out == ["[ag] late", "[ag] later"] and ag.is_idle()


def test_at_time_units_and_bad_times() -> None:
    from stations.agentspeak.stdlib import _at_delay_ms
    assert [_at_delay_ms(t) for t in ("now +5", "now + 5 ms", "now +2 s", "now +2 seconds",
                                      "now +3 minutes", "now +1 hour", "now +2 d")] == \
        [5, 5, 2000, 2000, 180_000, 3_600_000, 172_800_000]
    ag, _, warns = make('!s. +!s <- .at("tomorrow", {+!g}).')
    run_idle(ag)
    assert len(warns) == 1 and "'now +N [unit]'" in warns[0] and "ag.asl:1" in warns[0]


def test_add_plan_twice_keeps_one_plan_with_both_sources() -> None:
    ag, out, _ = make("!s. +!s <- .add_plan({+!g <- .print(g)}); .add_plan({+!g <- .print(g)}, bob); !g.")
    run_idle(ag)
    assert out == ["[ag] g"]
    (p,) = ag.plans[("+!", "g", 0, False)]
    assert [str(a) for a in p.label.annots] == ["source(bob)", "source(self)"]


def test_range_with_a_zero_step_fails_the_formula() -> None:
    ag, out, warns = make("!s. +!s <- for (.range(X, 1, 3, 0)) { .print(X) }.")
    run_idle(ag)
    assert out == [] and len(warns) == 1 and "the step is 0" in warns[0]
