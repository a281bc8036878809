"""Replies stay small: an error reply quotes at most a short, marked excerpt of the bad input."""

from __future__ import annotations

import msgpack
import pytest

from bus import codec, keys
from bus.config import BusOptions
from bus.messages import GeometryReply, GeometryRequest
from bus.session import Bus, open_session
from geometry_server.excerpt import MAX_ERROR_CHARS, excerpt
from geometry_server.service import GeometryService
from tests.geometry_server.test_server_budgets import _start_server

BIG = "x" * 300_000
MANY = ["k1"] * 100_000

BAD = [
    {"kind": BIG},
    {"kind": "int", "pred": BIG, "args": ["k1", "curr", "gr1"]},
    {"kind": "int", "pred": "canMov", "args": MANY},
    {"kind": "int", "pred": "canMov", "args": ["k1", "curr", BIG]},
    {"kind": "int", "pred": "canMov", "args": [BIG, "curr", "gr1"]},
    {"kind": "int", "pred": "canMov", "args": BIG},
    {"kind": "act", "pred": "canMov", "args": ["k1", "curr", "gr1"], "wait_s": BIG},
    {"kind": "facts", "pred": BIG},
    {"kind": "facts", "pred": "coll", "args": ["k1", BIG]},
    {"kind": "facts", "pred": "coll", "args": MANY},
    {"kind": "facts", "pred": "coll", "args": ["k1", "ws2"], "samples": BIG},
    {"kind": "attach", "child": BIG, "parent": "k1"},
    {"kind": "add_body", "shape": BIG, "size": [0.1], "name": "b"},
    {"kind": "add_body", "shape": "box", "size": [0.1] * 100_000, "name": "b"},
    {"kind": "add_body", "type": "two_finger", "slot": BIG},
    {"kind": "add_body", "epc": BIG, "slot": 5},
    {"kind": "add_body", "shape": "sphere", "size": [0.1], "name": BIG, "pose": [0, 0, 1, 0, 0, 0]},
    {"kind": "move_body", "body": "pc", "pose": MANY},
    {"kind": "set_q", "arm": "k1", "q": BIG},
    {"kind": "set_q", "arm": BIG, "q": "home"},
    {"kind": "world", "params": BIG},
]


@pytest.mark.parametrize("request_", BAD, ids=range(len(BAD)))
def test_an_error_reply_quotes_a_short_marked_excerpt_of_the_bad_input(request_) -> None:
    service = _service()
    reply = service.handle(request_)
    assert not reply["ok"] and reply["error"], reply
    for field in ("error", "reason"):
        assert len(reply[field]) <= MAX_ERROR_CHARS + 40, (field, len(reply[field]))
    assert len(msgpack.packb(reply, default=str)) < 2000
    if "xxxxxxxxxx" in reply["error"]:
        assert "(300000 characters)" in reply["error"]  # the excerpt says it is one


_SERVICE: list[GeometryService] = []


def _service() -> GeometryService:
    if not _SERVICE:  # one world for all the cases: none of them changes it
        _SERVICE.append(GeometryService.from_config(None, seed=0, speed_factor=1000.0))
    return _SERVICE[0]


def test_excerpts_are_repr_when_short_and_marked_when_long() -> None:
    assert excerpt("gr9") == "'gr9'" and excerpt(["k1", "curr"]) == "['k1', 'curr']" and excerpt(1.5) == "1.5"
    assert excerpt(BIG) == repr("x" * 40) + "... (300000 characters)"
    assert excerpt(MANY) == "['k1', 'k1', 'k1', 'k1', ...] (100000 items)"
    assert len(excerpt([[BIG] * 10] * 10)) <= 160


def test_a_300_kb_request_gets_a_small_reply_over_zenoh(procs, router) -> None:
    """The issue's case: a 300 kB request got a 1.2 MB reply (the input quoted twice)."""
    from tests.geometry_server.test_server_budgets import CELL

    _start_server(procs, router)
    with open_session(BusOptions(cell=CELL, connect=(router.endpoint,))) as s:
        bus = Bus(s, CELL)
        key = keys.geometry_int(CELL)
        sizes = []
        for request in (GeometryRequest("int", "canMov", ("k1", "curr", BIG)),
                        GeometryRequest("int", "canMov", tuple(MANY)),
                        GeometryRequest("add_body", "", (), "test", {"name": BIG, "shape": "sphere", "size": [0.1],
                                                                      "pose": [0, 0, 1, 0, 0, 0]})):
            payload = bus.encode(key, request)
            assert len(payload) > 250_000
            replies = list(s.get(key, payload=payload, encoding=codec.zenoh_encoding(request), timeout=30))
            assert len(replies) == 1 and replies[0].ok is not None
            data = replies[0].ok.payload.to_bytes()
            reply = codec.decode(key, data, str(replies[0].ok.encoding)).message
            assert isinstance(reply, GeometryReply) and not reply.ok and reply.error
            sizes.append(len(data))
        # 300 kB that do not decode at all
        replies = list(s.get(key, payload=b"\xc1" * 300_000, encoding=codec.zenoh_encoding(GeometryRequest), timeout=30))
        data = replies[0].ok.payload.to_bytes()
        reply = codec.decode(key, data, str(replies[0].ok.encoding)).message
        assert not reply.ok and "does not decode" in reply.error
        sizes.append(len(data))
        bus.close()
    assert max(sizes) < 4000, sizes
