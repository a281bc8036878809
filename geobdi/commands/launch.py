"""Launch the whole cell: router, recorder, geometry server, transfer system and the six stations, supervised.

`geobdi launch [--config F] [--speed X] [--record FILE | --no-record] [--timeout S] [--scenario NAME]
[bus flags]` starts each as its own process (the router only when no --connect names one; it listens
on --listen, default tcp/127.0.0.1:7447), waits until every one is alive (presence) within --timeout,
then shows a live status table on a terminal (plain log lines otherwise) until Ctrl-C or SIGTERM,
which stop everything in order and finish the recording. With --scenario it runs the scenario and
exits when it has ended. A child that dies is named with its exit code and the last lines of its
log. Exit codes: 0 stopped on request or scenario done, 1 a process died, did not come up, or the
scenario failed, 2 a bad flag.
"""

from __future__ import annotations

import argparse
import signal
import sys

from bus.config import add_config_arguments, options_from_args
from geobdi import argtypes
from geobdi.paths import DEFAULT_CELL_CONFIG, RECORDINGS, unused_path

SCENARIO_NAMES = ("fetch-tool",)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Flags of `geobdi launch`."""
    parser.add_argument("--config", type=argtypes.existing_file, default=DEFAULT_CELL_CONFIG,
                        help="the cell config (TOML)")
    parser.add_argument("--speed", type=argtypes.positive(argtypes.MAX_SPEED), default=1.0,
                        help=f"simulated time (devices, motions, the conveyor) runs this many times faster than "
                             f"real time (> 0, at most {argtypes.MAX_SPEED:g})")
    rec = parser.add_mutually_exclusive_group()
    rec.add_argument("--record", type=argtypes.output_file(make_parents=True), default=None, metavar="FILE",
                     help="the recording (default recordings/launch-<cell>-<UTC time>.mcap); not an existing file")
    rec.add_argument("--no-record", action="store_true", help="record nothing")
    parser.add_argument("--timeout", type=argtypes.seconds(), default=60.0, metavar="S",
                        help="how long the processes may take to be alive (default 60)")
    parser.add_argument("--scenario", choices=SCENARIO_NAMES, default=None,
                        help="run a scenario once the cell is up, then stop (fetch-tool: k1 fetches a free "
                             "pneumatic gripper from the rack)")
    add_config_arguments(parser)
    parser.epilog = "example: geobdi launch --speed 10 --scenario fetch-tool"


def run(args: argparse.Namespace) -> int:
    """Run the cell until stopped (or its scenario has ended)."""
    from bus.recorder import default_output
    from stations.launch import Launcher, LaunchOptions

    options = options_from_args(args)
    record = None
    if not args.no_record:
        record = args.record or unused_path(default_output(f"launch-{options.cell}", RECORDINGS))
    launcher = Launcher(LaunchOptions(args.config, options, speed=args.speed, record=record, timeout_s=args.timeout,
                                      scenario=args.scenario, live=sys.stdout.isatty(),
                                      router_listen=tuple(args.listen)))
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: launcher.request_stop())
    return launcher.run()
