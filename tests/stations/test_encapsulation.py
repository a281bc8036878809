"""The §4 encapsulation: the generated text, and !e_canMov against a real geometry server process."""

from __future__ import annotations

import threading
import time
from pathlib import Path

import pytest

from bus import keys
from bus.config import BusOptions
from bus.errors import ConfigError
from bus.messages import GeometryRequest
from bus.paths import DEFAULT_CELL_CONFIG
from bus.presence import wait_for_roles
from bus.session import Bus, open_session
from geometry_server.client import GeometryClient
from geobdi.supervise import geobdi_command
from stations.agentspeak import Agent, compile_source
from stations.clock import SimClock
from stations.encapsulation import GeometryBridge, GeometricPredicate, clauses, read_predicates
from stations.runner import AgentRunner
from tests.conftest import run_geobdi

EXPECTED = """\
@e_canMov[atomic] +!e_canMov(R,Curr,X) : true <- actSucc_canMov(R,Curr,X).
@e_canMov_fail[atomic] -!e_canMov(R,Curr,X) : true <- actFail_canMov(R,Curr,X); .fail.
action actSucc_canMov(R,Curr,X) : INT(canMov,R,Curr,X) <- exec(); post(); +reachable(R,X).
action actFail_canMov(R,Curr,X) : not INT(canMov,R,Curr,X) <- post(); -reachable(R,X).
@e_canMovGr[atomic] +!e_canMovGr(K,Gr,Curr,O) : true <- actSucc_canMovGr(K,Gr,Curr,O).
@e_canMovGr_fail[atomic] -!e_canMovGr(K,Gr,Curr,O) : true <- actFail_canMovGr(K,Gr,Curr,O); .fail.
action actSucc_canMovGr(K,Gr,Curr,O) : INT(canMovGr,K,Gr,Curr,O) <- exec(); post(); +reachable(K,Gr,O).
action actFail_canMovGr(K,Gr,Curr,O) : not INT(canMovGr,K,Gr,Curr,O) <- post(); -reachable(K,Gr,O).
@e_canPlace[atomic] +!e_canPlace(K,O,Curr,F) : true <- actSucc_canPlace(K,O,Curr,F).
@e_canPlace_fail[atomic] -!e_canPlace(K,O,Curr,F) : true <- actFail_canPlace(K,O,Curr,F); .fail.
action actSucc_canPlace(K,O,Curr,F) : INT(canPlace,K,O,Curr,F) <- exec(); post(); +placeable(K,O,F).
action actFail_canPlace(K,O,Curr,F) : not INT(canPlace,K,O,Curr,F) <- post(); -placeable(K,O,F).
"""


def test_the_generated_clauses_are_section_4s_rules() -> None:
    preds = read_predicates(DEFAULT_CELL_CONFIG)
    assert [p.name for p in preds] == ["canMov", "canMovGr", "canPlace"]
    assert "".join(line + "\n" for p in preds for line in clauses(p)) == EXPECTED
    res = run_geobdi("agents", "encapsulation")
    assert res.returncode == 0, res.stderr
    printed = [ln for ln in res.stdout.splitlines() if ln and not ln.startswith("//")]
    assert "\n".join(printed) + "\n" == EXPECTED
    assert "// canMovGr(K, Gr, curr, O)" in res.stdout


def test_phi_literals_several_and_negated(tmp_path: Path) -> None:
    p = GeometricPredicate("reach", ("A", "curr", "B"), ("near(A,B)", "seen(B)"), ("~near(A,B)",))
    assert clauses(p)[2] == ("action actSucc_reach(A,Curr,B) : INT(reach,A,Curr,B) <- exec(); post(); "
                             "+near(A,B); +seen(B).")
    assert clauses(p)[3] == "action actFail_reach(A,Curr,B) : not INT(reach,A,Curr,B) <- post(); -near(A,B)."
    bad = tmp_path / "cell.toml"
    bad.write_text('[predicates.reach]\nparams = ["A", "B"]\nphi_true = ["near(A,C)"]\n')
    with pytest.raises(ConfigError, match=r"predicates.reach.phi_true\[0\]: C is not one of the params"):
        read_predicates(bad)


PROGRAM = """
+!go(N) <- !e_canMov(k1, curr, gr1); .print("go ", N, ": reached gr1").
-!go(N)[error(E)] <- .print("go ", N, ": failed (", E, ")").
"""


