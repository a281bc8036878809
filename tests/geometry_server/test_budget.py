"""Every budget a request or the config may ask for is bounded, every request has a time budget, and
shutdown() gives up whatever is in progress (in-process; test_server_budgets.py runs the server)."""

from __future__ import annotations

import dataclasses
import threading
import time
import tomllib

import pytest

from geobdi.errors import ConfigError
from geobdi.paths import DEFAULT_CELL_CONFIG
from geometry_server.config import load_catalog, load_cell_config, parse_cell_config
from geometry_server.motion import RealClock
from geometry_server.service import GeometryService
from geometry_server.world import World

def _service(*, request_time_s: float | None = None, speed_factor: float = 1000.0) -> GeometryService:
    config = load_cell_config(DEFAULT_CELL_CONFIG)
    if request_time_s is not None:
        config = dataclasses.replace(config, limits=dataclasses.replace(config.limits, request_time_s=request_time_s))
    return GeometryService(World.from_config(config), seed=0, speed_factor=speed_factor, clock=RealClock())


def _slow_plans(service: GeometryService) -> None:
    """Plans checked at 1e-4 rad (the finest the config allows): an INT then computes for 1-3 s."""
    iface = service.interface
    iface.options = dataclasses.replace(iface.options, resolution_rad=1e-4, max_planning_time_s=20.0)


@pytest.mark.parametrize(("request_", "error"), [
    ({"kind": "facts", "pred": "coll", "args": ["k1", "ws2"], "samples": 10**7},
     "'samples' must be at most 5000 (limits.max_samples), got 10000000"),
    ({"kind": "act", "pred": "canMov", "args": ["k1", "curr", "gr1"], "wait_s": 1e6},
     "'wait_s' must be at most 600 (limits.max_wait_s), got 1000000.0"),
])
def test_request_budgets_above_their_bound_are_a_clear_error(request_, error: str) -> None:
    service = _service()
    t0 = time.monotonic()
    r = service.handle(request_)
    assert not r["ok"] and r["error"] == error
    assert time.monotonic() - t0 < 1.0


@pytest.mark.parametrize(("table", "key", "value", "message"), [
    ("reasoning", "ik_restarts", 100000, "reasoning.ik_restarts: must be at most 1000, got 100000"),
    ("planner", "max_planning_time_s", 3600.0, "planner.max_planning_time_s: must be at most 60, got 3600"),
    ("reasoning", "coll_samples", 6000, "reasoning.coll_samples: must be at most limits.max_samples (5000), got 6000"),
    ("limits", "request_time_s", 1e9, "limits.request_time_s: must be at most 3600, got 1e+09"),
    ("motion", "swept_margin_m", 1e-6, "motion.swept_margin_m: must be at least 0.002, got 1e-06"),
    ("cell", "workspace_max_m", [1.6, 1.6, -1.0], "cell.workspace_max_m: must exceed workspace_min_m on every axis"),
])
def test_config_budgets_are_bounded(table: str, key: str, value, message: str) -> None:
    data = tomllib.loads(DEFAULT_CELL_CONFIG.read_text())
    data[table][key] = value
    catalog = load_catalog(DEFAULT_CELL_CONFIG.parent / "catalog.toml")
    with pytest.raises(ConfigError) as info:
        parse_cell_config(data, "configs/cell.toml", catalog, base_dir=DEFAULT_CELL_CONFIG.parent)
    assert str(info.value).startswith(f"configs/cell.toml: {message}")


def test_a_maximal_coll_stops_at_the_request_time_budget_and_says_so() -> None:
    service = _service(request_time_s=0.3)
    t0 = time.monotonic()
    r = service.handle({"kind": "facts", "pred": "coll", "args": ["k1", "ws2"], "samples": 5000})
    took = time.monotonic() - t0
    assert r["error"] == "" and r["status"] == "unknown" and r["samples"] < 5000
    assert "time budget of 0.3 s" in r["proof"] and f"no witness in {r['samples']} samples" in r["proof"]
    assert took < 1.0, took


def test_an_int_that_cannot_finish_in_its_time_budget_is_a_clear_error() -> None:
    service = _service(request_time_s=0.3)
    _slow_plans(service)
    t0 = time.monotonic()
    r = service.handle({"kind": "int", "pred": "canMov", "args": ["k2", "curr", "gr4"]})
    took = time.monotonic() - t0
    assert not r["ok"] and r["error"].startswith("the request exceeded its time budget of 0.3 s (in "), r
    assert took < 1.0, took


def test_shutdown_gives_up_a_long_int_and_an_act_waiting_for_a_motion() -> None:
    service = _service(speed_factor=0.05)  # k1's motion would take a minute
    replies: dict = {}

    def ask(name: str, request: dict) -> None:
        replies[name] = service.handle(request)

    mover = threading.Thread(target=ask, args=("k1", {"kind": "act", "pred": "canMov", "args": ["k1", "curr", "gr1"]}))
    mover.start()
    deadline = time.monotonic() + 30
    while "k1" not in service.reservations():
        assert time.monotonic() < deadline and "k1" not in replies, replies.get("k1")
        time.sleep(0.005)
    _slow_plans(service)  # k2's INT would compute for seconds
    planner = threading.Thread(target=ask, args=("k2", {"kind": "int", "pred": "canMov", "args": ["k2", "curr", "gr4"]}))
    waiter = threading.Thread(target=ask, args=("k1 again", {"kind": "int", "pred": "canMov", "args": ["k1", "curr", "gr2"]}))
    planner.start()
    waiter.start()
    while not service._arm_locks["k2"].locked():  # k2's INT is computing (the other one waits for k1)
        assert time.monotonic() < deadline and "k2" not in replies, replies.get("k2")
        time.sleep(0.005)
    t0 = time.monotonic()
    service.shutdown()
    for t in (mover, planner, waiter):
        t.join(5)
    took = time.monotonic() - t0
    assert took < 1.0, took
    for name in ("k1", "k2", "k1 again"):
        assert replies[name]["error"].startswith("the geometry server is shutting down"), (name, replies[name])
    assert "k1" not in service.reservations()
