"""The `geobdi` command: argparse subcommands, one module each under geobdi.commands."""

from __future__ import annotations

import argparse
import importlib
import logging
import sys
from collections.abc import Sequence

from geobdi import __version__
from geobdi.errors import GeobdiError

# name -> (module, one-line help). Each module has add_arguments(parser) and run(args) -> int,
# and imports nothing heavy (OMPL, pinocchio, FCL) at module level, so `geobdi --help` stays fast.
COMMANDS: dict[str, tuple[str, str]] = {
    "router": ("geobdi.commands.router", "run a Zenoh router for the cell"),
    "record": ("geobdi.commands.record", "record all cell traffic to an MCAP file"),
    "replay": ("geobdi.commands.replay", "republish a recording onto the bus"),
    "log": ("geobdi.commands.log", "inspect, print and recover MCAP recordings"),
    "status": ("geobdi.commands.status", "list the processes alive in the cell"),
    "demo": ("geobdi.commands.demo", "the main job on the default cell"),
    "launch": ("geobdi.commands.launch", "launch the whole cell: router, recorder, geometry, transfer, six stations"),
    "agents": ("geobdi.commands.agents", "run or check AgentSpeak programs; print the §4 encapsulation"),
    "geometry": ("geobdi.commands.geometry", "run the geometry server (INT queries)"),
    "station": ("geobdi.commands.station", "run one station: its agent, its simulated PLC, its bus adapter"),
    "transfer": ("geobdi.commands.transfer", "run the transfer system: the conveyor between the stations' stop gates"),
    "inspect": ("geobdi.commands.inspect", "show a running agent's beliefs, events, intentions and PLC image"),
    "query": ("geobdi.commands.query", "ask the geometry server a geometric predicate"),
}

EXIT_INTERNAL = 70   # an unexpected exception: a bug of ours (sysexits' EX_SOFTWARE), not a bad input
VERBOSE_PREFIX = "_verbose_"


def build_parser() -> argparse.ArgumentParser:
    """The full parser with every subcommand whose module is present."""
    parser = argparse.ArgumentParser(prog="geobdi", description="BDI station agents for a robotic cell, with geometric reasoning over Zenoh.")
    parser.add_argument("-v", "--verbose", action="count", default=0, help="more log output (-vv: debug)")
    parser.add_argument("--version", action="version", version=f"geobdi {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, (module_name, help_text) in COMMANDS.items():
        try:
            module = importlib.import_module(module_name)
        except ModuleNotFoundError as exc:
            if exc.name != module_name:
                raise
            continue
        p = sub.add_parser(name, help=help_text, description=(module.__doc__ or help_text).strip())
        module.add_arguments(p)
        _add_verbose(p, 1)
        p.set_defaults(_run=module.run)
    return parser


def _add_verbose(parser: argparse.ArgumentParser, depth: int) -> None:
    """`-v` after the subcommand too (`geobdi record -v`), at every level of nested subcommands.

    A subparser parses into a namespace of its own that then overwrites the parent's values, so each
    level counts into its own attribute and main() adds them up.
    """
    parser.add_argument("-v", "--verbose", action="count", default=0, dest=f"{VERBOSE_PREFIX}{depth}",
                        help="more log output (-vv: debug)")
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for child in action.choices.values():
                _add_verbose(child, depth + 1)


def verbosity(args: argparse.Namespace) -> int:
    """The -v count, wherever on the command line the flags were given."""
    return args.verbose + sum(v for k, v in vars(args).items() if k.startswith(VERBOSE_PREFIX))


def configure_logging(verbosity: int) -> None:
    """Log lines on stderr; the level follows -v."""
    level = logging.WARNING if verbosity == 0 else logging.INFO if verbosity == 1 else logging.DEBUG
    logging.basicConfig(level=level, stream=sys.stderr, format="%(levelname)s %(name)s: %(message)s")


def main(argv: Sequence[str] | None = None) -> int:
    """Parse the arguments, run one subcommand, return its exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "_run", None):
        parser.print_help()
        return 2
    verbose = verbosity(args)
    configure_logging(verbose)
    try:
        return int(args._run(args) or 0)
    except GeobdiError as exc:
        print(f"geobdi {args.command}: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130
    except BrokenPipeError:  # `geobdi ... | head` closed the pipe: not an error
        import os
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except Exception as exc:  # the last line of defence: a bug must still not show a traceback
        return _internal_error(args.command, exc, verbose)


def _internal_error(command: str, exc: Exception, verbose: int) -> int:
    from bus.errors import zenoh_text

    if verbose >= 2:
        import traceback
        traceback.print_exc()
    lines = str(exc).strip().splitlines()
    detail = f"{type(exc).__name__}: {zenoh_text(lines[0])}" if lines else type(exc).__name__
    hint = "" if verbose >= 2 else " (run with -vv for the traceback)"
    print(f"geobdi {command}: internal error: {detail}{hint}", file=sys.stderr)
    return EXIT_INTERNAL


if __name__ == "__main__":
    sys.exit(main())
