"""The cell config: the default cell loads, and every bad value names the file and the key path."""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np
import pytest

from geobdi.errors import ConfigError
from geobdi.paths import DEFAULT_CELL_CONFIG
from geometry_server.config import load_catalog, load_cell_config, parse_cell_config


@pytest.fixture(scope="module")
def raw() -> dict:
    return tomllib.loads(DEFAULT_CELL_CONFIG.read_text())


@pytest.fixture(scope="module")
def catalog():
    return load_catalog(DEFAULT_CELL_CONFIG.parent / "catalog.toml")


def parse(data: dict, catalog):
    return parse_cell_config(data, "configs/cell.toml", catalog, base_dir=DEFAULT_CELL_CONFIG.parent)


def test_default_cell_loads_with_the_design_names() -> None:
    cfg = load_cell_config(DEFAULT_CELL_CONFIG)
    assert set(cfg.arms) == {"k1", "k2"}
    symbols = {b.symbol for b in cfg.bodies if b.symbol}
    for s in ["gr1", "gr2", "gr3", "gr4", "gr5", "gr6", "pc", "leaf1", "leaf2", "pin", "ball1", "ball2", "ball3",
              "spring1", "spring2", "spring3", "retainer", "rack", "ws1", "ws2", "inspect", "fix1", "fix2"]:
        assert s in symbols, s
    slots = [b.parent for b in cfg.bodies if b.name in ("gr1", "gr2", "gr3", "gr4")]
    assert slots == ["rack/slot1", "rack/slot2", "rack/slot3", "rack/slot4"]
    assert cfg.body("gr5").parent == "k1" and cfg.body("gr6").parent == "k2"
    assert {cfg.body(f"gr{i}").type_name for i in range(1, 7)} == {"two_finger", "pneumatic"}
    assert not any(b.parent in ("rack/slot5", "rack/slot6") for b in cfg.bodies)
    # unmapped bodies exist (the surjection leaves some out)
    assert any(b.symbol is None for b in cfg.bodies)
    p = cfg.predicates["canMovGr"]
    assert p.params == ("K", "Gr", "curr", "O") and p.phi_true == ("reachable(K,Gr,O)",)
    assert p.phi_false == ("~reachable(K,Gr,O)",)
    assert {"canMov", "canMovGr", "canPlace"} <= set(cfg.predicates)
    # degrees in the file, radians in the code
    assert np.allclose(cfg.arms["k1"].poses_rad["home"], np.radians([-90, -90, 90, 0, 90, 0]))


@pytest.mark.parametrize(
    ("mutate", "message"),
    [
        (lambda d: d["bodies"]["gr1"].__setitem__("pose", [1, 2, 3]), "configs/cell.toml: bodies.gr1.pose: expected 6 numbers"),
        (lambda d: d["bodies"]["gr1"].__setitem__("type", "hammer"), "bodies.gr1.type: unknown type 'hammer'"),
        (lambda d: d["bodies"]["gr1"].__setitem__("sise", 1), "bodies.gr1.sise: unknown key"),
        (lambda d: d["bodies"]["gr1"].__setitem__("parent", "nowhere"), "bodies.gr1.parent: unknown body or arm 'nowhere'"),
        (lambda d: d["bodies"]["floor"].__setitem__("size", [1, -1, 1]), "bodies.floor.size: dimensions must be positive"),
        (lambda d: d["bodies"]["floor"].__setitem__("shape", "cone"), "bodies.floor.shape: unknown shape 'cone'"),
        (lambda d: d["bodies"]["pc"].__setitem__("symbol", "curr"), "bodies.pc.symbol: 'curr' is reserved"),
        (lambda d: d["bodies"]["gr2"].__setitem__("parent", "rack/slot1"), "bodies.gr2.parent: slot 'rack/slot1' already holds gr1"),
        (lambda d: d["bodies"]["gr1"].__setitem__("parent", "k1"), "already holds"),
        (lambda d: d["arms"]["k1"].__setitem__("start", "nap"), "arms.k1.start: unknown pose 'nap'"),
        (lambda d: d["arms"]["k1"].__setitem__("urdf", "robots/none.urdf"), "arms.k1.urdf: no such file"),
        (lambda d: d["motion"].__setitem__("publish_hz", 5), "motion.publish_hz: must be at least 20"),
        (lambda d: d["predicates"]["canMov"].__setitem__("arm", "Q"), "predicates.canMov.arm: 'Q' is not one of the params"),
        (lambda d: d["predicates"]["canMov"]["goals"][0].__setitem__("tcp", [[0, 0, 0, 0, 0, 0]]), "predicates.canMov.goals[0]: needs exactly one of"),
        (lambda d: d["predicates"]["canMov"]["goals"][0].__setitem__("tool0", [[0, 0, 0]]), "predicates.canMov.goals[0].tool0[0]: expected 6 numbers"),
        (lambda d: d["bodies"]["leaf1"].__setitem__("symbol", "pc"), "bodies.leaf1.symbol: 'pc' names more than one movable body"),
        (lambda d: d["planner"].__setitem__("max_planning_time_s", "fast"), "planner.max_planning_time_s: expected a number"),
    ],
)
def test_bad_values_name_file_and_key(raw: dict, catalog, mutate, message: str) -> None:
    import copy

    data = copy.deepcopy(raw)
    mutate(data)
    with pytest.raises(ConfigError) as err:
        parse(data, catalog)
    assert message in str(err.value)
    assert str(err.value).startswith("configs/cell.toml: ")


def test_missing_file_and_bad_toml(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="file not found"):
        load_cell_config(tmp_path / "nope.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[cell\nid=1")
    with pytest.raises(ConfigError, match="not valid TOML"):
        load_cell_config(bad)


def test_catalog_epcs_resolve(catalog) -> None:
    t = catalog.type_of_epc("urn:epc:id:sgtin:4012345.066601.7")
    assert t is not None and t.cls == "gripper" and t.tcp_pose is not None
    assert catalog.type_of_epc("urn:epc:id:sgtin:0.0.0") is None
