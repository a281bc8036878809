"""Record all traffic of a cell (data keys and presence) to an MCAP file until Ctrl-C or SIGTERM."""

from __future__ import annotations

import argparse
import signal
import sys
import threading
import time
from pathlib import Path

from bus.config import add_config_arguments, options_from_args
from geobdi.paths import RECORDINGS


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Flags of `geobdi record`."""
    add_config_arguments(parser)
    parser.add_argument("--out", "-o", type=Path, default=None,
                        help="the MCAP file to write (default recordings/<cell>-<UTC time>.mcap)")
    parser.add_argument("--keys", action="append", default=[], metavar="EXPR",
                        help="record only these key expressions (repeatable; default cell/<cell>/** and presence)")
    parser.add_argument("--flush-period", type=float, default=1.0, metavar="S",
                        help="close a chunk at least this often, in seconds (what a crash can lose)")
    parser.add_argument("--duration", type=float, default=None, metavar="S", help="stop after S seconds")
    parser.add_argument("--name", default="recorder", help="the name in the presence token")
    parser.epilog = "example: geobdi record --out recordings/run1.mcap"


def run(args: argparse.Namespace) -> int:
    """Record until stopped; print the totals on stderr."""
    from bus.recorder import Recorder, RecorderOptions, default_output, record_until
    from bus.session import open_session

    options = options_from_args(args)
    out = args.out or default_output(options.cell, RECORDINGS)
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    if args.duration is not None:
        threading.Timer(args.duration, stop.set).start()
    session = open_session(options)
    with session:
        recorder = Recorder(session, options.cell, out,
                            RecorderOptions(key_exprs=tuple(args.keys), flush_period_s=args.flush_period,
                                            name=args.name)).setup()
        print(f"geobdi record: writing {out}", file=sys.stderr, flush=True)
        started = time.monotonic()
        if sys.stderr.isatty():
            stats = _record_live(recorder, stop, started)
        else:
            stats = record_until(recorder, stop)
    elapsed = time.monotonic() - started
    print(f"geobdi record: {stats.messages} messages on {stats.channels} channels in {elapsed:.1f} s -> {out}",
          file=sys.stderr)
    if stats.undecodable:
        print(f"geobdi record: {stats.undecodable} payloads did not decode as msgpack messages (recorded raw)",
              file=sys.stderr)
    return 0


def _record_live(recorder, stop: threading.Event, started: float):
    from rich.console import Console
    from rich.live import Live

    from bus.recorder import record_until

    console = Console(stderr=True)
    last = {"t": started, "n": 0, "rate": 0.0}

    def line(st) -> str:
        now = time.monotonic()
        if now - last["t"] >= 1.0:
            last["rate"] = (st.messages - last["n"]) / (now - last["t"])
            last["t"], last["n"] = now, st.messages
        bad = f", {st.undecodable} raw" if st.undecodable else ""
        return f"recording: {st.messages} messages, {last['rate']:.0f} msgs/s, {st.channels} channels{bad}"

    with Live("", console=console, refresh_per_second=4, transient=True) as live:
        return record_until(recorder, stop, on_tick=lambda st: live.update(line(st)))
