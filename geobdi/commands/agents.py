"""Run or check AgentSpeak programs in one process.

`geobdi agents run FILE.asl [FILE2.asl ...]`: each file is an agent named after its stem; they run
until every agent is idle or a limit is reached. `.print` lines go to stdout, warnings to stderr.
Exit codes: 0 all idle (or .stopMAS), 1 parse error, 2 a file that cannot be read (missing, not
UTF-8) or a bad flag, 3 limit (--max-cycles / --timeout).
`geobdi agents check FILE.asl ...`: parse and report every error; exit 1 when there is one (2 when a
file cannot be read).
`geobdi agents encapsulation [--config CELL.toml]`: print the paper's §4 encapsulation (plans and
action-rules) generated for every geometric predicate of the cell config; exit 2 on a bad config.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from geobdi import argtypes
from geobdi.paths import DEFAULT_CELL_CONFIG

EXIT_PARSE_ERROR = 1
EXIT_UNREADABLE = 2


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="agents_command", metavar="{run,check,encapsulation}")
    sub.required = True
    run_p = sub.add_parser("run", help="run agents until all are idle")
    run_p.add_argument("files", nargs="+", metavar="FILE.asl")
    run_p.add_argument("--max-cycles", type=argtypes.whole(1, 2**63 - 1), default=None, metavar="N",
                       help="stop (exit 3) after N reasoning cycles of every agent (N >= 1)")
    run_p.add_argument("--timeout", type=argtypes.seconds(argtypes.MAX_RUN_S), default=None, metavar="S",
                       help="stop (exit 3) after S seconds of wall-clock time (S > 0)")
    run_p.add_argument("--seed", type=argtypes.seed, default=0, help="seed of .random, a whole number >= 0 "
                                                                     "(default 0)")
    check_p = sub.add_parser("check", help="parse programs and report every error")
    check_p.add_argument("files", nargs="+", metavar="FILE.asl")
    enc_p = sub.add_parser("encapsulation", help="print the §4 encapsulation of the cell's geometric predicates")
    enc_p.add_argument("--config", type=argtypes.existing_file, default=DEFAULT_CELL_CONFIG,
                       help="the cell config (TOML) whose [predicates] are encapsulated")


def _read(path: str) -> str | None:
    """The program text, or None after a one-line error (missing, a directory, not UTF-8)."""
    try:
        return Path(path).read_text(encoding="utf-8")
    except OSError as exc:
        print(f"{path}: error: cannot read: {exc.strerror or exc}", file=sys.stderr)
    except UnicodeDecodeError as exc:
        print(f"{path}: error: not UTF-8 text (byte 0x{exc.object[exc.start]:02x} at offset {exc.start})",
              file=sys.stderr)
    return None


def _lint(text: str, path: str) -> None:
    """Print the lint warnings of a source that parses (they never change the exit code)."""
    from stations.agentspeak.parser import lint_program, parse_program
    from stations.agentspeak.stdlib import INTERNAL_ACTIONS
    for d in lint_program(parse_program(text, path), INTERNAL_ACTIONS):
        print(d.format(), file=sys.stderr)


def _check(args: argparse.Namespace) -> int:
    from stations.agentspeak.parser import check_program
    bad = 0
    unreadable = False
    for f in args.files:
        text = _read(f)
        if text is None:
            unreadable = True
            continue
        diags = check_program(text, f)
        for d in diags:
            print(d.format(), file=sys.stderr)
        if diags:
            bad += 1
            print(f"{f}: {len(diags)} error(s)", file=sys.stderr)
        else:
            _lint(text, f)
            print(f"{f}: ok")
    return EXIT_UNREADABLE if unreadable else EXIT_PARSE_ERROR if bad else 0


def _run(args: argparse.Namespace) -> int:
    from stations.agentspeak.errors import AslSyntaxError
    from stations.agentspeak.parser import check_program
    from stations.agentspeak.runtime import MultiAgentSystem, RunStatus, compile_source

    programs = []
    failed = unreadable = False
    names: set[str] = set()
    for f in args.files:
        text = _read(f)
        if text is None:
            unreadable = True
            continue
        diags = check_program(text, f)
        if diags:
            for d in diags:
                print(d.format(), file=sys.stderr)
            failed = True
            continue
        _lint(text, f)
        name = Path(f).stem
        if name in names:
            print(f"{f}: error: a second agent named '{name}'", file=sys.stderr)
            failed = True
            continue
        names.add(name)
        try:
            programs.append((name, compile_source(text, f)))
        except AslSyntaxError as exc:
            print(str(exc), file=sys.stderr)
            failed = True
    if unreadable:
        return EXIT_UNREADABLE
    if failed:
        return EXIT_PARSE_ERROR

    def out(line: str) -> None:
        sys.stdout.write(line + "\n")

    def warn(line: str) -> None:
        sys.stdout.flush()
        sys.stderr.write("warning: " + line + "\n")
        sys.stderr.flush()

    mas = MultiAgentSystem(seed=args.seed, out=out, warn=warn)
    for name, prog in programs:
        mas.add_agent(name, prog)
    result = mas.run(max_cycles=args.max_cycles, timeout_s=args.timeout)
    sys.stdout.flush()
    if result.status == RunStatus.CYCLE_LIMIT:
        print(f"geobdi agents: stopped at the cycle limit ({result.cycles} cycles)", file=sys.stderr)
        return 3
    if result.status == RunStatus.TIMEOUT:
        print(f"geobdi agents: stopped at the time limit ({args.timeout} s, {result.cycles} cycles)",
              file=sys.stderr)
        return 3
    return 0


def _encapsulation(args: argparse.Namespace) -> int:
    from stations.encapsulation import load_encapsulation

    _, text = load_encapsulation(args.config)
    sys.stdout.write(text)
    return 0


def run(args: argparse.Namespace) -> int:
    if args.agents_command == "check":
        return _check(args)
    if args.agents_command == "encapsulation":
        return _encapsulation(args)
    return _run(args)
