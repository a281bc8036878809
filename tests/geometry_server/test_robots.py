"""Kinematics of the KR 6 R900 sixx model: FK against the datasheet, IK round trips, limits, base poses."""

from __future__ import annotations

import numpy as np
import pytest

from geometry_server import transforms as tf
from geometry_server.robots import DEFAULT_URDF, ArmSpec, IkOptions, RobotModelError, arm_from_urdf_text, load_arm


@pytest.fixture(scope="module")
def arm():
    return load_arm(ArmSpec("k1"))


def test_tool0_at_zero_is_datasheet_point(arm):
    pose = arm.tool_pose(np.zeros(6))
    np.testing.assert_allclose(pose[:3, 3], [0.98, 0.0, 0.435], atol=1e-9)
    # tool0 is the flange turned +90 deg about y: its z axis points along world +x at q = 0.
    np.testing.assert_allclose(pose[:3, 2], [1.0, 0.0, 0.0], atol=1e-9)


def test_limits_and_velocities_in_radians(arm):
    np.testing.assert_allclose(np.degrees(arm.lower), [-170, -190, -120, -185, -120, -350], atol=1e-6)
    np.testing.assert_allclose(np.degrees(arm.upper), [170, 45, 156, 185, 120, 350], atol=1e-6)
    np.testing.assert_allclose(np.degrees(arm.vmax_rad_s), [360, 300, 360, 381, 388, 615], atol=1e-6)


def test_link_names_and_boxes(arm):
    assert arm.link_names == tuple(f"k1/{n}" for n in ("base_link", "link_1", "link_2", "link_3", "link_4", "link_5", "link_6"))
    shape, pose = arm.collision_boxes(np.zeros(6))["k1/link_2"]
    # link_2 box (-.089,-.130,-.089)->(.544,.120,.089) in its frame, whose origin is at (0.025, 0, 0.4).
    assert shape.kind == "box"
    np.testing.assert_allclose(shape.size, (0.633, 0.25, 0.178), atol=1e-9)
    np.testing.assert_allclose(pose[:3, 3], (0.025 + 0.2275, -0.005, 0.4), atol=1e-9)
    assert ("k1/link_2", "k1/link_3") in arm.adjacent_pairs


def test_base_pose_moves_everything():
    base = tf.from_xyz_rpy([1.0, 2.0, 0.1], [0.0, 0.0, np.pi / 2])
    arm = load_arm(ArmSpec("k2", DEFAULT_URDF, base))
    local = load_arm(ArmSpec("k2"))
    rng = np.random.default_rng(3)
    for _ in range(20):
        q = arm.random_q(rng)
        np.testing.assert_allclose(arm.tool_pose(q), base @ local.tool_pose(q), atol=1e-12)
        boxes, local_boxes = arm.collision_boxes(q), local.collision_boxes(q)
        for name in arm.link_names:
            np.testing.assert_allclose(boxes[name][1], base @ local_boxes[name][1], atol=1e-12)


def test_ik_round_trip_from_near_seed(arm):
    rng = np.random.default_rng(1)
    for _ in range(50):
        q_true = arm.random_q(rng)
        target = arm.tool_pose(q_true)
        res = arm.ik(target, arm.clip(q_true + rng.normal(0, 0.1, 6)), rng)
        assert res.ok, res.reason
        assert res.restarts == 0
        assert tf.poses_close(arm.tool_pose(res.q), target, 1e-4, 1e-3)
        assert arm.within_limits(res.q)


def test_ik_round_trip_from_random_restarts(arm):
    rng = np.random.default_rng(2)
    solved = 0
    for _ in range(40):
        target = arm.tool_pose(arm.random_q(rng))
        res = arm.ik(target, arm.random_q(rng), rng, IkOptions(max_restarts=20))
        if res.ok:
            solved += 1
            assert tf.poses_close(arm.tool_pose(res.q), target, 1e-4, 1e-3)
            assert arm.within_limits(res.q)
    assert solved >= 38


def test_ik_is_reproducible_with_the_same_rng_seed(arm):
    target = arm.tool_pose(np.array([0.3, -0.8, 0.9, 0.2, 0.5, -0.4]))
    a = arm.ik(target, np.zeros(6), np.random.default_rng(7))
    b = arm.ik(target, np.zeros(6), np.random.default_rng(7))
    np.testing.assert_array_equal(a.q, b.q)


def test_unreachable_target_fails_with_reason(arm):
    res = arm.ik(tf.from_xyz_rpy([3.0, 0.0, 0.5]), np.zeros(6), np.random.default_rng(0), IkOptions(max_restarts=3))
    assert not res.ok
    assert "no solution" in res.reason
    assert res.error_m > 1.0


def test_ik_solutions_are_distinct_and_valid(arm):
    rng = np.random.default_rng(5)
    target = arm.tool_pose(np.array([0.2, -1.2, 1.0, 0.3, 0.6, 0.1]))
    sols = arm.ik_solutions(target, np.zeros(6), rng, max_solutions=4, options=IkOptions(max_restarts=30))
    assert len(sols) >= 2
    for i, q in enumerate(sols):
        assert tf.poses_close(arm.tool_pose(q), target, 1e-4, 1e-3)
        for other in sols[i + 1 :]:
            assert np.max(np.abs(q - other)) >= 0.1
    rejected = arm.ik_solutions(target, np.zeros(6), rng, accept=lambda q: False)
    assert rejected == []


def test_copy_has_own_data(arm):
    other = arm.copy()
    assert other.model is arm.model and other.data is not arm.data
    np.testing.assert_allclose(other.tool_pose(np.zeros(6)), arm.tool_pose(np.zeros(6)))


def test_bad_urdf_is_a_geobdi_error():
    with pytest.raises(RobotModelError):
        arm_from_urdf_text("x", "<robot name='r'><link name='a'/></robot>")
    with pytest.raises(RobotModelError):
        load_arm(ArmSpec("x", DEFAULT_URDF.with_name("missing.urdf")))
