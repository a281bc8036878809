"""Run the geometry server: INT queries, act (plan + execute), facts and world changes on `cell/<c>/geometry/int`."""

from __future__ import annotations

import argparse
import signal
import sys
import threading
from pathlib import Path

from bus.config import add_config_arguments, options_from_args
from geobdi import argtypes
from geobdi.paths import DEFAULT_CELL_CONFIG

MAX_WORKERS = 64


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Flags of `geobdi geometry`."""
    parser.add_argument("--config", type=argtypes.existing_file, default=DEFAULT_CELL_CONFIG,
                        help="the cell config (TOML)")
    add_config_arguments(parser)
    parser.add_argument("--seed", type=argtypes.seed, default=0,
                        help="planner and IK seed, a whole number >= 0 (same seed, same plans)")
    parser.add_argument("--speed-factor", type=argtypes.positive(argtypes.MAX_SPEED), default=1.0,
                        help=f"simulated motions run this many times faster than real time (> 0, "
                             f"at most {argtypes.MAX_SPEED:g})")
    parser.add_argument("--workers", type=argtypes.whole(1, MAX_WORKERS), default=2,
                        help=f"coll requests served at once (1 to {MAX_WORKERS}; INT/act run one per arm, world "
                             f"changes two at once, describe/world/att/vol/near on threads of their own)")
    parser.epilog = "example: geobdi geometry --config configs/cell.toml  (then: geobdi query canMov k1 curr gr1)"


def run(args: argparse.Namespace) -> int:
    """Load the cell, serve until SIGINT/SIGTERM."""
    from bus.session import Bus, open_session_or_router
    from geometry_server.server import GeometryServer
    from geometry_server.service import GeometryService

    if args.workers < 1:
        print(f"geobdi geometry: --workers must be at least 1, got {args.workers}", file=sys.stderr)
        return 2
    # A long computation (a coll, a plan) holds the GIL between its C++ calls; the default 5 ms switch
    # interval is what a describe or an INT waits for it each time it needs the GIL back: make it 1 ms.
    sys.setswitchinterval(0.001)
    options = options_from_args(args)
    server_box: list[GeometryServer] = []

    def on_world(state) -> None:
        if server_box:
            server_box[0].publish_world(state)

    service = GeometryService.from_config(args.config, seed=args.seed, speed_factor=args.speed_factor,
                                          on_world=on_world)
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    session, embedded = open_session_or_router(options)
    if embedded:
        print("geobdi geometry: no router found, so this process is the router (clients connect as usual)",
              file=sys.stderr, flush=True)
    with session:
        bus = Bus(session, options.cell)
        server = GeometryServer(bus, service, workers=args.workers)
        server_box.append(server)
        server.setup()
        print(f"geobdi geometry: serving cell {options.cell} from {args.config}", file=sys.stderr, flush=True)
        stop.wait()
        server.shutdown()
        bus.close()
    print(f"geobdi geometry: served {server.served} requests ({server.bad} undecodable)", file=sys.stderr)
    return 0
