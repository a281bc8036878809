"""Probe traffic: a publisher of numbered Probe messages at a set rate, for the demo, tests and benchmarks.

    python -m bus.probe --connect tcp/127.0.0.1:7447 --name p1 --count 1000 --rate 1000
"""

from __future__ import annotations

import argparse
import sys
import time

from bus import keys
from bus.config import add_config_arguments, options_from_args
from bus.messages import Probe
from bus.presence import PresenceWatch, declare_presence
from bus.session import Bus, open_session


def publish(bus: Bus, key: str, count: int, rate_hz: float, size_bytes: int = 0) -> int:
    """Publish `count` Probe messages on `key` at `rate_hz` (0: as fast as possible); returns the count."""
    filler = "x" * max(0, size_bytes - 20)
    pub = bus.publisher(key, Probe)
    period_ns = int(1e9 / rate_hz) if rate_hz > 0 else 0
    t0 = time.perf_counter_ns()
    for n in range(1, count + 1):
        if period_ns:
            due = t0 + (n - 1) * period_ns
            while True:
                left = due - time.perf_counter_ns()
                if left <= 0:
                    break
                time.sleep(left / 1e9 if left > 2_000_000 else 0)
        pub.put(bus.encode(key, Probe(n, filler)))
    return count


def main(argv: list[str] | None = None) -> int:
    """Publish probes, optionally after waiting for a recorder to be present."""
    parser = argparse.ArgumentParser(prog="python -m bus.probe", description=__doc__)
    add_config_arguments(parser)
    parser.add_argument("--name", default="probe")
    parser.add_argument("--count", type=int, default=100)
    parser.add_argument("--rate", type=float, default=100.0, help="messages per second (0: flat out)")
    parser.add_argument("--size", type=int, default=100, help="approximate payload bytes")
    parser.add_argument("--wait-for", action="append", default=[], metavar="ROLE",
                        help="wait until a process of this role is present before publishing")
    parser.add_argument("--linger", type=float, default=0.2, help="seconds to stay after the last put")
    args = parser.parse_args(argv)
    options = options_from_args(args)
    with open_session(options) as session:
        token = declare_presence(session, options.cell, "probe", args.name)
        if args.wait_for:
            watch = PresenceWatch(session, options.cell).setup()
            watch.wait_for(args.wait_for, timeout_s=20)
            watch.shutdown()
        bus = Bus(session, options.cell)
        publish(bus, keys.probe(options.cell, args.name), args.count, args.rate, args.size)
        time.sleep(args.linger)
        bus.close()
        token.undeclare()
    return 0


if __name__ == "__main__":
    sys.exit(main())
