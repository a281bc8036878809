"""Absurd poses: bodies stay inside the cell's workspace, and IK treats any non-finite value as no solution."""

from __future__ import annotations

import copy
import tomllib
import warnings

import numpy as np
import pytest

from geobdi.errors import ConfigError
from geobdi.paths import DEFAULT_CELL_CONFIG
from geometry_server.config import load_catalog, parse_cell_config, pose_from_list
from geometry_server.service import GeometryService


@pytest.fixture()
def service() -> GeometryService:
    return GeometryService.from_config(None, seed=0, speed_factor=1000.0)


def test_move_body_to_an_absurd_pose_is_refused_and_changes_nothing(service: GeometryService) -> None:
    before = service.world.pose_of("pc").copy()
    r = service.handle({"kind": "move_body", "body": "pc", "pose": [0.55, 0, 1e300, 0, 0, 0]})
    assert not r["ok"] and r["error"] == ("'pose'[2] = 1e+300 m is outside the cell's workspace "
                                          "(z from -0.1 to 2 m: cell.workspace_min_m, workspace_max_m)")
    assert np.array_equal(service.world.pose_of("pc"), before)
    assert "att(conveyor,pc)" in service.handle({"kind": "facts", "pred": "att", "args": ["pc"]})["facts"]
    r = service.handle({"kind": "move_body", "body": "pc", "pose": [0.55, 0, 0.2, 0, 1e9, 0]})
    assert not r["ok"] and r["error"] == "'pose'[4] = 1e+09 degrees: an angle must be within +-360"


@pytest.mark.parametrize(("request_", "error"), [
    ({"kind": "add_body", "name": "far", "shape": "box", "size": [0.1, 0.1, 0.1], "pose": [5, 0, 0.5, 0, 0, 0]},
     "'pose'[0] = 5 m is outside the cell's workspace (x from -1.6 to 1.6 m: cell.workspace_min_m, workspace_max_m)"),
    ({"kind": "add_body", "name": "huge", "shape": "box", "size": [0.1, 1e300, 0.1], "pose": [0, 0, 0.5, 0, 0, 0]},
     "'size'[1] = 1e+300 m is larger than the cell's workspace (3.2 m)"),
    ({"kind": "add_body", "name": "off", "shape": "sphere", "size": [0.01], "parent": "pc", "pose": [0, 0, 1e12, 0, 0, 0]},
     "'pose'[2] = 1e+12 m puts the body farther from its parent than the cell's workspace is wide (2.1 m along z)"),
    ({"kind": "add_body", "name": "out", "shape": "sphere", "size": [0.01], "parent": "pc", "pose": [0, 0, 2.0, 0, 0, 0]},
     "out would be at [0.55, 0.0, 2.222] m, outside the cell's workspace [-1.6, -1.6, -0.1] .. [1.6, 1.6, 2.0] m"),
])
def test_add_body_outside_the_workspace_is_refused_and_leaves_no_trace(service: GeometryService, request_, error) -> None:
    names = set(service.world.bodies)
    r = service.handle(request_)
    assert not r["ok"] and r["error"] == error
    assert set(service.world.bodies) == names


def test_ik_treats_non_finite_values_as_no_solution(service: GeometryService) -> None:
    arm = service.world.arms["k1"]
    rng = np.random.default_rng(0)
    absurd = pose_from_list([0.5, 0.0, 0.5, 0, 0, 0])
    absurd[2, 3] = 1e300
    nan = absurd.copy()
    nan[0, 3] = np.nan
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no overflow warnings either
        for target in (absurd, nan):
            assert arm.ik_solutions(target, arm.lower * 0, rng, max_solutions=3) == []
            res = arm.ik(target, arm.lower * 0, rng)
            assert not res.ok and res.reason.startswith("no solution") and np.all(np.isfinite(res.q))


def test_an_out_of_reach_target_is_unreachable_not_a_self_collision(service: GeometryService) -> None:
    """The world API takes the absurd pose (the request fields no longer do): INT answers unreachable."""
    w = service.world
    with w.lock:
        w.detach("pc")
        p = w.pose_of("pc")
        p[2, 3] = 1e300
        w.set_body_pose("pc", p)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        r = service.handle({"kind": "int", "pred": "canMovGr", "args": ["k1", "gr5", "curr", "pc"]})
    assert not r["ok"] and r["facts"] == ["unreachable(canMovGr,k1,gr5,pc)"], r
    assert "self-collision" not in r["reason"]


def test_a_config_body_outside_the_workspace_is_a_config_error() -> None:
    data = tomllib.loads(DEFAULT_CELL_CONFIG.read_text())
    data = copy.deepcopy(data)
    data["bodies"]["cable_tray"]["pose"] = [-1.0, -1.0, 50.0, 0, 0, 0]
    with pytest.raises(ConfigError) as info:
        parse_cell_config(data, "configs/cell.toml", load_catalog(DEFAULT_CELL_CONFIG.parent / "catalog.toml"),
                          base_dir=DEFAULT_CELL_CONFIG.parent)
    assert str(info.value).startswith("configs/cell.toml: bodies.cable_tray.pose: outside the workspace")
