"""The main job on the default cell: a router, a recorder and probe publishers, then `log info` of the recording.

(The station agents and the geometry server join this job when they land; today it shows the bus.)
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

from geobdi.paths import RECORDINGS


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Flags of `geobdi demo`."""
    parser.add_argument("--port", type=int, default=0, help="router port (default: a free port)")
    parser.add_argument("--cell", default="hinge")
    parser.add_argument("--out", type=Path, default=None, help="the recording (default recordings/demo-<time>.mcap)")
    parser.add_argument("--publishers", type=int, default=3)
    parser.add_argument("--count", type=int, default=500, help="messages per publisher")
    parser.add_argument("--rate", type=float, default=250.0, help="messages per second per publisher")
    parser.epilog = "example: geobdi demo --publishers 3 --count 500"


def run(args: argparse.Namespace) -> int:
    """Run the demo processes under supervision, then describe the recording."""
    from bus.recorder import default_output
    from geobdi.commands.log import _info
    from geobdi.supervise import ProcessGroup, free_port, geobdi_command, wait_for_port

    port = args.port or free_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    out = args.out or default_output(f"demo-{args.cell}", RECORDINGS)
    bus = ["--connect", endpoint, "--cell", args.cell]
    logs = Path(tempfile.mkdtemp(prefix="geobdi-demo-"))
    print(f"demo: router on {endpoint}, recording to {out} (process logs in {logs})")
    with ProcessGroup(log_dir=logs) as group:
        group.start("router", geobdi_command("router", "--listen", endpoint, "--cell", args.cell))
        wait_for_port(port, 10)
        group.start("recorder", geobdi_command("record", "--out", str(out), *bus))
        pubs = [group.start(f"probe{i}", [sys.executable, "-m", "bus.probe", "pub", *bus, "--name", f"probe{i}",
                                          "--count", str(args.count), "--rate", str(args.rate),
                                          "--wait-for", "recorder"])
                for i in range(1, args.publishers + 1)]
        deadline = time.monotonic() + 60
        for p in pubs:
            p.proc.wait(max(1.0, deadline - time.monotonic()))
            if p.proc.returncode != 0:
                print(f"demo: {p.name} failed:\n{group.output(p.name)}", file=sys.stderr)
                return 1
        group.stop("recorder")
        print(group.output("recorder").strip())
    print()
    return _info(argparse.Namespace(file=out, json=False))
