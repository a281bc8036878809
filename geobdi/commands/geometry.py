"""Run the geometry server: INT queries, act (plan + execute), facts and world changes on `cell/<c>/geometry/int`.

One server per cell: a second one refuses to start (exit 2, naming the running one) unless it is a
--standby, which follows the running server's published world and takes over when it stops.
"""

from __future__ import annotations

import argparse
import dataclasses
import signal
import sys
import threading
from pathlib import Path

from bus.config import add_config_arguments, options_from_args
from geobdi import argtypes
from geobdi.paths import DEFAULT_CELL_CONFIG

MAX_WORKERS = 64
GRACEFUL_STOP_S = 30.0   # on SIGINT, how long the requests in progress (a motion) may take to finish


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
    parser.add_argument("--standby", action="store_true",
                        help="stand by for the running server: follow its world state and take over, with that "
                             "state, when it stops (without this flag a second server in a cell refuses to start)")
    parser.epilog = "example: geobdi geometry --config configs/cell.toml  (then: geobdi query canMov k1 curr gr1)"


def run(args: argparse.Namespace) -> int:
    """Load the cell, serve until SIGINT/SIGTERM (as a standby: wait to take over first)."""
    from bus.session import Bus, open_session_or_router
    from geometry_server import state as world_state
    from geometry_server.election import ServerRunning, claim, open_claim_session, zid_of
    from geometry_server.handover import StatePublisher, Standby
    from geometry_server.idempotency import IdempotentService, ReplyCache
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
    standby_box: list[Standby] = []
    graceful = {"s": 0.0}

    def on_signal(signum, _frame) -> None:
        # Ctrl-C (SIGINT): let the motions in progress end and reply first; SIGTERM: stop within 2 s.
        if signum != signal.SIGINT or stop.is_set():
            graceful["s"] = 0.0
            if server_box:
                server_box[0].hurry()
        else:
            graceful["s"] = GRACEFUL_STOP_S
        stop.set()
        if standby_box:
            standby_box[0].stop()

    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, on_signal)
    session, embedded = open_session_or_router(options)
    if embedded:
        print("geobdi geometry: no router found, so this process is the router (clients connect as usual)",
              file=sys.stderr, flush=True)
    with session, open_claim_session(options) as own:
        zid = zid_of(session)
        loaded = None
        if args.standby:
            standby = Standby(session, own, options.cell, zid).setup()
            standby_box.append(standby)
            print(f"geobdi geometry: standby in cell {options.cell} (zenoh id {zid}): waiting for the running "
                  f"server's state", file=sys.stderr, flush=True)
            try:
                while True:
                    loaded = standby.run()
                    if loaded is None:
                        return 0
                    try:
                        server_claim = claim(own, session, options.cell, wait_for=loaded.zid, standby_hint=False)
                        break
                    except ServerRunning as exc:  # another standby won: follow it
                        print(f"geobdi geometry: standby: {exc}; standing by", file=sys.stderr, flush=True)
                        standby.wait_for_server(60.0)
                # The last state of a stopping server (newer than the one that ended the wait, if it finished work).
                loaded = standby.final_state() or loaded
            finally:
                standby.shutdown()
        else:
            server_claim = claim(own, session, options.cell)
        try:
            cache = ReplyCache()
            if loaded is not None:
                world_state.restore(service, dataclasses.asdict(loaded))
                kept = cache.load(list(loaded.replies))
                print(f"geobdi geometry: took over from {loaded.zid} with its world (state {loaded.seq}, "
                      f"{kept} recent replies)", file=sys.stderr, flush=True)
            bus = Bus(session, options.cell)
            # The states go out on the claim session: in order with the claim (see geometry_server.handover).
            state_bus = Bus(own, options.cell)
            publisher = StatePublisher(state_bus, service, cache, zid=zid, seq=loaded.seq if loaded else 0,
                                       router=embedded)
            server = GeometryServer(bus, IdempotentService(service, cache, on_change=publisher.publish),
                                    workers=args.workers)
            server_box.append(server)
            publisher.setup()
            server.setup()
            print(f"geobdi geometry: serving cell {options.cell} from {args.config} (zenoh id {zid})",
                  file=sys.stderr, flush=True)
            stop.wait()
            server.shutdown(graceful_s=graceful["s"])  # in progress: finished (SIGINT) or given up; states published
            server_claim.release()  # a standby may take over now; it asks for the last state
            publisher.linger(session, options.cell)
            publisher.shutdown()
            bus.close()
            state_bus.close()
        finally:
            server_claim.release()
    print(f"geobdi geometry: served {server.served} requests ({server.bad} undecodable)", file=sys.stderr)
    return 0