class Mind:
    """An agent with the encapsulation, run by its own loop thread, against the geometry server at `ask`."""

    def __init__(self, ask, timeout_s: float = 5.0) -> None:
        self.lines: list[str] = []
        self.cond = threading.Condition()
        clock = SimClock()
        self.agent = Agent("k1", None, clock=clock.sim_ns, out=self._out, warn=lambda w: None)
        self.runner = AgentRunner(self.agent, clock)
        self.bridge = GeometryBridge(ask, timeout_s=timeout_s, wake=self.runner.wake)
        self.bridge.install(self.agent, read_predicates(DEFAULT_CELL_CONFIG))
        self.agent.load(compile_source(PROGRAM, "go.asl"))
        self.runner.setup()

    def _out(self, line: str) -> None:
        with self.cond:
            self.lines.append(line)
            self.cond.notify_all()

    def go(self, n: int, timeout_s: float = 30) -> str:
        self.runner.call_soon(lambda: self.agent.achieve(f"go({n})"))
        prefix = f"[k1] go {n}: "
        with self.cond:
            assert self.cond.wait_for(lambda: any(ln.startswith(prefix) for ln in self.lines), timeout_s), self.lines
            return next(ln for ln in self.lines if ln.startswith(prefix))[len(prefix):]

    def believes(self, formula: str) -> bool:
        done = threading.Event()
        box: list = []
        self.runner.call_soon(lambda: (box.append(self.agent.query(formula)), done.set()))
        assert done.wait(5)
        return bool(box[0])

    def stop(self) -> None:
        self.runner.shutdown()


def test_e_canmov_fails_with_the_obstruction_then_succeeds_with_the_pose(procs, router) -> None:
    cell = "encap"
    procs.start("geometry", geobdi_command("geometry", *router.flags(cell), "--speed-factor", "20"))
    with open_session(BusOptions(cell=cell, connect=(router.endpoint,))) as session:
        wait_for_roles(session, cell, [("geometry", "server")], 60)
        client = GeometryClient(Bus(session, cell), requester="test")
        parked = client.ask(GeometryRequest("act", "canMov", ("k2", "curr", "gr1")))   # k2 parks over gr1
        assert parked.ok, parked.reason
        mind = Mind(client.ask_async)
        try:
            # in the way: -!e_canMov ran (its post() put FCT in the beliefs) and !e_canMov still failed
            assert mind.go(1) == "failed (ia_failed)"
            assert mind.believes("obsAll(k2,canMov,k1,gr1)[exact,source(self)]")
            assert mind.believes("obsSome(k2,canMov,k1,gr1)")
            assert not mind.believes("reachable(k1,gr1)") and not mind.believes("at(k1,gr1)")
            home = client.ask(GeometryRequest("act", "canMov", ("k2", "curr", "home")))
            assert home.ok, home.reason
            # free: exec() moved the arm, post() believed the pose facts, then Φ⊤
            assert mind.go(2) == "reached gr1"
            assert mind.believes("at(k1,gr1)[source(self)]") and mind.believes("reachable(k1,gr1)")
            assert not mind.believes("obsAll(_,canMov,k1,gr1)")             # the stale FCT went
            world = client.ask(GeometryRequest("world")).extra["world"]
            assert world["at"]["k1"] == "gr1"
        finally:
            mind.stop()
        # the server stopped: INT is false at once, with geometryUnavailable believed
        procs.stop("geometry")
        mind = Mind(client.ask_async, timeout_s=1.0)
        try:
            start = time.monotonic()
            assert mind.go(3, timeout_s=10) == "failed (ia_failed)"
            assert time.monotonic() - start < 2.5
            assert mind.believes("geometryUnavailable[source(self)]")
        finally:
            mind.stop()


def test_a_silent_geometry_server_makes_int_false_within_the_time_out(procs, router) -> None:
    cell = "silent"
    with open_session(BusOptions(cell=cell, connect=(router.endpoint,))) as session:
        held = []
        queryable = session.declare_queryable(keys.geometry_int(cell), held.append)  # answers nothing
        client = GeometryClient(Bus(session, cell), requester="test")
        mind = Mind(client.ask_async, timeout_s=0.5)
        try:
            start = time.monotonic()
            assert mind.go(1, timeout_s=10) == "failed (ia_failed)"
            took = time.monotonic() - start
            # two INTs (actSucc's, then actFail's re-check), each given up after 0.5 s
            assert 0.9 < took < 3.0, took
            assert mind.believes("geometryUnavailable") and len(held) == 2
        finally:
            mind.stop()
            held.clear()
            queryable.undeclare()
