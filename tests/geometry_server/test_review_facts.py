"""Review findings on facts: coll of carried objects, goal-less queries, two-argument att, determinism."""

from __future__ import annotations

import numpy as np
import pytest

from geometry_server import abstractions as ab
from geometry_server.service import GeometryService


@pytest.fixture()
def service() -> GeometryService:
    return GeometryService.from_config(None, seed=0, speed_factor=1000.0)


def _coll(service: GeometryService, a: str, b: str) -> dict:
    return service.handle({"kind": "facts", "pred": "coll", "args": [a, b]})


def test_coll_of_a_carried_object_uses_its_carriers_configuration_space(service: GeometryService) -> None:
    """Finding 3: ~coll(gr5, slot1) and ~coll(gr5, k2) were "proved" with gr5 fixed at its current pose."""
    for other in ("slot1", "k2", "fix1"):
        r = _coll(service, "gr5", other)
        assert r["status"] == "true" and r["facts"] == [f"coll(gr5,{other})"], r
        assert "k1" in r["witness"]  # gr5 moves with k1: the witness is a configuration of k1
        assert ab.verify_coll_witness(service.world, ab.coll(service.world, "gr5", other, np.random.default_rng(0)))
    # the proof side stays sound: gr5 can never reach beyond k1's sphere
    centre, radius = ab.reach_sphere(service.world, "gr5")
    k1c, _ = ab.reach_sphere(service.world, "k1")
    assert np.allclose(centre, k1c)
    w = service.world
    rng = np.random.default_rng(1)
    rel = np.linalg.inv(w.arms["k1"].tool_pose(w.arm_q("k1"))) @ w.pose_of("gr5")
    r_gr5 = w.bodies["gr5"].shape.bounding_radius_m()
    for _ in range(300):
        p = w.arms["k1"].tool_pose(w.arms["k1"].random_q(rng)) @ rel
        assert np.linalg.norm(p[:3, 3] - centre) + r_gr5 <= radius + 1e-9


def test_coll_of_an_arm_and_what_it_carries_samples_the_carried_pose(service: GeometryService) -> None:
    """Finding 3: coll(k1, gr5) had k1/link_4 touching gr5 at its current pose, which gr5 leaves when k1 moves."""
    w = service.world
    ans = ab.coll(w, "k1", "gr5", np.random.default_rng(0))
    assert ans.status is ab.CollStatus.TRUE and set(ans.witness) == {"k1"}
    q = np.array(ans.witness["k1"])
    # the witness holds with gr5 where k1's flange puts it at q (and the flange contact does not count)
    assert ans.touching is not None and ans.touching[0].startswith("k1/") and ans.touching[0] != "k1/link_6"
    assert ab.verify_coll_witness(w, ans)
    rel = np.linalg.inv(w.arms["k1"].tool_pose(w.arm_q("k1"))) @ w.pose_of("gr5")
    assert not np.allclose(w.arms["k1"].tool_pose(q) @ rel, w.pose_of("gr5"), atol=1e-3)


@pytest.mark.parametrize(
    ("pred", "args", "message"),
    [
        ("canMov", ["k1", "curr", "rack"], "canMov declares no goals for rack (class rack)"),
        ("canMov", ["k1", "curr", "inspect"], "canMov declares no goals for inspect (class frame)"),
        ("canMov", ["k1", "curr", "leaf1"], "canMov declares no goals for leaf1 (class part, type leaf)"),
        ("canMovGr", ["k1", "gr5", "curr", "slot1"], "canMovGr declares no goals for slot1 (class slot)"),
    ],
)
def test_no_goals_is_an_error_not_unreachable(service: GeometryService, pred: str, args: list, message: str) -> None:
    """Finding 5: zero SMP goal poses answered the (false) fact unreachable(...)."""
    for kind in ("int", "act"):
        r = service.handle({"kind": kind, "pred": pred, "args": args})
        assert not r["ok"] and r["error"] == message and r["facts"] == []


def test_two_argument_att_is_the_undirected_closure_of_the_tree(service: GeometryService) -> None:
    """Finding 6: att(gr1, slot1), att(conveyor, leaf1), att(k1, leaf1) (leaf1 gripped) answered ~att."""
    h = service.handle

    def att(a: str, b: str) -> list[str]:
        return h({"kind": "facts", "pred": "att", "args": [a, b]})["facts"]

    assert att("slot1", "gr1") == ["att(slot1,gr1)"] and att("gr1", "slot1") == ["att(gr1,slot1)"]
    assert att("conveyor", "leaf1") == ["att(conveyor,leaf1)"] and att("leaf1", "pc") == ["att(leaf1,pc)"]
    assert att("leaf1", "leaf2") == ["att(leaf1,leaf2)"]  # both fixed in pc: each constrains the other
    assert att("slot1", "gr2") == ["~att(slot1,gr2)"] and att("k1", "k2") == ["~att(k1,k2)"]
    assert att("k1", "leaf1") == ["~att(k1,leaf1)"]
    assert h({"kind": "act", "pred": "canMovGr", "args": ["k1", "gr5", "curr", "leaf1"]})["ok"]
    assert h({"kind": "attach", "child": "leaf1", "parent": "gr5"})["ok"]
    assert att("k1", "leaf1") == ["att(k1,leaf1)"] and att("leaf1", "k1") == ["att(leaf1,k1)"]
    assert att("conveyor", "leaf1") == ["~att(conveyor,leaf1)"]
    # the listing stays the direct edges, parent first
    facts = h({"kind": "facts", "pred": "att", "args": ["leaf1"]})["facts"]
    assert facts == ["att(gr5,leaf1)"]


def test_the_same_request_in_the_same_world_gets_the_same_answer() -> None:
    """Finding 10: one RNG for every request: an unrelated coll query first changed later plans."""

    def run(pre: list[dict]) -> list:
        s = GeometryService.from_config(None, seed=0, speed_factor=1000.0)
        for p in pre:
            s.handle(p)
        out = []
        for target in ("gr1", "slot5", "pc"):
            r = s.handle({"kind": "int", "pred": "canMov", "args": ["k1", "curr", target]})
            out.append((r["ok"], r["facts"], r["plan"]))
        out.append(s.handle({"kind": "facts", "pred": "coll", "args": ["k1", "k2"]})["witness"])
        return out

    a = run([])
    b = run([{"kind": "facts", "pred": "coll", "args": ["k1", "k2"]},
             {"kind": "int", "pred": "canMov", "args": ["k1", "curr", "fix1"]},
             {"kind": "int", "pred": "canMov", "args": ["k2", "curr", "gr4"]}])
    assert a == b
