"""Review findings on world changes: atomic add_body, attach preconditions, request field validation."""

from __future__ import annotations

import math

import numpy as np
import pytest

from geometry_server.service import GeometryService
from geometry_server.world import WorldError


@pytest.fixture()
def service() -> GeometryService:
    return GeometryService.from_config(None, seed=0, speed_factor=1000.0)


def test_add_body_on_a_flange_that_holds_a_tool_is_refused_and_leaves_no_trace(service: GeometryService) -> None:
    """Finding 2: the reply was "missing field 'k1'" while t9 stayed in the world beside gr5."""
    h = service.handle
    r = h({"kind": "add_body", "type": "two_finger", "name": "t9", "parent": "k1"})
    assert not r["ok"] and r["error"] == "k1 already holds gr5"
    assert "t9" not in service.world.bodies and not service.world.scene.has_body("t9")
    assert service.world.tool_of("k1") == "gr5"
    assert h({"kind": "int", "pred": "canMov", "args": ["k1", "curr", "gr1"]})["ok"]
    r = h({"kind": "add_body", "shape": "box", "size": [0.05, 0.05, 0.05], "name": "t10", "parent": "k2"})
    assert not r["ok"] and "k2 already holds gr6" in r["error"] and "t10" not in service.world.bodies


def test_add_body_as_a_tool_on_a_free_flange(service: GeometryService) -> None:
    h = service.handle
    assert h({"kind": "act", "pred": "canMov", "args": ["k2", "curr", "slot6"]})["ok"]
    assert h({"kind": "detach", "child": "gr6", "to": "slot6"})["ok"]
    r = h({"kind": "add_body", "shape": "box", "size": [0.05, 0.05, 0.05], "name": "box1", "parent": "k2"})
    assert not r["ok"] and "not a tool (no mount pose)" in r["error"]
    r = h({"kind": "add_body", "type": "two_finger", "parent": "k2"})
    assert r["ok"] and "att(k2,gr7)" in r["facts"] and service.world.tool_of("k2") == "gr7"


def test_world_add_body_checks_before_it_changes_anything(service: GeometryService) -> None:
    w = service.world
    spec = service.config.catalog.types["two_finger"]
    n, v = len(w.bodies), w.version
    with pytest.raises(WorldError, match="k1 already holds gr5"):
        w.add_body("t9", spec.shape, cls="gripper", symbol="gr9", parent="k1", type_name="two_finger")
    assert len(w.bodies) == n and w.version == v and not w.scene.has_body("t9")


def test_attach_needs_the_child_at_its_new_seat_or_parent(service: GeometryService) -> None:
    """Finding 7: attach teleported gr6 from k2's flange into slot 5, and gripped leaf1 1.15 m away."""
    h = service.handle
    w = service.world
    before = w.pose_of("gr6").copy()
    r = h({"kind": "attach", "child": "gr6", "parent": "slot5"})
    assert not r["ok"] and "gr6 is" in r["error"] and "m from the seat of slot5" in r["error"]
    assert w.bodies["gr6"].parent == "k2" and np.allclose(w.pose_of("gr6"), before)
    r = h({"kind": "attach", "child": "leaf1", "parent": "gr5"})
    assert not r["ok"] and "m from gr5" in r["error"] and w.bodies["leaf1"].parent == "pc"
    assert not h({"kind": "int", "pred": "canPlace", "args": ["k1", "leaf1", "curr", "fix1"]})["ok"]
    assert h({"kind": "facts", "pred": "att", "args": ["k1", "leaf1"]})["facts"] == ["~att(k1,leaf1)"]
    # where the arm has brought it, it goes in
    assert h({"kind": "act", "pred": "canMov", "args": ["k2", "curr", "slot5"]})["ok"]
    assert h({"kind": "detach", "child": "gr6", "to": "slot5"})["ok"]


