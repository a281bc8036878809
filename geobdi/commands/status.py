"""The processes of the cell: alive, state, and what each agent is doing — the table `geobdi launch` shows.

Presence comes from the liveliness tokens; each agent's state and current intention from its mind
(`cell/<c>/agent/NAME/mind`, which also holds its PLC's trip), the transfer system's from a query of
its state. A rich table on a terminal, plain lines otherwise; `--json` lists the live processes as
`[{"role", "name"}, ...]`.
"""

from __future__ import annotations

import argparse
import json
import sys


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
    """Print the cell's table (or its live processes as JSON)."""
    from bus.config import options_from_args
    from bus.presence import alive
    from bus.session import open_session
    from stations.cellview import CellView, render_table, row_line

    options = options_from_args(args)
    with open_session(options) as session:
        procs = alive(session, options.cell, timeout_s=args.timeout)
        if args.json:
            print(json.dumps([{"role": r, "name": n} for r, n in procs]))
            return 0
        view = CellView()
        view.set_present(set(procs))
        if procs:
            _ask(session, options.cell, view, args.timeout)
    if not procs:
        print(f"no process alive in cell {options.cell}")
        return 0
    rows = view.rows()
    if sys.stdout.isatty():
        from rich.console import Console

        Console().print(render_table(rows, f"cell {options.cell}: {len(procs)} alive"))
    else:
        print(f"cell {options.cell}: {len(procs)} alive")
        for row in rows:
            print("  " + row_line(row))
    return 0


def _ask(session, cell: str, view, timeout_s: float) -> None:
    """The agents' minds and the transfer system's state, into the view."""
    import zenoh

    from bus import codec, keys
    from bus.errors import DecodeError

    for key in (f"{keys.root(cell)}/agent/*/mind", keys.transfer_state(cell)):
        for reply in session.get(key, target=zenoh.QueryTarget.ALL, timeout=timeout_s):
            sample = reply.ok
            if sample is None:
                continue
            try:
                env = codec.decode(str(sample.key_expr), sample.payload.to_bytes(), str(sample.encoding))
            except DecodeError:
                continue
            view.on_message(env.message)
