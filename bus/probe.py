"""Probe traffic for the demo, tests and benchmarks: a publisher of numbered messages, a sink, an echo.

    python -m bus.probe pub  --connect tcp/127.0.0.1:7447 --name p1 --count 1000 --rate 1000
    python -m bus.probe sink --connect tcp/127.0.0.1:7447 --keys 'cell/sim-01/**' --count 1000 --out recv.tsv
    python -m bus.probe echo --connect tcp/127.0.0.1:7447 --name e1 --size 2400

`echo` answers every query on `cell/<c>/probe/<name>` with a Probe message of about --size bytes, at
once or, with the query parameter `hold_ms=X`, after computing for X ms (as a server computes an
answer) and saying in `held_ns` how long it held the query. A round trip minus `held_ns` is the cost
of a Zenoh query with no work of ours in it: the floor under any served query.
"""

from __future__ import annotations

import argparse
import signal
import sys
import threading
import time
from pathlib import Path

import msgpack
import zenoh

from bus import codec, keys
from bus.config import add_config_arguments, options_from_args
from bus.messages import Probe
from bus.presence import PresenceWatch, declare_presence
from bus.session import Bus, open_session


def publish(bus: Bus, key: str, count: int, rate_hz: float, size_bytes: int = 0,
            dump: list[bytes] | None = None, reliable: bool | None = None) -> int:
    """Publish `count` Probe messages on `key` at `rate_hz` (0: as fast as possible); returns the count.

    `reliable` None: the key's traffic class (BLOCK for probe keys); False: DROP under congestion."""
    filler = "x" * max(0, size_bytes - 20)
    pub = bus.publisher(key, Probe, reliable=reliable)
    period_ns = int(1e9 / rate_hz) if rate_hz > 0 else 0
    t0 = time.perf_counter_ns()
    for n in range(1, count + 1):
        if period_ns:
            due = t0 + (n - 1) * period_ns
            while True:
                left = due - time.perf_counter_ns()
                if left <= 0:
                    break
                time.sleep(left / 1e9 - 0.001 if left > 2_000_000 else 0)
        payload = bus.encode(key, Probe(n, filler))
        pub.put(payload)
        if dump is not None:
            dump.append(payload)
    return count


def _pub(args: argparse.Namespace) -> int:
    options = options_from_args(args)
    with open_session(options) as session:
        token = declare_presence(session, options.cell, "probe", args.name)
        if args.wait_for:
            watch = PresenceWatch(session, options.cell).setup()
            watch.wait_for(args.wait_for, timeout_s=30)
            watch.shutdown()
        bus = Bus(session, options.cell, mode=options.mode)
        bus.watch_link(f"probe {args.name}")
        dump: list[bytes] | None = [] if args.dump else None
        t0 = time.monotonic()
        publish(bus, keys.probe(options.cell, args.name), args.count, args.rate, args.size, dump,
                reliable=None if args.traffic == "block" else False)
        print(f"published {args.count} in {time.monotonic() - t0:.3f} s", flush=True)
        if args.dump:
            with open(args.dump, "wb") as f:
                for payload in dump or []:
                    f.write(msgpack.packb(payload, use_bin_type=True))
        time.sleep(args.linger)
        bus.close()
        token.undeclare()
    return 0


def _sink(args: argparse.Namespace) -> int:
    options = options_from_args(args)
    lines: list[str] = []
    done = threading.Event()
    lock = threading.Lock()

    def on_sample(sample: zenoh.Sample) -> None:
        t = time.perf_counter_ns()
        with lock:
            if args.times_only:
                lines.append(t)
            else:
                lines.append(f"{t}\t{sample.key_expr}\t{sample.payload.to_bytes().hex()}\t{sample.encoding}")
            if args.count and len(lines) >= args.count:
                done.set()

    with open_session(options) as session:
        subs = [session.declare_subscriber(e, on_sample) for e in args.keys]
        token = declare_presence(session, options.cell, "sink", args.name)
        done.wait(args.timeout)
        token.undeclare()
        for s in subs:
            s.undeclare()
    with lock:
        Path(args.out).write_text("".join(f"{line}\n" for line in lines))
    return 0 if (not args.count or len(lines) >= args.count) else 1


def _echo(args: argparse.Namespace) -> int:
    options = options_from_args(args)
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    key = keys.probe(options.cell, args.name)
    with open_session(options) as session:
        bus = Bus(session, options.cell, mode=options.mode)
        reply_key = zenoh.KeyExpr(key)
        encoding = codec.zenoh_encoding(Probe)
        filler = "x" * max(0, args.size - 20)
        n = 0

        def on_query(query: zenoh.Query) -> None:
            nonlocal n
            t0 = time.perf_counter_ns()
            n += 1
            try:
                hold_ms = float(query.parameters.get("hold_ms") or 0)
            except ValueError:
                query.reply_err(f"hold_ms must be a number of milliseconds, got {query.parameters.get('hold_ms')!r}")
                query.drop()
                return
            if hold_ms > 0:
                end = t0 + int(hold_ms * 1e6)
                while time.perf_counter_ns() < end:
                    pass  # computing, not sleeping: the process stays on its CPU as a planning server does
            held = time.perf_counter_ns() - t0
            query.reply(reply_key, bus.encode(key, Probe(n, filler, held)), encoding=encoding)
            query.drop()

        queryable = session.declare_queryable(key, on_query, complete=True)
        token = declare_presence(session, options.cell, "probe", args.name)
        stop.wait()
        token.undeclare()
        queryable.undeclare()
    return 0


def main(argv: list[str] | None = None) -> int:
    """`pub`, `sink` or `echo`."""
    parser = argparse.ArgumentParser(prog="python -m bus.probe", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="what", required=True)
    p = sub.add_parser("pub", help="publish numbered Probe messages")
    add_config_arguments(p)
    p.add_argument("--name", default="probe")
    p.add_argument("--count", type=int, default=100)
    p.add_argument("--rate", type=float, default=100.0, help="messages per second (0: flat out)")
    p.add_argument("--size", type=int, default=100, help="approximate payload bytes")
    p.add_argument("--wait-for", action="append", default=[], metavar="ROLE",
                   help="wait until a process of this role is present before publishing")
    p.add_argument("--linger", type=float, default=0.2, help="seconds to stay after the last put")
    p.add_argument("--dump", type=Path, default=None, help="write every payload sent to this file (msgpack stream)")
    p.add_argument("--traffic", choices=("block", "drop"), default="block",
                   help="congestion control: block (the probe keys' class) or drop")
    p.set_defaults(_run=_pub)
    p = sub.add_parser("sink", help="write every sample received to a TSV file")
    add_config_arguments(p)
    p.add_argument("--name", default="sink")
    p.add_argument("--keys", action="append", required=True, metavar="EXPR")
    p.add_argument("--count", type=int, default=0, help="stop after this many samples (0: at the timeout)")
    p.add_argument("--timeout", type=float, default=30.0)
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--times-only", action="store_true", help="keep only receive times (the fastest subscriber)")
    p.set_defaults(_run=_sink)
    p = sub.add_parser("echo", help="answer every query on the probe key with a Probe message, until SIGINT/SIGTERM")
    add_config_arguments(p)
    p.add_argument("--name", default="echo")
    p.add_argument("--size", type=int, default=100, help="approximate reply payload bytes")
    p.set_defaults(_run=_echo)
    args = parser.parse_args(argv)
    return args._run(args)


if __name__ == "__main__":
    sys.exit(main())
