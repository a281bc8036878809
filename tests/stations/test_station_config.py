"""The stations section of the cell config: the default cell loads; every mistake names the file and key path."""

from __future__ import annotations

from pathlib import Path

import pytest

from bus.errors import ConfigError
from bus.paths import CONFIGS, DEFAULT_CELL_CONFIG
from stations.config import load_stations_config


def test_the_default_cell_declares_six_stations() -> None:
    cfg = load_stations_config(DEFAULT_CELL_CONFIG)
    assert list(cfg.stations) == ["k1", "k2", "ws1", "ws2", "rack", "inspect"]
    k1 = cfg.station("k1")
    assert k1.program == CONFIGS / "agents" / "k1.asl" and k1.plc.scan_period_ms == 10
    assert k1.plc.tags["drivesEnabled"].safe is False and k1.plc.tags["toolLock"].safe is None
    assert [i.name for i in k1.plc.interlocks] == ["noDropInAir", "noUnlockHolding", "noDropTool"]
    assert k1.plc.tags["toolId"].type == "text" and k1.plc.tags["toolId"].parse
    assert [i.name for i in cfg.station("ws1").plc.interlocks] == ["noReleaseClamped", "noClampWithoutPallet"]
    assert cfg.transfer is not None and dict(cfg.transfer.stops) == {"ws1": -0.70, "ws2": 0.70, "inspect": 0.95}
    assert cfg.station("inspect").plc.tags["forceN"].deadband == 0.5
    with pytest.raises(ConfigError, match=r"cell.toml: stations.k9: no such station \(declared: k1, k2, ws1"):
        cfg.station("k9")


def _load(tmp_path: Path, text: str):
    path = tmp_path / "cell.toml"
    path.write_text(text)
    return load_stations_config(path)


BASE = """
[stations.k1.tags]
grip = { io = "out" }
gripped = { io = "in" }
held = { io = "in" }
level = { io = "in", type = "real", min = 0, max = 10 }
"""


@pytest.mark.parametrize("extra, where, problem", [
    ("[stations]\nscan_period_ms = 0\n", "stations.scan_period_ms", "must be at least 0.1"),
    ("[stations]\nscan_rate = 3\n", "stations.scan_rate", "unknown setting"),
    ("[stations.k1]\nwatchdog_ms = 15\n", "stations.k1.watchdog_ms", "more than two scan periods"),
    ("[stations.k1.tags.bad]\nio = \"sideways\"\n", "stations.k1.tags.bad.io", "expected one of 'in', 'out'"),
    ("[stations.k1.tags.Bad]\nio = \"in\"\n", "stations.k1.tags.Bad", "a lower-case letter"),
    ("[stations.k1.tags.v]\nio = \"in\"\nsafe = true\n", "stations.k1.tags.v.safe", "only outputs"),
    ("[stations.k1.tags.w]\nio = \"in\"\ntype = \"real\"\ninit = 20\nmax = 10\n", "stations.k1.tags.w.init",
     "outside min .. max"),
    ("[stations.k1.devices.g]\nmodel = \"robot\"\n", "stations.k1.devices.g.model", "unknown device model 'robot'"),
    ("[stations.k1.devices.g]\nmodel = \"actuator\"\noutput = \"nope\"\ncommands = {a = true}\ntravel_ms = 5\n",
     "stations.k1.devices.g.output", "no tag 'nope' in stations.k1.tags"),
    ("[stations.k1.devices.g]\nmodel = \"actuator\"\noutput = \"gripped\"\ncommands = {a = true}\ntravel_ms = 5\n",
     "stations.k1.devices.g.output", "must be a digital output"),
    ("[stations.k1.devices.g]\nmodel = \"actuator\"\noutput = \"grip\"\ncommands = {a = true}\ntravel_ms = 50\n"
     "timeout_ms = 10\n", "stations.k1.devices.g.timeout_ms", "longer than travel_ms"),
    ("[[stations.k1.interlocks]]\nname = \"x\"\noutput = \"gripped\"\n", "stations.k1.interlocks[0].output",
     "not an output tag"),
    ("[[stations.k1.interlocks]]\nname = \"x\"\noutput = \"grip\"\nwhen = [\"held\", \"colour > 3\"]\n",
     "stations.k1.interlocks[0].when[1]", "no tag 'colour'"),
    ("[[stations.k1.interlocks]]\nname = \"x\"\noutput = \"grip\"\nwhen = [\"level\"]\n",
     "stations.k1.interlocks[0].when[0]", "level is analog"),
    ("[[stations.k1.interlocks]]\nname = \"x\"\noutput = \"grip\"\nwhen = [\"held >= 2\"]\n",
     "stations.k1.interlocks[0].when[0]", "held is digital"),
])
def test_a_mistake_names_the_file_and_the_key(tmp_path: Path, extra: str, where: str, problem: str) -> None:
    with pytest.raises(ConfigError) as err:
        _load(tmp_path, BASE + extra)
    assert str(err.value).startswith(f"{tmp_path / 'cell.toml'}: {where}: ")
    assert problem in str(err.value)


def test_a_file_that_is_not_toml_or_missing(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="not valid TOML"):
        _load(tmp_path, "[stations\n")
    with pytest.raises(ConfigError, match="file not found"):
        load_stations_config(tmp_path / "none.toml")
