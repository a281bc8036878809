"""Republish a recording onto the bus with its recorded timing (scaled), optionally into another cell."""

from __future__ import annotations

import argparse
import re
import signal
import sys
import threading
from pathlib import Path

from bus.config import add_config_arguments, options_from_args


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Flags of `geobdi replay`."""
    parser.add_argument("file", type=Path, help="the MCAP recording")
    add_config_arguments(parser)
    speed = parser.add_mutually_exclusive_group()
    speed.add_argument("--speed", type=float, default=1.0, metavar="X", help="time scale (2 = twice as fast)")
    speed.add_argument("--max-speed", action="store_true", help="publish as fast as possible, in order")
    parser.add_argument("--keys", action="append", default=[], metavar="EXPR",
                        help="replay only these key expressions (repeatable)")
    parser.add_argument("--loop", action="store_true", help="start again at the end, until Ctrl-C")
    parser.add_argument("--start-offset", type=float, default=0.0, metavar="S",
                        help="skip the first S seconds of the recording")
    parser.add_argument("--include-presence", action="store_true",
                        help="also replay recorded presence samples (off: presence is not traffic)")
    parser.epilog = "example: geobdi replay recordings/run1.mcap --cell sim-01 --speed 2"


def run(args: argparse.Namespace) -> int:
    """Replay; --cell here names the cell to publish into (without it the recorded keys are kept)."""
    from bus.logfile import info
    from bus.replay import Replayer, ReplayOptions
    from bus.session import open_session

    if args.speed <= 0:
        print("geobdi replay: --speed must be > 0", file=sys.stderr)
        return 2
    options = options_from_args(args)
    summary = info(args.file)  # fails early, with exit 2, on a damaged file
    ropts = ReplayOptions(speed=args.speed, max_speed=args.max_speed, key_exprs=tuple(args.keys),
                          cell=args.cell, loop=args.loop,
                          start_offset_s=args.start_offset, include_presence=args.include_presence)
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    from bus.presence import declare_presence

    with open_session(options) as session:
        token = declare_presence(session, args.cell or options.cell, "replay", re.sub(r"[^A-Za-z0-9_.-]", "_", args.file.stem))
        replayer = Replayer(session, args.file, ropts)
        if sys.stderr.isatty():
            stats = _run_with_progress(replayer, stop, summary.messages)
        else:
            stats = replayer.run(stop)
        token.undeclare()
    print(f"geobdi replay: {stats.published} messages published in {stats.passes} pass(es)", file=sys.stderr)
    return 0


def _run_with_progress(replayer, stop: threading.Event, total: int):
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

    with Progress(TextColumn("replay"), BarColumn(), MofNCompleteColumn(), TimeRemainingColumn(),
                  transient=True) as progress:
        per_pass = replayer.total() if total else 0
        task = progress.add_task("replay", total=per_pass or None)

        def tick(n: int) -> None:
            if n % 50 == 0 or n % max(per_pass, 1) == 0:
                progress.update(task, completed=(n - 1) % per_pass + 1 if per_pass else n)

        stats = replayer.run(stop, on_message=tick)
        progress.update(task, completed=per_pass)
        return stats
