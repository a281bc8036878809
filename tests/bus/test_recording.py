"""Recorder, log tools and replay, with real processes on loopback."""

from __future__ import annotations

import json
import signal
import time
from pathlib import Path

import msgpack
import pytest
import zenoh
from mcap.reader import make_reader
from mcap.writer import Writer

from bus import codec, keys
from bus.config import BusOptions
from bus.messages import Probe
from bus.presence import PresenceWatch
from bus.session import Bus, open_session
from geobdi.supervise import geobdi_command
from tests.conftest import probe_argv, run_geobdi


def _session(router, cell: str = "test") -> zenoh.Session:
    return open_session(BusOptions(cell=cell, connect=(router.endpoint,)))


def _wait_present(router, cell: str, wanted, timeout_s: float = 20) -> None:
    with _session(router, cell) as s:
        watch = PresenceWatch(s, cell).setup()
        try:
            watch.wait_for(wanted, timeout_s)
        finally:
            watch.shutdown()


def _dumped(path: Path) -> list[bytes]:
    with open(path, "rb") as f:
        return list(msgpack.Unpacker(f, raw=False))


def test_recording_holds_exactly_what_was_published(procs, router, tmp_path: Path) -> None:
    out = tmp_path / "run.mcap"
    procs.start("recorder", geobdi_command("record", "--out", str(out), *router.flags()))
    counts = {"p1": 300, "p2": 200, "p3": 100}
    for name, n in counts.items():
        procs.start(name, probe_argv("pub", *router.flags(), "--name", name, "--count", str(n), "--rate", "2000",
                                     "--wait-for", "recorder", "--dump", str(tmp_path / f"{name}.dump")))
    for name in counts:
        assert procs.get(name).proc.wait(30) == 0, procs.output(name)
    assert procs.stop("recorder") == 0, procs.output("recorder")

    recorded: dict[str, list[bytes]] = {}
    with open(out, "rb") as f:  # the mcap library's own reader, not ours
        reader = make_reader(f)
        summary = reader.get_summary()
        for schema, channel, message in reader.iter_messages():
            if channel.topic.startswith("cell/test/probe/"):
                assert channel.message_encoding == "msgpack"
                assert schema is not None and schema.name == "Probe/1" and schema.encoding == "jsonschema"
                assert channel.metadata["zenoh_encoding"] == "application/msgpack;Probe/1"
                assert message.publish_time == msgpack.unpackb(message.data)["_ns"]
                recorded.setdefault(channel.topic, []).append(message.data)
    assert summary is not None
    for name, n in counts.items():
        assert recorded[f"cell/test/probe/{name}"] == _dumped(tmp_path / f"{name}.dump")
        assert len(recorded[f"cell/test/probe/{name}"]) == n
    # presence was recorded too, though `**` does not match `@alive`
    topics = {c.topic for c in summary.channels.values()}
    assert "cell/test/@alive/probe/p1" in topics

    res = run_geobdi("log", "info", str(out), "--json")
    assert res.returncode == 0, res.stderr
    doc = json.loads(res.stdout)
    assert doc["channels"]["cell/test/probe/p1"] == 300
    assert doc["types"]["cell/test/probe/p2"] == "Probe/1"
    assert doc["messages"] >= 600 and doc["end_ns"] >= doc["start_ns"] > 0

    res = run_geobdi("log", "cat", str(out), "--keys", "cell/test/probe/p3", "--limit", "5")
    lines = [json.loads(x) for x in res.stdout.splitlines()]
    assert [x["data"]["n"] for x in lines] == [1, 2, 3, 4, 5]
    assert all(x["key"] == "cell/test/probe/p3" and x["type"] == "Probe/1" for x in lines)


