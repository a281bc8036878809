"""§5 abstractions and their definitions: att (rigid attachment), vol (m³), coll (witness / proof / unknown), near."""

from __future__ import annotations

import math

import numpy as np
import pytest

from geometry_server import abstractions as ab
from geometry_server.service import GeometryService
from geometry_server.transforms import invert


@pytest.fixture()
def service() -> GeometryService:
    return GeometryService.from_config(None, seed=0, speed_factor=50.0)


def test_att_after_locking_a_tool(service: GeometryService) -> None:
    h = service.handle
    assert h({"kind": "act", "pred": "canMov", "args": ["k1", "curr", "slot5"]})["ok"]
    assert h({"kind": "detach", "child": "gr5", "to": "slot5"})["facts"] == ["~att(k1,gr5)", "att(slot5,gr5)", "inToolRack(gr5)"]
    assert h({"kind": "act", "pred": "canMov", "args": ["k1", "curr", "gr1"]})["ok"]
    reply = h({"kind": "attach", "child": "gr1", "parent": "k1"})
    assert reply["facts"] == ["~att(slot1,gr1)", "att(k1,gr1)", "~inToolRack(gr1)"]
    assert h({"kind": "facts", "pred": "att", "args": ["k1", "gr1"]})["facts"] == ["att(k1,gr1)"]
    assert "att(k1,gr1)" in h({"kind": "facts", "pred": "att", "args": []})["facts"]
    assert h({"kind": "facts", "pred": "att", "args": ["slot1", "gr1"]})["facts"] == ["~att(slot1,gr1)"]
    # the definition: a degree of freedom of gr1 is fixed relative to k1 (here all six, in tool0's frame)
    w = service.world
    arm = w.arms["k1"]
    rels = []
    for q in (w.arm_q("k1"), w.arm_q("k1") + 0.2, w.arm_q("k1") - 0.3):
        w.set_arm_q("k1", q)
        rels.append(invert(arm.tool_pose(q)) @ w.pose_of("gr1"))
    assert all(np.allclose(rels[0], r, atol=1e-9) for r in rels)


def test_att_of_the_hinge_on_the_pallet(service: GeometryService) -> None:
    facts = service.handle({"kind": "facts", "pred": "att", "args": ["pc"]})["facts"]
    assert "att(pc,leaf1)" in facts and "att(conveyor,pc)" in facts
    # the retainer lies on the pallet beside leaf1, not on it: attaching it to leaf1 from there is refused
    # (test_retainer_placed_on_leaf1_moves_with_the_pallet puts it there with the arm)
    r = service.handle({"kind": "detach", "child": "retainer", "to": "leaf1"})
    assert not r["ok"] and "m from leaf1" in r["error"]
    assert "att(pc,retainer)" in service.handle({"kind": "facts", "pred": "att", "args": ["retainer"]})["facts"]


def test_vol_of_a_box_and_a_cylinder(service: GeometryService) -> None:
    r = service.handle({"kind": "facts", "pred": "vol", "args": ["gr1"]})
    assert r["facts"] == ["vol(gr1,0.000768)"] and math.isclose(r["volume_m3"], 0.08 * 0.08 * 0.12)
    assert math.isclose(service.handle({"kind": "facts", "pred": "vol", "args": ["pc"]})["volume_m3"], 0.3 * 0.2 * 0.04)
    assert math.isclose(service.handle({"kind": "facts", "pred": "vol", "args": ["gr3"]})["volume_m3"], math.pi * 0.035**2 * 0.10)
    # a symbol over several bodies: the sum
    assert math.isclose(service.handle({"kind": "facts", "pred": "vol", "args": ["inspect"]})["volume_m3"],
                        2 * 0.04 * 0.04 * 0.5 + 0.36 * 0.04 * 0.04)


