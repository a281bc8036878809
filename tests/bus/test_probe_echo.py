"""The echo probe (`python -m bus.probe echo`): the benchmarks' floor under a served query."""

from __future__ import annotations

import time

import zenoh

from bus import codec, keys
from bus.config import BusOptions
from bus.messages import Probe
from bus.presence import wait_for_roles
from bus.session import open_session
from tests.conftest import probe_argv

CELL = "echo"


def test_echo_replies_at_once_or_after_holding_and_rejects_a_bad_hold(procs, router) -> None:
    procs.start("echo", probe_argv("echo", *router.flags(CELL), "--name", "e1", "--size", "500"))
    with open_session(BusOptions(cell=CELL, connect=(router.endpoint,))) as s:
        wait_for_roles(s, CELL, [("probe", "e1")], timeout_s=30)
        key = keys.probe(CELL, "e1")

        def ask(parameters: str = "") -> tuple[zenoh.Reply, float]:
            t0 = time.perf_counter()
            replies = list(s.get(f"{key}?{parameters}" if parameters else key, timeout=10))
            assert len(replies) == 1
            return replies[0], time.perf_counter() - t0

        quick, _ = ask()
        msg = codec.decode(key, quick.ok.payload.to_bytes(), str(quick.ok.encoding)).message
        assert isinstance(msg, Probe) and msg.n == 1 and len(msg.text) >= 400
        assert 0 <= msg.held_ns < 5_000_000

        held, elapsed = ask("hold_ms=30")
        msg = codec.decode(key, held.ok.payload.to_bytes(), str(held.ok.encoding)).message
        assert msg.n == 2
        assert 30_000_000 <= msg.held_ns < 1_000_000_000
        assert elapsed * 1e9 >= msg.held_ns

        bad, _ = ask("hold_ms=soon")
        assert bad.ok is None and "hold_ms must be a number" in bad.err.payload.to_string()

        again, _ = ask()
        assert codec.decode(key, again.ok.payload.to_bytes(), str(again.ok.encoding)).message.n == 4
