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


def test_the_fetch_tool_scenario_runs_end_to_end_and_the_recording_holds_the_cell(procs, tmp_path) -> None:
    from collections import Counter

    from bus.logfile import iter_records

    cell = "fetch"
    out = tmp_path / "fetch.mcap"
    _, launch = _launched(procs, cell, "--scenario", "fetch-tool", "--record", str(out))
    assert launch.proc.wait(120) == 0, procs.output("launch")
    text = procs.output("launch")
    assert "launch: scenario fetch-tool: k1 fetches a free pneumatic gripper from the rack" in text
    assert "launch: scenario fetch-tool: done in " in text and "(k1 achieved fetchTool(pneumatic))" in text
    assert "Traceback" not in text

    records = list(iter_records(out))
    count = Counter(r.key for r in records)
    root = f"cell/{cell}"
    stations = ("k1", "k2", "ws1", "ws2", "rack", "inspect")
    assert all(count[f"{root}/agent/{s}/events"] > 0 for s in stations), count       # every agent's reasoning
    assert all(count[f"{root}/plc/{s}/{d}"] > 0 for s in stations for d in ("in", "out", "status")), count
    assert count[f"{root}/geometry/world"] > 0 and count[f"{root}/transfer/state"] > 0
    data = [(r.key, r.data()) for r in records if r.key.startswith(root)]

    def on(key: str) -> list:
        return [d for k, d in data if k == f"{root}/{key}"]

    # the geometry audit: k1's motions, its tool into slot5 and gr3 onto its flange, asked by its PLC
    audit = on("geometry/audit")
    changes = [(a["request"]["kind"], a["request"].get("params", {}), a["reply"]["ok"]) for a in audit
               if a["request"]["kind"] in ("attach", "detach")]
    assert ("detach", {"child": "gr5", "to": "slot5"}, True) in changes
    assert ("attach", {"child": "gr3", "parent": "k1"}, True) in changes
    acts = [a["request"]["args"] for a in audit if a["request"]["kind"] == "act" and a["reply"]["ok"]]
    assert acts == [["k1", "curr", "slot5"], ["k1", "curr", "gr3"], ["k1", "curr", "home"]]
    # k1 asked the rack, believed its new tool, perceived it, and said so to everyone
    asked = [m["content"] for m in on("agent/rack/inbox") if m["performative"] == "askOne"]
    assert asked == ["freeGripper(pneumatic,_)", "freeSlot(_)"]
    told = [m for m in on("agent/rack/inbox") if m["performative"] == "tell"]
    assert [m["content"] for m in told] == ["hasTool(k1,gr3)"]
    k1 = [(e["kind"], e["literal"]) for e in on("agent/k1/events")]
    assert ("+belief", "tool(gr3)[source(self)]") in k1 and ("+belief", "toolId(gr3)[source(percept)]") in k1
    assert ("goal_achieved", "fetchTool(pneumatic)[source(launch)]") in k1
    assert on("plc/k1/in")[-1]["signals"]["toolId"] == "gr3"
    # the rack's reader in slot5 saw gr5 arrive
    assert {"reader": "slot5", "slot": 5, "epc": "urn:epc:id:sgtin:4012345.066601.3", "present": True} in on("rfid/slot5")
