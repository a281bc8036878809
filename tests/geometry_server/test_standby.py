"""One geometry server per cell, a standby that takes over with the published world, and retried acts.

Real processes on a real router (free ports): `geobdi geometry`, `geobdi geometry --standby`, `geobdi query`.
"""

from __future__ import annotations

import json
import re
import signal
import subprocess
import threading
import time

import zenoh

from bus import codec, keys
from bus.config import BusOptions
from bus.messages import GeometryReply, GeometryRequest
from bus.presence import wait_for_roles
from bus.session import Bus, open_session
from geobdi.supervise import free_port, geobdi_command
from geometry_server.client import GeometryClient
from tests.conftest import _env, announce_subscribed, run_geobdi

CELL = "standby"
GR7_EPC = "urn:epc:id:sgtin:4012345.066601.7"
ACT = GeometryRequest("act", "canMov", ("k1", "curr", "gr1"), "test", request_id="test-act-1")


def _start(procs, router, name: str, *flags: str, speed: str = "20") -> None:
    procs.start(name, geobdi_command("geometry", *router.flags(CELL), "--speed-factor", speed, *flags))


def _wait(router, *roles) -> None:
    with open_session(BusOptions(cell=CELL, connect=(router.endpoint,))) as s:
        wait_for_roles(s, CELL, list(roles), timeout_s=60)


def _zid(output: str) -> str:
    """The zenoh id a server process printed first ("serving ... (zenoh id X)", or as a standby "standby ... (zenoh id X)")."""
    m = re.search(r"\(zenoh id ([0-9a-f]+)\)", output)
    assert m, output
    return m.group(1)


def _first_reply(reply: GeometryReply) -> GeometryReply:
    """The reply without what says how it travelled (replayed, retries)."""
    return GeometryReply(reply.ok, reply.facts, reply.plan, reply.reason, reply.planning_ms, reply.error,
                         {k: v for k, v in reply.extra.items() if k not in ("replayed", "retries")})


def _world(client: GeometryClient) -> tuple[dict, tuple[str, ...]]:
    world = dict(client.ask(GeometryRequest("world")).extra["world"])
    world.pop("version")
    return world, client.ask(GeometryRequest("facts", "att")).facts


def test_a_second_server_refuses_to_start_and_names_the_first(procs, router) -> None:
    _start(procs, router, "geo1")
    _wait(router, ("geometry", "server"))
    res = run_geobdi("geometry", *router.flags(CELL))
    assert res.returncode == 2, res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in res.stderr
    zid = _zid(procs.output("geo1"))
    assert f"a geometry server is already running in cell {CELL} (presence geometry/server, zenoh id {zid})" in lines[0]
    assert "--standby" in lines[0]
    assert procs.get("geo1").proc.poll() is None  # the first one serves on


def test_two_servers_started_at_once_end_with_one(procs, router) -> None:
    for name in ("racer1", "racer2"):
        _start(procs, router, name)
    _wait(router, ("geometry", "server"))
    deadline = time.monotonic() + 60
    while not procs.dead() and time.monotonic() < deadline:
        time.sleep(0.05)  # the loser exits right after its claim
    dead = procs.dead()
    assert len(dead) == 1, [procs.output(n) for n in ("racer1", "racer2")]
    loser = dead[0]
    out = procs.output(loser.name)
    assert loser.proc.returncode == 2 and "Traceback" not in out
    assert "geometry server is already running" in out or "wins the tie-break" in out
    winner = "racer2" if loser.name == "racer1" else "racer1"
    assert _zid(procs.output(winner)) in out


def test_a_standby_takes_over_with_the_published_world_and_replays_completed_acts(procs, router) -> None:
    _start(procs, router, "geo1")
    _wait(router, ("geometry", "server"))
    _start(procs, router, "standby", "--standby")
    _wait(router, "geometry-standby")

    # The same act twice with one id, from the command line: it moves once; both replies are equal.
    argv = ("query", "canMov", "k2", "curr", "gr4", "--act", "--request-id", "cli-act-1", *router.flags(CELL))
    one, two = run_geobdi(*argv, "--json"), run_geobdi(*argv, "--json")
    assert one.returncode == 0 and two.returncode == 0, one.stderr + two.stderr
    doc1, doc2 = json.loads(one.stdout), json.loads(two.stdout)
    assert "replayed" not in doc1 and doc2.pop("replayed") is True
    assert doc1 == doc2
    text = run_geobdi(*argv)
    assert "note: the server had already served this request id" in text.stdout

    with open_session(BusOptions(cell=CELL, connect=(router.endpoint,))) as s:
        bus = Bus(s, CELL)
        with GeometryClient(bus, requester="test") as client:
            first = client.ask(ACT)
            assert first.ok and first.plan is not None and "at(k1,gr1)" in first.facts
            added = client.ask(GeometryRequest("add_body", params={"epc": GR7_EPC, "slot": 5}))
            assert "gripper(gr7)" in added.facts
            before = _world(client)
            assert before[0]["bodies"]["gr7"]["parent"] == "rack/slot5"

            procs.stop("geo1", sig=signal.SIGKILL)  # a crash: no goodbye
            retried = client.ask(ACT)  # a retry of the same act lands on the standby once it took over
            assert retried.extra["replayed"] is True
            assert _first_reply(retried) == _first_reply(first)
            assert _world(client) == before  # nothing moved again, and gr7 and k1's pose came along
            k1 = before[0]["arms"]["k1"]["q"]
            assert max(abs(a - b) for a, b in zip(k1, first.plan["waypoints"][-1])) < 1e-9
        bus.close()
    out = procs.output("standby")
    assert f"took over from {_zid(procs.output('geo1'))}" in out
    # The new server refuses a second one too, and it is now the one named.
    res = run_geobdi("geometry", *router.flags(CELL))
    assert res.returncode == 2 and _zid(out) in res.stderr


