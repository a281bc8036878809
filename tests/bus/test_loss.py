"""Loss made loud: full schemas, an MCAP checker's verdict, router loss and stalled subscribers marked in the
recording, `_seq` holes in `log info`, the payload limit, and overlapping `record --keys`."""

from __future__ import annotations

import json
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import zenoh
from mcap.reader import make_reader

from bus import codec, keys
from bus.config import BusOptions
from bus.errors import PayloadTooLarge
from bus.messages import Probe
from bus.presence import PresenceWatch
from bus.session import Bus, open_session
from geobdi.supervise import geobdi_command, wait_for_port
from tests.conftest import probe_argv, run_geobdi

LOST = re.compile(r"lost the router at \d{4}-\d\d-\d\dT\d\d:\d\d:\d\d\.\d{3}Z")
BACK = re.compile(r"reconnected to the router at \d{4}-\d\d-\d\dT\d\d:\d\d:\d\d\.\d{3}Z after [\d.]+ s")


def _wait_present(router, cell: str, wanted, timeout_s: float = 20) -> None:
    with open_session(BusOptions(cell=cell, connect=(router.endpoint,))) as s:
        watch = PresenceWatch(s, cell).setup()
        try:
            watch.wait_for(wanted, timeout_s)
        finally:
            watch.shutdown()


def _info(path: Path) -> dict:
    res = run_geobdi("log", "info", str(path), "--json")
    assert res.returncode == 0, res.stderr
    return json.loads(res.stdout)


def _recorded(path: Path, topic: str) -> list[int]:
    with open(path, "rb") as f:
        return [m.sequence for _, c, m in make_reader(f).iter_messages() if c.topic == topic]


def _doctor(path: Path) -> list[dict]:
    res = subprocess.run([str(Path(sys.executable).with_name("pymcap-cli")), "doctor", str(path), "--format", "jsonl"],
                         capture_output=True, text=True, timeout=60)
    findings = [json.loads(line) for line in res.stdout.splitlines() if line.startswith("{")]
    assert findings, res.stdout + res.stderr
    return findings


def test_every_channel_carries_its_full_schema_and_the_file_passes_the_mcap_doctor(procs, router, tmp_path) -> None:
    out = tmp_path / "typed.mcap"
    procs.start("recorder", geobdi_command("record", "--out", str(out), *router.flags()))
    _wait_present(router, "test", [("recorder", "recorder")])
    from bus.messages import AgentMessage, PlcImage
    with open_session(BusOptions(cell="test", connect=(router.endpoint,))) as s:
        token = s.liveliness().declare_token(keys.alive("test", "probe", "brief"))
        claim = s.liveliness().declare_token("cell/test/@alive/geometry/server/5fc2")  # a deeper liveliness key
        bus = Bus(s, "test")
        bus.put(keys.agent_inbox("test", "k1"), AgentMessage("tell", "rack", "k1", "free(slot5)"))
        bus.put(keys.plc("test", "ws1", "in"), PlcImage("ws1", 1, {"clamp": True}))
        s.put("cell/test/unknown", codec.encode(Probe(1), stamp_ns=1, seq=1),
              encoding=zenoh.Encoding("application/msgpack;Mystery/2"))
        s.put("cell/test/text", "plain", encoding=zenoh.Encoding.TEXT_PLAIN)
        s.delete("cell/test/gone")
        time.sleep(0.3)
        token.undeclare()
        claim.undeclare()
        _wait_present(router, "test", [("recorder", "recorder")])
        time.sleep(0.3)
        bus.close()
    assert procs.stop("recorder") == 0, procs.output("recorder")

    with open(out, "rb") as f:
        summary = make_reader(f).get_summary()
    by_topic: dict[str, list] = {}
    for ch in summary.channels.values():
        by_topic.setdefault(ch.topic, []).append(ch)
    for topic, mt_name in (("cell/test/agent/k1/inbox", "AgentMessage"), ("cell/test/plc/ws1/in", "PlcImage")):
        (ch,) = by_topic[topic]
        schema = summary.schemas[ch.schema_id]
        doc = json.loads(schema.data)
        mt = next(m for m in codec.registered_types() if m.name == mt_name)
        assert schema.name == f"{mt_name}/1" and schema.encoding == "jsonschema"
        assert doc == codec.json_schema(mt)
        assert set(doc["required"]) >= {"station", "scan"} or set(doc["required"]) >= {"performative", "content"}
    # presence: put and delete share one channel, typed Presence/1
    (pres,) = by_topic["cell/test/@alive/probe/brief"]
    assert pres.message_encoding == "msgpack" and summary.schemas[pres.schema_id].name == "Presence/1"
    (deep,) = by_topic["cell/test/@alive/geometry/server/5fc2"]
    assert deep.metadata["presence"] == "true" and deep.metadata["raw"] == "false"
    # no channel without a message encoding; unknown and raw types are named
    assert all(ch.message_encoding for ch in summary.channels.values())
    assert summary.schemas[by_topic["cell/test/unknown"][0].schema_id].name == "Mystery/2"
    assert by_topic["cell/test/text"][0].metadata["raw"] == "true"
    assert summary.schemas[by_topic["cell/test/gone"][0].schema_id].name == "Deleted/1"

    lines = [json.loads(x) for x in run_geobdi("log", "cat", str(out), "--keys", "cell/test/@alive/**").stdout.splitlines()]
    assert [x["data"]["alive"] for x in lines if x["key"].endswith("/brief")] == [True, False]

    findings = _doctor(out)
    bad = [f for f in findings if f.get("severity") in ("error", "warning")]
    assert not bad, bad


