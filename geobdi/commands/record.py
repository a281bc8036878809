"""Record all traffic of a cell (data keys and presence) to an MCAP file until Ctrl-C or SIGTERM."""

from __future__ import annotations

import argparse
import signal
import sys
import threading
import time
from pathlib import Path

from bus.config import add_config_arguments, options_from_args
from geobdi import argtypes
from geobdi.errors import GeobdiError
from geobdi.paths import RECORDINGS, unused_path


class OutputExists(GeobdiError):
    """`record --out FILE` names a file that is already there, and --force was not given."""

    def __init__(self, path: Path) -> None:
        self.path = path
        super().__init__(f"{path} exists: give --force to overwrite it, or another --out")


class OutputUnwritable(GeobdiError):
    """The recording cannot be created where --out says."""

    def __init__(self, path: Path, problem: str) -> None:
        self.path = path
        self.problem = problem
        super().__init__(f"cannot write {path}: {problem}")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Flags of `geobdi record`."""
    add_config_arguments(parser)
    parser.add_argument("--out", "-o", type=argtypes.output_file(make_parents=True), default=None,
                        help="the MCAP file to write (default recordings/<cell>-<UTC time>.mcap); "
                             "an existing file only with --force")
    parser.add_argument("--force", action="store_true", help="overwrite the --out file if it exists")
    parser.add_argument("--keys", action="append", default=[], metavar="EXPR", type=argtypes.key_expr,
                        help="record only these key expressions (repeatable; default cell/<cell>/** and presence)")
    parser.add_argument("--flush-period", type=argtypes.seconds(), default=1.0, metavar="S",
                        help="close a chunk at least this often, in seconds (what a crash can lose)")
    parser.add_argument("--duration", type=argtypes.seconds(argtypes.MAX_RUN_S), default=None, metavar="S",
                        help="stop after S seconds")
    parser.add_argument("--name", default="recorder", type=argtypes.name_segment,
                        help="the name in the presence token")
    parser.epilog = "example: geobdi record --out recordings/run1.mcap"


def run(args: argparse.Namespace) -> int:
    """Record until stopped; print the totals on stderr."""
    from bus.recorder import Recorder, RecorderOptions, default_output, record_until
    from bus.session import open_session

    options = options_from_args(args)
    out = args.out or unused_path(default_output(options.cell, RECORDINGS))
    if out.exists() and not args.force:
        raise OutputExists(out)
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    session = open_session(options)
    with session:
        try:
            recorder = Recorder(session, options.cell, out,
                                RecorderOptions(key_exprs=tuple(args.keys), flush_period_s=args.flush_period,
                                                name=args.name)).setup()
        except OSError as exc:  # permissions, a full disk, a path component that is a file
            raise OutputUnwritable(out, exc.strerror or str(exc)) from None
        if args.duration is not None:
            timer = threading.Timer(args.duration, stop.set)
            timer.daemon = True  # an early exit must not wait for it
            timer.start()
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
