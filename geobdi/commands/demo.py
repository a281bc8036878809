"""The main job on the default cell: router, recorder, geometry server and probe publishers as separate
processes; a few INT queries and one executed motion; then `log info` of the recording.

(The station agents join this job when they land.)
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

from geobdi.paths import DEFAULT_CELL_CONFIG, RECORDINGS

QUERIES = [
    ("int", "canMov", ("k1", "curr", "gr1")),
    ("int", "canMovGr", ("k1", "gr5", "curr", "pc")),
    ("facts", "coll", ("k1", "k2")),
    ("facts", "att", ("k1", "gr5")),
    ("act", "canMov", ("k2", "curr", "gr4")),
    ("int", "canMov", ("k1", "curr", "gr4")),
]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Flags of `geobdi demo`."""
    parser.add_argument("--port", type=int, default=0, help="router port (default: a free port)")
    parser.add_argument("--cell", default="hinge")
    parser.add_argument("--config", type=Path, default=DEFAULT_CELL_CONFIG, help="the cell config")
    parser.add_argument("--out", type=Path, default=None, help="the recording (default recordings/demo-<time>.mcap)")
    parser.add_argument("--publishers", type=int, default=2, help="probe publishers beside the geometry traffic")
    parser.add_argument("--count", type=int, default=500, help="messages per publisher")
    parser.add_argument("--rate", type=float, default=250.0, help="messages per second per publisher")
    parser.epilog = "example: geobdi demo --publishers 3 --count 500"


def run(args: argparse.Namespace) -> int:
    """Run the demo processes under supervision, then describe the recording."""
    from bus.config import BusOptions
    from bus.messages import GeometryRequest
    from bus.presence import PresenceWatch
    from bus.recorder import default_output
    from bus.session import Bus, open_session
    from geobdi.commands.log import print_info
    from geobdi.supervise import ProcessGroup, free_port, geobdi_command, wait_for_port
    from geometry_server.client import GeometryClient

    port = args.port or free_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    out = args.out or default_output(f"demo-{args.cell}", RECORDINGS)
    flags = ["--connect", endpoint, "--cell", args.cell]
    logs = Path(tempfile.mkdtemp(prefix="geobdi-demo-"))
    print(f"demo: router on {endpoint}, recording to {out} (process logs in {logs})")
    with ProcessGroup(log_dir=logs) as group:
        group.start("router", geobdi_command("router", "--listen", endpoint, "--cell", args.cell))
        wait_for_port(port, 10)
        group.start("recorder", geobdi_command("record", "--out", str(out), *flags))
        group.start("geometry", geobdi_command("geometry", "--config", str(args.config), "--speed-factor", "4",
                                               *flags))
        with open_session(BusOptions(cell=args.cell, connect=(endpoint,))) as session:
            watch = PresenceWatch(session, args.cell).setup()
            try:
                watch.wait_for([("recorder", "recorder"), ("geometry", "server")], timeout_s=60)
            except Exception:
                print(f"demo: the geometry server did not come up:\n{group.output('geometry')}", file=sys.stderr)
                raise
            finally:
                watch.shutdown()
            pubs = [group.start(f"probe{i}", [sys.executable, "-m", "bus.probe", "pub", *flags, "--name", f"probe{i}",
                                              "--count", str(args.count), "--rate", str(args.rate)])
                    for i in range(1, args.publishers + 1)]
            bus = Bus(session, args.cell)
            client = GeometryClient(bus, requester="demo")
            for kind, pred, qargs in QUERIES:
                reply = client.ask(GeometryRequest(kind, pred, qargs))
                verb = {"int": "INT", "act": "act", "facts": "fact"}[kind]
                answer = "error: " + reply.error if reply.error else ("true" if reply.ok else "false")
                facts = ", ".join(reply.facts)
                print(f"demo: {verb} {pred}({', '.join(qargs)}) -> {answer}"
                      f"{'  [' + facts + ']' if facts else ''}  ({reply.planning_ms:.1f} ms)")
            bus.close()
        deadline = time.monotonic() + 60
        for p in pubs:
            p.proc.wait(max(1.0, deadline - time.monotonic()))
            if p.proc.returncode != 0:
                print(f"demo: {p.name} failed:\n{group.output(p.name)}", file=sys.stderr)
                return 1
        group.stop("geometry")
        group.stop("recorder")
        print(group.output("recorder").strip())
    print()
    return print_info(out)
