"""GeometryService.handle: reply shape, bad requests, act with post(), RFID discovery, several threads at once."""

from __future__ import annotations

import threading

import numpy as np
import pytest

from geometry_server.motion import FakeClock
from geometry_server.service import KINDS, GeometryService


@pytest.fixture()
def service() -> GeometryService:
    return GeometryService.from_config(None, seed=0, speed_factor=50.0)


def test_int_reply_fields(service: GeometryService) -> None:
    r = service.handle({"kind": "int", "pred": "canMov", "args": ["k1", "curr", "gr1"]})
    assert set(r) >= {"ok", "facts", "plan", "reason", "planning_ms", "error"}
    assert r["ok"] is True and r["error"] == "" and r["planning_ms"] > 0
    wps, times = r["plan"]["waypoints"], r["plan"]["times"]
    assert len(wps) == len(times) >= 2 and all(len(q) == 6 and all(isinstance(x, float) for x in q) for q in wps)
    assert times[0] == 0.0 and times == sorted(times)
    # INT does not move the arm
    assert np.allclose(service.world.arm_q("k1"), service.config.arms["k1"].poses_rad["home"])


@pytest.mark.parametrize(
    ("request_", "error"),
    [
        ({"kind": "int", "pred": "canFly", "args": ["k1"]}, "unknown predicate 'canFly' (known: canMov/3, canMovGr/4, canPlace/4)"),
        ({"kind": "int", "pred": "canMov", "args": ["k1", "curr"]}, "canMov/3 takes 3 arguments (R, curr, X), got 2"),
        ({"kind": "int", "pred": "canMov", "args": ["k1", "curr", "gr9"]}, "unknown object 'gr9' in canMov argument 3"),
        ({"kind": "int", "pred": "canMov", "args": ["k1", "curr", 3]}, "'args' must be a list of constants"),
        ({"kind": "int", "args": []}, "missing 'pred'"),
        ({"kind": "fly"}, "unknown request kind 'fly'"),
        ({}, "unknown request kind None"),
        ({"kind": "facts", "pred": "colour", "args": []}, "unknown fact predicate 'colour'"),
        ({"kind": "facts", "pred": "vol", "args": ["gr1", "gr2"]}, "vol takes 1 argument"),
        ({"kind": "facts", "pred": "coll", "args": ["k1", "zz"]}, "unknown object 'zz'"),
        ({"kind": "attach", "child": "gr9", "parent": "k1"}, "unknown object 'gr9' in 'child'"),
        ({"kind": "attach", "child": "gr1", "parent": "k1"}, "k1 already holds gr5"),
        ({"kind": "detach", "child": "rack"}, "rack/frame is not attached to anything"),
        ({"kind": "add_body", "epc": "urn:epc:id:sgtin:0.0.0", "slot": 5}, "EPC 'urn:epc:id:sgtin:0.0.0' is not in the catalog"),
        ({"kind": "add_body", "type": "two_finger", "slot": 1}, "slot slot1 already holds gr1"),
        ({"kind": "add_body", "type": "two_finger", "slot": 9}, "no rack slot 9"),
        ({"kind": "set_q", "arm": "k3", "q": "home"}, "'arm' must be one of k1, k2"),
    ],
)
def test_bad_requests_get_an_error_reply(service: GeometryService, request_: dict, error: str) -> None:
    r = service.handle(request_)
    assert r["ok"] is False and error in r["error"], r["error"]
    assert r["facts"] == [] and r["plan"] is None
    # and the service keeps serving
    assert service.handle({"kind": "facts", "pred": "vol", "args": ["gr1"]})["ok"]


