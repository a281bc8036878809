"""What docs/geometry.md promises about add_body without a symbol and the reach of a plan's last waypoint."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from geometry_server.service import GeometryService
from geometry_server.smp import smp_poses


@pytest.fixture()
def service() -> GeometryService:
    return GeometryService.from_config(None, seed=0, speed_factor=1000.0)


def test_add_body_with_an_empty_symbol_is_geometry_only_as_in_the_config(service: GeometryService) -> None:
    r = service.handle({"kind": "add_body", "name": "crate", "symbol": "", "shape": "box", "size": [0.3, 0.3, 0.3],
                        "pose": [-0.15, -0.075, 0.7, 0, 0, 0]})  # right above gr1
    assert r["ok"] and r["symbol"] is None and r["name"] == "crate" and r["facts"] == []
    w = service.world
    assert "crate" in w.bodies and w.bodies["crate"].symbol is None and "crate" not in w.symbols()
    # it takes part in collision checking, and is never named in facts: the static world blocks the goals
    int_ = service.handle({"kind": "int", "pred": "canMov", "args": ["k1", "curr", "gr1"]})
    assert not int_["ok"] and "crate" in int_["reason"] and not any("crate" in f for f in int_["facts"])
    assert all("crate" not in f for f in service.handle({"kind": "facts", "pred": "near"})["facts"])
    bad = service.handle({"kind": "add_body", "symbol": None, "shape": "sphere", "size": [0.05], "pose": [0, 0, 1, 0, 0, 0]})
    assert bad["error"] == "add_body without a symbol needs a 'name'"


def test_add_body_with_a_name_and_no_symbol_takes_the_name_when_it_is_a_constant(service: GeometryService) -> None:
    r = service.handle({"kind": "add_body", "name": "plate", "shape": "box", "size": [0.1, 0.1, 0.01],
                        "pose": [0.3, 0.3, 0.6, 0, 0, 0]})
    assert r["ok"] and r["symbol"] == "plate" and r["facts"][0] == "obstacle(plate)"
    r = service.handle({"kind": "add_body", "name": "cell/beam", "shape": "box", "size": [0.1, 0.1, 0.1],
                        "pose": [-0.3, 0.3, 0.9, 0, 0, 0]})
    assert r["ok"] and r["symbol"] is None and "cell/beam" not in service.world.symbols()
    r = service.handle({"kind": "add_body", "type": "two_finger", "slot": 5, "name": "spare"})
    assert r["ok"] and r["symbol"] == "gr7"  # a gripper gets the next free grN


@pytest.mark.parametrize(("pred", "args"), [
    ("canMov", ["k1", "curr", "gr1"]), ("canMov", ["k2", "curr", "gr4"]), ("canMov", ["k1", "curr", "slot5"]),
    ("canMov", ["k1", "curr", "pc"]), ("canMovGr", ["k1", "gr5", "curr", "pc"]), ("canMov", ["k2", "curr", "fix2"]),
])
def test_a_plans_last_waypoint_reaches_its_goal_pose_within_the_ik_tolerance(service: GeometryService, pred, args) -> None:
    """docs/geometry.md, Reach tolerance: 0.1 mm and 1e-3 rad."""
    r = service.handle({"kind": "int", "pred": pred, "args": args})
    assert r["ok"], r["reason"]
    task = service._task({"pred": pred, "args": args})
    w = service.world
    tool = w.arms[task.arm].tool_pose(np.array(r["plan"]["waypoints"][-1]))
    errors = []
    for pose, _ in smp_poses(w, task):
        err_m = float(np.linalg.norm(tool[:3, 3] - pose[:3, 3]))
        err_rad = float(np.linalg.norm(pin.log3(tool[:3, :3].T @ pose[:3, :3])))
        errors.append((err_m + err_rad, err_m, err_rad))
    _, err_m, err_rad = min(errors)
    assert err_m <= 1e-4 and err_rad <= 1e-3, (err_m, err_rad)
