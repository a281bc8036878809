"""The transfer line's logic and the PLC's view of the world, on a fake clock."""

from __future__ import annotations

from concurrent.futures import Future

from bus.messages import GeometryReply, TransferStop
from stations.clock import FakeClock
from stations.plc.world import WorldView
from stations.transfer import STALE_S, Conveyor, TransferConfig

MS = 1_000_000
LINE = TransferConfig({"ws1": -0.70, "ws2": 0.70, "inspect": 0.95}, speed_m_s=0.5, update_hz=10)


class Mover:
    """The geometry server's side of move_body: records poses, answers at once (or refuses while `refuse` says why)."""

    def __init__(self) -> None:
        self.moves: list[float] = []
        self.refuse = ""

    def __call__(self, position_m: float) -> Future:
        self.moves.append(position_m)
        fut: Future = Future()
        fut.set_result(GeometryReply(False, error=self.refuse) if self.refuse else GeometryReply(True))
        return fut


def _line() -> tuple[Conveyor, FakeClock, Mover]:
    clock = FakeClock(speed=10.0)
    mover = Mover()
    c = Conveyor(LINE, clock, mover)
    c.place(0.0)
    return c, clock, mover


def run(c: Conveyor, clock: FakeClock, ms: int, step_ms: int = 20) -> None:
    for _ in range(ms // step_ms):
        clock.advance(step_ms * MS)
        c.tick()


def test_the_conveyor_carries_the_pallet_to_the_first_caller_and_waits_for_the_gate() -> None:
    c, clock, mover = _line()
    assert c.state().at == "" and not c.state().moving
    c.on_stop(TransferStop("ws2", call=True))
    c.on_stop(TransferStop("ws1", call=True))
    c.tick()
    st = c.state()
    assert st.moving and st.target == "ws2" and st.calls == ("ws2", "ws1")
    run(c, clock, 100)                       # 1 s simulated = 0.5 m of the 0.70 m
    assert 0.45 <= mover.moves[-1] <= 0.5 and c.state().moving
    run(c, clock, 100)
    assert mover.moves[-1] == 0.70 and c.state().at == "ws2" and not c.state().moving
    assert all(a <= b for a, b in zip(mover.moves, mover.moves[1:]))       # steadily along the line
    assert len(mover.moves) <= 5                                          # 10 Hz of real time, not every tick
    # ws1 still calls, but ws2's gate holds the pallet until released
    c.on_stop(TransferStop("ws2"))
    run(c, clock, 200)
    assert c.state().at == "ws2" and mover.moves[-1] == 0.70
    c.on_stop(TransferStop("ws2", release=True))
    c.tick()
    assert c.state().moving and c.state().target == "ws1" and c.state().released == ("ws2",)
    run(c, clock, 400)
    assert c.state().at == "ws1" and mover.moves[-1] == -0.70


def test_a_refused_move_holds_the_pallet_and_is_tried_again() -> None:
    c, clock, mover = _line()
    c.on_stop(TransferStop("ws1", call=True))
    c.tick()
    run(c, clock, 60)
    mover.refuse = "pc would be moved into k1's motion in flight"
    run(c, clock, 200)
    held = c.position_m
    assert c.state().blocked == mover.refuse and c.state().moving and held > -0.70
    mover.refuse = ""
    run(c, clock, 400)
    assert c.state().at == "ws1" and c.state().blocked == ""


def test_a_silent_station_neither_calls_nor_releases() -> None:
    c, clock, mover = _line()
    c.on_stop(TransferStop("inspect", call=True))
    clock.advance(int((STALE_S + 0.1) * 1e9))
    c.tick()
    assert not c.state().moving and c.state().calls == ()
    assert c.state().at == ""


def test_the_world_view_asks_one_at_a_time_and_knows_a_fresh_reading() -> None:
    clock = FakeClock()
    asked: list[Future] = []

    def ask(request, timeout_s):
        fut: Future = Future()
        asked.append(fut)
        return fut

    def world(version: int, facts=()) -> GeometryReply:
        return GeometryReply(True, tuple(facts), extra={"world": {"version": version, "arms": {"k1": {"tool": "gr5"}},
                                                                  "bodies": {"gr5": {"symbol": "gr5", "class": "gripper"}},
                                                                  "at": {"k1": "slot5"}}})

    view = WorldView(ask, clock_ns=clock.monotonic_ns, every_s=2.0)
    view.tick()
    assert len(asked) == 1 and not view.available
    ticket = view.refresh()                   # asked while one is in flight: needs the next one
    view.tick()
    assert len(asked) == 1
    asked[0].set_result(world(3, ["att(k1,gr5)", "att(slot1,gr1)"]))
    assert not view.fresh(ticket) and view.facts.tool_of("k1") == "gr5" and view.facts.children("slot1") == ["gr1"]
    view.tick()
    assert len(asked) == 2
    asked[1].set_result(world(2))             # an older world than the one held: kept out
    assert view.fresh(ticket) and view.facts.version == 3
    view.tick()
    assert len(asked) == 2                    # nothing wanted, not due
    clock.advance(2_000 * MS)
    view.tick()
    asked[2].set_exception(RuntimeError("no geometry server answers"))
    assert not view.available and view.facts.version == 3
    view.changed()
    view.tick()
    assert len(asked) == 4