def test_an_act_lost_with_its_server_is_sent_again_and_runs_once_on_the_standby(procs, router) -> None:
    _start(procs, router, "geo1", speed="0.1")  # a motion of seconds, to stop the server in the middle
    _wait(router, ("geometry", "server"))
    _start(procs, router, "standby", "--standby")
    _wait(router, "geometry-standby")
    with open_session(BusOptions(cell=CELL, connect=(router.endpoint,))) as s:
        moving = threading.Event()

        def on_world(sample: zenoh.Sample) -> None:
            env = codec.decode(str(sample.key_expr), sample.payload.to_bytes(), str(sample.encoding))
            if "k1" in env.message.joints:
                moving.set()

        sub = s.declare_subscriber(keys.geometry_world(CELL), on_world)
        with open_session(BusOptions(cell=CELL, connect=(router.endpoint,))) as watcher:
            announce_subscribed(s, watcher, CELL, "world")
        bus = Bus(s, CELL)
        with GeometryClient(bus, requester="test") as client:
            request = GeometryRequest("act", "canMov", ("k1", "curr", "gr2"), "test", request_id="lost-act-1")
            replies: list[object] = []
            t = threading.Thread(target=lambda: replies.append(_ask_or_error(client, request)))
            t.start()
            assert moving.wait(30), procs.output("geo1")
            procs.stop("geo1", sig=signal.SIGKILL)  # mid-motion: the reply is lost with it
            t.join(90)
            assert replies and isinstance(replies[0], GeometryReply), replies
            reply = replies[0]
            # What really happened: the first server died mid-motion (its act never completed, so the
            # standby did not know its id); the client sent it again and the standby ran it.
            assert reply.ok and reply.extra["retries"] >= 1 and "replayed" not in reply.extra
            world, _ = _world(client)
            assert max(abs(a - b) for a, b in zip(world["arms"]["k1"]["q"], reply.plan["waypoints"][-1])) < 1e-9
            again = client.ask(request)  # and now it is done: a further retry replays it
            assert again.extra["replayed"] is True and _first_reply(again) == _first_reply(reply)
        sub.undeclare()
        bus.close()


def test_a_server_stopped_mid_act_finishes_it_before_the_standby_takes_over(procs, router) -> None:
    """A graceful stop (SIGINT) lets the act in progress end; the standby takes over with the world after it."""
    _start(procs, router, "geo1", speed="0.1")
    _wait(router, ("geometry", "server"))
    _start(procs, router, "standby", "--standby")
    _wait(router, "geometry-standby")
    with open_session(BusOptions(cell=CELL, connect=(router.endpoint,))) as s:
        moving = threading.Event()
        sub = s.declare_subscriber(keys.geometry_world(CELL), lambda _sample: moving.set())
        with open_session(BusOptions(cell=CELL, connect=(router.endpoint,))) as watcher:
            announce_subscribed(s, watcher, CELL, "world")
        bus = Bus(s, CELL)
        with GeometryClient(bus, requester="test") as client:
            request = GeometryRequest("act", "canMov", ("k1", "curr", "gr2"), "test", request_id="stopped-act-1")
            replies: list[object] = []
            t = threading.Thread(target=lambda: replies.append(_ask_or_error(client, request)))
            t.start()
            assert moving.wait(30), procs.output("geo1")
            stopper = threading.Thread(target=lambda: procs.stop("geo1", timeout_s=30))
            stopper.start()
            t.join(90)
            stopper.join(60)
            assert replies and isinstance(replies[0], GeometryReply), replies
            reply = replies[0]
            assert reply.ok  # geo1 finished it and answered (or, had that reply been lost, the standby replays it)
            _wait(router, ("geometry", "server"))
            world, _ = _world(client)  # asked of the standby now
            logs = procs.output("geo1") + procs.output("standby")
            assert "took over" in logs
            assert max(abs(a - b) for a, b in zip(world["arms"]["k1"]["q"], reply.plan["waypoints"][-1])) < 1e-9, \
                f"retries={reply.extra.get('retries')} replayed={reply.extra.get('replayed')}\n{logs}"
            again = client.ask(request)
            assert again.extra["replayed"] is True and _first_reply(again) == _first_reply(reply)
        sub.undeclare()
        bus.close()


def _ask_or_error(client: GeometryClient, request: GeometryRequest) -> object:
    try:
        return client.ask(request, timeout_s=60)
    except Exception as exc:  # the test thread reports it instead of dying silently
        return exc


def test_a_standby_refuses_a_server_that_is_its_own_router(procs, monkeypatch) -> None:
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    monkeypatch.setenv("GEOBDI_CONNECT", endpoint)  # the "default" endpoint, on a free port for the test
    procs.env["GEOBDI_CONNECT"] = endpoint
    procs.start("geo1", geobdi_command("geometry", "--cell", CELL))
    deadline = time.monotonic() + 60
    while True:  # the server opens its router only after loading the cell
        try:
            with open_session(BusOptions(cell=CELL, connect=(endpoint,))) as s:
                wait_for_roles(s, CELL, [("geometry", "server")], timeout_s=60)
            break
        except Exception:
            if time.monotonic() > deadline:
                raise
            time.sleep(0.2)
    res = subprocess.run(geobdi_command("geometry", "--standby", "--cell", CELL), capture_output=True, text=True,
                         timeout=60, env=_env())  # GEOBDI_CONNECT from monkeypatch: the server's own router
    assert res.returncode == 2, res.stderr
    assert "is also the cell's router" in res.stderr and "Traceback" not in res.stderr

