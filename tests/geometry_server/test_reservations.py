"""Motions in flight and the arms beside them: a reservation is the swept volume inflated by the margin, no
coarser; an arm that stands in one is told so and waits; two arms sent home at once keep the margin."""

from __future__ import annotations

import dataclasses
import threading
import time

import coal
import numpy as np
import pytest

from geobdi.paths import DEFAULT_CELL_CONFIG
from geometry_server import abstractions as ab
from geometry_server.collision import group_sizes
from geometry_server.config import load_cell_config
from geometry_server.motion import STEP_FRACTION, RealClock, SweptVolume, dense_states, dense_steps
from geometry_server.planner import Trajectory, path_valid
from geometry_server.service import GeometryService
from geometry_server.shapes import Shape
from geometry_server.world import World

MARGIN_M = 0.02  # swept_margin_m of the default cell


def _service(speed_factor: float = 1000.0, publish_hz: float | None = None, on_world=None) -> GeometryService:
    config = load_cell_config(DEFAULT_CELL_CONFIG)
    assert config.motion.swept_margin_m == MARGIN_M
    if publish_hz is not None:  # a denser world stream, so the recorded states sample the motions finely
        config = dataclasses.replace(config, motion=dataclasses.replace(config.motion, publish_hz=publish_hz))
    return GeometryService(World.from_config(config), seed=0, speed_factor=speed_factor, clock=RealClock(),
                           on_world=on_world)


def _put(service: GeometryService, arm: str, target: str) -> None:
    """Put the arm where canMov(arm, curr, target) goes (set_q: no motion needed)."""
    r = service.handle({"kind": "int", "pred": "canMov", "args": [arm, "curr", target]})
    assert r["ok"], r["reason"]
    assert service.handle({"kind": "set_q", "arm": arm, "q": r["plan"]["waypoints"][-1]})["ok"]


def _distance(world: World, q1, q2) -> float:
    """The distance between k1 and k2 (links and carried tools) at q1, q2, with coal's exact distance."""
    g1, g2 = ab._Geometry(world, "k1"), ab._Geometry(world, "k2")
    best = np.inf
    for ga, pa in zip(g1.geoms, g1.poses(np.asarray(q1, dtype=float))):
        for gb, pb in zip(g2.geoms, g2.poses(np.asarray(q2, dtype=float))):
            d = coal.distance(ga, ab._coal_tf(pa), gb, ab._coal_tf(pb), coal.DistanceRequest(), coal.DistanceResult())
            best = min(best, float(d))
    return best


def _home_trajectory(service: GeometryService, arm: str) -> Trajectory:
    r = service.handle({"kind": "int", "pred": "canMov", "args": [arm, "curr", "home"]})
    assert r["ok"], r["reason"]
    return Trajectory(tuple(np.array(q) for q in r["plan"]["waypoints"]), tuple(r["plan"]["times"]))


def test_a_reservation_is_the_swept_volume_inflated_by_the_margin_and_no_more() -> None:
    """Probe spheres at known distances from k2's motion slot5 -> home: inside the margin they are in the
    reservation; a few millimetres beyond the margin (the old reservation reached ~5 cm) they are not."""
    service = _service()
    _put(service, "k2", "slot5")
    w = service.world
    traj = _home_trajectory(service, "k2")
    sv = SweptVolume(w, "k2", traj, MARGIN_M)
    # the real swept volume, sampled four times finer than the reservation is, in one coal tree; "closer than
    # s" is a collision with security margin s (exact in the narrow phase; the boxes are grown for the broad one)
    fine = dense_states(traj.waypoints, dense_steps(w, "k2", 0.005 / 4))
    geo = ab._Geometry(w, "k2")
    truth = coal.DynamicAABBTreeCollisionManager()
    keep = []
    for q in fine:
        for g, p in zip(geo.geoms, geo.poses(q)):
            obj = coal.CollisionObject(g, ab._coal_tf(p))
            obj.computeAABB()
            obj.getAABB().expand(0.05)
            keep.append(obj)
    truth.registerObjects(keep)
    truth.setup()
    radius = 0.002

    def closer_than(point: np.ndarray, s: float) -> bool:
        probe = coal.CollisionObject(coal.Sphere(radius), coal.Transform3s(np.eye(3), point))
        probe.computeAABB()
        cb = coal.CollisionCallBackDefault()
        cb.data.request.security_margin = s
        truth.collide(probe, cb)
        return cb.data.result.isCollision()

    # points straight out from the faces of the forearm and wrist boxes at three instants of the motion
    checked = {"in": 0, "out": 0}
    for t in np.linspace(0.2, 0.8, 3) * traj.duration_s:
        boxes = w.arms["k2"].collision_boxes(traj.at(t))
        for link in ("k2/link_3", "k2/link_4", "k2/link_5"):
            shape, pose = boxes[link]
            for axis in range(3):
                for sign in (1.0, -1.0):
                    normal = pose[:3, axis] * sign
                    face = pose[:3, 3] + normal * shape.size[axis] / 2
                    for offset in (0.012, 0.03, 0.04):
                        point = face + normal * (offset + radius)
                        hit = sv.hits([("probe", Shape("sphere", (radius,)), _at(point))])
                        if closer_than(point, MARGIN_M - 0.001):
                            assert hit, f"{point} is inside the margin of the motion, but not in its reservation"
                            checked["in"] += 1
                        elif not closer_than(point, MARGIN_M * (1 + STEP_FRACTION) + 0.001):
                            assert not hit, f"{point} is beyond margin + {STEP_FRACTION:g} margin of the motion, yet reserved"
                            checked["out"] += 1
    assert checked["in"] >= 10 and checked["out"] >= 10, checked


