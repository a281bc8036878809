"""Look into a running agent's mind: its beliefs, pending events, intentions and its PLC's I/O image.

`geobdi inspect NAME [--json] [--follow] [bus flags]` asks the agent's queryable
(`cell/<c>/agent/NAME/mind`). `--json` prints `{"agent", "cycle", "beliefs": [...], "events": [...],
"intentions": [...], "plc": {...}}` with literals as Jason text; `--follow` then streams the
agent's belief, goal and intention changes (one line each, or one JSON object per line with --json)
until Ctrl-C. Exit 0; 1 when no agent of that name answers in the cell; 2 for a bad flag.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import threading

from bus.config import add_config_arguments, options_from_args
from geobdi import argtypes

EXIT_NO_AGENT = 1


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("name", type=argtypes.name_segment, help="the agent (a station's name, e.g. k1)")
    parser.add_argument("--json", action="store_true", help="print JSON")
    parser.add_argument("--follow", action="store_true", help="then print the agent's events until Ctrl-C")
    parser.add_argument("--timeout", type=argtypes.seconds(), default=3.0, metavar="S",
                        help="how long to wait for the agent's answer (default 3)")
    add_config_arguments(parser)
    parser.epilog = "example: geobdi inspect k1 --json"


def run(args: argparse.Namespace) -> int:
    from bus import codec, keys
    from bus.errors import DecodeError
    from bus.messages import AgentEvent, AgentMind
    from bus.session import open_session

    options = options_from_args(args)
    key = keys.agent_mind(options.cell, args.name)
    with open_session(options) as session:
        mind = None
        for reply in session.get(key, timeout=args.timeout):
            sample = reply.ok
            if sample is None:
                continue
            try:
                env = codec.decode(key, sample.payload.to_bytes(), str(sample.encoding))
            except DecodeError as exc:
                print(f"geobdi inspect: {exc}", file=sys.stderr)
                return EXIT_NO_AGENT
            if isinstance(env.message, AgentMind):
                mind = env.message
                break
        if mind is None:
            print(f"geobdi inspect: no agent {args.name} answers in cell {options.cell} within {args.timeout:g} s "
                  f"(is `geobdi station {args.name}` running there?)", file=sys.stderr)
            return EXIT_NO_AGENT
        if args.json:
            doc = dataclasses.asdict(mind)
            print(json.dumps({k: doc[k] for k in ("agent", "cycle", "beliefs", "events", "intentions", "plc")}))
        else:
            print(_text(mind))
        sys.stdout.flush()
        if not args.follow:
            return 0
        done = threading.Event()

        def on_event(sample) -> None:
            try:
                ev = codec.decode(str(sample.key_expr), sample.payload.to_bytes(), str(sample.encoding)).message
            except DecodeError:
                return
            if not isinstance(ev, AgentEvent):
                return
            if args.json:
                line = json.dumps(dataclasses.asdict(ev))
            else:
                line = f"{ev.kind} {ev.literal}" + (f"  ({ev.detail})" if ev.detail else "")
            try:
                sys.stdout.write(line + "\n")
                sys.stdout.flush()
            except BrokenPipeError:
                done.set()

        sub = session.declare_subscriber(keys.agent_events(options.cell, args.name), on_event)
        try:
            done.wait()
        except KeyboardInterrupt:
            pass
        sub.undeclare()
    return 0


def _text(mind) -> str:
    out = [f"agent {mind.agent} (cycle {mind.cycle})", f"beliefs ({len(mind.beliefs)}):"]
    out += [f"  {b}" for b in mind.beliefs]
    out.append(f"events ({len(mind.events)}):" + ("" if mind.events else " none"))
    out += [f"  {e}" for e in mind.events]
    out.append(f"intentions ({len(mind.intentions)}):" + ("" if mind.intentions else " none"))
    for it in mind.intentions:
        state = it["state"] + (f" on {it['waiting']}" if it["waiting"] else "")
        out.append(f"  #{it['id']} {state}")
        for fr in it["stack"]:
            at = f" at {fr['at']} (line {fr['line']})" if fr["at"] else ""
            out.append(f"    {fr['plan']}{at}")
    plc = mind.plc
    if plc:
        trip = f"TRIPPED: {plc['reason']}" if plc["tripped"] else "running"
        out.append(f"plc {plc['station']}: scan {plc['scan']}, {trip}, overruns {plc['overruns']}")
        out.append("  in:  " + " ".join(f"{k}={_value(v)}" for k, v in plc["inputs"].items()))
        out.append("  out: " + " ".join(f"{k}={_value(v)}" for k, v in plc["outputs"].items()))
        if plc["forced"]:
            out.append("  forced: " + " ".join(f"{k}={_value(v)}" for k, v in plc["forced"].items()))
        if plc["running"]:
            out.append("  running: " + " ".join(f"{d}:{c}" for d, c in plc["running"].items()))
    return "\n".join(out)


def _value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return v or '""'   # an empty text signal
    return f"{v:g}" if isinstance(v, float) else str(v)
