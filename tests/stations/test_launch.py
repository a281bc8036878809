"""`geobdi launch` with real processes: the whole cell comes up, `geobdi status` and `geobdi inspect` read it from
another process, a station that dies is named and launch exits non-zero; the fetch-tool scenario runs end to
end and its recording holds the cell's reasoning, PLC I/O, the geometry audit and the world states."""

from __future__ import annotations

import json
import os
import signal
import time

import psutil

from geobdi.supervise import free_port, geobdi_command
from tests.conftest import run_geobdi

SPEED = "20"


def _launched(procs, cell: str, *extra: str) -> tuple[str, object]:
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    launch = procs.start("launch", geobdi_command("launch", "--listen", endpoint, "--cell", cell, "--speed", SPEED,
                                                  *extra))
    return endpoint, launch


def _children(launch) -> dict[str, psutil.Process]:
    """The launched processes by their geobdi command (router, station k1, ...)."""
    out = {}
    for p in psutil.Process(launch.proc.pid).children():
        argv = p.cmdline()
        i = argv.index("geobdi") + 1 if "geobdi" in argv else 0
        out[" ".join(argv[i:i + 2]) if argv[i] == "station" else argv[i]] = p
    return out


def test_the_launched_cell_shows_in_status_and_inspect_and_a_dead_station_is_named(procs) -> None:
    cell = "launched"
    endpoint, launch = _launched(procs, cell, "--no-record")
    procs.wait_until(lambda t: time.sleep(t) or "processes alive in" in procs.output("launch"), 90,
                     "the launched cell", ["launch"])
    flags = ("--connect", endpoint, "--cell", cell)
    # the same table from another terminal: every process alive, the stations idle
    res = run_geobdi("status", *flags, "--timeout", "2")
    assert res.returncode == 0, res.stderr
    lines = res.stdout.splitlines()
    assert lines[0] == f"cell {cell}: 9 alive"
    rows = {ln.split()[1]: ln.split()[2:] for ln in lines[1:]}
    assert set(rows) == {f"launch-{launch.proc.pid}", "server", "transfer", "k1", "k2", "ws1", "ws2", "rack",
                         "inspect"}
    assert all(r[0] == "alive" for r in rows.values()) and rows["k1"][1] == "idle"
    assert rows["transfer"][1:] == ["pc", "between", "stops"]
    listed = json.loads(run_geobdi("status", *flags, "--json").stdout)
    assert {"role": "station", "name": "k1"} in listed and len(listed) == 9
    # k1's mind: its tool, believed and perceived from its tool changer, which read the geometry server
    deadline = time.monotonic() + 10
    while True:
        mind = json.loads(run_geobdi("inspect", "k1", "--json", *flags).stdout)
        if "toolId(gr5)[source(percept)]" in mind["beliefs"] or time.monotonic() > deadline:
            break
    assert "tool(gr5)[source(self)]" in mind["beliefs"] and "toolId(gr5)[source(percept)]" in mind["beliefs"]
    assert mind["plc"]["inputs"]["toolId"] == "gr5"

    # a station dies: launch names it, with its code and last lines, stops the rest and exits non-zero
    children = _children(launch)
    assert {"router", "geometry", "transfer", "station k2"} <= set(children)
    everything = psutil.Process(launch.proc.pid).children(recursive=True)      # the PLC processes too
    assert len(everything) == len(children) + 6
    os.kill(children["station k2"].pid, signal.SIGKILL)
    assert launch.proc.wait(30) == 1
    out = procs.output("launch")
    assert "launch: k2 was killed by SIGKILL (log " in out and "; its last lines:\ngeobdi station k2: running" in out
    assert "launch: process logs kept in " in out
    gone, alive = psutil.wait_procs(everything, timeout=10)
    assert alive == []
