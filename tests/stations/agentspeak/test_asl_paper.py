"""The paper's own examples (§2 and §4) written literally and run end to end."""

from __future__ import annotations

from concurrent.futures import Future

from stations.agentspeak import Agent, Struct, atom, compile_source


def test_section2_mov_plan_with_nav_action_rule() -> None:
    src = """
    at(r1, t1).
    !mov(r1, t1, t2).
    +!mov(R, F, T) : canMov(R, F, T) <- nav(R, F, T); ?at(R, T); .print(R, " at ", T).
    action nav(R, F, T) : at(R, F) & canMov(R, F, T) <- mvExec(R, F, T); mvEff().
    """
    out: list[str] = []
    ag = Agent("robot", compile_source(src, "robot.asl"), out=out.append)
    moved = []
    ag.register_evaluable("canMov", 3, lambda r, f, t: t == atom("t2"))   # a geometric predicate
    ag.register_function("mvExec", lambda r, f, t: moved.append((r.functor, f.functor, t.functor)))
    ag.register_function("mvEff", lambda: [Struct("at", (atom("r1"), atom("t2"))),
                                           Struct("at", (atom("r1"), atom("t1")), neg=True)])
    while ag.step():
        pass
    assert moved == [("r1", "t1", "t2")] and out == ["[robot] r1 at t2"]
    assert ag.query("at(r1, X)") == [{"X": atom("t2")}]


ENCAPSULATION = """
// §4 for p = canMovGr: the goal !e_canMovGr(...) wraps INT, exec(), post() and Φ⊤/Φ⊥
@e1[atomic] +!e_canMovGr(K, G, C, P) : true <- actSucc_canMovGr(K, G, C, P).
@e2[atomic] -!e_canMovGr(K, G, C, P) : true <- actFail_canMovGr(K, G, C, P); .fail.
action actSucc_canMovGr(K, G, C, P) : INT(canMovGr, K, G, C, P) <- exec(); post(); +reachable(K, G, P).
action actFail_canMovGr(K, G, C, P) : not INT(canMovGr, K, G, C, P) <- post(); -reachable(K, G, P).

!fetch.
!tick.
+!fetch <- !e_canMovGr(k1, gr1, curr, pc); .print("fetched pc").
-!fetch <- .findall(F, obsAll(F, canMovGr, k1, gr1), L); .print("cannot fetch pc, obstructed by ", L).
+!tick <- .print(tick1); .print(tick2).
"""


def run_encapsulation(int_answer: bool) -> tuple[list[str], list[str]]:
    out: list[str] = []
    ag = Agent("k1", compile_source(ENCAPSULATION, "k1.asl"), out=out.append)
    pending: list[Future] = []
    log: list[str] = []

    def int_query(p, k, g, c, o):
        f: Future = Future()
        pending.append(f)
        log.append(f"INT({p},{k},{g},{c},{o})")
        return f
    ag.register_evaluable("INT", 5, int_query)
    ag.register_function("exec", lambda: log.append("exec"))
    ag.register_function("post", lambda: log.append("post") or
                         ([] if int_answer else [Struct("obsAll", (atom("k2"), atom("canMovGr"), atom("k1"), atom("gr1")))]))
    for _ in range(50):
        ag.step()
        if pending and not pending[-1].done():
            pending[-1].set_result(int_answer)
    while ag.step():
        pass
    return out, log


def test_section4_encapsulation_success() -> None:
    out, log = run_encapsulation(True)
    assert log == ["INT(canMovGr,k1,gr1,curr,pc)", "exec", "post"]
    # the atomic plan holds the agent from the INT query to the effects: tick runs before or after
    assert out.index("[k1] fetched pc") >= 0 and "[k1] tick1" in out


def test_section4_encapsulation_failure_posts_facts_and_still_fails() -> None:
    out, log = run_encapsulation(False)
    assert log[0] == "INT(canMovGr,k1,gr1,curr,pc)" and log[-1] == "post" and "exec" not in log
    assert "[k1] cannot fetch pc, obstructed by [k2]" in out
