"""The world as data and loaded into another service (geometry_server.state), as a standby does."""

from __future__ import annotations

import msgpack
import pytest

from geometry_server import state
from geometry_server.service import GeometryService
from geometry_server.world import WorldError

GR7_EPC = "urn:epc:id:sgtin:4012345.066601.7"


def _world(svc: GeometryService) -> dict:
    reply = svc.handle({"kind": "world"})
    reply.pop("planning_ms")
    reply["world"].pop("version")
    return reply


def test_a_restored_service_has_the_same_world_and_answers_the_same() -> None:
    a = GeometryService.from_config(speed_factor=1000)
    assert a.handle({"kind": "act", "pred": "canMov", "args": ["k1", "curr", "gr1"]})["ok"]
    assert a.handle({"kind": "add_body", "epc": GR7_EPC, "slot": 5})["symbol"] == "gr7"
    assert a.handle({"kind": "detach", "child": "gr5"})["error"] == ""
    assert a.handle({"kind": "move_body", "body": "pc", "pose": [0.6, 0, 0.2, 0, 0, 0]})["error"] == ""
    captured = state.capture(a)
    # It travels as msgpack (GeometryState): the round trip must not change it.
    captured = msgpack.unpackb(msgpack.packb(captured), raw=False)

    b = GeometryService.from_config(speed_factor=1000)
    assert _world(b) != _world(a)
    state.restore(b, captured)
    assert _world(b) == _world(a)
    assert state.capture(b) == state.capture(a)
    for req in ({"kind": "facts", "pred": "att"}, {"kind": "facts", "pred": "near", "args": ["gr7"]},
                {"kind": "int", "pred": "canMov", "args": ["k2", "curr", "gr7"]}):
        ra, rb = a.handle(dict(req)), b.handle(dict(req))
        assert (ra["ok"], ra["facts"], ra["plan"]) == (rb["ok"], rb["facts"], rb["plan"])
    assert b.motions == a.motions == 1
    assert b._at == a._at and b._at["k1"] == "gr1"


def test_a_state_of_another_cell_is_refused() -> None:
    b = GeometryService.from_config(speed_factor=1000)
    with pytest.raises(WorldError, match="arm 'k9'"):
        state.restore(b, {"joints": {"k9": [0.0] * 6}, "bodies": {}})
    captured = state.capture(b)
    captured["bodies"]["gr1"]["parent"] = "nowhere"
    with pytest.raises(WorldError, match="'nowhere'"):
        state.restore(GeometryService.from_config(speed_factor=1000), captured)
