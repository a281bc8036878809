"""exec() in simulated time: world callback rate, carried bodies, swept-volume reservations and two arms moving at once."""

from __future__ import annotations

import threading

import numpy as np
import pytest

from geometry_server import abstractions as ab
from geometry_server.motion import FakeClock, RealClock, SweptVolume, arm_geometry, run_motion
from geometry_server.planner import Trajectory
from geometry_server.service import GeometryService
from geometry_server.transforms import invert


def test_run_motion_reports_at_least_20_hz_and_carries_the_tool() -> None:
    service = GeometryService.from_config(None, seed=0)
    w = service.world
    r = service.handle({"kind": "int", "pred": "canMov", "args": ["k1", "curr", "slot5"]})
    traj = Trajectory(tuple(np.array(q) for q in r["plan"]["waypoints"]), tuple(r["plan"]["times"]))
    clock = FakeClock(100.0)
    seen: list[tuple[float, dict]] = []
    rel0 = invert(w.arms["k1"].tool_pose(w.arm_q("k1"))) @ w.pose_of("gr5")

    def on_world(state: dict) -> None:
        seen.append((clock.now_s(), state))
        q = np.array(state["joints"]["k1"])
        # the gripper's reported pose follows the flange
        rel = invert(w.arms["k1"].tool_pose(q)) @ w.pose_of("gr5")
        assert np.allclose(rel, rel0, atol=1e-9)
        assert np.allclose(state["bodies"]["gr5"][:3], w.pose_of("gr5")[:3, 3])

    rec = run_motion(w, "k1", traj, clock=clock, speed_factor=0.5, publish_hz=25, on_world=on_world)
    assert rec.duration_s == pytest.approx(traj.duration_s)
    assert rec.wall_s == pytest.approx(traj.duration_s / 0.5)  # half speed: twice as long on the clock
    gaps = np.diff([t for t, _ in seen])
    assert len(seen) >= 2 and np.all(gaps <= 1 / 20 + 1e-9)
    assert np.allclose(seen[-1][1]["joints"]["k1"], traj.waypoints[-1])
    assert np.allclose(w.arm_q("k1"), traj.waypoints[-1])


def test_swept_volume_contains_the_whole_motion() -> None:
    service = GeometryService.from_config(None, seed=0)
    w = service.world
    r = service.handle({"kind": "int", "pred": "canMov", "args": ["k1", "curr", "gr1"]})
    traj = Trajectory(tuple(np.array(q) for q in r["plan"]["waypoints"]), tuple(r["plan"]["times"]))
    sv = SweptVolume(w, "k1", traj, margin_m=0.02)
    for t in np.linspace(0, traj.duration_s, 97):
        assert sv.hits(arm_geometry(w, "k1", traj.at(t)))
    far = [("probe", w.bodies["gr6"].shape, w.pose_of("gr6"))]  # k2's tool, at home, far away
    assert not sv.hits(far)


def test_a_reservation_blocks_plans_through_the_motion_in_flight(monkeypatch) -> None:
    service = GeometryService.from_config(None, seed=0)
    r = service.handle({"kind": "int", "pred": "canMov", "args": ["k1", "curr", "gr1"]})
    traj = Trajectory(tuple(np.array(q) for q in r["plan"]["waypoints"]), tuple(r["plan"]["times"]))
    # k1 "in flight" to slot 1 (reservation without moving): k2 may not go there, but may go elsewhere
    with service.world.lock:
        service._reservations["k1"] = SweptVolume(service.world, "k1", traj, service.config.motion.swept_margin_m)
    r2 = service.handle({"kind": "int", "pred": "canMov", "args": ["k2", "curr", "gr1"]})
    # the motion in flight is named as what is in the way; no lasting Φ⊥ (it may hold when the motion ends)
    assert not r2["ok"] and "obsAll(k1,canMov,k2,gr1)[moving]" in r2["facts"] and r2["phi"] == []
    assert service.handle({"kind": "int", "pred": "canMov", "args": ["k2", "curr", "gr4"]})["ok"]
    # a body may not be dropped into it either (the request waits, then gives up; here: short timeout)
    import geometry_server.changes as changes

    monkeypatch.setattr(changes, "WAIT_TIMEOUT_S", 0.2)
    bad = service.handle({"kind": "add_body", "name": "crate", "symbol": "crate", "shape": "box",
                          "size": [0.1, 0.1, 0.1], "pose": [-0.15, -0.075, 0.7, 0, 0, 0]})
    assert not bad["ok"] and "in the path of k1's motion" in bad["error"]
    assert "crate" not in service.world.symbols()


