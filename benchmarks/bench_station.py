"""Station benchmark: the whole cell launched (`geobdi launch`), then its PLCs' scan, messages between station
processes, INT as an agent sees it, start-up time, memory and an idle agent's CPU. Prints one JSON object.

    python benchmarks/bench_station.py [--duration 60] [--messages 300] [--ints 40]

* scan: p50/p99 of every PLC's start-to-start scan interval and the overruns, from the PLCs' own status
  (`PlcStatus/1`), over --duration seconds with the six stations, the geometry server and the rest running
  (and the other measurements below loading the cell meanwhile);
* send: a `.send(ws2, achieve, ping(N))` from the ws1 station process to ws2, one way: from the message's
  stamp at ws1's publish to the stamp of ws2's `+intention` event for it (ws2's outbox stamps it, so its
  publishing thread's hop is included); paced 5 ms apart;
* ask: a `.send(ws2, askOne, ...)` round trip from ws1: the interval between the stamps of successive
  questions, each sent as soon as the previous answer came back;
* INT: k1 evaluates a context `INT(canMov, k1, curr, gr1)` in a loop (a new intention each time): the
  interval between successive intentions, vs the same `int` request asked by a bare client here, paired;
* launch: `geobdi launch` started until every process is alive (by presence, seen from here);
* memory: resident set of every process of the cell and the total; CPU of an idle agent (the k2
  station's process, nothing to do) and of its PLC's process, over 5 s.

The benchmark teaches ws1, ws2 and k1 their loops at run time (`tellHow` from an agent of its own),
so the stations run their configured programs. Targets from the issue are reported in `targets`.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
import threading
import time
from collections import defaultdict
from pathlib import Path

import psutil

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from bus import codec, keys  # noqa: E402
from bus.config import BusOptions  # noqa: E402
from bus.messages import AgentEvent, AgentMessage, GeometryRequest, PlcStatus  # noqa: E402
from bus.presence import PresenceWatch  # noqa: E402
from bus.session import Bus, open_session  # noqa: E402
from geometry_server.client import GeometryClient  # noqa: E402
from stations.agentspeak import Agent, compile_source  # noqa: E402
from stations.clock import SimClock  # noqa: E402
from stations.host import AgentHost  # noqa: E402
from stations.supervise import ProcessGroup, free_port, geobdi_command  # noqa: E402

CELL = "bench"
STATIONS = ("k1", "k2", "ws1", "ws2", "rack", "inspect")
TEACHER = """
+!teach(R, P) <- .send(R, tellHow, P).
+!start(R, G) <- .send(R, achieve, G).
"""
LOOPS = {
    "ws1": ["+!pings(0).", "+!pings(N) <- .send(ws2, achieve, ping(N)); .wait(5); !pings(N-1).",
            "+!asks(0).", "+!asks(N) <- .send(ws2, askOne, workspace(W), A); !asks(N-1)."],
    "ws2": ["+!ping(N)."],
    "k1": ["+!ints(0).", "+!ints(N) : INT(canMov, k1, curr, gr1) <- !!ints(N-1).",
           "+!ints(N) <- !!ints(N-1)."],
}


def pct(values: list[float], q: float) -> float:
    s = sorted(values)
    return round(s[min(len(s) - 1, int(q * len(s)))], 3) if s else float("nan")


class Watch:
    """Everything the measurements need from the bus, by key, with the senders' stamps."""

    def __init__(self, session) -> None:
        self.lock = threading.Lock()
        self.events: dict[str, list[tuple[int, AgentEvent]]] = defaultdict(list)
        self.inbox: dict[str, list[tuple[int, AgentMessage]]] = defaultdict(list)
        self.status: dict[str, PlcStatus] = {}
        self.first_status: dict[str, PlcStatus] = {}
        root = keys.root(CELL)
        self.subs = [session.declare_subscriber(f"{root}/agent/*/events", self._on),
                     session.declare_subscriber(f"{root}/agent/*/inbox", self._on),
                     session.declare_subscriber(f"{root}/plc/*/status", self._on)]

    def _on(self, sample) -> None:
        env = codec.decode(str(sample.key_expr), sample.payload.to_bytes(), str(sample.encoding))
        m = env.message
        with self.lock:
            if isinstance(m, AgentEvent):
                self.events[m.agent].append((env.stamp_ns, m))
            elif isinstance(m, AgentMessage):
                self.inbox[m.receiver].append((env.stamp_ns, m))
            elif isinstance(m, PlcStatus):
                self.status[m.station] = m
                self.first_status.setdefault(m.station, m)

    def wait(self, test, timeout_s: float, what: str) -> bool:
        """Until test() holds (True), or the time-out (False: agent events are drop traffic, a few may be lost;
        the figures are then taken from what came, and `n` says how many)."""
        deadline = time.monotonic() + timeout_s
        while True:
            with self.lock:
                if test():
                    return True
            if time.monotonic() > deadline:
                print(f"bench_station: {what}: not all seen within {timeout_s:g} s", file=sys.stderr)
                return False
            time.sleep(0.02)


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--duration", type=float, default=60.0, help="seconds the scan is watched (default 60)")
    p.add_argument("--messages", type=int, default=300, help="achieves and askOnes sent (each)")
    p.add_argument("--ints", type=int, default=40, help="INT evaluations by k1, and as many bare queries")
    args = p.parse_args()
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    out: dict = {"duration_s": args.duration}
    with tempfile.TemporaryDirectory() as tmp, ProcessGroup(log_dir=Path(tmp)) as group:
        t0 = time.monotonic()
        launch = group.start("launch", geobdi_command("launch", "--listen", endpoint, "--cell", CELL, "--no-record",
                                                       "--speed", "1"))
        session = None
        while session is None:
            try:
                session = open_session(BusOptions(cell=CELL, connect=(endpoint,)))
            except Exception:  # noqa: BLE001 - the router is not up yet
                group.check_running()
                time.sleep(0.05)
        watch = Watch(session)
        presence = PresenceWatch(session, CELL).setup()
        wanted = [("geometry", "server"), ("transfer", "transfer")] + [("station", s) for s in STATIONS]
        presence.wait_for(wanted, 120)
        out["launch_to_all_alive_s"] = round(time.monotonic() - t0, 2)
        text = group.output("launch")
        if "processes alive in " in text:
            out["launch_reported_s"] = float(text.split("processes alive in ", 1)[1].split()[0])
        started = time.monotonic()

        bus = Bus(session, CELL)
        clock = SimClock()
        teacher = AgentHost(bus, Agent("bench", None, clock=clock.sim_ns), clock, presence=presence)
        teacher.setup(compile_source(TEACHER, "bench.asl"))
        teacher.start()
        presence.wait_for([("station", "bench")], 10)

        def do(goal: str) -> None:
            teacher.runner.call_soon(lambda: teacher.agent.achieve(goal))

        for agent, plans in LOOPS.items():
            for plan in plans:
                do(f"teach({agent}, {json.dumps(plan)})")
        time.sleep(0.5)   # the plans are told; the agents add them in their next cycles

        # one-way achieve ws1 -> ws2
        n = args.messages
        do(f"start(ws1, pings({n}))")
        watch.wait(lambda: sum(1 for _, e in watch.events["ws2"] if e.kind == "+intention"
                               and e.literal.startswith("ping(")) >= n, 60 + n * 0.05, "the pings")
        with watch.lock:
            sent = {m.content: ns for ns, m in watch.inbox["ws2"] if m.performative == "achieve"}
            began = {e.literal.split("[")[0]: ns for ns, e in watch.events["ws2"] if e.kind == "+intention"}
        one_way = [(began[c] - ns) / 1e6 for c, ns in sent.items() if c in began]
        out["send_achieve_one_way_ms"] = {"p50": pct(one_way, 0.5), "p99": pct(one_way, 0.99), "n": len(one_way)}

        # askOne round trip from ws1
        do(f"start(ws1, asks({n}))")
        watch.wait(lambda: sum(1 for _, m in watch.inbox["ws2"] if m.performative == "askOne") >= n,
                   60 + n * 0.05, "the questions")
        with watch.lock:
            asks = [ns for ns, m in watch.inbox["ws2"] if m.performative == "askOne"]
        rtt = [(b - a) / 1e6 for a, b in zip(asks, asks[1:])]
        out["askOne_round_trip_ms"] = {"p50": pct(rtt, 0.5), "p99": pct(rtt, 0.99), "n": len(rtt)}

        # INT as k1 sees it vs a bare client, paired
        client = GeometryClient(bus, requester="bench")
        req = GeometryRequest("int", "canMov", ("k1", "curr", "gr1"))
        for _ in range(3):
            client.ask(req)   # warm: the server's IK cache for this pose, as k1's loop will find it
        m = args.ints
        do(f"start(k1, ints({m}))")
        watch.wait(lambda: sum(1 for _, e in watch.events["k1"] if e.kind == "+intention"
                               and e.literal.startswith("ints(")) >= m + 1, 60 + m, "k1's INT loop")
        with watch.lock:
            starts = [ns for ns, e in watch.events["k1"] if e.kind == "+intention" and e.literal.startswith("ints(")]
        agent_int = [(b - a) / 1e6 for a, b in zip(starts, starts[1:])]
        bare = []
        for _ in range(m):
            t = time.perf_counter()
            client.ask(req)
            bare.append((time.perf_counter() - t) * 1e3)
        a50, b50 = statistics.median(agent_int), statistics.median(bare)
        out["int_ms"] = {"agent_p50": round(a50, 3), "agent_p99": pct(agent_int, 0.99), "bare_client_p50": round(b50, 3),
                         "bare_client_p99": pct(bare, 0.99), "ratio_p50": round(a50 / b50, 3)}

        # memory, and an idle agent's CPU (k2 has nothing to do)
        procs = psutil.Process(launch.proc.pid).children(recursive=True)
        rss = {}
        k2 = k2_plc = None
        for pr in procs:
            try:
                argv = pr.cmdline()
                mem = pr.memory_info().rss
            except psutil.Error:
                continue
            if "stations.plc.process" in argv:
                name = f"plc {argv[argv.index('--station') + 1]}"
            elif "geobdi" in argv:
                i = argv.index("geobdi") + 1
                name = " ".join(argv[i:i + 2]) if argv[i] == "station" else argv[i]
            else:
                name = " ".join(argv[:3])
            rss[name] = round(mem / 2**20, 1)
            if name == "station k2":
                k2 = pr
            if name == "plc k2":
                k2_plc = pr
        rss["launch"] = round(psutil.Process(launch.proc.pid).memory_info().rss / 2**20, 1)
        out["rss_mb"] = dict(sorted(rss.items()))
        out["rss_total_mb"] = round(sum(rss.values()), 1)
        for pr in (k2, k2_plc):
            if pr is not None:
                pr.cpu_percent(None)
        time.sleep(5.0)
        out["idle_cpu_percent"] = {"agent k2": round(k2.cpu_percent(None), 2) if k2 else None,
                                   "plc k2": round(k2_plc.cpu_percent(None), 2) if k2_plc else None}

        # the scan, over the rest of the duration
        left = args.duration - (time.monotonic() - started)
        if left > 0:
            time.sleep(left)
        time.sleep(1.2)   # one more status from every PLC
        with watch.lock:
            status = dict(watch.status)
            first = dict(watch.first_status)
        out["scan_ms"] = {s: {"p50": st.period_p50_ms, "p99": st.period_p99_ms,
                              "overruns": st.overruns - first[s].overruns, "overruns_since_start": st.overruns,
                              "max_scan_us": round(st.max_scan_us, 1)}
                          for s, st in sorted(status.items())}
        worst_p99 = max(st.period_p99_ms for st in status.values())
        overruns = sum(st.overruns - first[s].overruns for s, st in status.items())
        out["scan_worst_p99_ms"] = worst_p99
        out["scan_overruns_watched"] = overruns
        teacher.shutdown()
        for sub in watch.subs:
            sub.undeclare()
        presence.shutdown()
        session.close()
        group.stop("launch", timeout_s=20)
    out["targets"] = {
        "scan_p99_le_12ms": worst_p99 <= 12.0,
        "scan_0_overruns": overruns == 0,
        "send_p50_le_1ms": out["send_achieve_one_way_ms"]["p50"] <= 1.0,
        "int_ratio_le_1.2": out["int_ms"]["ratio_p50"] <= 1.2,
        "launch_le_10s": out["launch_to_all_alive_s"] <= 10.0,
        "launch_le_3s_moonshot": out["launch_to_all_alive_s"] <= 3.0,
        "rss_total_le_1.5GB": out["rss_total_mb"] <= 1536,
        "idle_agent_cpu_le_2pct": (out["idle_cpu_percent"]["agent k2"] or 0) <= 2.0,
    }
    print(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
