"""The outbox never makes its producer wait; the agent's observer reports every change of its mind."""

from __future__ import annotations

import threading
import time

from stations.agentspeak import Agent, compile_source
from stations.outbox import Outbox


def test_outbox_keeps_order_and_latest_and_never_blocks_the_producer() -> None:
    gate = threading.Event()
    sent: list[tuple[str, object]] = []

    def slow_put(key: str, message: object) -> None:
        gate.wait(5)  # a stalled subscriber
        sent.append((key, message))

    box = Outbox(slow_put, "test", max_queued=3).setup()
    try:
        start = time.perf_counter()
        for i in range(5):
            box.post("events", i)
        for i in range(100):
            box.post_latest("image", i)
        assert time.perf_counter() - start < 0.05  # posting did not wait on the stalled put
        gate.set()
        assert box.flush(5)
    finally:
        box.shutdown()
    events = [m for k, m in sent if k == "events"]
    images = [m for k, m in sent if k == "image"]
    assert images[-1] == 99 and len(images) <= 2          # superseded images were never sent
    assert events == sorted(events) and events[-1] == 4   # in order, the newest kept
    assert box.dropped == 5 - len(events) and box.dropped >= 1


def test_outbox_builds_lazy_messages_and_survives_a_failing_put() -> None:
    sent = []

    def put(key, message):
        if message == "bad":
            raise RuntimeError("no route")
        sent.append(message)

    box = Outbox(put, "test").setup()
    box.post("k", "bad")
    box.post("k", lambda: "built")
    assert box.flush(2)
    box.shutdown()
    assert sent == ["built"] and box.failed == 1


def test_the_observer_sees_beliefs_goals_and_intentions() -> None:
    seen = []
    ag = Agent("a", None)
    ag.observer = lambda kind, lit, it, detail: seen.append((kind, str(lit) if lit is not None else None, it, detail))
    ag.load(compile_source("""
        b(1).
        !g.
        +!g <- +c; !h; -b(1).
        +!h <- .fail.
        -!h <- +recovered.
        +!bad <- .fail.
    """))
    ag.achieve("bad")
    for _ in range(50):
        ag.step()
    kinds = [(k, lit) for k, lit, _, _ in seen]
    assert kinds[0] == ("+belief", "b(1)[source(self)]")
    assert ("+intention", "g[source(self)]") in kinds and ("+goal", "g[source(self)]") in kinds
    assert ("+belief", "c[source(self)]") in kinds and ("-belief", "b(1)[source(self)]") in kinds
    assert ("goal_failed", "h[source(self)]") in kinds            # -!h handles it
    assert ("goal_achieved", "g[source(self)]") in kinds
    assert ("+belief", "recovered[source(self)]") in kinds
    dropped = [d for k, _, _, d in seen if k == "intention_dropped"]
    assert len(dropped) == 1 and "!bad" in dropped[0]             # no -!bad plan: dropped, saying why
    assert [k for k, *_ in seen].count("intention_done") == 1     # g's intention ended