def test_router_loss_is_logged_marked_as_a_gap_and_counted_by_seq(procs, router, tmp_path) -> None:
    out = tmp_path / "gap.mcap"
    procs.start("recorder", geobdi_command("record", "--out", str(out), *router.flags()))
    count = 1500
    procs.start("pub", probe_argv("pub", *router.flags(), "--name", "g", "--count", str(count), "--rate", "500",
                                  "--wait-for", "recorder", "--linger", "1.0"))
    _wait_present(router, "test", [("probe", "g")])
    time.sleep(0.5)
    procs.stop("router", sig=signal.SIGKILL)
    lost_at = time.monotonic()
    procs.children = [c for c in procs.children if c.name != "router"]
    procs.start("router", geobdi_command("router", "--listen", router.endpoint))
    wait_for_port(router.port, 15)
    assert procs.get("pub").proc.wait(30) == 0, procs.output("pub")
    assert time.monotonic() - lost_at < 30
    _wait_present(router, "test", [("recorder", "recorder")])
    assert procs.stop("recorder") == 0, procs.output("recorder")

    for name in ("recorder", "pub"):
        text = procs.output(name)
        assert len(LOST.findall(text)) == 1 and len(BACK.findall(text)) == 1, f"{name}:\n{text}"
    doc = _info(out)
    topic = "cell/test/probe/g"
    seqs = _recorded(out, topic)
    assert seqs[-1] == count, "the publisher's last messages arrive after the reconnection"
    missing = doc["missing"].get(topic, 0)
    assert missing > 0 and missing + len(seqs) == count
    assert len(doc["gaps"]) == 1
    gap = doc["gaps"][0]
    assert gap["end_ns"] > gap["start_ns"] and gap["missed"][topic] == missing
    text = run_geobdi("log", "info", str(out)).stdout
    assert "missing" in text and "gap" in text


