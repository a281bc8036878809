"""Every subcommand with bad arguments: a one-line error on stderr, exit code 2, never a traceback.

Run in-process through geobdi.cli.main, as the console script does, except one case run as a real
process. GEOBDI_CONNECT points at a port nothing listens on, so a case that wrongly got past its
checks fails fast at connecting and never reaches a bus anybody else uses.
"""

from __future__ import annotations

import socket
from pathlib import Path

import pytest
from mcap.writer import Writer

from bus import codec, keys
from bus.mcapwriter import FastWriter
from bus.messages import Probe
from geobdi import cli
from geobdi.supervise import free_port
from tests.conftest import run_geobdi

HELD = "{held}"      # replaced by an endpoint whose port a socket of this module listens on
FILE = "{file}"      # a finished recording
OPEN = "{open}"      # a recording whose writer has not finished (no footer)
TEXT = "{text}"      # a plain text file
LATIN1 = "{latin1}"  # a file that is not UTF-8
DIR = "{dir}"        # a directory

CASES: list[tuple[list[str], str]] = [
    # query
    (["query", "canMov", "k1", "curr", "gr1", "--timeout", "-1"], "argument --timeout: expected seconds > 0"),
    (["query", "canMov", "k1", "curr", "gr1", "--timeout", "nan"], "expected a finite number"),
    (["query", "canMov", "k1", "curr", "gr1", "--timeout", "inf"], "expected a finite number"),
    (["query", "canMov", "k1", "curr", "gr1", "--timeout", "1e20"], "<= 3600"),
    (["query", "canMov", "k1", "curr", "gr1", "--timeout", "0"], "expected seconds > 0"),
    (["query", "canMov", "--param", "novalue"], "argument --param: expected KEY=VALUE"),
    (["query", "canMov", "--connect", "garbage"], "expected <protocol>/<address>"),
    (["query", "canMov", "--connect", "tcp/127.0.0.1:99999"], "port from 0 to 65535"),
    (["query", "canMov", "--cell", "a/b"], "bad cell id 'a/b'"),
    (["query", "canMov", "--zenoh-config", "/nonexistent/z.json5"], "no such file"),
    # status
    (["status", "--timeout", "-1"], "argument --timeout"),
    (["status", "--timeout", "x"], "expected a number, got 'x'"),
    (["status", "--connect", "{dead}"], "cannot reach the bus at {dead}: no router answers"),
    (["status", "--mode", "peer", "--listen", HELD], "cannot listen on {held_endpoint}: address already in use"),
    # launch
    (["launch", "--speed", "0"], "argument --speed"),
    (["launch", "--timeout", "0"], "argument --timeout"),
    (["launch", "--record", DIR], "is a directory"),
    (["launch", "--record", FILE], "exists: choose another --record"),
    (["launch", "--record", "x.mcap", "--no-record"], "not allowed with argument"),
    (["launch", "--scenario", "dance"], "argument --scenario: invalid choice: 'dance'"),
    (["launch", "--config", TEXT], "not valid TOML"),
    # transfer
    (["transfer", "--speed", "0"], "argument --speed"),
    (["transfer", "--config", "/nonexistent/cell.toml"], "no such file"),
    (["transfer", "--config", TEXT], "not valid TOML"),
    # router
    (["router", "--listen", "tcp/127.0.0.1"], "expected tcp/HOST:PORT"),
    (["router", "--name", "a/b"], "bad name 'a/b'"),
    (["router", "--listen", HELD], "cannot listen on {held_endpoint}: address already in use"),
    # record
    (["record", "--out", DIR], "is a directory"),
    (["record", "--out", FILE], "exists: give --force to overwrite it"),
    (["record", "--out", TEXT + "/x.mcap"], "is not a directory"),
    (["record", "--flush-period", "0"], "argument --flush-period"),
    (["record", "--duration", "-5"], "argument --duration"),
    (["record", "--duration", "inf"], "argument --duration: expected a finite number"),
    (["record", "--keys", "a//b"], "bad key expression 'a//b'"),
    (["record", "--name", "rec/1"], "bad name"),
    # replay
    (["replay", "/nonexistent.mcap"], "no such file"),
    (["replay", FILE, "--speed", "0"], "argument --speed"),
    (["replay", FILE, "--speed", "-2"], "argument --speed"),
    (["replay", FILE, "--start-offset", "-1"], "argument --start-offset"),
    (["replay", FILE, "--start-offset", "nan"], "argument --start-offset"),
    (["replay", FILE, "--keys", "cell/**/"], "bad key expression"),
    (["replay", TEXT], "not an MCAP file"),
    (["replay", OPEN], "still being written?"),
    # log
    (["log", "info", "/nonexistent.mcap"], "No such file or directory"),
    (["log", "info", DIR], "Is a directory"),
    (["log", "info", OPEN], "still being written?"),
    (["log", "cat", OPEN], "still being written?"),
    (["log", "cat", FILE, "--limit", "-1"], "argument --limit"),
    (["log", "cat", FILE, "--keys", "a//b"], "bad key expression"),
    (["log", "recover", FILE, "-o", "/nonexistent-dir/x.mcap"], "no such directory"),
    (["log", "recover", FILE, "-o", DIR], "is a directory"),
    (["log", "recover", FILE, "-o", FILE], "must not overwrite its source"),
    # agents
    (["agents", "run", LATIN1], "not UTF-8 text (byte 0xe9 at offset 2)"),
    (["agents", "check", LATIN1], "not UTF-8 text"),
    (["agents", "run", "/nonexistent.asl"], "cannot read"),
    (["agents", "run", TEXT, "--max-cycles", "0"], "argument --max-cycles"),
    (["agents", "run", TEXT, "--timeout", "0"], "argument --timeout"),
    (["agents", "run", TEXT, "--seed", "-1"], "argument --seed"),
    # geometry
    (["geometry", "--workers", "0"], "argument --workers: expected a whole number from 1 to 64, got '0'"),
    (["geometry", "--workers", "2.5"], "expected a whole number, got '2.5'"),
    (["geometry", "--seed", "-5"], "argument --seed"),
    (["geometry", "--speed-factor", "0"], "argument --speed-factor"),
    (["geometry", "--config", "/nonexistent.toml"], "no such file"),
    # demo
    (["demo", "--cell", "a/b"], "bad cell id"),
    (["demo", "--port", "99999"], "expected a TCP port from 1 to 65535, got '99999'"),
    (["demo", "--port", "0"], "expected a TCP port"),
    (["demo", "--port", "{held_port}"], "port {held_port} is in use"),
    (["demo", "--publishers", "-1"], "argument --publishers"),
    (["demo", "--count", "0"], "argument --count"),
    (["demo", "--rate", "nan"], "argument --rate"),
    (["demo", "--out", DIR], "is a directory"),
    (["demo", "--out", FILE], "exists: give --force"),
]


