"""INT (paper §3): true with SOL, or false with FCT — the obstruction cases and the obsSome/obsAll definitions."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from geometry_server.collision_fcl import FclChecker
from geometry_server.facts import split_annotation
from geometry_server.planner import interpolate_path
from geometry_server.service import GeometryService


@pytest.fixture()
def service() -> GeometryService:
    return GeometryService.from_config(None, seed=0, speed_factor=50.0)


def INT(service: GeometryService, pred: str, *args: str) -> dict:
    reply = service.handle({"kind": "int", "pred": pred, "args": list(args)})
    assert reply["error"] == "", reply["error"]
    return reply


def obs(reply: dict, kind: str) -> dict[str, str | None]:
    """{obstacle: annotation} of the obsSome/obsAll facts of a reply."""
    out = {}
    for f in reply["facts"]:
        text, ann = split_annotation(f)
        if text.startswith(kind + "("):
            out[text[len(kind) + 1 :].split(",")[0]] = ann
    return out


def assert_plan_clear(service: GeometryService, arm: str, reply: dict) -> None:
    """Re-check SOL densely (4x the planning resolution) with the independent python-fcl checker."""
    path = [np.array(q) for q in reply["plan"]["waypoints"]]
    assert np.allclose(path[0], service.world.arm_q(arm))
    checker = FclChecker(service.world.scene)
    fine = service.config.planner.resolution_rad / 4
    for q in interpolate_path(path, fine):
        assert checker.is_valid(arm, q), checker.colliding_pairs(arm, q)
    assert list(reply["plan"]["times"]) == sorted(reply["plan"]["times"])


def check_implication(reply: dict) -> None:
    assert set(obs(reply, "obsAll")) <= set(obs(reply, "obsSome"))  # obsAll implies obsSome


def test_k2_parked_away_true_and_no_obs_facts(service: GeometryService) -> None:
    r = INT(service, "canMov", "k1", "curr", "gr1")
    assert r["ok"] and r["facts"] == [] and r["phi"] == ["reachable(k1,gr1)"]
    assert_plan_clear(service, "k1", r)


def test_k2_parked_over_slot1_obsall_exact(service: GeometryService) -> None:
    assert service.handle({"kind": "act", "pred": "canMov", "args": ["k2", "curr", "gr1"]})["ok"]
    r = INT(service, "canMov", "k1", "curr", "gr1")
    assert not r["ok"] and r["plan"] is None
    assert "obsAll(k2,canMov,k1,gr1)[exact]" in r["facts"]
    assert "obsSome(k2,canMov,k1,gr1)" in r["facts"]
    assert r["phi"] == ["~reachable(k1,gr1)"]
    check_implication(r)
    # the definition of exact: every SMP goal of k1 collides with k2 (or what k2 carries)
    iface = service.interface
    task = service._task({"pred": "canMov", "args": ["k1", "curr", "gr1"]})
    from geometry_server.smp import smp_goals

    goals = smp_goals(service.world, task, np.random.default_rng(0), iface.ik_cache).goals
    k2_bodies = set(service.world.scene.arm_bodies("k2"))
    for g in goals:
        assert any(a in k2_bodies or b in k2_bodies for a, b in service.world.scene.colliding_pairs("k1", g.q))
    # with k2 removed a plan exists (obsSome's first half)
    res = iface._plan(task, [g.q for g in goals], frozenset({"k2"}), iface.obs_options)
    assert res.ok


def test_k2_partly_in_the_way_obssome_without_obsall_and_a_plan(service: GeometryService) -> None:
    assert service.handle({"kind": "act", "pred": "canMov", "args": ["k2", "curr", "slot6"]})["ok"]
    r = INT(service, "canMov", "k1", "curr", "gr1")
    assert r["ok"] and r["plan"] is not None
    assert obs(r, "obsSome") == {"k2": None} and obs(r, "obsAll") == {}
    assert_plan_clear(service, "k1", r)
    # the definition: some goal found without k2 collides with k2, and the plan found does not
    assert 0 < r["details"]["free_goals"] < r["details"]["goals"]


def test_bounded_obsall_when_the_path_not_the_goals_is_blocked(service: GeometryService) -> None:
    # A crate hanging in the way of the straight motion; every goal is free; tiny budgets make the planner give up.
    service.handle({"kind": "add_body", "name": "crate", "symbol": "crate", "shape": "box", "size": [0.15, 0.15, 0.15],
                    "pose": [-0.3, -0.31, 0.73, 0, 0, 0]})
    iface = service.interface
    iface.options = dataclasses.replace(iface.options, max_planning_time_s=0.002, max_verify_retries=0)
    iface.obs_options = dataclasses.replace(iface.obs_options, max_planning_time_s=0.002, max_verify_retries=0)
    r = INT(service, "canMov", "k1", "curr", "gr1")
    assert not r["ok"]
    assert obs(r, "obsAll") == {"crate": "bounded"} and "crate" in obs(r, "obsSome")
    check_implication(r)
    assert r["details"]["free_goals"] > 0  # not exact: goals are free, the way is not


def test_unreachable_goals(service: GeometryService) -> None:
    r = INT(service, "canMov", "k2", "curr", "ws1")
    assert not r["ok"] and r["facts"] == ["unreachable(canMov,k2,ws1)"]
    assert "no IK solution" in r["reason"]


def test_obstacle_out_of_reach_is_never_named(service: GeometryService) -> None:
    # ws2's fixture is out of k1's reach; a crate there obstructs nothing of k1
    service.handle({"kind": "add_body", "name": "crate", "symbol": "crate", "shape": "box", "size": [0.1, 0.1, 0.1],
                    "pose": [-0.55, 0.7, 0.5, 0, 0, 0]})
    for target in ("gr1", "fix1", "pc"):
        r = INT(service, "canMov", "k1", "curr", target)
        assert "crate" not in obs(r, "obsSome") and "crate" not in obs(r, "obsAll")


def test_gripper_must_be_locked_for_canmovgr(service: GeometryService) -> None:
    r = INT(service, "canMovGr", "k1", "gr1", "curr", "pc")
    assert not r["ok"] and r["facts"] == ["~att(k1,gr1)"] and "k1 holds gr5" in r["reason"]
    r = INT(service, "canMovGr", "k1", "gr5", "curr", "pc")
    assert r["ok"] and r["phi"] == ["reachable(k1,gr5,pc)"]
    assert_plan_clear(service, "k1", r)


def test_goal_in_the_static_world_gives_a_reason(service: GeometryService) -> None:
    # a fixture-like static block right where k1's approach poses over the conveyor are
    w = service.world
    from geometry_server.shapes import Shape

    w.add_body("hood", Shape("box", (0.5, 0.5, 0.1)), cls="frame", symbol=None, pose=_pose(0.55, 0, 0.55), movable=False)
    r = INT(service, "canMov", "k1", "curr", "conveyor")
    assert not r["ok"] and "collide with the static world (hood" in r["reason"]
    assert obs(r, "obsAll") == {}


def _pose(x: float, y: float, z: float) -> np.ndarray:
    p = np.eye(4)
    p[:3, 3] = (x, y, z)
    return p