def _at(point: np.ndarray) -> np.ndarray:
    pose = np.eye(4)
    pose[:3, 3] = point
    return pose


@pytest.mark.parametrize("k1_over", ["gr1", "gr3"])
def test_an_arm_beside_a_motion_is_not_in_its_reservation(k1_over: str) -> None:
    """The issue's case: k1 over gr1 (gr3), 5 cm from k2 over slot5; k2 moving home. k1 stands clear of the
    motion, so INT does not call it "in collision where it stands" (it was: reason `[]`, Φ⊥ ~reachable)."""
    service = _service()
    _put(service, "k1", k1_over)
    _put(service, "k2", "slot5")
    w = service.world
    assert _distance(w, w.arm_q("k1"), w.arm_q("k2")) > 0.045
    with w.lock:  # k2 "in flight" home: its reservation in force, without the motion
        service._reservations["k2"] = SweptVolume(w, "k2", _home_trajectory(service, "k2"), MARGIN_M)
    r = service.handle({"kind": "int", "pred": "canMov", "args": ["k1", "curr", "home"]})
    assert "where it stands" not in r["reason"], r["reason"]
    assert r["ok"] or "obsAll(k2,canMov,k1,home)[moving]" in r["facts"], (r["facts"], r["reason"])
    assert r["phi"] == (["reachable(k1,home)"] if r["ok"] else [])


def test_a_start_in_a_reservation_names_the_moving_arm_and_act_waits_for_it() -> None:
    """k1 over gr2 stands 1.2 cm from k2 over slot5, so inside the reservation of k2's motion home: INT says
    so (a fact naming k2, no Φ⊥), and act waits for that motion to end, then plans again."""
    service = _service(speed_factor=1.0)
    _put(service, "k1", "gr2")
    _put(service, "k2", "slot5")
    replies: dict = {}
    mover = threading.Thread(target=lambda: replies.update(
        k2=service.handle({"kind": "act", "pred": "canMov", "args": ["k2", "curr", "home"]})))
    mover.start()
    try:
        deadline = time.monotonic() + 30
        while "k2" not in service.reservations():
            assert time.monotonic() < deadline and "k2" not in replies, replies.get("k2")
            time.sleep(0.002)
        r = service.handle({"kind": "int", "pred": "canMov", "args": ["k1", "curr", "home"]})
        assert "k2" in service.reservations(), "k2's motion ended before the question: make it slower"
        assert not r["ok"] and r["facts"] == ["obsAll(k2,canMov,k1,home)[moving]"], r
        assert "k2's motion in flight" in r["reason"] and "[]" not in r["reason"]
        assert r["phi"] == []  # nothing lasting about reachability
        act = service.handle({"kind": "act", "pred": "canMov", "args": ["k1", "curr", "home"]})
    finally:
        mover.join(60)
    assert replies["k2"]["ok"], replies["k2"]["reason"]
    assert act["ok"], act["reason"]
    assert act["waited_s"] > 0 and act["facts"][0] == "at(k1,home)"