def test_every_kind_is_served(service: GeometryService) -> None:
    assert set(KINDS) == {"int", "act", "facts", "attach", "detach", "add_body", "move_body", "set_q", "world", "describe"}
    d = service.handle({"kind": "describe"})
    assert {p["name"] for p in d["predicates"]} == {"canMov", "canMovGr", "canPlace"}
    w = service.handle({"kind": "world"})
    assert w["world"]["arms"]["k1"]["tool"] == "gr5" and "att(k1,gr5)" in w["facts"] and w["world"]["at"]["k1"] == "home"
    m = service.handle({"kind": "move_body", "body": "pc", "pose": [0.55, 0.3, 0.222, 0, 0, 0]})
    assert m["ok"] and np.allclose(service.world.pose_of("leaf1")[1, 3], 0.24)
    s = service.handle({"kind": "set_q", "arm": "k2", "q": "over_rack"})
    assert s["ok"] and "valid" in s


def test_params_of_the_bus_message_are_merged(service: GeometryService) -> None:
    r = service.handle({"kind": "attach", "pred": "", "args": [], "requester": "k1", "params": {"child": "gr9", "parent": "k1"}})
    assert "unknown object 'gr9'" in r["error"]


def test_act_moves_the_arm_reports_the_world_and_posts_facts() -> None:
    states: list[dict] = []
    service = GeometryService.from_config(None, seed=0, speed_factor=1.0, clock=FakeClock(), on_world=states.append)
    r = service.handle({"kind": "act", "pred": "canMov", "args": ["k1", "curr", "slot5"]})
    assert r["ok"] and r["facts"][:2] == ["at(k1,slot5)", "~at(k1,home)"] and r["phi"] == ["reachable(k1,slot5)"]
    assert np.allclose(service.world.arm_q("k1"), r["plan"]["waypoints"][-1])
    assert len(states) >= 1 + int(r["duration_s"] * 20)  # >= 20 Hz of simulated time at speed 1
    assert all(set(s) == {"sim_time_ns", "joints", "bodies"} for s in states)
    times = [s["sim_time_ns"] for s in states]
    assert times == sorted(times)
    # a failed act does not move and returns FCT
    fail = service.handle({"kind": "act", "pred": "canMov", "args": ["k2", "curr", "ws1"]})
    assert not fail["ok"] and fail["facts"] == ["unreachable(canMov,k2,ws1)"]


def test_rfid_tool_in_slot5_then_an_arm_plans_to_it_and_locks_it(service: GeometryService) -> None:
    h = service.handle
    r = h({"kind": "add_body", "epc": "urn:epc:id:sgtin:4012345.066602.7", "slot": 5})
    assert r["ok"] and r["symbol"] == "gr7" and "gripper(gr7)" in r["facts"] and "inToolRack(gr7)" in r["facts"]
    assert h({"kind": "int", "pred": "canMov", "args": ["k2", "curr", "gr7"]})["ok"]
    # k2 puts gr6 back into slot 6, fetches gr7 and uses it
    assert h({"kind": "act", "pred": "canMov", "args": ["k2", "curr", "slot6"]})["ok"]
    assert h({"kind": "detach", "child": "gr6", "to": "slot6"})["ok"]
    assert h({"kind": "act", "pred": "canMov", "args": ["k2", "curr", "gr7"]})["ok"]
    assert h({"kind": "attach", "child": "gr7", "parent": "k2"})["facts"] == ["~att(slot5,gr7)", "att(k2,gr7)", "~inToolRack(gr7)"]
    r = h({"kind": "int", "pred": "canMovGr", "args": ["k2", "gr7", "curr", "pc"]})
    assert r["ok"], r["reason"]


