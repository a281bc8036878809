"""CollisionScene: world, other arm, attachments, allowed contacts, ignore sets, motions, and the fcl cross-check."""

from __future__ import annotations

import numpy as np
import pytest

from geometry_server import transforms as tf
from geometry_server.collision import CollisionScene, SceneError, Shape, motion_steps
from geometry_server.collision_fcl import FclChecker
from geometry_server.robots import ArmSpec, load_arm
from geometry_server.shapes import ShapeError

K2_BASE = tf.from_xyz_rpy([1.6, 0.0, 0.0], [0.0, 0.0, np.pi])
FOLDED = np.array([0.0, -1.9, 2.3, 0.0, 0.5, 0.0])  # arm pulled in over its base


@pytest.fixture(scope="module")
def arms():
    return load_arm(ArmSpec("k1")), load_arm(ArmSpec("k2", base_pose=K2_BASE))


@pytest.fixture()
def scene(arms):
    sc = CollisionScene(arms)
    sc.add_body("table", Shape.box(3.0, 2.0, 0.05), tf.from_xyz_rpy([0.8, 0.0, -0.025]))
    return sc


def cell(arms, n_boxes: int = 19, seed: int = 0) -> CollisionScene:
    sc = CollisionScene(arms)
    rng = np.random.default_rng(seed)
    sc.add_body("table", Shape.box(3.0, 2.0, 0.05), tf.from_xyz_rpy([0.8, 0.0, -0.025]))
    for i in range(n_boxes):
        ang, r = rng.uniform(0, 2 * np.pi), rng.uniform(0.7, 1.2)
        sc.add_body(f"box{i}", Shape.box(*rng.uniform(0.05, 0.2, 3)), tf.from_xyz_rpy([0.8 + r * np.cos(ang), r * np.sin(ang), rng.uniform(0.1, 1.2)]))
    return sc


def test_shapes_validate_and_measure():
    assert Shape.box(1, 2, 3).volume_m3() == pytest.approx(6.0)
    assert Shape.cylinder(0.1, 2).volume_m3() == pytest.approx(np.pi * 0.02)
    assert Shape.sphere(1).volume_m3() == pytest.approx(4 / 3 * np.pi)
    with pytest.raises(ShapeError):
        Shape("cone", (1, 2))
    with pytest.raises(ShapeError):
        Shape("box", (1, 2))
    with pytest.raises(ShapeError):
        Shape("sphere", (-1,))


def test_arm_at_zero_is_free_and_base_on_table_is_not_a_collision(scene):
    scene.set_arm_q("k2", FOLDED)
    assert scene.is_valid("k1", np.zeros(6))
    assert scene.colliding_pairs("k1", np.zeros(6)) == []


def test_obstacle_at_tool_collides_and_ignore_removes_it(scene):
    scene.set_arm_q("k2", FOLDED)
    scene.add_body("block", Shape.box(0.1, 0.1, 0.1), tf.from_xyz_rpy([0.95, 0.0, 0.435]))
    assert not scene.is_valid("k1", np.zeros(6))
    assert ("k1/link_6", "block") in scene.colliding_pairs("k1", np.zeros(6))
    assert scene.is_valid("k1", np.zeros(6), frozenset({"block"}))
    assert scene.colliding_pairs("k1", np.zeros(6), frozenset({"block"})) == []
    # Unknown names in ignore are absent already.
    assert not scene.is_valid("k1", np.zeros(6), frozenset({"nothing"}))


def test_other_arm_at_its_current_configuration(scene):
    # Both arms stretched towards each other: 0.98 m + 0.98 m > 1.6 m apart.
    scene.set_arm_q("k2", np.zeros(6))
    pairs = scene.colliding_pairs("k1", np.zeros(6))
    assert pairs and all(b.startswith("k2/") for _, b in pairs)
    assert not scene.is_valid("k1", np.zeros(6))
    assert scene.is_valid("k1", np.zeros(6), frozenset({"k2"}))  # an arm name stands for all its bodies
    scene.set_arm_q("k2", FOLDED)  # a cached checker must see the other arm move
    assert scene.is_valid("k1", np.zeros(6))
    np.testing.assert_allclose(scene.arm_q("k2"), FOLDED)


