"""The main job on the default cell: router, recorder, geometry server and probe publishers as separate
processes; a few INT queries and one executed motion; then `log info` of the recording.

It runs on its own router only (a --port in use is refused), names at once a child that exits, stops
every child on Ctrl-C or SIGTERM, and removes the children's log folder when it succeeds.
Exit codes: 0 done, 1 a process of the demo failed, 2 a bad flag or --port in use, 143 SIGTERM.
(The station agents join this job when they land.)
"""

from __future__ import annotations

import argparse
import os
import shutil
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from geobdi import argtypes
from geobdi.commands.log import print_info
from geobdi.errors import GeobdiError
from geobdi.paths import DEFAULT_CELL_CONFIG, RECORDINGS, unused_path

MAX_PUBLISHERS = 16
STARTUP_S = 60.0     # loading the cell and its robot models is the slow part
PUBLISH_S = 60.0

QUERIES = [
    ("int", "canMov", ("k1", "curr", "gr1")),
    ("int", "canMovGr", ("k1", "gr5", "curr", "pc")),
    ("facts", "coll", ("k1", "k2")),
    ("facts", "att", ("k1", "gr5")),
    ("act", "canMov", ("k2", "curr", "gr4")),
    ("int", "canMov", ("k1", "curr", "gr4")),
]