def test_concurrent_queries_from_several_threads(service: GeometryService) -> None:
    queries = [("canMov", ["k1", "curr", t]) for t in ("gr1", "gr2", "fix1", "pc")] + \
              [("canMov", ["k2", "curr", t]) for t in ("gr3", "gr4", "fix2", "ws1")]
    sequential = {tuple([p, *a]): service.handle({"kind": "int", "pred": p, "args": a})["ok"] for p, a in queries}
    results: list[tuple[tuple, bool]] = []
    errors: list[BaseException] = []

    def worker(i: int) -> None:
        try:
            for p, a in queries[i:] + queries[:i]:
                results.append((tuple([p, *a]), service.handle({"kind": "int", "pred": p, "args": a})["ok"]))
            results.append((("facts",), service.handle({"kind": "facts", "pred": "coll", "args": ["k1", "k2"]})["ok"]))
        except BaseException as exc:  # noqa: BLE001 - reported below
            errors.append(exc)

    threads = [threading.Thread(target=worker, args=(i,)) for i in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(timeout=60)
    assert not errors
    assert len(results) == 4 * (len(queries) + 1)
    for key, ok in results:
        if key != ("facts",):
            assert ok == sequential[key], key


def test_pick_and_place_a_part_with_the_attachment_tree(service: GeometryService) -> None:
    h = service.handle
    assert h({"kind": "act", "pred": "canMovGr", "args": ["k1", "gr5", "curr", "retainer"]})["ok"]
    grip = h({"kind": "attach", "child": "retainer", "parent": "gr5"})
    assert grip["facts"] == ["~att(pc,retainer)", "att(gr5,retainer)"]
    r = h({"kind": "act", "pred": "canPlace", "args": ["k1", "retainer", "curr", "fix1"]})
    assert r["ok"] and r["facts"][0] == "at(k1,fix1)" and r["phi"] == ["placeable(k1,retainer,fix1)"]
    w = service.world
    bottom = w.pose_of("retainer")[2, 3] - 0.002
    top = w.pose_of("ws1/fixture")[2, 3] + 0.015
    assert abs(bottom - top - 0.003) < 1e-3  # on the fixture, 3 mm above
    assert h({"kind": "detach", "child": "retainer", "to": "fix1"})["facts"] == ["~att(gr5,retainer)", "att(fix1,retainer)"]
    # the arm leaves; the part stays
    assert h({"kind": "act", "pred": "canMov", "args": ["k1", "curr", "home"]})["ok"]
    assert abs(w.pose_of("retainer")[2, 3] - 0.002 - top - 0.003) < 1e-3
    # canPlace needs the part in hand
    r = h({"kind": "int", "pred": "canPlace", "args": ["k1", "leaf1", "curr", "fix1"]})
    assert not r["ok"] and r["facts"] == ["~holding(k1,leaf1)"]


def test_the_papers_examples_read_literally(service: GeometryService) -> None:
    h = service.handle
    # INT(canMovGr, k1, gr1, curr, pc): k1 first swaps gr5 for gr1
    assert not h({"kind": "int", "pred": "canMovGr", "args": ["k1", "gr1", "curr", "pc"]})["ok"]
    assert h({"kind": "act", "pred": "canMov", "args": ["k1", "curr", "slot5"]})["ok"]
    assert h({"kind": "detach", "child": "gr5", "to": "slot5"})["ok"]
    assert h({"kind": "act", "pred": "canMov", "args": ["k1", "curr", "gr1"]})["ok"]
    assert h({"kind": "attach", "child": "gr1", "parent": "k1"})["ok"]
    r = h({"kind": "int", "pred": "canMovGr", "args": ["k1", "gr1", "curr", "pc", "null"]})
    assert r["ok"] and r["phi"] == ["reachable(k1,gr1,pc)"]
    r = h({"kind": "act", "pred": "canMovGr", "args": ["k1", "gr1", "curr", "pc"]})
    assert r["ok"] and r["facts"][:2] == ["at(k1,pc)", "~at(k1,gr1)"]


def test_an_epc_already_in_the_world_is_refused() -> None:
    from geometry_server.service import GeometryService

    s = GeometryService.from_config(None, seed=0, speed_factor=1000.0)
    first = s.handle({"kind": "add_body", "epc": "urn:epc:id:sgtin:4012345.066601.7", "slot": 5})
    assert first["ok"] and "gripper(gr7)" in first["facts"]
    again = s.handle({"kind": "add_body", "epc": "urn:epc:id:sgtin:4012345.066601.7", "slot": 6})
    assert not again["ok"] and again["error"] == "EPC 'urn:epc:id:sgtin:4012345.066601.7' is already gr7"
    known = s.handle({"kind": "add_body", "epc": "urn:epc:id:sgtin:4012345.066601.1", "slot": 6})
    assert not known["ok"] and "is already gr1" in known["error"]
