"""A bare agent on the bus, for the transport tests: `python asl_peer.py NAME FILE.asl [--wait-for PEER] BUS-FLAGS`.

Hosts one agent (stations.host.AgentHost) without a PLC, waits (by presence) for the named peers, runs
until .stopMAS or SIGTERM/SIGINT. `.print` lines go to stdout.
"""

from __future__ import annotations

import argparse
import signal
import sys
import threading
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from bus.config import add_config_arguments, options_from_args  # noqa: E402
from bus.session import Bus, open_session  # noqa: E402
from stations.agentspeak import Agent, load_program  # noqa: E402
from stations.clock import SimClock  # noqa: E402
from stations.host import AgentHost  # noqa: E402
from stations.transport import ROLE  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument("name")
    parser.add_argument("program")
    parser.add_argument("--wait-for", action="append", default=[])
    add_config_arguments(parser)
    args = parser.parse_args(argv)
    options = options_from_args(args)
    done = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: done.set())
    signal.signal(signal.SIGINT, lambda *_: done.set())
    session = open_session(options)
    try:
        bus = Bus(session, options.cell)
        clock = SimClock()
        host = AgentHost(bus, Agent(args.name, None, clock=clock.sim_ns), clock, on_stop=done.set)
        host.setup(load_program(args.program))
        host.presence.wait_for([(ROLE, peer) for peer in args.wait_for], 20)
        host.start()
        done.wait()
        host.shutdown()
        bus.close()
    finally:
        session.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
