"""Run a Zenoh router for the cell (a Python process in router mode); every other process connects to it.

It listens on the --listen endpoints; without them on the listen endpoints of the --zenoh-config
file; without either on tcp/127.0.0.1:7447.
"""

from __future__ import annotations

import argparse
import signal
import sys
import threading

from bus.config import DEFAULT_ENDPOINT, add_config_arguments, endpoints_of, options_from_args, router_config
from bus.presence import declare_presence
from geobdi import argtypes


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Flags of `geobdi router`."""
    add_config_arguments(parser)
    parser.add_argument("--name", default="router", type=argtypes.name_segment,
                        help="the name in its presence token (default router)")
    parser.epilog = f"example: geobdi router --listen {DEFAULT_ENDPOINT}"


def run(args: argparse.Namespace) -> int:
    """Serve until SIGINT/SIGTERM."""
    from bus.session import open_config

    options = options_from_args(args)
    conf = router_config(options=options)
    listen = endpoints_of(conf, "listen/endpoints")
    session = open_config(conf)  # a port in use is a BusListenError: "cannot listen on ...: address in use"
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    with session:
        token = declare_presence(session, options.cell, "router", args.name)
        print(f"geobdi router: listening on {', '.join(listen)} (cell {options.cell}, zid {session.info.zid()})",
              file=sys.stderr, flush=True)
        stop.wait()
        token.undeclare()
    return 0