NEIGHBOURS = [
    ("gr1", "slot5"), ("gr3", "slot5"), ("gr2", "slot6"), ("gr2", "gr4"),  # diagonal: ~5 cm apart at rest
    ("gr2", "slot5"), ("gr1", "slot6"), ("gr3", "gr4"),  # straight across the rack: closer than the margin
]


def test_both_arms_sent_home_at_once_from_neighbouring_slots_keep_the_margin() -> None:
    """Many times, both arms at once (k2 0 or 20 ms later): both get home, and no recorded joint state
    brings them closer than the margin, or, for arms that rest closer than that, than they rested."""
    states: list[dict] = []
    service = _service(speed_factor=4.0, publish_hz=200.0, on_world=states.append)
    w = service.world
    step_m = STEP_FRACTION * MARGIN_M
    runs = 0
    for k1_over, k2_over in NEIGHBOURS:
        for stagger_s in (0.0, 0.02):
            for arm in ("k1", "k2"):
                assert service.handle({"kind": "set_q", "arm": arm, "q": "home"})["ok"]
            _put(service, "k1", k1_over)
            _put(service, "k2", k2_over)
            rest_m = _distance(w, w.arm_q("k1"), w.arm_q("k2"))
            states.clear()
            replies: dict = {}
            start = threading.Barrier(2)

            def home(arm: str, delay_s: float) -> None:
                start.wait()
                time.sleep(delay_s)
                replies[arm] = service.handle({"kind": "act", "pred": "canMov", "args": [arm, "curr", "home"]})

            threads = [threading.Thread(target=home, args=("k1", 0.0)), threading.Thread(target=home, args=("k2", stagger_s))]
            for t in threads:
                t.start()
            for t in threads:
                t.join(60)
            case = f"k1 over {k1_over}, k2 over {k2_over}, k2 {stagger_s * 1e3:.0f} ms later"
            for arm in ("k1", "k2"):
                assert replies[arm]["ok"], (case, arm, replies[arm]["reason"], replies[arm]["facts"])
                assert replies[arm]["facts"][0] == f"at({arm},home)"
            assert len(states) >= 10, case
            # k2 may have to wait for k1 (or k1 for k2); a start beside a motion keeps its own distance
            floor = MARGIN_M if rest_m >= MARGIN_M else rest_m - step_m / 2 - 1e-4
            closest = min(_distance(w, st["joints"]["k1"], st["joints"]["k2"]) for st in states)
            assert closest >= floor, f"{case}: {closest * 1e3:.1f} mm apart (rested {rest_m * 1e3:.1f} mm apart)"
            runs += 1
    assert runs == 14


def _sample_tree(world: World, arm: str, states, security_m: float) -> coal.DynamicAABBTreeCollisionManager:
    """The arm's shapes at `states` in one coal tree, posed independently of the reservation's code (its own
    forward kinematics, abstractions._Geometry), boxes grown for `security_m`: the exact reference."""
    geo = ab._Geometry(world, arm)
    tree = coal.DynamicAABBTreeCollisionManager()
    keep = []
    for q in states:
        for g, p in zip(geo.geoms, geo.poses(np.asarray(q, dtype=float))):
            obj = coal.CollisionObject(g, ab._coal_tf(p))
            obj.computeAABB()
            obj.getAABB().expand(security_m)
            keep.append(obj)
    tree.registerObjects(keep)
    tree.setup()
    tree.keep = keep  # the objects live as long as the tree
    return tree


def _closer_than(tree, point: np.ndarray, radius: float, security_m: float) -> bool:
    probe = coal.CollisionObject(coal.Sphere(radius), coal.Transform3s(np.eye(3), point))
    probe.computeAABB()
    cb = coal.CollisionCallBackDefault()
    cb.data.request.security_margin = security_m
    tree.collide(probe, cb)
    return cb.data.result.isCollision()


