"""Session config from the shared flags: multicast off, endpoints, modes, config files, bad input."""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import pytest

from bus.config import BusOptions, add_config_arguments, build_config, options_from_args
from bus.errors import BusConfigError
from bus.messages import Probe
from bus.session import Bus, open_session
from tests.conftest import announce_subscribed


def _get(conf, key: str):
    return json.loads(conf.get_json(key))


def _parse(argv: list[str]) -> BusOptions:
    p = argparse.ArgumentParser()
    add_config_arguments(p)
    return options_from_args(p.parse_args(argv))


def test_defaults(monkeypatch) -> None:
    monkeypatch.delenv("GEOBDI_CELL", raising=False)
    monkeypatch.delenv("GEOBDI_CONNECT", raising=False)
    opts = _parse([])
    conf = build_config(opts)
    assert opts.cell == "hinge" and opts.mode == "client"
    assert _get(conf, "scouting/multicast/enabled") is False
    assert _get(conf, "connect/endpoints") == ["tcp/127.0.0.1:7447"]
    assert _get(conf, "mode") == "client"


def test_env_and_flags(monkeypatch) -> None:
    monkeypatch.setenv("GEOBDI_CELL", "line2")
    assert _parse([]).cell == "line2"
    assert _parse(["--cell", "x"]).cell == "x"
    opts = _parse(["--connect", "tcp/10.0.0.1:7447", "--connect", "tcp/10.0.0.2:7447", "--mode", "peer"])
    conf = build_config(opts)
    assert _get(conf, "connect/endpoints") == ["tcp/10.0.0.1:7447", "tcp/10.0.0.2:7447"]
    assert _get(conf, "mode") == "peer"
    assert _get(conf, "listen/endpoints") == ["tcp/127.0.0.1:0"]


def test_zenoh_config_file_then_flags(tmp_path: Path) -> None:
    f = tmp_path / "z.json5"
    f.write_text('{ mode: "peer", connect: { endpoints: ["tcp/127.0.0.1:1234"] }, scouting: { multicast: { enabled: true } } }')
    conf = build_config(_parse(["--zenoh-config", str(f)]))
    assert _get(conf, "connect/endpoints") == ["tcp/127.0.0.1:1234"]
    assert _get(conf, "scouting/multicast/enabled") is False  # ours wins: multicast stays off


def test_bad_zenoh_config_names_the_file(tmp_path: Path) -> None:
    f = tmp_path / "bad.json5"
    f.write_text("{ this is not json5 ")
    with pytest.raises(BusConfigError, match="bad.json5"):
        build_config(_parse(["--zenoh-config", str(f)]))


def test_bad_cell_flag(capsys, monkeypatch) -> None:
    with pytest.raises(SystemExit) as exit_info:  # checked by argparse, at parse time
        _parse(["--cell", "a/b"])
    assert exit_info.value.code == 2 and "bad cell id 'a/b'" in capsys.readouterr().err
    monkeypatch.setenv("GEOBDI_CELL", "x/*")
    with pytest.raises(BusConfigError, match="bad cell id"):
        _parse([])


def test_peers_exchange_through_a_router(router) -> None:
    opts = BusOptions(cell="peer", connect=(router.endpoint,), mode="peer")
    got: list[int] = []
    with open_session(opts) as a, open_session(opts) as b:
        sub = b.declare_subscriber("cell/peer/probe/**", lambda s: got.append(len(s.payload.to_bytes())))
        announce_subscribed(b, a, "peer", "b")
        bus = Bus(a, "peer")
        for n in range(20):
            bus.put("cell/peer/probe/x", Probe(n))
        deadline = time.monotonic() + 5
        while len(got) < 20 and time.monotonic() < deadline:
            time.sleep(0.02)
        sub.undeclare()
        bus.close()
    assert len(got) == 20