def test_moving_a_body_updates_cached_checkers(scene):
    scene.set_arm_q("k2", FOLDED)
    scene.add_body("block", Shape.sphere(0.05), tf.from_xyz_rpy([0.0, 1.5, 1.0]))
    assert scene.is_valid("k1", np.zeros(6))
    scene.set_body_pose("block", tf.from_xyz_rpy([0.7, 0.0, 0.4]))
    assert not scene.is_valid("k1", np.zeros(6))
    np.testing.assert_allclose(scene.body_pose("block")[:3, 3], [0.7, 0.0, 0.4])
    scene.remove_body("block")
    assert scene.is_valid("k1", np.zeros(6))


def test_self_collision_skips_adjacent_links_but_not_others(scene, arms):
    scene.set_arm_q("k2", FOLDED)
    k1 = arms[0]
    assert frozenset(("k1/link_1", "k1/link_2")) in k1.self_collision_excluded
    rng = np.random.default_rng(8)
    self_hits = set()
    for _ in range(400):
        q = k1.random_q(rng)
        for a, b in scene.colliding_pairs("k1", q):
            if b.startswith("k1/"):
                self_hits.add(frozenset((a, b)))
                assert not scene.is_valid("k1", q)
    assert self_hits, "random configurations never self-collided"
    assert not self_hits & k1.self_collision_excluded
    assert frozenset(("k1/base_link", "k1/link_2")) in self_hits  # upper arm swung down into the base


def test_attached_tool_follows_the_flange_and_touches_it_allowed(scene):
    scene.set_arm_q("k2", FOLDED)
    # A 20 cm cylinder whose base sits on the flange face (tool0 z is the flange normal).
    scene.add_body("gr1", Shape.cylinder(0.04, 0.2), tf.from_xyz_rpy([5.0, 5.0, 0.0]))
    scene.attach("gr1", "k1", tf.from_xyz_rpy([0.0, 0.0, 0.1]))
    assert scene.attachment("gr1")[0] == "k1"
    assert scene.arm_bodies("k1")[-1] == "gr1"
    np.testing.assert_allclose(scene.body_pose("gr1")[:3, 3], [1.08, 0.0, 0.435], atol=1e-9)
    assert scene.is_allowed("gr1", "k1/link_6")
    assert scene.is_valid("k1", np.zeros(6))
    # The tool now reaches an obstacle the bare arm would miss.
    scene.add_body("block", Shape.box(0.05, 0.2, 0.2), tf.from_xyz_rpy([1.15, 0.0, 0.435]))
    assert ("gr1", "block") in scene.colliding_pairs("k1", np.zeros(6))
    assert not scene.is_valid("k1", np.zeros(6))
    assert scene.is_valid("k1", np.zeros(6), frozenset({"gr1"}))
    # Seen from k2, gr1 is an obstacle where k1 holds it.
    scene.set_body_pose("block", tf.from_xyz_rpy([3.0, 3.0, 3.0]))
    k2 = scene.arm("k2")
    down = tf.from_xyz_rpy([1.08, 0.0, 0.47], [np.pi, 0.0, 0.0])  # k2's flange pressed onto gr1 from above
    res = k2.ik(down, FOLDED, np.random.default_rng(0))
    assert res.ok, res.reason
    assert "gr1" in {b for _, b in scene.colliding_pairs("k2", res.q)}
    assert scene.is_valid("k2", res.q, frozenset({"gr1", "k1"})) or any(
        b.startswith("k2/") for _, b in scene.colliding_pairs("k2", res.q, frozenset({"gr1", "k1"}))
    )
    # Detach: it stays where it is and no longer follows k1.
    scene.set_arm_q("k1", np.array([0.5, -1.0, 0.8, 0.0, 0.3, 0.0]))
    where = scene.body_pose("gr1")
    scene.detach("gr1")
    assert scene.attachment("gr1") is None and not scene.is_allowed("gr1", "k1/link_6")
    scene.set_arm_q("k1", np.zeros(6))
    np.testing.assert_allclose(scene.body_pose("gr1"), where)


