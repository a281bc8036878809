"""The Zenoh transport: two agents in two processes give the results they give in one process."""

from __future__ import annotations

import sys
import time
from pathlib import Path

from bus import codec
from bus.config import BusOptions
from bus.messages import AgentEvent
from bus.presence import wait_for_roles
from bus.session import open_session
from stations.agentspeak import MultiAgentSystem, load_program
from stations.agentspeak.terms import Struct, atom
from stations.agentspeak.transport import Message
from stations.transport import ROLE, from_wire, to_wire

HERE = Path(__file__).resolve().parent
PROGRAMS = HERE / "programs"
PEER = HERE / "asl_peer.py"


def _in_one_process() -> dict[str, list[str]]:
    lines: list[str] = []
    mas = MultiAgentSystem(out=lines.append, warn=lambda w: None)
    for name in ("alice", "bob"):
        mas.add_agent(name, load_program(PROGRAMS / f"{name}.asl"))
    mas.run(timeout_s=20)
    return {name: [ln for ln in lines if ln.startswith(f"[{name}] ")] for name in ("alice", "bob")}


def _printed(procs, name: str) -> list[str]:
    return [ln for ln in procs.output(name).splitlines() if ln.startswith(f"[{name}] ")]


def test_messages_round_trip_as_text() -> None:
    m = Message("tell", "alice", "bob", Struct("v", (1, 2.5, "a \"q\"", (atom("x"),)), (Struct("k", ()),)), "alice.1")
    back = from_wire(to_wire(m))
    assert back == Message("tell", "alice", "bob", m.content, "alice.1", None)
    reply = from_wire(to_wire(Message("tell", "bob", "alice", (), "bob.1", "alice.1")))
    assert reply.content == () and reply.in_reply_to == "alice.1"


def test_two_processes_give_the_results_of_one(procs, router) -> None:
    expected = _in_one_process()
    assert expected["alice"][-1] == "[alice] done"  # the reference run itself went through
    flags = router.flags("transport")
    procs.start("bob", [sys.executable, str(PEER), "bob", str(PROGRAMS / "bob.asl"), *flags])
    session = open_session(BusOptions(cell="transport", connect=(router.endpoint,)))
    events: list[AgentEvent] = []
    session.declare_subscriber("cell/transport/agent/*/events", lambda s: events.append(
        codec.decode(str(s.key_expr), s.payload.to_bytes(), str(s.encoding)).message))
    try:
        wait_for_roles(session, "transport", [(ROLE, "bob")], 20)
        procs.start("alice", [sys.executable, str(PEER), "alice", str(PROGRAMS / "alice.asl"),
                              "--wait-for", "bob", *flags])
        procs.wait_until(lambda poll_s: time.sleep(poll_s) or "[alice] done" in _printed(procs, "alice"),
                         30, "alice's last line")
        procs.wait_until(lambda poll_s: time.sleep(poll_s) or len(_printed(procs, "bob")) >= len(expected["bob"]),
                         10, "bob's lines")
    finally:
        session.close()
    alice = _printed(procs, "alice")
    # alice's answers come in the order she asked: the same lines, in the same order
    assert alice == expected["alice"]
    assert "[alice] send to carol failed: cannot send to carol: unknown agent" in alice
    assert "[alice] askOne price(apple,3)[source(bob)]" in alice
    # bob's plans interleave with his mailbox as the messages happen to arrive: the same lines
    bob = _printed(procs, "bob")
    assert sorted(bob) == sorted(expected["bob"])
    assert bob.index("[bob] told fact 2 by alice") < bob.index("[bob] untold fact 2 by alice")
    # and their minds' changes went out on their events keys
    seen = {(e.agent, e.kind, e.literal) for e in events}
    assert ("bob", "+belief", "fact(1)[source(alice)]") in seen
    assert ("bob", "-belief", "fact(2)[source(alice)]") in seen
    assert ("bob", "+goal", "greet(world)[source(alice)]") in seen
    assert ("bob", "goal_achieved", "greet(world)[source(alice)]") in seen
    failed = [e for e in events if e.agent == "alice" and e.kind == "goal_failed" and e.literal == "dead[source(self)]"]
    assert failed and "cannot send to carol: unknown agent" in failed[0].detail
