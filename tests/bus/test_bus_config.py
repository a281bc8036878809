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
from bus.presence import wait_for_roles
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


def _router_conf(argv: list[str]):
    from bus.config import router_config

    return router_config(options=_parse(argv))


def test_router_keeps_the_config_files_listen_endpoints_unless_a_flag_says_otherwise(tmp_path: Path) -> None:
    f = tmp_path / "r.json5"
    f.write_text('{ listen: { endpoints: ["tcp/127.0.0.1:17001", "tcp/127.0.0.1:17002"] } }')
    assert _get(_router_conf(["--zenoh-config", str(f)]), "listen/endpoints") == \
        ["tcp/127.0.0.1:17001", "tcp/127.0.0.1:17002"]
    assert _get(_router_conf(["--zenoh-config", str(f), "--listen", "tcp/127.0.0.1:17003"]),
                "listen/endpoints") == ["tcp/127.0.0.1:17003"]
    plain = tmp_path / "plain.json5"
    plain.write_text('{ scouting: { multicast: { enabled: true } } }')  # sets no endpoint: ours apply
    assert _get(_router_conf(["--zenoh-config", str(plain)]), "listen/endpoints") == ["tcp/127.0.0.1:7447"]
    per_mode = tmp_path / "per_mode.json5"
    per_mode.write_text('{ listen: { endpoints: { router: ["tcp/127.0.0.1:17004"], peer: ["tcp/127.0.0.1:0"] } } }')
    assert _get(_router_conf(["--zenoh-config", str(per_mode)]), "listen/endpoints") == ["tcp/127.0.0.1:17004"]


def test_clients_keep_the_config_files_endpoints_unless_a_flag_says_otherwise(tmp_path: Path, monkeypatch) -> None:
    monkeypatch.delenv("GEOBDI_CONNECT", raising=False)
    f = tmp_path / "c.json5"
    f.write_text('{ connect: { endpoints: ["tcp/127.0.0.1:17010"] }, listen: { endpoints: ["tcp/127.0.0.1:17011"] } }')
    conf = build_config(_parse(["--zenoh-config", str(f), "--mode", "peer"]))
    assert _get(conf, "connect/endpoints") == ["tcp/127.0.0.1:17010"]
    assert _get(conf, "listen/endpoints") == ["tcp/127.0.0.1:17011"]
    conf = build_config(_parse(["--zenoh-config", str(f), "--connect", "tcp/127.0.0.1:17012"]))
    assert _get(conf, "connect/endpoints") == ["tcp/127.0.0.1:17012"]
    empty = tmp_path / "empty.json5"
    empty.write_text("{}")
    assert _get(build_config(_parse(["--zenoh-config", str(empty)])), "connect/endpoints") == ["tcp/127.0.0.1:7447"]


def test_router_listens_where_its_config_file_says(procs, tmp_path: Path) -> None:
    from geobdi.supervise import free_port, geobdi_command, wait_for_port
    from tests.conftest import run_geobdi

    port = free_port()
    f = tmp_path / "router.json5"
    f.write_text(f'{{ listen: {{ endpoints: ["tcp/127.0.0.1:{port}"] }} }}')
    procs.start("router", geobdi_command("router", "--zenoh-config", str(f), "--cell", "zc", "--name", "filed"))
    wait_for_port(port, 15)
    with open_session(BusOptions(cell="zc", connect=(f"tcp/127.0.0.1:{port}",))) as session:
        wait_for_roles(session, "zc", [("router", "filed")], 15)  # the router there is the one we started
    res = run_geobdi("status", "--connect", f"tcp/127.0.0.1:{port}", "--cell", "zc", "--json")
    assert res.returncode == 0, res.stderr
    assert {"role": "router", "name": "filed"} in json.loads(res.stdout)
    assert f"listening on tcp/127.0.0.1:{port} " in procs.output("router")


def test_a_rejected_login_says_so(procs, tmp_path: Path) -> None:
    from geobdi.supervise import free_port, geobdi_command, wait_for_port
    from tests.conftest import run_geobdi

    port = free_port()
    users = tmp_path / "users.txt"
    users.write_text("alice:secret\n")
    router = tmp_path / "router.json5"
    router.write_text(json.dumps({"listen": {"endpoints": [f"tcp/127.0.0.1:{port}"]},
                                  "transport": {"auth": {"usrpwd": {"user": "router", "password": "r",
                                                                     "dictionary_file": str(users)}}}}))
    procs.start("router", geobdi_command("router", "--zenoh-config", str(router), "--cell", "auth"))
    wait_for_port(port, 15)

    def client(password: str) -> Path:
        path = tmp_path / f"client-{password}.json5"
        path.write_text(json.dumps({"connect": {"endpoints": [f"tcp/127.0.0.1:{port}"]},
                                    "transport": {"auth": {"usrpwd": {"user": "alice", "password": password}}}}))
        return path

    with open_session(BusOptions(cell="auth", zenoh_config=client("secret"))) as session:
        wait_for_roles(session, "auth", [("router", "router")], 15)  # the right login gets in
    res = run_geobdi("status", "--zenoh-config", str(client("wrong")), "--cell", "auth")
    assert res.returncode == 2
    assert res.stderr.strip() == (f"geobdi status: the router at tcp/127.0.0.1:{port} rejected the login of user "
                                  f"'alice': wrong user or password? (transport/auth/usrpwd in the --zenoh-config)")
