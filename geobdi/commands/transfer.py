"""Run the linear transfer system: the conveyor that carries the pallet carrier between the stations' stop gates.

`geobdi transfer [--config configs/cell.toml] [--speed X] [bus flags]`: equipment without an agent
(`[stations.transfer]` of the cell config). The stations command it through their PLCs (each stop's
`TransferStop/1` on `cell/<c>/transfer/stop/<stop>`); it moves the carrier in the geometry server's
world (`move_body`) and publishes its `TransferState/1` on `cell/<c>/transfer/state`. Declares its
presence (role `transfer`). Runs until SIGINT/SIGTERM (exit 0); exit 2 for a bad flag or a config
without `[stations.transfer]`.
"""

from __future__ import annotations

import argparse
import signal
import sys
import threading

from bus.config import add_config_arguments, options_from_args
from geobdi import argtypes
from geobdi.paths import DEFAULT_CELL_CONFIG


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Flags of `geobdi transfer`."""
    parser.add_argument("--config", type=argtypes.existing_file, default=DEFAULT_CELL_CONFIG,
                        help="the cell config (TOML)")
    parser.add_argument("--speed", type=argtypes.positive(argtypes.MAX_SPEED), default=1.0,
                        help=f"simulated time runs this many times faster than real time (> 0, at most "
                             f"{argtypes.MAX_SPEED:g}); the same --speed as the stations'")
    add_config_arguments(parser)
    parser.epilog = "example: geobdi transfer --speed 10 --connect tcp/127.0.0.1:7447"


def run(args: argparse.Namespace) -> int:
    """Run the line until SIGINT/SIGTERM."""
    from bus.errors import ConfigError
    from bus.session import Bus, open_session
    from geometry_server.client import GeometryClient
    from stations.clock import SimClock
    from stations.config import load_stations_config
    from stations.transfer import TransferProcess

    options = options_from_args(args)
    config = load_stations_config(args.config).transfer
    if config is None:
        raise ConfigError(str(args.config), "stations.transfer", "missing: the cell has no transfer line")
    done = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: done.set())
    with open_session(options) as session:
        bus = Bus(session, options.cell, mode=options.mode)
        geometry = GeometryClient(bus, requester="transfer")
        line = TransferProcess(bus, config, SimClock(args.speed), geometry.ask_async).setup()
        bus.watch_link("transfer")
        print(f"geobdi transfer: running in cell {options.cell} (carrier {config.carrier}, stops "
              f"{', '.join(f'{k} {v:g} m' for k, v in config.stops.items())}, speed {args.speed:g})",
              file=sys.stderr, flush=True)
        done.wait()
        line.shutdown()
        geometry.close()
        bus.close()
    return 0
