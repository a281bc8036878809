"""The geometry server in its own process, asked by other processes over a real router."""

from __future__ import annotations

import json
import threading
import time

import zenoh

from bus import codec, keys
from bus.config import BusOptions
from bus.messages import GeometryAudit, GeometryReply, GeometryRequest
from bus.presence import PresenceWatch
from bus.session import Bus, open_session
from geometry_server.client import GeometryClient, GeometryUnavailable
from geobdi.supervise import geobdi_command
from tests.conftest import announce_subscribed, run_geobdi

CELL = "geo"


def _start_server(procs, router) -> None:
    procs.start("geometry", geobdi_command("geometry", *router.flags(CELL), "--speed-factor", "20"))
    with open_session(BusOptions(cell=CELL, connect=(router.endpoint,))) as s:
        watch = PresenceWatch(s, CELL).setup()
        try:
            watch.wait_for([("geometry", "server")], timeout_s=60)
        finally:
            watch.shutdown()


def test_query_from_another_process(procs, router) -> None:
    _start_server(procs, router)
    res = run_geobdi("query", "canMov", "k1", "curr", "gr1", "--json", *router.flags(CELL))
    assert res.returncode == 0, res.stderr + procs.output("geometry")
    doc = json.loads(res.stdout)
    assert doc["ok"] is True
    assert len(doc["plan"]["waypoints"]) >= 2 and len(doc["plan"]["waypoints"]) == len(doc["plan"]["times"])
    assert all(len(q) == 6 for q in doc["plan"]["waypoints"])
    assert doc["planning_ms"] > 0

    res = run_geobdi("query", "canFly", "k1", *router.flags(CELL))
    assert res.returncode == 2
    assert "unknown predicate 'canFly'" in res.stderr

    res = run_geobdi("query", "canMov", "k1", "curr", *router.flags(CELL))  # wrong arity
    assert res.returncode == 2 and "canMov" in res.stderr


def test_bad_payloads_get_error_replies_and_audit_holds_everything(procs, router) -> None:
    _start_server(procs, router)
    with open_session(BusOptions(cell=CELL, connect=(router.endpoint,))) as s:
        audits: list[GeometryAudit] = []
        lock = threading.Lock()

        def on_audit(sample: zenoh.Sample) -> None:
            env = codec.decode(str(sample.key_expr), sample.payload.to_bytes(), str(sample.encoding))
            with lock:
                audits.append(env.message)

        sub = s.declare_subscriber(keys.geometry_audit(CELL), on_audit)
        with open_session(BusOptions(cell=CELL, connect=(router.endpoint,))) as watcher:
            announce_subscribed(s, watcher, CELL, "audit")
        # not msgpack at all
        replies = list(s.get(keys.geometry_int(CELL), payload=b"\xc1 junk",
                             encoding=zenoh.Encoding("application/msgpack;GeometryRequest/1"), timeout=10))
        assert len(replies) == 1 and replies[0].ok is not None
        env = codec.decode("r", replies[0].ok.payload.to_bytes(), str(replies[0].ok.encoding))
        assert isinstance(env.message, GeometryReply) and env.message.ok is False
        assert keys.geometry_int(CELL) in env.message.error and "not msgpack" in env.message.error

        bus = Bus(s, CELL)
        client = GeometryClient(bus, requester="test")
        # unknown object, then a good query: the server is still serving
        bad = client.ask(GeometryRequest("int", "canMov", ("k1", "curr", "nothing")))
        assert not bad.ok and "unknown object 'nothing'" in bad.error
        good = client.ask(GeometryRequest("int", "canMov", ("k1", "curr", "gr1")))
        assert good.ok and good.plan is not None

        # several agents at once
        futs = [client.ask_async(GeometryRequest("int", "canMov", (arm, "curr", tool)))
                for arm, tool in [("k1", "gr1"), ("k2", "gr4"), ("k1", "gr2"), ("k2", "gr4")]]
        results = [f.result(60) for f in futs]
        assert all(r.error == "" for r in results)
        assert any(r.ok for r in results)

        deadline = time.monotonic() + 10
        while time.monotonic() < deadline:
            with lock:
                if len(audits) >= 7:
                    break
            time.sleep(0.05)
        sub.undeclare()
        bus.close()
    with lock:
        assert len(audits) == 7
        assert any(a.request.get("undecodable") for a in audits)
        assert any(a.request.get("args") == ["k1", "curr", "nothing"] and a.reply["ok"] is False for a in audits)
        assert all(a.duration_ns >= 0 for a in audits)