def test_the_stages_of_a_reservation_decide_as_its_samples_do() -> None:
    """The chunk boxes and the sections are a broad phase only: for probes all around k2's motion slot5 -> home,
    at distances around the margin, the reservation answers exactly what its sampled shapes alone answer; the
    part ahead of an instant (`ahead`) answers what the samples from the one the arm has last passed answer,
    or what the whole does, never less, and the part the arm has left behind stops counting."""
    service = _service()
    _put(service, "k2", "slot5")
    w = service.world
    traj = _home_trajectory(service, "k2")
    sv = SweptVolume(w, "k2", traj, MARGIN_M, dense_steps(w, "k2", service._fine_rad()))
    first, sections = sv.stages
    assert first is not None and len(sections) >= 3 and all(s.coarse is not None for s in sections)
    security = sv.security_m
    whole = _sample_tree(w, "k2", sv.samples, security)
    t_mid = traj.duration_s * 0.7
    i_mid = int(np.searchsorted(sv.sample_times, t_mid, side="right")) - 1
    ahead = sv.ahead(t_mid)
    assert ahead.origin is sv and ahead._from > 0 and sv.ahead(None) is sv and sv.ahead(0.0) is sv
    still = _sample_tree(w, "k2", sv.samples[i_mid:], security)
    rng = np.random.default_rng(3)
    radius = 0.002
    counts = {"in": 0, "out": 0, "left behind": 0}
    for k in rng.integers(0, len(sv.samples), 60):
        boxes = w.arms["k2"].collision_boxes(sv.samples[k])
        for link in ("k2/link_2", "k2/link_3", "k2/link_4", "k2/link_6"):
            shape, pose = boxes[link]
            for _ in range(3):
                direction = rng.normal(size=3)
                direction /= np.linalg.norm(direction)
                point = pose[:3, 3] + direction * (np.linalg.norm(shape.size) / 2 + rng.uniform(0.0, 0.08))
                probe = [("probe", Shape("sphere", (radius,)), _at(point))]
                truth = _closer_than(whole, point, radius, security)
                assert sv.hits(probe) == truth, f"{point}: the stages say {not truth}, the samples {truth}"
                counts["in" if truth else "out"] += 1
                hit_ahead = ahead.hits(probe)
                if _closer_than(still, point, radius, security):
                    assert hit_ahead, f"{point} is by the motion still ahead of k2, yet not in force"
                assert not hit_ahead or truth
                counts["left behind"] += truth and not hit_ahead
    assert counts["in"] >= 50 and counts["out"] >= 50 and counts["left behind"] >= 5, counts


def test_an_arm_in_its_motion_is_always_inside_the_part_of_its_reservation_in_force() -> None:
    """What INT keeps out of while k2 moves (GeometryService._in_force) shrinks as k2 goes on, and always holds
    k2 where it is: sampled at every world message of its motion home."""
    service = _service(speed_factor=1.0)
    _put(service, "k2", "slot5")
    w = service.world
    seen: list[int] = []
    replies: dict = {}
    mover = threading.Thread(target=lambda: replies.update(
        k2=service.handle({"kind": "act", "pred": "canMov", "args": ["k2", "curr", "home"]})))
    mover.start()
    try:
        deadline = time.monotonic() + 30
        while "k2" not in replies:
            assert time.monotonic() < deadline
            with w.lock:
                views = service._in_force()
                if views:
                    assert views[0].hits_arm(w, "k2", w.arm_q("k2")), "k2 outside the part of its reservation in force"
                    seen.append(views[0]._from)
            time.sleep(0.002)
    finally:
        mover.join(60)
    assert replies["k2"]["ok"], replies["k2"]["reason"]
    assert len(seen) >= 10 and seen == sorted(seen) and seen[-1] >= 2, seen


def test_path_clear_decides_as_every_state_checked_in_turn() -> None:
    """One coarse-to-fine pass over the cell's states and the volumes' (CollisionScene.path_clear) answers what
    checking every state in turn answers: path_valid at the planner's fine resolution, then every state at the
    volume's density against its sampled shapes, for k2 in flight and for k2 at rest."""
    service = _service()
    _put(service, "k2", "slot5")
    w = service.world
    traj = _home_trajectory(service, "k2")
    fine = service._fine_rad()
    moving = SweptVolume(w, "k2", traj, MARGIN_M, dense_steps(w, "k2", fine))
    resting = SweptVolume.at_rest(w, "k2", MARGIN_M)
    assert (moving.step_scale, resting.step_scale, resting.with_security(0.01).step_scale) == (1.0, 2.0, 1.0)
    steps = dense_steps(w, "k1", fine)
    valid = w.scene.validity_fn("k1")
    geo = ab._Geometry(w, "k1")
    rng = np.random.default_rng(5)
    q0 = w.arm_q("k1")
    outcomes = set()
    for volume in (moving, resting):
        ref = _sample_tree(w, "k2", volume.samples, volume.security_m)
        cb = coal.CollisionCallBackDefault()
        cb.data.request.security_margin = volume.security_m

        def clear(q: np.ndarray) -> bool:
            for g, p in zip(geo.geoms[1:], geo.poses(q)[1:]):  # k1's moving bodies (not its base)
                obj = coal.CollisionObject(g, ab._coal_tf(p))
                obj.computeAABB()
                cb.data.clear()
                ref.collide(obj, cb)
                if cb.data.result.isCollision():
                    return False
            return True

        for _ in range(12):
            goal = q0 + rng.uniform(-0.6, 0.6, 6)
            path = [q0 + (goal - q0) * u for u in np.linspace(0.0, 1.0, 9)]
            states = []
            for a, b in zip(path, path[1:]):
                n = int(steps.counts(np.array([b - a]), volume.step_scale)[0])
                states += [a + (b - a) * (i / n) for i in range(1, n + 1)]
            expected = path_valid(valid, path, fine) and clear(path[0]) and all(clear(q) for q in states)
            got = w.scene.path_clear("k1", path, [volume], steps, is_valid=valid, resolution_rad=fine)
            assert got == expected, (volume.moving, goal)
            outcomes.add((volume.moving, got))
    assert len(outcomes) == 4, outcomes  # clear and blocked paths, beside k2 in flight and at rest