@pytest.mark.parametrize("traffic, stall_s", [("drop", 2.0), ("block", 7.0)])
def test_a_stalled_recorder_never_loses_messages_silently(procs, router, tmp_path, traffic, stall_s) -> None:
    # A SIGSTOPped recorder while a publisher goes on at 2000 msgs/s of 2 kB. drop: the publisher never
    # waits, the router drops what the recorder cannot take. block: the publisher is held up until Zenoh
    # closes the stalled link (~5 s). Either way every lost message must show in `log info`.
    out = tmp_path / "stalled.mcap"
    procs.start("recorder", geobdi_command("record", "--out", str(out), *router.flags()))
    _wait_present(router, "test", [("recorder", "recorder")])
    rec = procs.get("recorder").proc
    key = keys.probe("test", "s")
    period_s = 1 / 2000
    with open_session(BusOptions(cell="test", connect=(router.endpoint,))) as s:
        bus = Bus(s, "test")
        pub = bus.publisher(key, Probe, reliable=traffic == "block")
        filler = "x" * 2000
        rec.send_signal(signal.SIGSTOP)
        n, longest_put_s = 0, 0.0
        try:
            started = time.monotonic()
            while time.monotonic() - started < stall_s:
                n += 1
                t = time.monotonic()
                pub.put(bus.encode(key, Probe(n, filler)))
                longest_put_s = max(longest_put_s, time.monotonic() - t)
                time.sleep(max(0.0, started + n * period_s - time.monotonic()))
        finally:
            rec.send_signal(signal.SIGCONT)
        _wait_present(router, "test", [("recorder", "recorder")])
        for _ in range(20):  # after the stall, so a hole at the end of the burst shows too
            n += 1
            pub.put(bus.encode(key, Probe(n)))
            time.sleep(0.05)
        time.sleep(0.3)
        bus.close()
    assert procs.stop("recorder") == 0, procs.output("recorder")
    if traffic == "drop":
        assert longest_put_s < 0.5, f"a drop-class put waited {longest_put_s:.1f} s for a stalled subscriber"
    seqs = _recorded(out, key)
    doc = _info(out)
    assert len(seqs) < n - 20, "the stall cost no message on this machine, so this test proves nothing"
    assert seqs[-1] == n
    assert len(seqs) + doc["missing"][key] == n, doc
    assert "missing by _seq" in procs.output("recorder")


def test_payload_limit_is_refused_at_the_sender_with_a_clear_error(router) -> None:
    got: list[int] = []
    with open_session(BusOptions(cell="test", connect=(router.endpoint,))) as a, \
            open_session(BusOptions(cell="test", connect=(router.endpoint,))) as b:
        sub = b.declare_subscriber("cell/test/probe/big", lambda s: got.append(len(s.payload.to_bytes())))
        token = b.liveliness().declare_token(keys.alive("test", "sink", "big"))
        PresenceWatch(a, "test").setup().wait_for([("sink", "big")], 10)
        bus = Bus(a, "test")
        key = keys.probe("test", "big")
        with pytest.raises(PayloadTooLarge) as exc:
            bus.put(key, Probe(1, "x" * codec.MAX_PAYLOAD_BYTES))
        assert key in str(exc.value) and str(codec.MAX_PAYLOAD_BYTES) in str(exc.value)
        bus.put(key, Probe(2, "x" * (codec.MAX_PAYLOAD_BYTES - 100)))
        deadline = time.monotonic() + 10
        while not got and time.monotonic() < deadline:
            time.sleep(0.02)
        assert got and got[0] <= codec.MAX_PAYLOAD_BYTES
        env = codec.decode(key, bus.encode(key, Probe(3)), codec.encoding_of(Probe))
        assert env.seq == 2, "the refused message used no sequence number"
        token.undeclare()
        sub.undeclare()
        bus.close()


def test_overlapping_record_keys_record_each_message_once(procs, router, tmp_path) -> None:
    out = tmp_path / "overlap.mcap"
    procs.start("recorder", geobdi_command("record", "--out", str(out), "--keys", "cell/test/probe/**",
                                           "--keys", "cell/test/probe/a", "--keys", "cell/test/**", *router.flags()))
    _wait_present(router, "test", [("recorder", "recorder")])
    procs.start("a", probe_argv("pub", *router.flags(), "--name", "a", "--count", "40", "--rate", "1000"))
    assert procs.get("a").proc.wait(30) == 0
    time.sleep(0.3)
    assert procs.stop("recorder") == 0
    assert _recorded(out, "cell/test/probe/a") == list(range(1, 41))
    assert _info(out)["missing"] == {}
