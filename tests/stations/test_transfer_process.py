"""The transfer system as real processes: stations call and release the pallet carrier through their PLCs,
the conveyor carries it in the geometry server's world, and a clamped pallet stays where it is."""

from __future__ import annotations

from bus.config import BusOptions
from bus.messages import AgentEvent, GeometryRequest, PlcImage, TransferState
from bus.presence import wait_for_roles
from bus.session import Bus, open_session
from geobdi.supervise import geobdi_command
from geometry_server.client import GeometryClient
from stations.transport import ROLE
from tests.stations.busview import TestAgent, Traffic, alive

CELL = "line"
SPEED = "20"


def _achieved(name: str, goal: str):
    return lambda m: isinstance(m, AgentEvent) and m.kind == "goal_achieved" and m.literal == f"{goal}[source(tester)]"


def _pc_y(client: GeometryClient) -> tuple[float, float]:
    bodies = client.ask(GeometryRequest("world")).extra["world"]["bodies"]
    return bodies["pc"]["xyz"][1], bodies["leaf1"]["xyz"][1]


def test_the_stations_move_the_pallet_through_their_plcs(procs, router) -> None:
    flags = router.flags(CELL)
    procs.start("geometry", geobdi_command("geometry", *flags, "--speed-factor", SPEED))
    procs.start("transfer", geobdi_command("transfer", *flags, "--speed", SPEED))
    for ws in ("ws1", "ws2"):
        procs.start(ws, geobdi_command("station", ws, *flags, "--speed", SPEED))
    with open_session(BusOptions(cell=CELL, connect=(router.endpoint,))) as session:
        traffic = Traffic(session, CELL, ("agent", "plc", "transfer"))
        procs.wait_until(lambda poll_s: alive(session, CELL, ["ws1", "ws2"], poll_s)
                         and alive(session, CELL, ["transfer"], poll_s, role="transfer")
                         and alive(session, CELL, ["server"], poll_s, role="geometry"), 60, "the line")
        client = GeometryClient(Bus(session, CELL), requester="test")
        pc0, leaf0 = _pc_y(client)
        traffic.wait("transfer/state", lambda m: isinstance(m, TransferState) and m.blocked == "" and m.at == "")
        tester = TestAgent(session, CELL)
        wait_for_roles(session, CELL, [(ROLE, "tester")], 10)

        # ws2 calls the pallet and clamps it
        tester.achieve("tell(ws2, getPallet)", "[tester] sent ")
        traffic.wait("agent/ws2/events", _achieved("ws2", "getPallet"))
        state = traffic.wait("transfer/state", lambda m: m.at == "ws2")
        assert not state.moving
        assert abs(_pc_y(client)[0] - 0.70) < 1e-6
        traffic.wait("plc/ws2/in", lambda m: isinstance(m, PlcImage) and m.signals["palletPresent"]
                     and m.signals["palletClamped"])

        # ws1 calls too, but the pallet's fixture is clamped at ws2: its gate does not release it
        tester.achieve("tell(ws1, getPallet)", "[tester] sent ")
        traffic.wait("transfer/state", lambda m: m.calls == ("ws1",) and m.at == "ws2")
        tester.achieve('teach(ws2, "+!leak <- command(stop, release).")', "[tester] taught ")
        tester.achieve("tell(ws2, leak)", "[tester] sent ")
        dropped = traffic.wait("agent/ws2/events", lambda m: m.kind == "intention_dropped")
        assert "PLC ws2: interlock noReleaseClamped refuses gateRelease = true (not palletUnclamped)" in dropped.detail
        assert traffic.wait("transfer/state", lambda m: m.at == "ws2").released == ()
        tester.achieve("tell(ws2, sendPallet)", "[tester] sent ")
        # unclamped and released: the conveyor carries it (and the parts on it) to ws1, which clamps it
        traffic.wait("agent/ws2/events", _achieved("ws2", "sendPallet"))
        traffic.wait("agent/ws1/events", _achieved("ws1", "getPallet"), timeout_s=30)
        assert traffic.wait("transfer/state", lambda m: m.at == "ws1").released == ()
        pc1, leaf1 = _pc_y(client)
        assert abs(pc1 + 0.70) < 1e-6 and abs((leaf1 - leaf0) - (pc1 - pc0)) < 1e-6
        moves = [m for m in traffic.by_key[f"cell/{CELL}/transfer/state"] if m.moving]
        assert moves and {m.target for m in moves} == {"ws2", "ws1"}
        tester.shutdown()
    for name in ("ws1", "ws2", "transfer", "geometry"):
        assert procs.stop(name) == 0, procs.tail(name)
        assert "Traceback" not in procs.output(name)