def test_coll_k1_k2_true_with_a_witness_that_reverifies(service: GeometryService) -> None:
    r = service.handle({"kind": "facts", "pred": "coll", "args": ["k1", "k2"]})
    assert r["ok"] and r["facts"] == ["coll(k1,k2)"] and r["status"] == "true"
    assert set(r["witness"]) == {"k1", "k2"} and all(len(q) == 6 for q in r["witness"].values())
    answer = ab.CollAnswer("k1", "k2", ab.CollStatus.TRUE, witness=r["witness"])
    assert ab.verify_coll_witness(service.world, answer)  # the collision engine agrees, on a scene clone
    # and so does the independent python-fcl checker
    from geometry_server.collision_fcl import FclChecker

    scene = service.world.scene.clone()
    scene.set_arm_q("k2", np.array(r["witness"]["k2"]))
    k2_bodies = set(scene.arm_bodies("k2"))
    pairs = FclChecker(scene).colliding_pairs("k1", np.array(r["witness"]["k1"]))
    assert any(a in k2_bodies or b in k2_bodies for a, b in pairs)
    # and the witness is within the joint limits
    for arm, q in r["witness"].items():
        assert service.world.arms[arm].within_limits(np.array(q))


def test_coll_false_with_a_proof_and_unknown_without_budget(service: GeometryService) -> None:
    r = service.handle({"kind": "facts", "pred": "coll", "args": ["k2", "fix1"]})
    assert r["status"] == "false" and r["facts"] == ["~coll(k2,fix1)"] and "reach spheres disjoint" in r["proof"]
    # the proof is sound: k2 never reaches inside its sphere's complement, sampled
    centre, radius = ab.reach_sphere(service.world, "k2")
    rng = np.random.default_rng(3)
    arm = service.world.arms["k2"]
    for _ in range(300):
        for shape, pose in arm.collision_boxes(arm.random_q(rng)).values():
            assert np.linalg.norm(pose[:3, 3] - centre) + shape.bounding_radius_m() <= radius + 1e-9
    r = service.handle({"kind": "facts", "pred": "coll", "args": ["k1", "k2"], "samples": 0})
    assert r["status"] == "unknown" and r["facts"] == [] and not r["ok"]


def test_near_after_rfid_discovery(service: GeometryService) -> None:
    r = service.handle({"kind": "add_body", "epc": "urn:epc:id:sgtin:4012345.066601.7", "slot": 5})
    assert r["ok"] and r["symbol"] == "gr7"
    # paper §5: gripper(gr7), inToolRack(gr7) and near(gr7, gr1)
    for fact in ("gripper(gr7)", "inToolRack(gr7)", "near(gr7,gr1)"):
        assert fact in r["facts"]
    near = service.handle({"kind": "facts", "pred": "near", "args": ["gr7", "gr1"]})
    assert near["ok"] and near["facts"] == ["near(gr7,gr1)"]
    far = service.handle({"kind": "facts", "pred": "near", "args": ["gr7", "pc"]})
    assert not far["ok"] and far["facts"] == ["~near(gr7,pc)"]
    d = np.linalg.norm(service.world.pose_of("gr7")[:3, 3] - service.world.pose_of("gr1")[:3, 3])
    assert d <= service.config.near_distance_m


def test_retainer_placed_on_leaf1_moves_with_the_pallet(service: GeometryService) -> None:
    h = service.handle
    assert h({"kind": "act", "pred": "canMovGr", "args": ["k1", "gr5", "curr", "retainer"]})["ok"]
    h({"kind": "attach", "child": "retainer", "parent": "gr5"})
    assert h({"kind": "act", "pred": "canPlace", "args": ["k1", "retainer", "curr", "leaf1"]})["ok"]
    assert h({"kind": "detach", "child": "retainer", "to": "leaf1"})["facts"][-1] == "att(leaf1,retainer)"
    assert h({"kind": "act", "pred": "canMov", "args": ["k1", "curr", "home"]})["ok"]
    facts = h({"kind": "facts", "pred": "att", "args": []})["facts"]
    assert "att(pc,leaf1)" in facts and "att(leaf1,retainer)" in facts  # the paper's §5 example
    w = service.world
    before = w.pose_of("retainer")[:3, 3].copy()
    p = w.pose_of("pc")
    assert h({"kind": "move_body", "body": "pc", "pose": [p[0, 3], p[1, 3] + 0.2, p[2, 3], 0, 0, 0]})["ok"]
    assert np.allclose(w.pose_of("retainer")[:3, 3] - before, [0, 0.2, 0])  # what is attached moves together
