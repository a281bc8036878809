"""Republish a recording onto the bus with its recorded timing (scaled), optionally into another cell.

--start-offset counts from the recording's start as `geobdi log info` shows it (start_ns). Exit codes:
0 replayed, 2 a bad flag or file, 3 nothing to replay (offset past the end, --keys matching nothing):
a warning on stderr says why, and nothing is published.
"""

from __future__ import annotations

import argparse
import re
import signal
import sys
import threading

from bus.config import add_config_arguments, options_from_args
from geobdi import argtypes

EXIT_NOTHING = 3


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Flags of `geobdi replay`."""
    parser.add_argument("file", type=argtypes.existing_file, help="the MCAP recording")
    add_config_arguments(parser)
    speed = parser.add_mutually_exclusive_group()
    speed.add_argument("--speed", type=argtypes.positive(argtypes.MAX_SPEED), default=1.0, metavar="X",
                       help="time scale (2 = twice as fast)")
    speed.add_argument("--max-speed", action="store_true", help="publish as fast as possible, in order")
    parser.add_argument("--keys", action="append", default=[], metavar="EXPR", type=argtypes.key_expr,
                        help="replay only these key expressions (repeatable)")
    parser.add_argument("--loop", action="store_true", help="start again at the end, until Ctrl-C")
    parser.add_argument("--start-offset", type=argtypes.seconds(argtypes.MAX_OFFSET_S, zero_ok=True), default=0.0,
                        metavar="S", help="skip the first S seconds of the recording, counted from its start "
                                          "(start_ns of `log info`)")
    parser.add_argument("--include-presence", action="store_true",
                        help="also replay recorded presence: the recorded processes' liveliness tokens are "
                             "declared and undeclared as they were (off: presence is not traffic)")
    parser.epilog = "example: geobdi replay recordings/run1.mcap --cell sim-01 --speed 2"


def run(args: argparse.Namespace) -> int:
    """Replay; --cell here names the cell to publish into (without it the recorded keys are kept)."""
    from bus.logfile import info
    from bus.replay import Replayer, ReplayOptions, any_selected
    from bus.session import open_session

    options = options_from_args(args)
    summary = info(args.file)  # fails early, with exit 2, on a damaged file
    ropts = ReplayOptions(speed=args.speed, max_speed=args.max_speed, key_exprs=tuple(args.keys),
                          cell=args.cell, loop=args.loop,
                          start_offset_s=args.start_offset, include_presence=args.include_presence)
    if not any_selected(args.file, ropts):
        print(f"geobdi replay: warning: nothing to replay: {_why_nothing(args, summary, ropts)}", file=sys.stderr)
        return EXIT_NOTHING
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    from bus.presence import declare_presence

    with open_session(options) as session:
        token = declare_presence(session, args.cell or options.cell, "replay", re.sub(r"[^A-Za-z0-9_.-]", "_", args.file.stem))
        replayer = Replayer(session, args.file, ropts)
        if sys.stderr.isatty():
            stats = _run_with_progress(replayer, stop, replayer.total())
        else:
            stats = replayer.run(stop)
        token.undeclare()
    presence = f" ({stats.presence} of them presence samples)" if stats.presence else ""
    print(f"geobdi replay: {stats.published} messages published{presence} in {stats.passes} pass(es)",
          file=sys.stderr)
    return 0


def _why_nothing(args: argparse.Namespace, summary, ropts) -> str:
    """Why a replay with these flags selects no message of the recording."""
    from dataclasses import replace

    from bus.replay import any_selected

    if summary.messages == 0:
        return "the recording holds no message"
    if args.start_offset > summary.duration_s:
        return (f"--start-offset {args.start_offset:g} s is past the end of the recording "
                f"(it lasts {summary.duration_s:.3f} s from start_ns {summary.start_ns})")
    where = f"on {', '.join(args.keys)}" if args.keys else "but presence samples"
    after = f" from {args.start_offset:g} s on" if args.start_offset else ""
    presence_only = not args.include_presence and any_selected(args.file, replace(ropts, include_presence=True))
    hint = " (only presence samples: they are replayed with --include-presence)" if presence_only else ""
    return f"no message {where}{after}{hint}"


def _run_with_progress(replayer, stop: threading.Event, per_pass: int):
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

    with Progress(TextColumn("replay"), BarColumn(), MofNCompleteColumn(), TimeRemainingColumn(),
                  transient=True) as progress:
        task = progress.add_task("replay", total=per_pass or None)

        def tick(n: int) -> None:
            if n % 50 == 0 or n % max(per_pass, 1) == 0:
                progress.update(task, completed=(n - 1) % per_pass + 1 if per_pass else n)

        stats = replayer.run(stop, on_message=tick)
        progress.update(task, completed=per_pass)
        return stats
