"""Review findings on motion safety: world changes vs motions in flight, arm locks, post(), the world stream's rate."""

from __future__ import annotations

import threading
import time

import numpy as np

from geometry_server.motion import RealClock
from geometry_server.service import GeometryService


def _start_act(service: GeometryService, arm: str, target: str, replies: dict) -> threading.Thread:
    def go() -> None:
        replies[arm] = service.handle({"kind": "act", "pred": "canMov", "args": [arm, "curr", target]})

    t = threading.Thread(target=go)
    t.start()
    deadline = time.monotonic() + 30
    while arm not in service.reservations() and arm not in replies:
        assert time.monotonic() < deadline
        time.sleep(0.001)
    return t


def test_add_body_onto_what_a_moving_arm_carries_waits_for_the_motion() -> None:
    """Finding 1: a plank added under gr5 while k1 moves would enlarge k1 outside its reservation."""
    service = GeometryService.from_config(None, seed=0, speed_factor=0.3, clock=RealClock())
    replies: dict = {}
    t = _start_act(service, "k1", "gr1", replies)
    assert "k1" in service.reservations()
    r = service.handle({"kind": "add_body", "name": "plank", "symbol": "plank", "shape": "box", "size": [0.9, 0.9, 0.04],
                        "parent": "gr5", "pose": [0, 0, 0.12, 0, 0, 0]})
    # not applied while k1's motion (planned without the plank) was in flight
    assert "k1" in replies and "k1" not in service.reservations()
    t.join()
    assert replies["k1"]["ok"] and r["ok"] and service.world.carrier_arm("plank") == "k1"
    assert "att(gr5,plank)" in r["facts"]


def test_every_reservation_counts_when_the_world_changes() -> None:
    """Finding 1: _apply_clear no longer skips the reservation of the changed body's carrier."""
    service = GeometryService.from_config(None, seed=0, speed_factor=50.0)
    calls = []

    class Probe:
        arm = "k1"

        def hits(self, posed):
            calls.append([n for n, _, _ in posed])
            return False

    service._reservations["k1"] = Probe()  # type: ignore[assignment]
    try:
        service._apply_clear(lambda: None, lambda: None, lambda: ["gr5"])
    finally:
        del service._reservations["k1"]
    assert calls == [["gr5"]]


def test_moving_a_motions_target_waits_and_post_stays_true() -> None:
    """Finding 4: move_body of gr1 while k1 moves to it; then ~at, and gr1 leaves slot 1 (~att, ~inToolRack)."""
    service = GeometryService.from_config(None, seed=0, speed_factor=0.3, clock=RealClock())
    replies: dict = {}
    t = _start_act(service, "k1", "gr1", replies)
    r = service.handle({"kind": "move_body", "body": "gr1", "pose": [0.55, -0.9, 0.25, 0, 0, 0]})
    assert "k1" in replies, "move_body of the target was applied during the motion"
    t.join()
    assert replies["k1"]["facts"][0] == "at(k1,gr1)"
    w = service.world
    # when at(k1, gr1) was posted it was true: the target had not moved; the move came after
    assert r["ok"] and r["facts"] == ["~at(k1,gr1)", "~att(slot1,gr1)", "~inToolRack(gr1)"]
    assert service.handle({"kind": "world"})["world"]["at"]["k1"] is None
    assert w.bodies["gr1"].parent is None
    assert service.handle({"kind": "facts", "pred": "att", "args": ["slot1", "gr1"]})["facts"] == ["~att(slot1,gr1)"]
    assert service.handle({"kind": "add_body", "type": "two_finger", "slot": 1})["ok"]  # slot 1 is free


def test_post_does_not_claim_at_when_the_target_moved() -> None:
    """Finding 4: post() re-checks the target's pose before posting at(R, X)."""
    service = GeometryService.from_config(None, seed=0, speed_factor=1000.0)
    task = service._task({"pred": "canMov", "args": ["k1", "curr", "gr1"]})
    with service.world.lock:
        before = service._target_pose(service.world, task)
        moved = before.copy()
        moved[0, 3] += 0.3
        facts, note = service._post(task, moved)
    assert facts == ["~at(k1,home)"] and "gr1 moved" in note and service._at["k1"] is None


