"""Run one station: its AgentSpeak agent, its simulated PLC and its bus adapter, in this process.

`geobdi station NAME [--config configs/cell.toml] [--program FILE.asl] [--speed X] [bus flags]`:
NAME is a station of the cell config (`[stations.NAME]`: k1, k2, ws1, ws2, rack, inspect in the
default cell). The agent's program is `configs/agents/NAME.asl` (the config's `program`, or
--program); the PLC scans its I/O image every `scan_period_ms`; the process declares its presence
(role `station`) once it can be reached. `.print` lines go to stdout. Runs until SIGINT/SIGTERM
(exit 0) or the agent's `.stopMAS` (exit 0); exit 1 when the program does not parse or the agent's
loop fails, 2 for a bad flag or config.
"""

from __future__ import annotations

import argparse
import logging
import signal
import sys
import threading

from bus.config import add_config_arguments, options_from_args
from geobdi import argtypes
from geobdi.paths import DEFAULT_CELL_CONFIG

EXIT_PROGRAM = 1
SWITCH_INTERVAL_S = 0.001
"""The GIL switch interval in a station process: a busy agent hands the PLC's scan thread the GIL within
1 ms (Python's default, 5 ms, is half a scan period)."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("name", type=argtypes.name_segment, help="the station (a [stations.NAME] of the cell config)")
    parser.add_argument("--config", type=argtypes.existing_file, default=DEFAULT_CELL_CONFIG,
                        help="the cell config (TOML)")
    parser.add_argument("--program", type=argtypes.existing_file, default=None, metavar="FILE.asl",
                        help="the agent's program (default: the config's, agents/NAME.asl beside it)")
    parser.add_argument("--speed", type=argtypes.positive(argtypes.MAX_SPEED), default=1.0,
                        help=f"simulated time runs this many times faster than real time (> 0, at most "
                             f"{argtypes.MAX_SPEED:g}); give the geometry server the same --speed-factor")
    add_config_arguments(parser)


def run(args: argparse.Namespace) -> int:
    from bus.errors import ConfigError
    from bus.session import Bus, open_session
    from stations.agentspeak.errors import AslSyntaxError
    from stations.agentspeak.runtime import compile_source
    from stations.clock import SimClock
    from stations.config import load_stations_config
    from stations.encapsulation import read_predicates
    from stations.plc.link import PlcLink
    from stations.station import Station

    options = options_from_args(args)
    config = load_stations_config(args.config).station(args.name)
    path = args.program or config.program
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        where = "--program" if args.program else f"stations.{args.name}.program"
        raise ConfigError(str(args.config), where, f"{path}: cannot read: {exc.strerror or exc}") from None
    try:
        program = compile_source(text, str(path))
    except AslSyntaxError as exc:
        print(str(exc), file=sys.stderr)
        return EXIT_PROGRAM
    predicates = read_predicates(args.config)

    sys.setswitchinterval(SWITCH_INTERVAL_S)
    done = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: done.set())

    def out(line: str) -> None:
        sys.stdout.write(line + "\n")
        sys.stdout.flush()

    with open_session(options) as session:
        bus = Bus(session, options.cell, mode=options.mode)
        plc = PlcLink(args.name, args.config, options, speed=args.speed, log_level=logging.getLogger().level)
        station = Station(config, bus, SimClock(args.speed), program, predicates, plc=plc, out=out,
                          on_stop=done.set)
        try:
            station.setup()
        except BaseException:
            station.shutdown()
            raise
        print(f"geobdi station {args.name}: running in cell {options.cell} (program {path}, PLC scan "
              f"{config.plc.scan_period_ms:g} ms in its own process, pid {plc.pid}, speed {args.speed:g})",
              file=sys.stderr, flush=True)
        done.wait()
        failed = station.runner.error
        lost = station.plc_lost
        station.shutdown()
        bus.close()
    if lost:
        print(f"geobdi station {args.name}: its PLC process ended; the station stopped", file=sys.stderr)
        return EXIT_PROGRAM
    if failed is not None:
        print(f"geobdi station {args.name}: the agent's loop failed: {type(failed).__name__}: {failed}",
              file=sys.stderr)
        return EXIT_PROGRAM
    return 0
