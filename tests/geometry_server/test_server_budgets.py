"""No request stalls the others, and SIGTERM stops the server whatever it is doing (real processes, real Zenoh)."""

from __future__ import annotations

import signal
import time

import numpy as np

from bus.config import BusOptions
from bus.messages import GeometryRequest
from bus.presence import PresenceWatch
from bus.session import Bus, open_session
from geometry_server.client import GeometryClient, GeometryUnavailable
from geobdi.supervise import geobdi_command

CELL = "budgets"
# k1 against the table of ws2: the bounds overlap, no witness exists, so coll samples all it may (limits.max_samples)
MAXIMAL_COLL = GeometryRequest("facts", "coll", ("k1", "ws2"), "test", {"samples": 5000})


def _start_server(procs, router, speed_factor: str = "20"):
    child = procs.start("geometry", geobdi_command("geometry", *router.flags(CELL), "--speed-factor", speed_factor))
    with open_session(BusOptions(cell=CELL, connect=(router.endpoint,))) as s:
        watch = PresenceWatch(s, CELL).setup()
        try:
            watch.wait_for([("geometry", "server")], timeout_s=60)
        finally:
            watch.shutdown()
    return child


def _timed(client: GeometryClient, request: GeometryRequest) -> tuple[float, object]:
    t0 = time.perf_counter()
    reply = client.ask(request, timeout_s=30)
    return time.perf_counter() - t0, reply


def test_describe_world_att_and_the_other_arms_int_answer_at_once_while_a_maximal_coll_runs(procs, router) -> None:
    _start_server(procs, router)
    with open_session(BusOptions(cell=CELL, connect=(router.endpoint,))) as s:
        bus = Bus(s, CELL)
        with GeometryClient(bus, requester="test") as client:
            idle = [_timed(client, GeometryRequest("describe"))[0] for _ in range(10)]
            coll = client.ask_async(MAXIMAL_COLL, timeout_s=60)
            # replies on one route come in order: once this one is back, the coll has been handed to its lane
            client.ask(GeometryRequest("describe"), timeout_s=30)
            quick: list[float] = []
            for _ in range(15):
                for request in (GeometryRequest("describe"), GeometryRequest("world"), GeometryRequest("facts", "att")):
                    dt, reply = _timed(client, request)
                    assert reply.ok and not reply.error, reply.error
                    quick.append(dt)
            ints = []
            for arm, target in (("k1", "gr1"), ("k2", "gr4"), ("k1", "ws1")):
                dt, reply = _timed(client, GeometryRequest("int", "canMov", (arm, "curr", target)))
                assert reply.ok, reply.reason or reply.error
                ints.append(dt)
            assert not coll.done(), "the coll ended before the measurements: it no longer overlaps them"
        bus.close()
    p50, p90, worst = (float(np.percentile(quick, p)) for p in (50, 90, 100))
    # measured here: p50 ~1 ms, max 2-28 ms (idle describe ~0.6 ms); before, all of them waited for the coll (~20 s)
    assert p50 < 0.02 and p90 < 0.05 and worst < 0.25, \
        f"describe/world/att took p50 {p50 * 1e3:.1f}, p90 {p90 * 1e3:.1f}, max {worst * 1e3:.1f} ms " \
        f"(idle describe p50 {np.median(idle) * 1e3:.1f} ms) beside a maximal coll"
    # first INTs of each (cold IK): measured 50-250 ms beside the coll, ~100 ms alone
    assert max(ints) < 1.0, f"INT took {[round(t * 1e3) for t in ints]} ms beside a maximal coll"


def test_sigterm_stops_the_server_within_2_s_during_a_maximal_coll_and_a_motion(procs, router) -> None:
    child = _start_server(procs, router, speed_factor="0.05")  # the motion would take a minute
    with open_session(BusOptions(cell=CELL, connect=(router.endpoint,))) as s:
        bus = Bus(s, CELL)
        with GeometryClient(bus, requester="test") as client:
            coll = client.ask_async(MAXIMAL_COLL, timeout_s=60)
            motion = client.ask_async(GeometryRequest("act", "canMovGr", ("k1", "gr5", "curr", "pc")), timeout_s=60)
            queued = client.ask_async(GeometryRequest("int", "canMov", ("k1", "curr", "gr1")), timeout_s=60)
            client.ask(GeometryRequest("describe"), timeout_s=30)  # all three have reached their lanes
            deadline = time.monotonic() + 30
            while client.ask(GeometryRequest("world"), timeout_s=30).extra["world"]["moving"] != ["k1"]:
                assert time.monotonic() < deadline and not motion.done(), "k1 never started moving"
            t0 = time.monotonic()
            child.proc.send_signal(signal.SIGTERM)
            code = child.proc.wait(timeout=10)
            took = time.monotonic() - t0
            for fut in (coll, motion, queued):  # each gets an answer or learns the server is gone; none hangs
                try:
                    reply = fut.result(5)
                    assert reply.ok or reply.error, reply
                except GeometryUnavailable:
                    pass
        bus.close()
    assert code == 0, procs.output("geometry")
    assert took < 2.0, f"the server took {took:.2f} s to stop after SIGTERM"
    assert "Traceback" not in procs.output("geometry"), procs.output("geometry")
