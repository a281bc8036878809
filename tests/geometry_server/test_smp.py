"""SMP: goal poses from config placed at the objects' current poses, then IK; parsing of ground queries."""

from __future__ import annotations

import numpy as np
import pytest

from geobdi.paths import DEFAULT_CELL_CONFIG
from geometry_server.config import load_cell_config
from geometry_server.smp import IkCache, QueryError, parse_task, smp_goals, smp_poses
from geometry_server.transforms import from_xyz_rpy_deg, invert
from geometry_server.world import World, anchor_pose


@pytest.fixture(scope="module")
def config():
    return load_cell_config(DEFAULT_CELL_CONFIG)


@pytest.fixture()
def world(config) -> World:
    return World.from_config(config)


def test_pallet_carrier_has_its_single_trained_grasp_placed_at_its_pose(world: World) -> None:
    task = parse_task(world, "canMovGr", ["k1", "gr5", "curr", "pc"])
    poses = smp_poses(world, task)
    assert len(poses) == 1  # paper §3: "there is only one pose that will work"
    body = world.main_body("pc")
    tcp = world.config.catalog.types["two_finger"].tcp_pose
    rel = from_xyz_rpy_deg((-0.125, 0, 0.004), (180, 0, 90))
    expected = anchor_pose(world.pose_of("pc"), body.shape, "top") @ rel @ invert(tcp)
    assert np.allclose(poses[0][0], expected)
    # move the pallet: the goal moves with it
    moved = world.pose_of("pc")
    moved[1, 3] += 0.05
    world.set_body_pose("pc", moved)
    assert np.allclose(smp_poses(world, task)[0][0][:3, 3] - expected[:3, 3], [0, 0.05, 0])


def test_ik_goals_put_the_gripper_tcp_on_the_trained_pose(world: World) -> None:
    task = parse_task(world, "canMovGr", ["k1", "gr5", "curr", "pc"])
    res = smp_goals(world, task, np.random.default_rng(0))
    assert res.goals and res.unreachable == 0
    (pose, _), = smp_poses(world, task)
    for g in res.goals:
        assert world.arms["k1"].within_limits(g.q)
        assert np.allclose(world.arms["k1"].tool_pose(g.q), pose, atol=1e-3)


def test_canmov_goals_hover_above_the_tool(world: World) -> None:
    task = parse_task(world, "canMov", ["k1", "curr", "gr1"])
    poses = smp_poses(world, task)
    top = anchor_pose(world.pose_of("gr1"), world.bodies["gr1"].shape, "top")
    assert len(poses) == 8  # 2 heights x 4 yaws
    heights = sorted({round(p[2, 3] - top[2, 3], 6) for p, _ in poses})
    assert heights == [0.18, 0.26]
    for p, _ in poses:
        assert np.allclose(p[:2, 3], top[:2, 3])
        assert np.allclose(p[:3, 2], [0, 0, -1])  # tool0's z points down, ready for the vertical lock-in


def test_named_pose_is_a_joint_goal(world: World) -> None:
    res = smp_goals(world, parse_task(world, "canMov", ["k2", "curr", "home"]), np.random.default_rng(0))
    assert len(res.goals) == 1 and res.goals[0].tool0 is None
    assert np.allclose(res.goals[0].q, world.config.arms["k2"].poses_rad["home"])


def test_unreachable_target_has_no_goals(world: World) -> None:
    res = smp_goals(world, parse_task(world, "canMov", ["k2", "curr", "ws1"]), np.random.default_rng(0))
    assert res.goals == () and res.unreachable == res.poses == 4


def test_placement_goal_puts_the_held_object_on_the_fixture(world: World) -> None:
    # a test shortcut: put leaf1 into gr5 (held at its current pose relative to the flange)
    tool = world.arms["k1"].tool_pose(world.arm_q("k1"))
    world.detach("leaf1")
    world.set_body_pose("leaf1", tool @ from_xyz_rpy_deg((0, 0, 0.123), (180, 0, 0)))
    world.attach("leaf1", "gr5")
    task = parse_task(world, "canPlace", ["k1", "leaf1", "curr", "fix1"])
    res = smp_goals(world, task, np.random.default_rng(1))
    assert res.goals
    fixture_top = anchor_pose(world.pose_of("ws1/fixture"), world.bodies["ws1/fixture"].shape, "top")[2, 3]
    grip = invert(tool) @ world.pose_of("leaf1")
    for g in res.goals[:3]:
        leaf = world.arms["k1"].tool_pose(g.q) @ grip
        assert abs(leaf[2, 3] - 0.003 - 0.003 - fixture_top) < 2e-3  # bottom 3 mm above the top (leaf 6 mm thick)


def test_ik_cache_returns_the_same_goals(world: World) -> None:
    task = parse_task(world, "canMov", ["k1", "curr", "gr2"])
    cache = IkCache()
    a = smp_goals(world, task, np.random.default_rng(0), cache)
    b = smp_goals(world, task, np.random.default_rng(5), cache)
    assert len(a.goals) == len(b.goals) and all(np.allclose(x.q, y.q) for x, y in zip(a.goals, b.goals))


@pytest.mark.parametrize(
    ("pred", "args", "message"),
    [
        ("canFly", ["k1"], "unknown predicate 'canFly' (known: canMov/3, canMovGr/4, canPlace/4)"),
        ("canMov", ["k1", "curr"], "canMov/3 takes 3 arguments (R, curr, X), got 2"),
        ("canMov", ["k1", "curr", "gr9"], "unknown object 'gr9' in canMov argument 3"),
        ("canMov", ["gr1", "curr", "gr2"], "canMov argument 1 (R) must be an arm (k1, k2), got 'gr1'"),
        ("canMov", ["k1", "home", "gr2"], "canMov argument 2 (curr) must be 'curr'"),
        ("canMov", ["k1", "curr", "k2"], "the target 'k2' is an arm"),
        ("canMovGr", ["k1", "pc", "curr", "gr1"], "must be a gripper, 'pc' is a carrier"),
    ],
)
def test_bad_queries_say_what_is_wrong(world: World, pred: str, args: list[str], message: str) -> None:
    with pytest.raises(QueryError) as err:
        parse_task(world, pred, args)
    assert message in str(err.value)


def test_trailing_nulls_pad_to_the_largest_arity(world: World) -> None:
    task = parse_task(world, "canMov", ["k1", "curr", "gr1", "null"])
    assert task.args == ("k1", "curr", "gr1") and task.obs_args == ["k1", "gr1"]
    assert parse_task(world, "canMovGr", ["k1", "null", "curr", "pc"]).gripper == "gr5"


@pytest.mark.parametrize("part", ["ball1", "spring1", "pin", "leaf1", "retainer"])
def test_every_part_shape_has_grasp_poses_above_its_top(world: World, part: str) -> None:
    poses = smp_poses(world, parse_task(world, "canMovGr", ["k1", "gr5", "curr", part]))
    top = anchor_pose(world.pose_of(part), world.bodies[part].shape, "top")
    tcp = world.config.catalog.types["two_finger"].tcp_pose
    assert len(poses) == 4
    for p, _ in poses:
        assert np.allclose((p @ tcp)[:3, 3], top[:3, 3] + [0, 0, 0.003])
