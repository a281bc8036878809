"""Ask the geometry server a geometric predicate (INT), or plan and execute it (--act), from the command line.

Exit code: 0 when the answer is true, 1 when it is false, 2 when the request was bad or nobody answered.
"""

from __future__ import annotations

import argparse
import json
import sys

from bus.config import add_config_arguments, options_from_args
from geobdi import argtypes


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Flags of `geobdi query`."""
    parser.add_argument("pred", help="the predicate (canMov, canMovGr, canPlace, att, vol, coll, near) or a request "
                                     "kind (attach, detach, add_body, move_body, set_q, world, describe)")
    parser.add_argument("args", nargs="*", help="its arguments; `curr` is the current pose, `null` an unused one")
    add_config_arguments(parser)
    kind = parser.add_mutually_exclusive_group()
    kind.add_argument("--act", action="store_true", help="plan and execute (INT, then exec and post)")
    kind.add_argument("--kind", default=None,
                      help="request kind (int, act, facts, attach, detach, add_body, world); "
                           "default: facts for att/vol/coll/near, else int")
    parser.add_argument("--param", action="append", default=[], metavar="KEY=VALUE", type=argtypes.key_value,
                        help="extra request parameter (VALUE parsed as JSON when it can be)")
    parser.add_argument("--json", action="store_true", help="print the reply as one JSON object")
    parser.add_argument("--timeout", type=argtypes.seconds(), default=None, metavar="S",
                        help=f"how long to wait for the reply (> 0, at most {argtypes.MAX_WAIT_S:g} s)")
    parser.add_argument("--request-id", default="", metavar="ID",
                        help="the request's id (default: a fresh one); the server runs a world-changing request "
                             "once per id and answers a repeat with its first reply")
    parser.epilog = ("examples: geobdi query canMov k1 curr gr1 --json    "
                     "geobdi query canMovGr k1 gr5 curr pc --act    geobdi query coll k1 k2")


FACT_PREDICATES = {"att", "vol", "coll", "near"}
KIND_WORDS = {"attach", "detach", "add_body", "move_body", "set_q", "world", "describe"}  # PRED names the kind


def run(args: argparse.Namespace) -> int:
    """Send one request and print the reply."""
    from bus.messages import GeometryRequest
    from bus.session import Bus, open_session
    from geometry_server.client import GeometryClient

    options = options_from_args(args)
    pred = args.pred
    if args.act:
        kind = "act"
    elif args.kind:
        kind = args.kind
    elif pred in KIND_WORDS:
        kind, pred = pred, ""
    else:
        kind = "facts" if pred in FACT_PREDICATES else "int"
    params = {}
    for key, value in args.param:
        try:
            params[key] = json.loads(value)
        except json.JSONDecodeError:
            params[key] = value
    with open_session(options) as session:
        bus = Bus(session, options.cell, mode=options.mode)
        reply = GeometryClient(bus, requester="cli").ask(
            GeometryRequest(kind, pred, tuple(args.args), "cli", params, request_id=args.request_id), args.timeout)
        bus.close()
    if args.json:
        doc = {"ok": reply.ok, "facts": list(reply.facts), "plan": reply.plan, "reason": reply.reason,
               "planning_ms": reply.planning_ms}
        if reply.error:
            doc["error"] = reply.error
        doc.update(reply.extra)
        print(json.dumps(doc))
    else:
        if not reply.error:
            print("true" if reply.ok else "false")
            for fact in reply.facts:
                print(f"  {fact}")
            if reply.reason:
                print(f"  reason: {reply.reason}")
            if reply.plan:
                print(f"  plan: {len(reply.plan.get('waypoints', []))} waypoints, "
                      f"{(reply.plan.get('times') or [0])[-1]:.2f} s")
            print(f"  planning: {reply.planning_ms:.1f} ms")
            for line in _what_happened(reply):
                print(f"  note: {line}")
    if reply.error:
        print(f"geobdi query: {reply.error}", file=sys.stderr)
        return 2
    return 0 if reply.ok else 1


def _what_happened(reply) -> list[str]:
    """Lines saying that the reply was lost and asked for again, and whether the server had already done it."""
    out = []
    retries = reply.extra.get("retries", 0)
    if retries:
        out.append(f"the reply was lost {retries} time(s) (a server or router restart); asked again with the same "
                   f"request id")
    if reply.extra.get("replayed"):
        out.append("the server had already served this request id: this is its first reply, nothing ran again")
    return out