def test_allowed_contact_does_not_mask_other_contacts(scene):
    scene.set_arm_q("k2", FOLDED)
    # A part held in the gripper, sitting in its fixture at the moment of the grasp.
    scene.add_body("gr1", Shape.box(0.06, 0.06, 0.1), tf.from_xyz_rpy([5.0, 5.0, 5.0]))
    scene.attach("gr1", "k1", tf.from_xyz_rpy([0.0, 0.0, 0.05]))
    scene.add_body("part", Shape.box(0.04, 0.04, 0.04), tf.from_xyz_rpy([5.0, 5.0, 5.0]))
    scene.attach("part", "k1", tf.from_xyz_rpy([0.0, 0.0, 0.12]))
    scene.add_body("fixture", Shape.box(0.1, 0.1, 0.1), tf.from_xyz_rpy([0.98 + 0.12 + 0.06, 0.0, 0.435]))
    assert ("part", "fixture") in scene.colliding_pairs("k1", np.zeros(6))
    assert ("gr1", "part") in scene.colliding_pairs("k1", np.zeros(6))
    scene.allow("part", "fixture")
    scene.allow("gr1", "part")
    assert scene.is_valid("k1", np.zeros(6))
    assert scene.colliding_pairs("k1", np.zeros(6)) == []
    # The fixture still blocks the links and the gripper (it left the tree for pairwise checks).
    scene.set_body_pose("fixture", tf.from_xyz_rpy([0.98 + 0.03, 0.0, 0.435]))
    assert ("gr1", "fixture") in scene.colliding_pairs("k1", np.zeros(6))
    assert not scene.is_valid("k1", np.zeros(6))
    scene.disallow("gr1", "part")
    assert ("gr1", "part") in scene.colliding_pairs("k1", np.zeros(6))


def test_motion_valid_at_resolution(scene):
    scene.set_arm_q("k2", FOLDED)
    q0 = np.array([-1.0, -0.5, 0.5, 0.0, 0.0, 0.0])
    q1 = np.array([1.0, -0.5, 0.5, 0.0, 0.0, 0.0])
    assert scene.motion_valid("k1", q0, q1, 0.02)
    scene.add_body("post", Shape.box(0.04, 0.04, 1.2), tf.from_xyz_rpy([0.8, 0.0, 0.6]))
    assert scene.is_valid("k1", q0) and scene.is_valid("k1", q1)
    assert not scene.motion_valid("k1", q0, q1, 0.02)
    assert scene.motion_valid("k1", q0, q1, 0.02, frozenset({"post"}))
    assert motion_steps(q0, q1, 0.02) == 100


def test_errors_name_the_body(scene):
    with pytest.raises(SceneError, match="nope"):
        scene.body_pose("nope")
    with pytest.raises(SceneError):
        scene.add_body("table", Shape.sphere(0.1), np.eye(4))
    with pytest.raises(SceneError):
        scene.add_body("k1/extra", Shape.sphere(0.1), np.eye(4))
    with pytest.raises(SceneError):
        scene.set_body_pose("k1/link_2", np.eye(4))
    with pytest.raises(SceneError):
        scene.detach("table")
    with pytest.raises(SceneError):
        scene.arm_q("k9")


