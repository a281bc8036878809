"""The PLC as its own controller: a frozen station process trips its PLC's watchdog, a dead one drives it safe."""

from __future__ import annotations

import os
import signal
import time

import psutil

from bus.config import BusOptions
from bus.messages import PlcImage, PlcStatus
from bus.presence import wait_for_roles
from bus.session import open_session
from geobdi.supervise import geobdi_command
from stations.transport import ROLE
from tests.stations.busview import TestAgent, Traffic, alive

CELL = "plcproc"


def test_the_watchdog_trips_while_the_agent_is_frozen_and_the_plc_goes_safe_when_it_dies(procs, router) -> None:
    with open_session(BusOptions(cell=CELL, connect=(router.endpoint,))) as session:
        traffic = Traffic(session, CELL, ("plc",))
        station = procs.start("k1", geobdi_command("station", "k1", *router.flags(CELL), "--speed", "10"))
        procs.wait_until(lambda poll_s: alive(session, CELL, ["k1"], poll_s), 30, "station k1")
        # one station to users: one presence token, and the PLC is a child process of its own
        plcs = psutil.Process(station.proc.pid).children()
        assert [p.cmdline()[2] for p in plcs] == ["stations.plc.process"]
        plc = plcs[0]
        traffic.wait("plc/k1/out", lambda m: isinstance(m, PlcImage) and m.signals["drivesEnabled"] is True)
        traffic.wait("plc/k1/status", lambda m: isinstance(m, PlcStatus) and not m.tripped)

        # the agent's process frozen: its PLC keeps scanning, the watchdog (1 s) trips, outputs go safe
        mark_status, mark_out = traffic.since("plc/k1/status"), traffic.since("plc/k1/out")
        os.kill(station.proc.pid, signal.SIGSTOP)
        frozen = time.monotonic()
        try:
            trip = traffic.wait("plc/k1/status", lambda m: m.tripped, timeout_s=5, after=mark_status)
            took = time.monotonic() - frozen
            safe = traffic.wait("plc/k1/out", lambda m: m.signals["drivesEnabled"] is False, after=mark_out)
        finally:
            os.kill(station.proc.pid, signal.SIGCONT)
        assert trip.reason.startswith("no heartbeat from the agent for ") and "(watchdog 1000 ms)" in trip.reason
        assert 0.9 < took < 3.0, took
        assert safe.signals["toolLock"] is True                 # safe = "hold": the tool stays locked
        assert plc.status() != psutil.STATUS_STOPPED

        # back: the agent perceived the trip; a reset clears it and the drives come back
        tester = TestAgent(session, CELL)
        wait_for_roles(session, CELL, [(ROLE, "tester")], 10)
        mark_status, mark_out = traffic.since("plc/k1/status"), traffic.since("plc/k1/out")
        tester.achieve("tell(k1, resume)", "[tester] sent ")
        traffic.wait("plc/k1/status", lambda m: not m.tripped, after=mark_status)
        traffic.wait("plc/k1/out", lambda m: m.signals["drivesEnabled"] is True, after=mark_out)
        assert "[k1] my PLC tripped: drives disabled, tool and gripper held" in procs.output("k1")
        tester.shutdown()

        # the agent's process killed: the PLC sees its pipe close, drives safe, says so, and exits
        mark_status = traffic.since("plc/k1/status")
        os.kill(station.proc.pid, signal.SIGKILL)
        gone = traffic.wait("plc/k1/status", lambda m: m.tripped, after=mark_status)
        assert gone.reason == "the agent's process is gone (its pipe closed)"
        traffic.wait("plc/k1/out", lambda m: m.signals["drivesEnabled"] is False)
        plc.wait(5)                # not our child: psutil cannot tell its code, only that it ended in time
        assert not plc.is_running()