@pytest.fixture(scope="module")
def held_port():
    """A port this module listens on, as a foreign router would."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        yield s.getsockname()[1]


@pytest.fixture(scope="module")
def files(tmp_path_factory, held_port) -> dict[str, str]:
    d = tmp_path_factory.mktemp("bad-args")
    done = d / "done.mcap"
    with open(done, "wb") as f:
        w = Writer(f)
        w.start()
        w.finish()
    with open(d / "open.mcap", "wb") as f:
        w = FastWriter(f)
        w.start(profile="geobdi", library="test")
        w.flush()
    (d / "text.txt").write_text("not a recording\n")
    (d / "latin1.asl").write_bytes("p(\xe9t\xe9).\n".encode("latin-1"))
    return {FILE: str(done), OPEN: str(d / "open.mcap"), TEXT: str(d / "text.txt"),
            LATIN1: str(d / "latin1.asl"), DIR: str(d), HELD: f"tcp/127.0.0.1:{held_port}",
            "{held_endpoint}": f"tcp/127.0.0.1:{held_port}", "{held_port}": str(held_port),
            "{dead}": f"tcp/127.0.0.1:{free_port()}"}


def _fill(text: str, files: dict[str, str]) -> str:
    for k, v in files.items():
        text = text.replace(k, v)
    return text


def _run(argv: list[str], capsys) -> tuple[int, str, str]:
    try:
        rc = cli.main(argv)
    except SystemExit as exc:  # argparse's error()
        rc = exc.code
    out, err = capsys.readouterr()
    return rc, out, err


def _error_lines(err: str) -> list[str]:
    """stderr without argparse's usage block (a `usage:` line and its indented continuation lines)."""
    lines = [line for line in err.splitlines() if line.strip()]
    if lines and lines[0].startswith("usage:"):
        lines = lines[1:]
        while lines and lines[0].startswith(" "):
            lines = lines[1:]
    return lines