def test_no_server_is_a_clear_error_then_a_late_server_answers(procs, router) -> None:
    """A client made before the server exists fails clearly, then (same client, same declared querier)
    gets answers once a server appears."""
    with open_session(BusOptions(cell=CELL, connect=(router.endpoint,))) as s:
        bus = Bus(s, CELL)
        with GeometryClient(bus) as client:
            request = GeometryRequest("int", "canMov", ("k1", "curr", "gr1"))
            fut = client.ask_async(request, timeout_s=2)
            try:
                fut.result(10)
                raise AssertionError("expected GeometryUnavailable")
            except GeometryUnavailable as exc:
                assert f"no geometry server answers on cell/{CELL}/geometry/int" in str(exc)
            try:
                client.ask(request, timeout_s=2)
                raise AssertionError("expected GeometryUnavailable")
            except GeometryUnavailable:
                pass
            _start_server(procs, router)
            assert client.ask(request, timeout_s=2).ok is True
            assert client.ask_async(request, timeout_s=2).result(10).ok is True
        bus.close()


def test_server_without_a_router_becomes_the_router(procs, monkeypatch) -> None:
    """Two terminals, as a newcomer does it: `geobdi geometry`, then `geobdi query` (no --connect anywhere)."""
    from geobdi.supervise import free_port

    endpoint = f"tcp/127.0.0.1:{free_port()}"
    monkeypatch.setenv("GEOBDI_CONNECT", endpoint)  # the "default" endpoint, on a free port for the test
    procs.env["GEOBDI_CONNECT"] = endpoint
    procs.start("geometry", geobdi_command("geometry", "--cell", CELL))
    deadline = time.monotonic() + 60
    while True:
        res = run_geobdi("query", "canMov", "k1", "curr", "gr1", "--json", "--cell", CELL, timeout_s=60)
        if res.returncode == 0 or time.monotonic() > deadline:
            break
        time.sleep(0.5)
    assert res.returncode == 0, res.stderr + procs.output("geometry")
    assert json.loads(res.stdout)["ok"] is True
    assert "this process is the router" in procs.output("geometry")


def test_act_streams_joint_states_at_20_hz_or_more(procs, router) -> None:
    procs.start("geometry", geobdi_command("geometry", *router.flags(CELL), "--speed-factor", "1"))
    with open_session(BusOptions(cell=CELL, connect=(router.endpoint,))) as s:
        watch = PresenceWatch(s, CELL).setup()
        watch.wait_for([("geometry", "server")], timeout_s=60)
        watch.shutdown()
        states: list[tuple[int, dict]] = []
        lock = threading.Lock()

        def on_world(sample: zenoh.Sample) -> None:
            env = codec.decode(str(sample.key_expr), sample.payload.to_bytes(), str(sample.encoding))
            with lock:
                states.append((time.monotonic_ns(), env.message.joints))

        sub = s.declare_subscriber(keys.geometry_world(CELL), on_world)
        with open_session(BusOptions(cell=CELL, connect=(router.endpoint,))) as watcher:
            announce_subscribed(s, watcher, CELL, "world")
        bus = Bus(s, CELL)
        reply = GeometryClient(bus).ask(GeometryRequest("act", "canMovGr", ("k1", "gr5", "curr", "pc")))
        assert reply.ok, reply.reason or reply.error
        duration_s = reply.plan["times"][-1]
        assert duration_s > 0.2
        time.sleep(0.2)
        sub.undeclare()
        bus.close()
    with lock:
        moving = [(t, j) for t, j in states if "k1" in j]
    assert len(moving) >= 2
    span_s = (moving[-1][0] - moving[0][0]) / 1e9
    rate_hz = (len(moving) - 1) / span_s
    assert rate_hz >= 20, f"{len(moving)} joint states over {span_s:.2f} s"
    final = moving[-1][1]["k1"]
    assert max(abs(a - b) for a, b in zip(final, reply.plan["waypoints"][-1])) < 1e-6