def test_int_takes_its_snapshot_over_while_only_a_moving_arm_moved() -> None:
    """k1's INT reuses its snapshot while only k2, in its reserved motion, has moved (with k2 where it is now,
    in the snapshot's collision scene too), and takes a new one once anything else changed."""
    service = _service()
    _put(service, "k2", "slot5")
    w = service.world
    traj = _home_trajectory(service, "k2")
    with w.lock:
        service._reservations["k2"] = SweptVolume(w, "k2", traj, MARGIN_M)
    ask = {"kind": "int", "pred": "canMov", "args": ["k1", "curr", "gr1"]}
    service.handle(ask)
    snap = service._snapshots["k1"][1]
    with w.lock:
        w.set_arm_q("k2", traj.at(traj.duration_s / 2), in_reservation=True)
    service.handle(ask)
    assert service._snapshots["k1"][1] is snap
    assert np.array_equal(snap.arm_q("k2"), w.arm_q("k2")) and snap.version == w.version
    for link in w.arms["k2"].link_names:
        assert np.allclose(snap.scene.body_pose(link), w.scene.body_pose(link), atol=1e-12)
    with w.lock:
        del service._reservations["k2"]
    assert service.handle({"kind": "set_q", "arm": "k2", "q": "home"})["ok"]
    service.handle(ask)
    assert service._snapshots["k1"][1] is not snap


def test_posed_frames_agree_with_pinocchio_with_a_tool_on_the_flange() -> None:
    """The swept volumes' forward kinematics (numpy, all states at once) puts every body, the tool k1 carries
    included, where pinocchio does."""
    import pinocchio as pin

    w = _service().world
    states = np.random.default_rng(2).uniform(-2.5, 2.5, (20, 6))
    posed = w.scene.posed_frames("k1", states)
    chk = w.scene._checker("k1", frozenset())
    assert "gr5" in posed.names and posed.rot.shape == (20, len(posed.names), 3, 3)
    data, gdata = chk.model.createData(), chk.gself.createData()
    for k, q in enumerate(states):
        pin.updateGeometryPlacements(chk.model, data, chk.gself, gdata, q)
        for b, m in enumerate(gdata.oMg):
            assert np.allclose(m.rotation, posed.rot[k, b], atol=1e-9)
            assert np.allclose(m.translation, posed.pos[k, b], atol=1e-9)


def test_a_group_of_states_stays_within_reach_of_its_middle_state() -> None:
    """path_clear clears a group of states at one check of its middle state against the volume grown by reach:
    every state of every group (as path_clear cuts them) lies within reach of that middle state, whatever the
    steps and the travel of the segment."""
    rng = np.random.default_rng(11)
    n = [int(x) for x in rng.integers(1, 60, 200)]
    travel = [float(x) for x in rng.choice([0.0, 1e-4, 0.003, 0.02, 0.19, 0.5], 200)]
    reach = 0.02
    sizes = group_sizes(n, travel, reach)
    for n_k, t, size in zip(n, travel, sizes):
        assert 1 <= size <= n_k
        for first in range(1, n_k + 1, size):
            last = min(first + size - 1, n_k)
            mid = (first + last) // 2
            assert max(mid - first, last - mid) * t / n_k <= reach + 1e-15, (n_k, t, size)
    assert max(sizes) > 1  # groups do form where the arm moves little per step
