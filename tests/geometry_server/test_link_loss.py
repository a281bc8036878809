"""A router that dies and comes back: the geometry server and its clients say so, once each, and serve again."""

from __future__ import annotations

import logging
import re
import signal
import time

from bus.config import BusOptions
from bus.messages import GeometryRequest
from bus.presence import PresenceWatch
from bus.session import Bus, open_session
from geobdi.supervise import geobdi_command, wait_for_port
from geometry_server.client import GeometryClient

CELL = "link"
LOST = re.compile(r"lost the router at \d{4}-\d\d-\d\dT\d\d:\d\d:\d\d\.\d{3}Z")
BACK = re.compile(r"reconnected to the router at \d{4}-\d\d-\d\dT[\d:.]+Z after [\d.]+ s")


def _wait_server(router, timeout_s: float = 60) -> None:
    with open_session(BusOptions(cell=CELL, connect=(router.endpoint,))) as s:
        watch = PresenceWatch(s, CELL).setup()
        try:
            watch.wait_for([("geometry", "server")], timeout_s=timeout_s)
        finally:
            watch.shutdown()


def test_server_and_client_log_the_lost_router_and_serve_after_it_returns(procs, router, caplog) -> None:
    procs.start("geometry", geobdi_command("geometry", *router.flags(CELL), "--speed-factor", "20"))
    _wait_server(router)
    caplog.set_level(logging.WARNING, logger="bus.session")
    with open_session(BusOptions(cell=CELL, connect=(router.endpoint,))) as s:
        bus = Bus(s, CELL)
        with GeometryClient(bus, requester="ops") as client:
            assert client.ask(GeometryRequest("describe")).ok
            procs.stop("router", sig=signal.SIGKILL)
            procs.children = [c for c in procs.children if c.name != "router"]
            deadline = time.monotonic() + 10
            while not LOST.search(caplog.text) and time.monotonic() < deadline:
                time.sleep(0.05)
            procs.start("router", geobdi_command("router", "--listen", router.endpoint))
            wait_for_port(router.port, 15)
            _wait_server(router)
            deadline = time.monotonic() + 15
            while not BACK.search(caplog.text) and time.monotonic() < deadline:
                time.sleep(0.05)
            assert client.ask(GeometryRequest("describe")).ok  # served again, through the new router
        bus.close()
    mine = [r.getMessage() for r in caplog.records if "geometry client ops" in r.getMessage()]
    assert len([m for m in mine if LOST.search(m)]) == 1 and len([m for m in mine if BACK.search(m)]) == 1, mine
    procs.stop("geometry")
    text = procs.output("geometry")
    assert len(LOST.findall(text)) == 1 and len(BACK.findall(text)) == 1, text
    assert "geometry server: lost the router at" in text and "geometry server: reconnected to the router" in text
