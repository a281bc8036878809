"""Idempotent world changes: a request id runs once, repeats get the first reply (geometry_server.idempotency)."""

from __future__ import annotations

import threading

import pytest

from geometry_server.idempotency import CACHED_KINDS, IdempotentService, ReplyCache
from geometry_server.service import GeometryService

ACT = {"kind": "act", "pred": "canMov", "args": ["k1", "curr", "gr1"], "requester": "test"}


@pytest.fixture(scope="module")
def make_service():
    return lambda speed_factor=1000.0: GeometryService.from_config(speed_factor=speed_factor)


def test_the_same_act_twice_with_one_id_moves_once_and_both_replies_are_equal(make_service) -> None:
    changes: list[int] = []
    svc = make_service()
    wrapped = IdempotentService(svc, on_change=lambda: changes.append(svc.motions))
    first = wrapped.handle(dict(ACT, request_id="test-1"))
    assert first["ok"] and first["plan"] is not None
    q_after = svc.world.arm_q("k1")
    again = wrapped.handle(dict(ACT, request_id="test-1", requester="someone-else"))
    assert svc.motions == 1
    assert (svc.world.arm_q("k1") == q_after).all()
    assert again.pop("replayed") is True
    assert again == first
    assert changes == [1]  # the state is published after the first, not after the replay
    assert wrapped.replayed == 1
    # A new id is a new request: it runs (the arm is at gr1 already, so it plans from there).
    third = wrapped.handle(dict(ACT, request_id="test-2"))
    assert "replayed" not in third and svc.motions == 2


def test_a_repeat_that_arrives_while_the_first_runs_waits_for_its_reply(make_service) -> None:
    svc = make_service(speed_factor=2.0)  # a motion of a few hundred ms
    wrapped = IdempotentService(svc)
    replies: list[dict] = []
    lock = threading.Lock()

    def ask() -> None:
        r = wrapped.handle(dict(ACT, request_id="slow-1"))
        with lock:
            replies.append(r)

    threads = [threading.Thread(target=ask) for _ in range(3)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(60)
    assert svc.motions == 1
    assert len(replies) == 3
    assert sum(1 for r in replies if r.get("replayed")) == 2
    plain = [{k: v for k, v in r.items() if k != "replayed"} for r in replies]
    assert plain[0] == plain[1] == plain[2]
    assert plain[0]["duration_s"] > 0


def test_an_id_reused_for_another_request_is_a_bad_request(make_service) -> None:
    svc = make_service()
    wrapped = IdempotentService(svc)
    assert wrapped.handle(dict(ACT, request_id="dup"))["ok"]
    other = wrapped.handle({"kind": "act", "pred": "canMov", "args": ["k2", "curr", "gr4"], "request_id": "dup"})
    assert other["ok"] is False
    assert "request_id 'dup' was already used for a different request" in other["error"]
    assert svc.motions == 1


def test_reads_and_requests_without_an_id_are_not_cached(make_service) -> None:
    svc = make_service()
    wrapped = IdempotentService(svc)
    assert {"int", "facts", "world", "describe"}.isdisjoint(CACHED_KINDS)
    wrapped.handle({"kind": "int", "pred": "canMov", "args": ["k1", "curr", "gr1"], "request_id": "r1"})
    wrapped.handle({"kind": "world", "request_id": "r2"})
    assert len(wrapped.cache) == 0
    wrapped.handle(dict(ACT))
    wrapped.handle(dict(ACT))
    assert svc.motions == 2 and len(wrapped.cache) == 0


def test_the_cache_is_bounded_in_size_and_age() -> None:
    now = [0]
    cache = ReplyCache(max_entries=3, max_age_s=10.0, clock_ns=lambda: now[0])
    for i in range(5):
        assert cache.begin(f"id{i}", "act", "fp") is None
        cache.finish(f"id{i}", "act", {"ok": True, "n": i})
        now[0] += 1_000_000_000
    assert len(cache) == 3
    assert cache.begin("id0", "act", "fp") is None  # forgotten: it would run again
    cache.fail("id0", RuntimeError("not run"))
    assert cache.begin("id4", "act", "fp").reply == {"ok": True, "n": 4}
    assert [e["id"] for e in cache.recent(2)] == ["id3", "id4"]  # the newest, oldest first
    one = cache.begin("id4", "act", "fp").size_bytes
    assert [e["id"] for e in cache.recent(10, max_bytes=2 * one)] == ["id3", "id4"]  # a byte budget too
    now[0] += 9_000_000_000  # id2 (done at 2 s) is now 12 s old, id4 (at 4 s) 10 s
    assert [e["id"] for e in cache.recent(10)] == ["id4"]


def test_replies_carried_in_the_state_replay_on_another_server(make_service) -> None:
    a = IdempotentService(make_service())
    first = a.handle(dict(ACT, request_id="carried"))
    carried = a.cache.recent()
    assert [e["id"] for e in carried] == ["carried"]
    b_service = make_service()
    b = IdempotentService(b_service)
    assert b.cache.load(carried) == 1
    again = b.handle(dict(ACT, request_id="carried"))
    assert again.pop("replayed") is True and again == first
    assert b_service.motions == 0