class PortInUse(GeobdiError):
    """The demo's --port is held by another process: the demo must not run its motions on a foreign router."""

    def __init__(self, port: int) -> None:
        self.port = port
        super().__init__(f"port {port} is in use (another router?): the demo runs its own router; "
                         f"choose another --port, or leave it out for a free one")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Flags of `geobdi demo`."""
    parser.add_argument("--port", type=argtypes.port, default=None, help="router port (default: a free port)")
    parser.add_argument("--cell", default="hinge", type=argtypes.cell_id, help="cell id (default hinge)")
    parser.add_argument("--config", type=argtypes.existing_file, default=DEFAULT_CELL_CONFIG, help="the cell config")
    parser.add_argument("--out", type=argtypes.output_file(make_parents=True), default=None,
                        help="the recording (default recordings/demo-<cell>-<time>.mcap)")
    parser.add_argument("--force", action="store_true", help="overwrite the --out file if it exists")
    parser.add_argument("--publishers", type=argtypes.whole(0, MAX_PUBLISHERS), default=2,
                        help=f"probe publishers beside the geometry traffic (0 to {MAX_PUBLISHERS})")
    parser.add_argument("--count", type=argtypes.whole(1, 1_000_000), default=500, help="messages per publisher")
    parser.add_argument("--rate", type=argtypes.positive(100_000), default=250.0,
                        help="messages per second per publisher")
    parser.epilog = "example: geobdi demo --publishers 3 --count 500"


def run(args: argparse.Namespace) -> int:
    """Run the demo processes under supervision, then describe the recording."""
    from bus.recorder import default_output
    from geobdi.commands.record import OutputExists
    from geobdi.supervise import EXIT_SIGTERM, ChildExited, Terminated, free_port, port_in_use, terminate_on_sigterm

    if args.port is not None and port_in_use(args.port):
        raise PortInUse(args.port)
    port = args.port or free_port()
    out = args.out or unused_path(default_output(f"demo-{args.cell}", RECORDINGS))
    if out.exists() and not args.force:
        raise OutputExists(out)
    logs = Path(tempfile.mkdtemp(prefix="geobdi-demo-"))
    ok = False
    try:
        with terminate_on_sigterm():
            ok = _run(args, port, out, logs) == 0
    except Terminated:
        print("demo: stopped by SIGTERM; its processes are stopped", file=sys.stderr)
        return EXIT_SIGTERM
    except ChildExited as exc:
        if exc.name == "router" and "cannot listen" in exc.tail:
            raise PortInUse(port) from None  # taken between our check and the router's bind
        print(f"demo: {exc}", file=sys.stderr)
        return 1
    finally:
        if ok:
            shutil.rmtree(logs, ignore_errors=True)
        else:
            print(f"demo: process logs kept in {logs}", file=sys.stderr)
    print()
    return print_info(out)


def _run(args: argparse.Namespace, port: int, out: Path, logs: Path) -> int:
    """Start, use and stop the demo's processes; 0 when every step went well."""
    from bus.config import BusOptions
    from bus.errors import BusTimeout
    from bus.messages import GeometryRequest
    from bus.presence import PresenceWatch
    from bus.session import Bus, open_session
    from geobdi.supervise import ProcessGroup, geobdi_command
    from geometry_server.client import GeometryClient

    endpoint = f"tcp/127.0.0.1:{port}"
    flags = ["--connect", endpoint, "--cell", args.cell]
    # A name no other router has: its presence token proves that the router we talk to is our child.
    router_name = f"demo-{os.getpid()}"
    print(f"demo: router on {endpoint}, recording to {out} (process logs in {logs})")
    with ProcessGroup(log_dir=logs) as group:
        group.start("router", geobdi_command("router", "--listen", endpoint, "--cell", args.cell,
                                             "--name", router_name))
        group.wait_until(lambda t: _accepts(port, t), STARTUP_S, f"the router on {endpoint}", ["router"])
        with open_session(BusOptions(cell=args.cell, connect=(endpoint,))) as session:
            watch = PresenceWatch(session, args.cell).setup()

            def present(wanted):
                def ready(wait_s: float) -> bool:
                    try:
                        watch.wait_for(wanted, wait_s)
                        return True
                    except BusTimeout:
                        return False
                return ready

            try:
                group.wait_until(present([("router", router_name)]), STARTUP_S, "the demo's router", ["router"])
                group.start("recorder", geobdi_command("record", "--out", str(out), *flags,
                                                       *(["--force"] if args.force else [])))
                group.start("geometry", geobdi_command("geometry", "--config", str(args.config),
                                                       "--speed-factor", "4", *flags))
                group.wait_until(present([("recorder", "recorder"), ("geometry", "server")]), STARTUP_S,
                                 "the recorder and the geometry server")
            finally:
                watch.shutdown()
            pubs = [group.start(f"probe{i}", [sys.executable, "-m", "bus.probe", "pub", *flags, "--name", f"probe{i}",
                                              "--count", str(args.count), "--rate", str(args.rate)])
                    for i in range(1, args.publishers + 1)]
            servers = ["router", "recorder", "geometry"]
            bus = Bus(session, args.cell)
            client = GeometryClient(bus, requester="demo")
            for kind, pred, qargs in QUERIES:
                reply = client.ask(GeometryRequest(kind, pred, qargs))
                group.check_running(servers)  # "no geometry server answers" names the one that died
                verb = {"int": "INT", "act": "act", "facts": "fact"}[kind]
                answer = "error: " + reply.error if reply.error else ("true" if reply.ok else "false")
                facts = ", ".join(reply.facts)
                print(f"demo: {verb} {pred}({', '.join(qargs)}) -> {answer}"
                      f"{'  [' + facts + ']' if facts else ''}  ({reply.planning_ms:.1f} ms)")
            bus.close()
        deadline = time.monotonic() + PUBLISH_S
        for p in pubs:
            group.wait_until(lambda t, p=p: _waited(p.proc, t), max(1.0, deadline - time.monotonic()),
                             f"{p.name} to finish", servers)
            if p.proc.returncode != 0:
                group.check_running([p.name])
        group.stop("geometry")
        if group.stop("recorder") != 0:
            group.check_running(["recorder"])
        print(group.output("recorder").strip())
    return 0


def _accepts(port: int, wait_s: float) -> bool:
    """Whether something accepts TCP connections on the port; waits up to wait_s when not."""
    try:
        with socket.create_connection(("127.0.0.1", port), timeout=wait_s):
            return True
    except OSError:
        time.sleep(wait_s)
        return False


def _waited(proc, wait_s: float) -> bool:
    try:
        proc.wait(wait_s)
        return True
    except subprocess.TimeoutExpired:
        return False
