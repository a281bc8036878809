"""The world: symbol map (a surjection with unmapped bodies), attachment tree, attach/detach, bodies added at run time."""

from __future__ import annotations

import numpy as np
import pytest

from geobdi.paths import DEFAULT_CELL_CONFIG
from geometry_server.config import load_cell_config
from geometry_server.transforms import invert, poses_close
from geometry_server.world import ObjectKind, World, WorldError


@pytest.fixture(scope="module")
def config():
    return load_cell_config(DEFAULT_CELL_CONFIG)


@pytest.fixture()
def world(config) -> World:
    return World.from_config(config)


def test_symbol_map_is_a_surjection_that_ignores_unmapped_bodies(world: World) -> None:
    for link in world.arms["k1"].link_names:
        assert world.symbol_of(link) == "k1"
    assert world.bodies_of("k1") == world.arms["k1"].link_names
    assert world.symbol_of("floor") is None and world.symbol_of("cable_tray") is None
    assert "floor" not in world.symbols() and None not in world.symbols()
    assert len(world.bodies_of("inspect")) == 3  # several bodies, one constant
    assert world.kind_of("k2") is ObjectKind.ARM
    assert world.kind_of("gr1") is ObjectKind.MOVABLE
    assert world.kind_of("rack") is ObjectKind.STATIC
    with pytest.raises(WorldError, match="unknown object 'gr9'"):
        world.kind_of("gr9")


def test_start_state_every_body_collision_free(world: World) -> None:
    for arm in world.arms:
        assert world.scene.is_valid(arm, world.arm_q(arm)), world.scene.colliding_pairs(arm, world.arm_q(arm))
    assert world.tool_of("k1") == "gr5" and world.tool_of("k2") == "gr6"
    assert world.slot_occupant("rack/slot5") is None and world.slot_occupant("rack/slot6") is None


def test_carried_bodies_follow_the_arm(world: World) -> None:
    arm = world.arms["k1"]
    rel0 = invert(arm.tool_pose(world.arm_q("k1"))) @ world.pose_of("gr5")
    q = world.arm_q("k1") + np.array([0.3, 0.1, -0.2, 0.4, 0.2, 0.5])
    world.set_arm_q("k1", q)
    rel1 = invert(arm.tool_pose(q)) @ world.pose_of("gr5")
    assert poses_close(rel0, rel1, 1e-9, 1e-9)
    # the collision scene sees it there too
    assert poses_close(world.scene.body_pose("gr5"), world.pose_of("gr5"), 1e-9, 1e-9)


def test_parts_ride_with_the_pallet(world: World) -> None:
    before = world.pose_of("leaf1")
    target = world.pose_of("pc")
    target[1, 3] += 0.3
    world.set_body_pose("pc", target)
    after = world.pose_of("leaf1")
    assert np.allclose(after[:3, 3] - before[:3, 3], [0, 0.3, 0])
    assert np.allclose(world.scene.body_pose("leaf1"), after)


def test_attach_needs_the_flange_near_the_tool(world: World) -> None:
    with pytest.raises(WorldError, match="k1 already holds gr5"):
        world.attach("gr1", "k1")
    with pytest.raises(WorldError, match=r"gr5 is 0\.\d+ m from the seat of slot5"):
        world.attach("gr5", "rack/slot5")  # k1 at home: no teleporting a tool from the flange into the rack
    # test shortcut: release gr5 and put it just above slot 5's seat, then it may go in
    world.detach("gr5")
    above = world.pose_of("rack/slot5") @ world._seat_pose("rack/slot5", world.bodies["gr5"].shape)
    above[2, 3] += 0.01
    world.set_body_pose("gr5", above)
    world.attach("gr5", "rack/slot5")  # it sits on slot 5's seat
    seat = world.pose_of("rack/slot5")
    assert np.allclose(world.pose_of("gr5")[:2, 3], seat[:2, 3])
    assert world.pose_of("gr5")[2, 3] > seat[2, 3]
    with pytest.raises(WorldError, match="m from gr1"):
        world.attach("gr1", "k1")  # k1 is at home, far from slot 1


def test_detach_leaves_the_body_where_it_is(world: World) -> None:
    pose = world.pose_of("gr6")
    world.detach("gr6")
    assert world.bodies["gr6"].parent is None and world.tool_of("k2") is None
    assert np.allclose(world.pose_of("gr6"), pose)
    world.set_arm_q("k2", world.arm_q("k2") + 0.2)
    assert np.allclose(world.pose_of("gr6"), pose)  # no longer follows
    with pytest.raises(WorldError, match="not attached"):
        world.detach("gr6")


def test_add_body_at_run_time_in_a_free_slot(world: World, config) -> None:
    assert world.next_symbol("gr") == "gr7"
    spec = config.catalog.type_of_epc("urn:epc:id:sgtin:4012345.066601.7")
    world.add_body("gr7", spec.shape, cls=spec.cls, symbol="gr7", parent="rack/slot5", type_name=spec.name)
    assert "gr7" in world.symbols() and world.slot_occupant("rack/slot5") == "gr7"
    assert world.scene.has_body("gr7")
    assert np.allclose(world.pose_of("gr7")[:2, 3], world.pose_of("rack/slot5")[:2, 3])
    with pytest.raises(WorldError, match="already holds gr7"):
        world.add_body("gr8", spec.shape, cls="gripper", symbol="gr8", parent="rack/slot5")
    with pytest.raises(WorldError, match="taken"):
        world.add_body("x", spec.shape, cls="gripper", symbol="gr1", parent="rack/slot6")
    world.remove_body("gr7")
    assert "gr7" not in world.symbols() and not world.scene.has_body("gr7")