def test_move_body_keeps_a_parent_it_still_touches(service: GeometryService) -> None:
    """Finding 4 (decision): the pallet carrier moved along the line stays att(conveyor, pc)."""
    p = service.world.pose_of("pc")
    r = service.handle({"kind": "move_body", "body": "pc", "pose": [p[0, 3], p[1, 3] + 0.2, p[2, 3], 0, 0, 0]})
    assert r["ok"] and r["facts"] == []
    assert service.handle({"kind": "facts", "pred": "att", "args": ["conveyor", "pc"]})["ok"]
    r = service.handle({"kind": "move_body", "body": "pc", "pose": [p[0, 3], p[1, 3], p[2, 3] + 0.5, 0, 0, 0]})
    assert r["ok"] and r["facts"] == ["~att(conveyor,pc)"] and service.world.bodies["pc"].parent is None


@pytest.mark.parametrize(
    ("request_", "message"),
    [
        ({"kind": "move_body", "body": "k1", "pose": [0, 0, 1, 0, 0, 0]}, "'body' must name a movable body; 'k1' is an arm"),
        ({"kind": "move_body", "body": "k1/link_2", "pose": [0, 0, 1, 0, 0, 0]}, "'k1/link_2' is a link of k1"),
        ({"kind": "attach", "child": "k1", "parent": "gr1"}, "'child' must name a movable body; 'k1' is an arm"),
        ({"kind": "detach", "child": "k1"}, "'child' must name a movable body; 'k1' is an arm"),
        ({"kind": "move_body", "body": "gr1", "pose": [0, 0, math.nan, 0, 0, 0]}, "'pose'[2] must be a finite number, got nan"),
        ({"kind": "act", "pred": "canMov", "args": ["k1", "curr", "gr1"], "wait_s": "abc"}, "'wait_s' must be a finite number"),
        ({"kind": "act", "pred": "canMov", "args": ["k1", "curr", "gr1"], "wait_s": None}, "'wait_s' must be a finite number"),
        ({"kind": "act", "pred": "canMov", "args": ["k1", "curr", "gr1"], "wait": "no"}, "'wait' must be true or false"),
        ({"kind": "facts", "pred": "coll", "args": ["k1", "k2"], "samples": 1.5}, "'samples' must be a whole number >= 0"),
        ({"kind": "facts", "pred": "coll", "args": ["k1", "k2"], "samples": -1}, "'samples' must be a whole number >= 0"),
        ({"kind": "set_q", "arm": "k1", "q": [0, 0, 0, 0, 0, None]}, "'q'[5] must be a finite number, got None"),
        ({"kind": "set_q", "arm": ["k1"], "q": "home"}, "'arm' must be one of k1, k2, got ['k1']"),
        ({"kind": "add_body", "shape": "box", "size": [0.1, 0.1, 0.1], "name": "w6", "pose": [0, 0, 0, 0, 0, 0], "class": 7},
         "'class' must be a constant"),
        ({"kind": "add_body", "shape": "box", "size": [0.1, None, 0.1], "name": "w7", "pose": [5, 5, 5, 0, 0, 0]},
         "'size'[1] must be a finite number"),
        ({"kind": "add_body", "shape": "blob", "size": [0.1], "name": "w8", "pose": [5, 5, 5, 0, 0, 0]},
         "'shape' must be box, cylinder or sphere"),
        ({"kind": "add_body", "type": "two_finger", "slot": True}, "'slot' must be a slot number or a slot symbol"),
        ({"kind": "int", "pred": "canMov", "args": ["k1", "curr", "gr1"], "params": "x"}, "'params' must be a map"),
    ],
)
def test_bad_request_fields_say_what_and_where(service: GeometryService, request_: dict, message: str) -> None:
    """Finding 9: raw KeyError/TypeError/ValueError texts, NaN poses accepted, class 7 -> the fact 7(w6)."""
    n = len(service.world.bodies)
    r = service.handle(request_)
    assert not r["ok"] and message in r["error"], r["error"]
    assert len(service.world.bodies) == n