def test_undecodable_payload_is_counted_recorded_raw_and_survived(procs, router, tmp_path: Path) -> None:
    out = tmp_path / "raw.mcap"
    procs.start("recorder", geobdi_command("record", "--out", str(out), *router.flags()))
    _wait_present(router, "test", [("recorder", "recorder")])
    with _session(router) as s:
        bad = s.declare_publisher("cell/test/junk", encoding=zenoh.Encoding("application/msgpack;Probe/1"),
                                  congestion_control=zenoh.CongestionControl.BLOCK)
        bad.put(b"\xc1\xc1 not msgpack")
        s.put("cell/test/text", "plain text", encoding=zenoh.Encoding.TEXT_PLAIN)
        bus = Bus(s, "test")
        for n in range(1, 11):
            bus.put(keys.probe("test", "after"), Probe(n))
        time.sleep(0.5)  # samples in flight reach the recorder before it is told to stop
        bus.close()
    assert procs.stop("recorder") == 0
    err = procs.output("recorder")
    assert "2 payloads did not decode" in err and "cell/test/junk" in err
    res = run_geobdi("log", "cat", str(out), "--keys", "cell/test/**")
    lines = [json.loads(x) for x in res.stdout.splitlines()]
    raw = [x for x in lines if x["type"] == "raw"]
    assert {x["key"] for x in raw} == {"cell/test/junk", "cell/test/text"}
    assert bytes.fromhex(next(x for x in raw if x["key"] == "cell/test/junk")["data"]["raw_hex"]) == b"\xc1\xc1 not msgpack"
    assert [x["data"]["n"] for x in lines if x["key"] == "cell/test/probe/after"] == list(range(1, 11))


def test_killed_recorder_loses_nothing_that_was_flushed(procs, router, tmp_path: Path) -> None:
    out = tmp_path / "killed.mcap"
    procs.start("recorder", geobdi_command("record", "--out", str(out), "--flush-period", "0.5",
                             *router.flags()))
    procs.start("pub", probe_argv("pub", *router.flags(), "--name", "k", "--count", "2000", "--rate", "4000",
                                  "--wait-for", "recorder"))
    assert procs.get("pub").proc.wait(30) == 0
    time.sleep(1.5)  # three flush periods: everything published is now in closed chunks
    procs.get("recorder").proc.send_signal(signal.SIGKILL)
    procs.get("recorder").proc.wait(5)

    res = run_geobdi("log", "info", str(out))
    assert res.returncode == 2
    assert "log recover" in res.stderr and "Traceback" not in res.stderr

    saved = tmp_path / "saved.mcap"
    res = run_geobdi("log", "recover", str(out), "-o", str(saved))
    assert res.returncode == 0, res.stderr
    assert "saved" in res.stdout
    res = run_geobdi("log", "info", str(saved), "--json")
    assert res.returncode == 0, res.stderr
    assert json.loads(res.stdout)["channels"]["cell/test/probe/k"] == 2000


def _write_stream(path: Path, cell: str, n: int, period_ns: int) -> None:
    """A recording of a steady stream, written directly (exact timestamps)."""
    with open(path, "wb") as f:
        w = Writer(f)
        w.start()
        sid = w.register_schema("Probe/1", "jsonschema", b"{}")
        cid = w.register_channel(keys.probe(cell, "s"), "msgpack", sid,
                                 {"zenoh_encoding": codec.encoding_of(Probe), "kind": "put", "raw": "false"})
        t0 = 1_700_000_000_000_000_000
        for i in range(n):
            t = t0 + i * period_ns
            w.add_message(cid, t, codec.encode(Probe(i + 1), stamp_ns=t, seq=i + 1), t, i + 1)
        w.finish()


def test_replay_into_another_cell_delivers_everything_in_order_on_time(procs, router, tmp_path: Path) -> None:
    src = tmp_path / "stream.mcap"
    n = 1000
    _write_stream(src, "test", n, 1_000_000)  # 1 kHz for one second
    recv = tmp_path / "recv.tsv"
    procs.start("sink", probe_argv("sink", *router.flags("sim-01"), "--keys", "cell/sim-01/**",
                                   "--count", str(n), "--timeout", "30", "--out", str(recv)))
    _wait_present(router, "sim-01", [("sink", "sink")])
    res = run_geobdi("replay", str(src), "--connect", router.endpoint, "--cell", "sim-01")
    assert res.returncode == 0, res.stderr
    assert procs.get("sink").proc.wait(30) == 0, procs.output("sink")
    rows = [line.split("\t") for line in recv.read_text().splitlines()]
    assert len(rows) == n
    assert {r[1] for r in rows} == {"cell/sim-01/probe/s"}
    ns = [codec.decode(r[1], bytes.fromhex(r[2]), r[3]).message.n for r in rows]
    assert ns == list(range(1, n + 1))
    t = [int(r[0]) for r in rows]
    gaps_err = sorted(abs((b - a) - 1_000_000) for a, b in zip(t, t[1:]))
    p99 = gaps_err[int(0.99 * len(gaps_err))]
    assert p99 < 5_000_000, f"p99 gap error {p99 / 1e6:.2f} ms"
    span = (t[-1] - t[0]) / 1e9
    assert 0.95 < span < 1.1