def test_world_messages_keep_their_rate_while_the_other_arm_plans() -> None:
    """Finding 8: INT of k2 no longer holds the world lock, so k1's joint states keep flowing (>= 20 Hz)."""
    stamps: list[float] = []
    service = GeometryService.from_config(None, seed=0, speed_factor=0.25, clock=RealClock(),
                                          on_world=lambda st: stamps.append(time.monotonic()))
    assert service.handle({"kind": "add_body", "name": "slab", "symbol": "slab", "shape": "box", "size": [1.2, 0.04, 0.9],
                           "pose": [0, 0.30, 0.75, 0, 0, 0]})["ok"]
    # make k2's INT slow: a long planning budget it spends in full (the slab blocks every goal's way)
    iface = service.interface
    import dataclasses

    iface.options = dataclasses.replace(iface.options, max_planning_time_s=0.3)
    iface.obs_options = dataclasses.replace(iface.obs_options, max_planning_time_s=0.3)
    stamps.clear()
    replies: dict = {}
    t = _start_act(service, "k1", "gr1", replies)
    n0 = len(stamps)

    def k2() -> None:
        for _ in range(2):
            service.handle({"kind": "int", "pred": "canMov", "args": ["k2", "curr", "gr4"]})

    t2 = threading.Thread(target=k2)
    t2.start()
    t.join()
    t2.join()
    # The first interval holds k1's own act starting (its plan re-checked, its reservation built) before its
    # motion publishes; the rate under k2's planning is what follows.
    gaps = np.diff(stamps[max(0, n0 - 1):])[1:]
    assert replies["k1"]["ok"] and len(gaps) > 5
    assert gaps.max() < 0.1, f"a {gaps.max():.3f} s gap between world messages (25 Hz expected)"


def test_a_world_change_retakes_the_arm_locks_when_the_carrier_changed_meanwhile(monkeypatch) -> None:
    """Finding 11: which arm locks to take is decided under the world lock and re-checked after taking them."""
    service = GeometryService.from_config(None, seed=0, speed_factor=50.0)
    real = service._concerned
    calls = {"n": 0}

    def stale_first(names):
        calls["n"] += 1
        return set() if calls["n"] == 1 else real(names)  # the first decision misses k1 (as if gr5 was attached just after)

    monkeypatch.setattr(service, "_concerned", stale_first)
    lock = service._arm_locks["k1"]
    lock.acquire()  # k1 "moving"
    done = threading.Event()
    reply: dict = {}

    def add() -> None:
        reply.update(service.handle({"kind": "add_body", "name": "b", "symbol": "b", "shape": "sphere", "size": [0.01],
                                     "parent": "gr5", "pose": [0, 0, 0.06, 0, 0, 0]}))
        done.set()

    th = threading.Thread(target=add)
    th.start()
    try:
        assert not done.wait(0.3), "the change went ahead without k1's lock"
    finally:
        lock.release()
    th.join(10)
    assert done.is_set() and reply["ok"] and calls["n"] >= 3


def test_act_rechecks_a_snapshot_plan_against_the_world_before_reserving(monkeypatch) -> None:
    """Finding 8: INT plans on a snapshot without the lock; a body added meanwhile must not be driven into."""
    from geometry_server.config import pose_from_list
    from geometry_server.shapes import Shape

    service = GeometryService.from_config(None, seed=0, speed_factor=1000.0)
    w = service.world
    real = service._evaluate
    calls = {"n": 0}

    def evaluate_then_change(req):
        out = real(req)
        calls["n"] += 1
        if calls["n"] == 1:  # between the snapshot's plan and the reservation, a crate appears over gr1
            p = w.pose_of("gr1")[:3, 3]
            with w.lock:
                w.add_body("crate", Shape.box(0.3, 0.3, 0.3), cls="obstacle", symbol="crate",
                           pose=pose_from_list([p[0], p[1], p[2] + 0.25, 0, 0, 0]))
        return out

    monkeypatch.setattr(service, "_evaluate", evaluate_then_change)
    q0 = w.arm_q("k1")
    r = service.handle({"kind": "act", "pred": "canMov", "args": ["k1", "curr", "gr1"]})
    assert calls["n"] >= 2, "the stale plan was reserved without a second look"
    if r["ok"]:
        assert all(w.scene.is_valid("k1", np.array(q)) for q in r["plan"]["waypoints"])
    else:
        assert np.allclose(w.arm_q("k1"), q0) and any("crate" in f for f in r["facts"])
