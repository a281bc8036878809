"""`geobdi station NAME` as real processes: presence, PLC images and status, percepts, messages to and
from other agents, a dead receiver, bad flags."""

from __future__ import annotations

import json
import time

import pytest

from bus.config import BusOptions
from bus.messages import AgentEvent, PlcImage, PlcStatus
from bus.presence import wait_for_roles
from bus.session import open_session
from geobdi.supervise import geobdi_command
from stations.transport import ROLE
from tests.conftest import run_geobdi
from tests.stations.busview import TestAgent, Traffic, alive

CELL = "st"

def _station(procs, router, name: str, *extra: str) -> None:
    procs.start(name, geobdi_command("station", name, *router.flags(CELL), "--speed", "10", *extra))


def test_stations_run_their_plc_and_talk_to_other_agents(procs, router) -> None:
    with open_session(BusOptions(cell=CELL, connect=(router.endpoint,))) as session:
        traffic = Traffic(session, CELL)
        _station(procs, router, "k1")
        _station(procs, router, "rack")
        procs.wait_until(lambda poll_s: alive(session, CELL, ["k1", "rack"], poll_s), 30, "stations k1 and rack")
        tester = TestAgent(session, CELL)
        wait_for_roles(session, CELL, [(ROLE, "tester")], 10)

        # the PLC publishes its image and its health; the agent perceives its inputs
        traffic.wait("plc/k1/out", lambda m: isinstance(m, PlcImage) and m.signals["drivesEnabled"] is True)
        traffic.wait("plc/k1/status", lambda m: isinstance(m, PlcStatus) and m.period_ms == 10 and not m.tripped)
        traffic.wait("agent/k1/events", lambda m: isinstance(m, AgentEvent) and m.kind == "+belief"
                     and m.literal == "toolLocked[source(percept)]")
        assert tester.achieve("ask(k1, tool(T))", "[tester] answer ") == "[tester] answer tool(gr5)[source(k1)]"
        assert tester.achieve("ask(rack, freeSlot(S))", "[tester] answer ") == \
            "[tester] answer freeSlot(slot5)[source(rack)]"

        # a goal from another agent becomes a PLC command; the device reports done in simulated time
        tester.achieve("tell(k1, grip)", "[tester] sent ")
        traffic.wait("plc/k1/out", lambda m: m.signals["gripperClose"] is True)
        traffic.wait("plc/k1/in", lambda m: m.signals["gripperClosed"] is True and m.signals["gripperOpen"] is False)
        traffic.wait("agent/k1/events", lambda m: m.kind == "goal_achieved" and m.literal == "grip[source(tester)]")

        # the mind inspector: beliefs (its tool), and the PLC's image as the agent's process sees it
        res = run_geobdi("inspect", "k1", "--json", *router.flags(CELL))
        assert res.returncode == 0, res.stderr
        mind = json.loads(res.stdout)
        assert list(mind) == ["agent", "cycle", "beliefs", "events", "intentions", "plc"] and mind["agent"] == "k1"
        assert "tool(gr5)[source(self)]" in mind["beliefs"] and "toolLocked[source(percept)]" in mind["beliefs"]
        assert mind["plc"]["outputs"]["gripperClose"] is True and mind["plc"]["tripped"] is False
        text = run_geobdi("inspect", "k1", *router.flags(CELL)).stdout
        assert "  tool(gr5)[source(self)]" in text and "gripperClose=true" in text
        follow = procs.start("follow", geobdi_command("inspect", "k1", "--follow", "--json", *router.flags(CELL)))
        procs.wait_until(lambda poll_s: time.sleep(poll_s) or procs.output("follow").startswith("{"), 15,
                         "inspect --follow's first answer")
        tester.achieve("tell(k1, release)", "[tester] sent ")
        traffic.wait("agent/k1/events", lambda m: m.kind == "goal_achieved" and m.literal == "release[source(tester)]")
        procs.wait_until(lambda poll_s: time.sleep(poll_s) or '"literal": "release[source(tester)]"'
                         in procs.output("follow"), 10, "the followed events")
        assert procs.stop("follow") in (0, 130) and follow.proc.returncode in (0, 130)

        # a receiver that died: its presence went, the send fails at once with the clear error
        procs.stop("rack", sig=9)
        tester.host.presence.wait_gone((ROLE, "rack"), 10)   # the sender's own view of who is alive
        assert tester.achieve("tell(rack, report)", "[tester] failed") == \
            "[tester] failed: cannot send to rack: unknown agent"
        tester.host.shutdown()
        assert procs.stop("k1") == 0
    assert "Traceback" not in procs.output("k1")


@pytest.mark.parametrize("args, code, text", [
    (["station", "k9"], 2, "stations.k9: no such station (declared: k1, k2, ws1, ws2, rack, inspect)"),
    (["station", "k1", "--speed", "0"], 2, "argument --speed"),
    (["station", "a/b"], 2, "bad name 'a/b'"),
    (["inspect", "a/b"], 2, "bad name 'a/b'"),
    (["inspect", "k1", "--timeout", "0"], 2, "argument --timeout"),
])
def test_bad_station_arguments(args, code, text) -> None:
    res = run_geobdi(*args, "--connect", "tcp/127.0.0.1:1")
    assert res.returncode == code and text in res.stderr, res.stderr


def test_inspect_says_when_no_agent_answers(router) -> None:
    res = run_geobdi("inspect", "k7", "--timeout", "0.3", *router.flags(CELL))
    assert res.returncode == 1
    assert "no agent k7 answers in cell st within 0.3 s (is `geobdi station k7` running there?)" in res.stderr


def test_a_program_that_does_not_parse(tmp_path, router) -> None:
    bad = tmp_path / "bad.asl"
    bad.write_text("+!g <- .print(\"unclosed).\n")
    res = run_geobdi("station", "k1", "--program", str(bad), *router.flags(CELL))
    assert res.returncode == 1 and "bad.asl:1" in res.stderr and "Traceback" not in res.stderr