@pytest.mark.parametrize("content", [b"", b"garbage, not an mcap file at all", b"\x89MCAP0\r\n\x01\x02"])
def test_log_info_on_bad_file_exits_2(tmp_path: Path, content: bytes) -> None:
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(content)
    res = run_geobdi("log", "info", str(bad))
    assert res.returncode == 2
    assert str(bad) in res.stderr and "Traceback" not in res.stderr
    assert len(res.stderr.strip().splitlines()) == 1


def test_log_info_on_truncated_file_exits_2(tmp_path: Path) -> None:
    good = tmp_path / "good.mcap"
    _write_stream(good, "test", 500, 1_000_000)
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(good.read_bytes()[: good.stat().st_size // 2])
    res = run_geobdi("log", "info", str(cut))
    assert res.returncode == 2 and "log recover" in res.stderr and "Traceback" not in res.stderr
    res = run_geobdi("log", "cat", str(cut))
    assert res.returncode == 2 and "Traceback" not in res.stderr


def test_connect_to_nothing_fails_fast_and_clearly() -> None:
    from geobdi.supervise import free_port

    start = time.monotonic()
    res = run_geobdi("status", "--connect", f"tcp/127.0.0.1:{free_port()}", timeout_s=20)
    assert time.monotonic() - start < 10
    assert res.returncode == 2
    assert "cannot reach the bus" in res.stderr and "Traceback" not in res.stderr


def test_status_lists_live_processes_within_a_second(procs, router, tmp_path: Path) -> None:
    procs.start("recorder", geobdi_command("record", "--out", str(tmp_path / "s.mcap"),
                             *router.flags()))
    _wait_present(router, "test", [("recorder", "recorder")])
    start = time.monotonic()
    res = run_geobdi("status", *router.flags(), "--json")
    assert res.returncode == 0, res.stderr
    assert {"role": "recorder", "name": "recorder"} in json.loads(res.stdout)
    assert time.monotonic() - start < 3.0  # includes starting Python; the query itself waits <= 0.8 s


def test_recorder_killed_while_traffic_flows_loses_at_most_one_flush_period(procs, router, tmp_path: Path) -> None:
    out = tmp_path / "midrun.mcap"
    flush_s = 0.5
    procs.start("recorder", geobdi_command("record", "--out", str(out), "--flush-period", str(flush_s),
                                           *router.flags()))
    procs.start("pub", probe_argv("pub", *router.flags(), "--name", "m", "--count", "6000", "--rate", "1000",
                                  "--wait-for", "recorder"))
    _wait_present(router, "test", [("probe", "m")])
    time.sleep(2.0)  # traffic is flowing; kill in the middle of it
    kill_ns = time.time_ns()
    procs.get("recorder").proc.send_signal(signal.SIGKILL)
    procs.get("recorder").proc.wait(5)
    saved = tmp_path / "saved.mcap"
    res = run_geobdi("log", "recover", str(out), "-o", str(saved))
    assert res.returncode == 0, res.stderr
    with open(saved, "rb") as f:
        got = [(m.sequence, m.publish_time) for _, c, m in make_reader(f).iter_messages()
               if c.topic == "cell/test/probe/m"]
    seqs = [s for s, _ in got]
    assert seqs == list(range(1, len(seqs) + 1))  # a gap-free prefix of what was published
    newest_s = (kill_ns - max(t for _, t in got)) / 1e9
    assert newest_s < flush_s + 0.3, f"lost the last {newest_s:.2f} s (flush period {flush_s} s)"


def test_record_keys_filter(procs, router, tmp_path: Path) -> None:
    out = tmp_path / "filtered.mcap"
    procs.start("recorder", geobdi_command("record", "--out", str(out), "--keys", "cell/test/probe/a",
                                           *router.flags()))
    _wait_present(router, "test", [("recorder", "recorder")])
    for name in ("a", "b"):
        procs.start(name, probe_argv("pub", *router.flags(), "--name", name, "--count", "50", "--rate", "1000"))
    for name in ("a", "b"):
        assert procs.get(name).proc.wait(30) == 0
    assert procs.stop("recorder") == 0
    res = run_geobdi("log", "info", str(out), "--json")
    assert json.loads(res.stdout)["channels"] == {"cell/test/probe/a": 50}
