"""List the processes alive in the cell (role and name), from their liveliness tokens."""

from __future__ import annotations

import argparse
import json


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Flags of `geobdi status`."""
    from bus.config import add_config_arguments
    from geobdi import argtypes

    add_config_arguments(parser)
    parser.add_argument("--timeout", type=argtypes.seconds(), default=0.8, metavar="S",
                        help="how long to collect answers (default 0.8)")
    parser.add_argument("--json", action="store_true", help="a JSON list of {role, name}")
    parser.epilog = "example: geobdi status --cell hinge"


def run(args: argparse.Namespace) -> int:
    """Print one `role name` line per live process."""
    from bus.config import options_from_args
    from bus.presence import alive
    from bus.session import open_session

    options = options_from_args(args)
    with open_session(options) as session:
        procs = alive(session, options.cell, timeout_s=args.timeout)
    if args.json:
        print(json.dumps([{"role": r, "name": n} for r, n in procs]))
        return 0
    if not procs:
        print(f"no process alive in cell {options.cell}")
        return 0
    print(f"cell {options.cell}: {len(procs)} alive")
    for role, name in procs:
        print(f"  {role:<10} {name}")
    return 0
