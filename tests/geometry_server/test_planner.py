"""plan_motion (OMPL) results, statuses, reproducibility, dense python-fcl re-check; time-parameterisation."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from geometry_server import transforms as tf
from geometry_server.collision import CollisionScene, Shape
from geometry_server.collision_fcl import FclChecker
from geometry_server.planner import (
    PlannerError,
    PlannerOptions,
    PlanStatus,
    Trajectory,
    interpolate_path,
    plan_motion,
    time_parameterise,
)
from geometry_server.robots import ArmSpec, load_arm

REPO = Path(__file__).resolve().parents[2]
K2_BASE = tf.from_xyz_rpy([1.6, 0.0, 0.0], [0.0, 0.0, np.pi])
FOLDED = np.array([0.0, -1.9, 2.3, 0.0, 0.5, 0.0])
LEFT = np.array([1.2, -1.2, 1.2, 0.0, 0.6, 0.0])
RIGHT = np.array([-1.2, -1.2, 1.2, 0.0, 0.6, 0.0])


@pytest.fixture(scope="module")
def arms():
    return load_arm(ArmSpec("k1")), load_arm(ArmSpec("k2", base_pose=K2_BASE))


@pytest.fixture(scope="module")
def walled(arms):
    """k1 with a post in front of it: swinging from LEFT to RIGHT at that height must go around."""
    sc = CollisionScene(arms)
    sc.set_arm_q("k2", FOLDED)
    sc.add_body("table", Shape.box(3.0, 2.0, 0.05), tf.from_xyz_rpy([0.8, 0.0, -0.025]))
    sc.add_body("post", Shape.box(0.1, 0.1, 0.9), tf.from_xyz_rpy([0.6, 0.0, 0.45]))
    return sc


def cluttered(arms, seed: int) -> CollisionScene:
    sc = CollisionScene(arms)
    sc.set_arm_q("k2", FOLDED)
    rng = np.random.default_rng(seed)
    sc.add_body("table", Shape.box(3.0, 2.0, 0.05), tf.from_xyz_rpy([0.8, 0.0, -0.025]))
    for i in range(19):
        ang, r = rng.uniform(-2.5, 2.5), rng.uniform(0.55, 1.0)
        sc.add_body(f"b{i}", Shape.box(*rng.uniform(0.05, 0.15, 3)), tf.from_xyz_rpy([r * np.cos(ang), r * np.sin(ang), rng.uniform(0.1, 1.0)]))
    return sc


def test_plan_goes_around_the_post(walled, arms):
    k1 = arms[0]
    valid = walled.validity_fn("k1")
    assert valid(LEFT) and valid(RIGHT)
    assert not walled.motion_valid("k1", LEFT, RIGHT, 0.02)
    opts = PlannerOptions(seed=3)
    res = plan_motion(valid, LEFT, [RIGHT], k1.lower, k1.upper, opts)
    assert res.ok, res.reason
    assert res.status is PlanStatus.SOLVED and res.goal_index == 0
    np.testing.assert_allclose(res.path[0], LEFT)
    np.testing.assert_allclose(res.path[-1], RIGHT)
    steps = np.max(np.abs(np.diff(np.array(res.path), axis=0)), axis=1)
    assert np.all(steps <= opts.interpolate_max_step_rad + 1e-9)
    assert all(k1.within_limits(q) for q in res.path)
    assert res.checks > 0 and res.planning_ms > 0
    ok, checked = FclChecker(walled).path_valid("k1", res.path, opts.resolution_rad / 4)
    assert ok and checked > len(res.path)


def test_same_seed_same_path(walled, arms):
    k1 = arms[0]
    valid = walled.validity_fn("k1")
    a = plan_motion(valid, LEFT, [RIGHT], k1.lower, k1.upper, PlannerOptions(seed=5))
    b = plan_motion(valid, LEFT, [RIGHT], k1.lower, k1.upper, PlannerOptions(seed=5))
    assert a.ok and b.ok
    assert len(a.path) == len(b.path)
    for x, y in zip(a.path, b.path):
        np.testing.assert_array_equal(x, y)


def test_every_plan_is_collision_free_at_four_times_the_resolution(arms):
    """Plans re-checked by python-fcl (a code path independent of motion_valid) at resolution / 4."""
    k1 = arms[0]
    rng = np.random.default_rng(21)
    solved = 0
    for trial in range(8):
        sc = cluttered(arms, seed=100 + trial)
        valid = sc.validity_fn("k1")
        while True:
            a, b = k1.random_q(rng), k1.random_q(rng)
            a[3:] *= 0.3  # keep the wrist moves moderate so the test stays fast
            b[3:] *= 0.3
            if valid(a) and valid(b):
                break
        goals = [b] + k1.ik_solutions(k1.tool_pose(b), b, rng, 3, accept=valid)
        opts = PlannerOptions(seed=trial, max_planning_time_s=2.0)
        res = plan_motion(valid, a, goals, k1.lower, k1.upper, opts)
        if not res.ok:
            continue
        solved += 1
        ok, _ = FclChecker(sc).path_valid("k1", res.path, opts.resolution_rad / 4)
        assert ok, f"trial {trial}: plan collides when re-checked densely"
    assert solved >= 6


def test_invalid_start_and_goals(walled, arms):
    k1 = arms[0]
    valid = walled.validity_fn("k1")
    inside_post = np.array([0.0, -0.3, 0.3, 0.0, 0.0, 0.0])
    assert not valid(inside_post)
    r = plan_motion(valid, inside_post, [RIGHT], k1.lower, k1.upper)
    assert r.status is PlanStatus.INVALID_START and "collision" in r.reason and r.path == ()
    beyond = k1.upper + 0.1
    r = plan_motion(valid, beyond, [RIGHT], k1.lower, k1.upper)
    assert r.status is PlanStatus.INVALID_START and "limits" in r.reason
    r = plan_motion(valid, LEFT, [inside_post, beyond], k1.lower, k1.upper)
    assert r.status is PlanStatus.NO_VALID_GOAL and "1 in collision, 1 outside" in r.reason
    r = plan_motion(valid, LEFT, [], k1.lower, k1.upper)
    assert r.status is PlanStatus.NO_VALID_GOAL and not r.ok


def _two_rooms(q: np.ndarray) -> bool:
    # 2-D: a wall at x = 0 with no door; the right room is unreachable from the left.
    return abs(q[0]) > 0.1


def test_timeout_when_no_path_exists_and_another_goal_is_chosen():
    lo, hi = np.array([-1.0, -1.0]), np.array([1.0, 1.0])
    opts = PlannerOptions(max_planning_time_s=0.05, resolution_rad=0.01)
    r = plan_motion(_two_rooms, np.array([-0.5, 0.0]), [np.array([0.5, 0.0])], lo, hi, opts)
    assert r.status is PlanStatus.TIMEOUT and r.path == () and "no exact path" in r.reason
    r = plan_motion(_two_rooms, np.array([-0.5, 0.0]), [np.array([0.5, 0.0]), np.array([-0.5, 0.8])], lo, hi, opts)
    assert r.ok and r.goal_index == 1


def test_straight_line_needs_no_tree(walled, arms):
    k1 = arms[0]
    q1 = LEFT + np.array([0.2, 0.0, 0.0, 0.0, 0.0, 0.0])
    r = plan_motion(walled.validity_fn("k1"), LEFT, [q1], k1.lower, k1.upper)
    assert r.ok and r.reason == "straight line"


def test_other_planners_and_bad_options(walled, arms):
    k1 = arms[0]
    r = plan_motion(walled.validity_fn("k1"), LEFT, [RIGHT], k1.lower, k1.upper, PlannerOptions(planner="RRT", try_direct=False, seed=1))
    assert r.ok, r.reason
    with pytest.raises(PlannerError):
        PlannerOptions(planner="Magic")
    with pytest.raises(PlannerError):
        PlannerOptions(max_planning_time_s=0)
    with pytest.raises(PlannerError):
        plan_motion(_two_rooms, np.zeros(3), [np.zeros(2)], np.zeros(2), np.ones(2))


def test_time_parameterisation_respects_velocity_limits(arms):
    k1 = arms[0]
    path = interpolate_path([np.zeros(6), np.array([1.0, -0.5, 0.5, 2.0, 0.0, 3.0]), np.array([0.0, 0.0, 0.0, 0.0, 1.0, 0.0])], 0.05)
    traj = time_parameterise(path, k1.vmax_rad_s)
    wp = np.array(traj.waypoints)
    dt = np.diff(traj.times_s)
    speeds = np.abs(np.diff(wp, axis=0)) / dt[:, None]
    assert np.all(speeds <= k1.vmax_rad_s * (1 + 1e-9))
    assert np.any(np.isclose(speeds, k1.vmax_rad_s).any(axis=1))  # the slowest joint runs at its limit
    slow = time_parameterise(path, k1.vmax_rad_s, speed_factor=0.5)
    assert slow.duration_s == pytest.approx(2 * traj.duration_s)
    np.testing.assert_allclose(traj.at(-1.0), path[0])
    np.testing.assert_allclose(traj.at(traj.duration_s + 1), path[-1])
    mid = 0.5 * (traj.times_s[3] + traj.times_s[4])
    np.testing.assert_allclose(traj.at(mid), 0.5 * (path[3] + path[4]))
    with pytest.raises(PlannerError):
        Trajectory((np.zeros(6),), (0.0, 1.0))


def test_no_nanobind_leak_warning_at_exit():
    code = (
        "import numpy as np\n"
        "from geometry_server.planner import plan_motion, PlannerOptions\n"
        "r = plan_motion(lambda q: abs(q[0]) > 0.1 or q[1] > 0.5, np.array([-0.5, 0.0]), [np.array([0.5, 0.0])],"
        " np.array([-1.0, -1.0]), np.array([1.0, 1.0]), PlannerOptions(try_direct=False))\n"
        "assert r.ok, r.reason\n"
    )
    env = dict(os.environ, PYTHONPATH=str(REPO))
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=60)
    assert out.returncode == 0, out.stderr
    assert "leak" not in out.stderr.lower(), out.stderr


def _thin_wall(q: np.ndarray) -> bool:
    # 2-D: a 2 cm wall at x = 0 with a door at y > 0.8; coarse motion checks step right over it.
    return not (abs(q[0]) < 0.01 and q[1] < 0.8)


def test_dense_recheck_replans_paths_that_jump_a_thin_wall():
    lo, hi = np.array([-1.0, -1.0]), np.array([1.0, 1.0])
    start, goal = np.array([-0.5, -0.5]), np.array([0.5, -0.5])
    # seed 1: the first path found steps over the wall (the seeds that do so change with the OMPL set-up)
    coarse = PlannerOptions(resolution_rad=0.1, verify_factor=4, try_direct=False, seed=1)
    r = plan_motion(_thin_wall, start, [goal], lo, hi, coarse)
    assert r.ok and "re-planned" in r.reason, r.reason
    assert all(_thin_wall(q) for q in interpolate_path(r.path, coarse.resolution_rad / 4))
    no_retry = PlannerOptions(resolution_rad=0.1, verify_factor=4, try_direct=False, seed=1, max_verify_retries=0)
    r0 = plan_motion(_thin_wall, start, [goal], lo, hi, no_retry)
    assert r0.status is PlanStatus.UNVERIFIED and r0.path == () and "re-check" in r0.reason



def test_two_threads_plan_at_once_on_their_own_scenes(walled, arms):
    import threading

    k1 = arms[0]
    results: dict[int, list] = {}

    def work(k: int) -> None:
        sc = walled.clone()
        valid = sc.validity_fn("k1")
        results[k] = [plan_motion(valid, LEFT, [RIGHT], k1.lower, k1.upper, PlannerOptions(seed=i, try_direct=False)) for i in range(3)]

    threads = [threading.Thread(target=work, args=(k,)) for k in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    ref = FclChecker(walled)
    for plans in results.values():
        for r in plans:
            assert r.ok, r.reason
            assert ref.path_valid("k1", r.path, 0.005)[0]
