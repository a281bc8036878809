"""The mind snapshot: beliefs, pending events, intentions with their stacks, the PLC image."""

from __future__ import annotations

from bus.paths import DEFAULT_CELL_CONFIG
from stations.agentspeak import Agent, compile_source
from stations.clock import FakeClock
from stations.config import load_stations_config
from stations.mind import mind_of
from stations.plc.scan import Plc


def test_the_mind_of_an_agent_waiting_in_a_subgoal() -> None:
    agent = Agent("a", compile_source("""
        tool(gr5).
        !work.
        +!work <- +busy; !step(1).
        @wait +!step(N) <- .wait({+go}); .print(N).
    """, "a.asl"))
    for _ in range(10):
        agent.step()
    agent.achieve("later")
    cfg = load_stations_config(DEFAULT_CELL_CONFIG).station("k1").plc
    plc = Plc(cfg, FakeClock())
    plc.scan_once()
    mind = mind_of(agent, plc.snapshot())
    assert mind.beliefs == ("tool(gr5)[source(self)]", "busy[source(self)]")
    assert mind.events == ("+!later[source(self)]",)
    (it,) = mind.intentions
    assert it["state"] == "waiting" and it["waiting"] == "event"
    assert [(f["plan"], f["at"], f["line"]) for f in it["stack"]] == [
        ("+!work", "!step(1)", 4), ("@wait", ".wait({+go})", 5)]
    assert mind.plc["outputs"]["drivesEnabled"] is True and mind.plc["scan"] == 1