@pytest.fixture(autouse=True)
def _no_bus(monkeypatch, files) -> None:
    monkeypatch.setenv("GEOBDI_CONNECT", files["{dead}"])
    monkeypatch.delenv("GEOBDI_CELL", raising=False)


@pytest.mark.parametrize("argv, expected", CASES, ids=[" ".join(a) for a, _ in CASES])
def test_bad_arguments_get_one_line_and_exit_2(argv: list[str], expected: str, files, capsys) -> None:
    argv = [_fill(a, files) for a in argv]
    rc, out, err = _run(argv, capsys)
    lines = _error_lines(err)
    assert rc == 2, (argv, out, err)
    assert len(lines) == 1, lines
    assert _fill(expected, files) in lines[0]
    assert "Traceback" not in out + err
    assert ".rs:" not in err and "/.cargo/" not in err  # no Rust source paths from Zenoh
    if expected.startswith("cannot listen"):
        assert "cannot reach" not in err


def test_a_real_process_prints_no_traceback_either(files) -> None:
    res = run_geobdi("query", "canMov", "k1", "curr", "gr1", "--timeout", "nan", timeout_s=30)
    assert res.returncode == 2
    assert "Traceback" not in res.stdout + res.stderr
    assert _error_lines(res.stderr) == ["geobdi query: error: argument --timeout: expected a finite number, got 'nan'"]


def test_verbose_flag_counts_before_and_after_the_subcommand() -> None:
    parser = cli.build_parser()
    assert cli.verbosity(parser.parse_args(["record", "-v", "--out", "x.mcap"])) == 1
    assert cli.verbosity(parser.parse_args(["-v", "log", "-v", "info", "-v", "x.mcap"])) == 3
    assert cli.verbosity(parser.parse_args(["agents", "run", "-vv", "a.asl"])) == 2
    assert cli.verbosity(parser.parse_args(["status"])) == 0


def test_log_cat_prints_presence_and_undecodable_samples(tmp_path: Path, capsys) -> None:
    path = tmp_path / "presence.mcap"
    with open(path, "wb") as f:
        w = Writer(f)
        w.start()
        key = keys.alive("c", "probe", "a")
        put = w.register_channel(key, "", 0, {"zenoh_encoding": "zenoh/bytes", "kind": "put", "raw": "false",
                                              "presence": "true"})
        gone = w.register_channel(key, "", 0, {"zenoh_encoding": "zenoh/bytes", "kind": "delete", "raw": "false",
                                               "presence": "true"})
        sid = w.register_schema("Probe/1", "jsonschema", b"{}")
        probe = w.register_channel(keys.probe("c", "a"), "msgpack", sid,
                                   {"zenoh_encoding": codec.encoding_of(Probe), "kind": "put", "raw": "false"})
        w.add_message(put, 1, b"", 1, 0)
        w.add_message(probe, 2, b"", 2, 0)          # an empty payload on a msgpack channel
        w.add_message(probe, 3, b"\xc1", 3, 0)      # a byte msgpack never uses
        w.add_message(gone, 4, b"", 4, 0)
        w.finish()
    rc, out, err = _run(["log", "cat", str(path)], capsys)
    assert rc == 0, err
    lines = out.splitlines()
    assert [('"presence"' in line, '"undecodable"' in line) for line in lines] == \
        [(True, False), (False, True), (False, True), (False, False)]
    assert '"presence-gone"' in lines[3]


def test_an_unexpected_exception_is_one_line_naming_the_command(monkeypatch, capsys) -> None:
    from geobdi.commands import status

    def broken(args):
        raise RuntimeError("a bug\nwith a second line")

    monkeypatch.setattr(status, "run", broken)
    rc, out, err = _run(["status"], capsys)
    assert rc == cli.EXIT_INTERNAL
    assert err.strip() == "geobdi status: internal error: RuntimeError: a bug (run with -vv for the traceback)"
    rc, out, err = _run(["status", "-vv"], capsys)
    assert rc == cli.EXIT_INTERNAL and "Traceback" in err and "RuntimeError: a bug" in err
