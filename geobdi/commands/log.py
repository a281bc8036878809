"""Inspect (`info`), print (`cat`) and salvage (`recover`) MCAP recordings."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from geobdi import argtypes


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Flags of `geobdi log info|cat|recover`."""
    sub = parser.add_subparsers(dest="log_command", metavar="ACTION", required=True)
    p = sub.add_parser("info", help="duration, message count, per-key counts, rates and types",
                       description="Describe a recording.", epilog="example: geobdi log info recordings/run1.mcap")
    p.add_argument("file", type=Path)
    p.add_argument("--json", action="store_true", help="one JSON object instead of a table")
    p.set_defaults(_log=_info)
    p = sub.add_parser("cat", help="one JSON line per message", description="Print the messages of a recording.",
                       epilog="example: geobdi log cat recordings/run1.mcap --keys 'cell/hinge/agent/**' --limit 20")
    p.add_argument("file", type=Path)
    p.add_argument("--keys", action="append", default=[], metavar="EXPR", type=argtypes.key_expr,
                   help="only these key expressions")
    p.add_argument("--limit", type=argtypes.whole(0, 2**63 - 1), default=None, metavar="N",
                   help="stop after N messages")
    p.set_defaults(_log=_cat)
    p = sub.add_parser("recover", help="salvage a recording whose writer was killed",
                       description="Write every message of every complete chunk into a new, indexed file.",
                       epilog="example: geobdi log recover recordings/crashed.mcap -o recordings/saved.mcap")
    p.add_argument("file", type=Path)
    p.add_argument("-o", "--out", type=argtypes.output_file(make_parents=False), default=None,
                   help="output file (default FILE.recovered.mcap)")
    p.set_defaults(_log=_recover)


def run(args: argparse.Namespace) -> int:
    """Dispatch to the action; a bad file is a one-line error and exit code 2."""
    return args._log(args)


def _info(args: argparse.Namespace) -> int:
    return print_info(args.file, as_json=args.json)


def print_info(path: Path, *, as_json: bool = False) -> int:
    """Print what `log info` prints of a recording."""
    from bus.logfile import info

    summary = info(path)
    if as_json:
        print(json.dumps(summary.to_json(), sort_keys=True))
        return 0
    dur = summary.duration_s
    print(f"file:      {summary.path}")
    print(f"messages:  {summary.messages}")
    print(f"duration:  {dur:.3f} s")
    print(f"start_ns:  {summary.start_ns}")
    print(f"end_ns:    {summary.end_ns}")
    print(f"channels:  {len(summary.channels)}")
    width = max((len(c.key) for c in summary.channels), default=10)
    print(f"  {'key':<{width}}  {'count':>8}  {'msgs/s':>9}  {'missing':>7}  type")
    shown: set[str] = set()
    for ch in sorted(summary.channels, key=lambda c: (c.key, c.type_name)):
        rate = ch.count / dur if dur > 0 else 0.0
        missing = summary.missing.get(ch.key, 0) if ch.key not in shown and ch.kind == "put" else 0
        shown.add(ch.key)
        print(f"  {ch.key:<{width}}  {ch.count:>8}  {rate:>9.1f}  {missing or '':>7}  {ch.type_name}")
    total = sum(summary.missing.values())
    if total:
        print(f"missing:   {total} messages missing by _seq holes (sent, never recorded)")
    for gap in summary.gaps:
        from bus.session import utc_text
        lost = sum(gap.missed.values())
        print(f"gap:       no router from {utc_text(gap.start_ns)} to {utc_text(gap.end_ns)} "
              f"({(gap.end_ns - gap.start_ns) / 1e9:.1f} s), {lost} messages missing around it")
    return 0


def _cat(args: argparse.Namespace) -> int:
    from bus.logfile import iter_records

    out = sys.stdout
    n = 0
    try:
        for rec in iter_records(args.file, args.keys):
            if args.limit is not None and n >= args.limit:
                break
            line = {"t_ns": rec.log_ns, "key": rec.key, "type": rec.type_name, "data": _jsonable(rec.data())}
            out.write(json.dumps(line, sort_keys=True) + "\n")
            n += 1
    except BrokenPipeError:  # `| head` closed the pipe: not an error
        sys.stderr.close()
    return 0


def _recover(args: argparse.Namespace) -> int:
    from bus.logfile import recover

    out = args.out or args.file.with_suffix(".recovered.mcap")
    res = recover(args.file, out)
    state = "source was intact" if res.complete else "source was truncated"
    print(f"geobdi log recover: saved {res.messages} messages on {res.channels} channels to {res.out} ({state})")
    return 0


def _jsonable(value):
    if isinstance(value, bytes):
        return {"bytes_hex": value.hex()}
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_jsonable(v) for v in value]
    return value