def _touching(service: GeometryService, q1: np.ndarray, q2: np.ndarray) -> tuple[str, str] | None:
    w = service.world
    g1, g2 = ab._Geometry(w, "k1"), ab._Geometry(w, "k2")
    return ab._first_contact(g1, g1.poses(q1), g2, g2.poses(q2))


@pytest.mark.parametrize(
    ("k1_target", "k2_target", "together"),
    [
        ("gr1", "slot5", True),  # slots 1 and 5 are diagonal neighbours across the rack: both move at once
        ("gr1", "slot6", False),  # k1's path sweeps where k2 would go: k2's act waits for k1's motion to end
    ],
)
def test_two_arms_move_at_once_to_neighbouring_slots_and_never_touch(k1_target: str, k2_target: str, together: bool) -> None:
    states: list[dict] = []
    lock = threading.Lock()

    def on_world(state: dict) -> None:
        with lock:
            states.append(state)

    service = GeometryService.from_config(None, seed=0, speed_factor=0.25, clock=RealClock(), on_world=on_world)
    replies: dict[str, dict] = {}
    moving_together = threading.Event()

    def go(arm: str, target: str) -> None:
        replies[arm] = service.handle({"kind": "act", "pred": "canMov", "args": [arm, "curr", target]})

    def go_k2_once_k1_moves() -> None:
        # INT runs on snapshots without the world lock, so which arm reserves first is a race: start k2 once
        # k1's motion is in flight (k2 then plans around k1's reservation, or waits for it).
        while "k1" not in service.reservations() and "k1" not in replies:
            threading.Event().wait(0.001)
        go("k2", k2_target)

    movers = [threading.Thread(target=go, args=("k1", k1_target)), threading.Thread(target=go_k2_once_k1_moves)]

    def watch() -> None:
        while any(t.is_alive() for t in movers):
            if len(service.reservations()) == 2:
                moving_together.set()
                return
            threading.Event().wait(0.005)

    threads = [*movers, threading.Thread(target=watch)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(timeout=60)
    assert replies["k1"]["ok"] and replies["k2"]["ok"], (replies["k1"]["reason"], replies["k2"]["reason"])
    if together:
        assert moving_together.is_set(), "the two motions never overlapped in time"
    else:
        assert max(replies["k1"]["waited_s"], replies["k2"]["waited_s"]) > 0
    # 1) every published instant: both arms' geometry (with their tools) disjoint
    assert len(states) > 10
    for st in states:
        hit = _touching(service, np.array(st["joints"]["k1"]), np.array(st["joints"]["k2"]))
        assert hit is None, (hit, st["sim_time_ns"])
    # 2) densely sampled times of both trajectories against each other's whole path (the reservation's promise)
    trajs = {a: Trajectory(tuple(np.array(q) for q in replies[a]["plan"]["waypoints"]), tuple(replies[a]["plan"]["times"]))
             for a in ("k1", "k2")}
    for t1 in np.linspace(0, trajs["k1"].duration_s, 40):
        for t2 in np.linspace(0, trajs["k2"].duration_s, 40):
            assert _touching(service, trajs["k1"].at(t1), trajs["k2"].at(t2)) is None
    assert replies["k1"]["facts"][0] == f"at(k1,{k1_target})" and replies["k2"]["facts"][0] == f"at(k2,{k2_target})"
