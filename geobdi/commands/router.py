"""Run a Zenoh router for the cell (a Python process in router mode); every other process connects to it."""

from __future__ import annotations

import argparse
import signal
import sys
import threading

from bus.config import DEFAULT_ENDPOINT, add_config_arguments, options_from_args, router_config
from bus.presence import declare_presence


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Flags of `geobdi router`."""
    add_config_arguments(parser)
    parser.epilog = f"example: geobdi router --listen {DEFAULT_ENDPOINT}"


def run(args: argparse.Namespace) -> int:
    """Serve until SIGINT/SIGTERM."""
    import zenoh

    from bus.errors import BusConnectError

    options = options_from_args(args)
    listen = options.listen or (DEFAULT_ENDPOINT,)
    try:
        session = zenoh.open(router_config(listen, options))
    except zenoh.ZError as exc:
        raise BusConnectError(listen, f"cannot listen: {str(exc).split(' at /', 1)[0]}") from None
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    with session:
        token = declare_presence(session, options.cell, "router", "router")
        print(f"geobdi router: listening on {', '.join(listen)} (cell {options.cell})", file=sys.stderr, flush=True)
        stop.wait()
        token.undeclare()
    return 0