def _decorate(sc: CollisionScene) -> None:
    sc.add_body("gr1", Shape.cylinder(0.04, 0.16), np.eye(4))
    sc.attach("gr1", "k1", tf.from_xyz_rpy([0.0, 0.0, 0.08]))
    sc.add_body("gr2", Shape.box(0.08, 0.08, 0.12), np.eye(4))
    sc.attach("gr2", "k2", tf.from_xyz_rpy([0.0, 0.0, 0.06]))
    sc.add_body("part", Shape.sphere(0.03), np.eye(4))
    sc.attach("part", "k1", tf.from_xyz_rpy([0.0, 0.0, 0.18]))
    sc.allow("gr1", "part")
    sc.add_body("fixture", Shape.box(0.2, 0.2, 0.1), tf.from_xyz_rpy([0.9, 0.3, 0.5]))
    sc.allow("part", "fixture")
    sc.set_arm_q("k2", np.array([0.3, -1.3, 1.1, 0.2, 0.4, 0.0]))


def test_coal_and_fcl_agree_on_random_configurations(arms):
    sc = cell(arms)
    _decorate(sc)
    ref = FclChecker(sc)
    rng = np.random.default_rng(11)
    valid = 0
    for k in range(600):
        q = arms[0].random_q(rng)
        ignore = frozenset() if k % 3 else frozenset({"box3", "k2", "gr1"})
        coal_pairs = sc.colliding_pairs("k1", q, ignore)
        assert coal_pairs == ref.colliding_pairs("k1", q, ignore), q
        ok = sc.is_valid("k1", q, ignore)
        assert ok == (not coal_pairs)
        valid += ok
    assert 60 < valid < 540  # the sample exercised both answers


def test_clone_is_independent(arms):
    sc = cell(arms)
    _decorate(sc)
    twin = sc.clone()
    rng = np.random.default_rng(4)
    for _ in range(100):
        q = arms[0].random_q(rng)
        assert sc.colliding_pairs("k1", q) == twin.colliding_pairs("k1", q)
    twin.add_body("wall", Shape.box(0.1, 3.0, 3.0), tf.from_xyz_rpy([0.5, 0.0, 1.0]))
    assert not twin.is_valid("k1", np.zeros(6))
    assert not sc.has_body("wall")
    np.testing.assert_allclose(twin.arm_q("k2"), sc.arm_q("k2"))
    assert twin.attachment("gr1")[0] == "k1" and twin.is_allowed("part", "fixture")


def test_ignore_sets_are_built_once_and_reused(arms, monkeypatch):
    import geometry_server.collision as collision

    sc = cell(arms)
    builds = []
    real = collision._ArmChecker.__init__

    def counting(self, *a, **k):
        builds.append(1)
        real(self, *a, **k)

    monkeypatch.setattr(collision._ArmChecker, "__init__", counting)
    rng = np.random.default_rng(0)
    qs = [arms[0].random_q(rng) for _ in range(50)]
    without = frozenset({"box1", "box2"})
    for q in qs:
        sc.is_valid("k1", q)
        sc.is_valid("k1", q, without)
        sc.is_valid("k1", q, {"box1", "box2"})  # a plain set works too and hits the same checker
    assert len(builds) == 2
    sc.set_arm_q("k2", FOLDED)  # pose changes update the trees in place
    sc.is_valid("k1", qs[0], without)
    assert len(builds) == 2
    sc.add_body("new", Shape.sphere(0.05), tf.from_xyz_rpy([3.0, 3.0, 3.0]))  # structure changes rebuild
    sc.is_valid("k1", qs[0], without)
    assert len(builds) == 3


def test_clones_answer_the_same_from_two_threads(arms):
    import threading

    sc = cell(arms)
    _decorate(sc)
    rng = np.random.default_rng(9)
    qs = [arms[0].random_q(rng) for _ in range(300)]
    expected = [sc.is_valid("k1", q) for q in qs]
    answers: dict[int, list[bool]] = {}

    def work(k: int, scene: CollisionScene) -> None:
        answers[k] = [scene.is_valid("k1", q) for q in qs]

    threads = [threading.Thread(target=work, args=(k, sc.clone())) for k in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert answers[0] == expected and answers[1] == expected
