"""One geometry server per cell: claims and the tie-break (geometry_server.election), over a real router."""

from __future__ import annotations

import threading
import time

import pytest

from bus import keys
from bus.config import BusOptions
from bus.presence import declare_presence, wait_for_roles
from bus.session import open_session
from geometry_server.election import ClaimStuck, ServerRunning, claim, open_claim_session, zid_of


def _session(router):
    return open_session(_options(router))


def _options(router) -> BusOptions:
    return BusOptions(cell="elect", connect=(router.endpoint,))


def _claim_session(router):
    """The session a server makes its claims on (one for its whole life)."""
    return open_claim_session(_options(router))


def test_racers_end_with_exactly_one_server(router) -> None:
    """Two processes' sessions claim at the same instant, twenty times over: one serves, the other backs off."""
    with _session(router) as a, _session(router) as b, _claim_session(router) as a_own, _claim_session(router) as b_own:
        own = {"a": a_own, "b": b_own}
        for round_ in range(20):
            cell = f"race{round_}"
            barrier = threading.Barrier(2)
            outcome: dict[str, object] = {}

            def contend(name: str, session) -> None:
                barrier.wait()
                try:
                    c = claim(own[name], session, cell, timeout_s=10)
                    # What the server does once it won: declare its presence (the losers wait for it).
                    outcome[name] = (c, declare_presence(session, cell, "geometry", "server"))
                except ServerRunning as exc:
                    outcome[name] = exc

            threads = [threading.Thread(target=contend, args=("a", a)), threading.Thread(target=contend, args=("b", b))]
            for t in threads:
                t.start()
            for t in threads:
                t.join(20)
            winners = [n for n, o in outcome.items() if isinstance(o, tuple)]
            losers = [o for o in outcome.values() if isinstance(o, ServerRunning)]
            assert len(winners) == 1 and len(losers) == 1, outcome
            winner_zid = zid_of(a if winners[0] == "a" else b)
            assert winner_zid in str(losers[0])
            c, token = outcome[winners[0]]
            token.undeclare()
            c.release()


def test_a_claim_with_a_smaller_id_wins_and_a_larger_one_is_waited_for(router) -> None:
    with _session(router) as me, _session(router) as other, _claim_session(router) as me_own, \
            _claim_session(router) as other_own:
        # Claims are liveliness tokens named by zenoh id: another session can hold one of any id.
        small = other.liveliness().declare_token(keys.geometry_claim("tie", "0"))
        with pytest.raises(ServerRunning, match=r"starting in cell tie \(zenoh id 0\) and wins the tie-break"):
            claim(me_own, me, "tie", timeout_s=5)
        small.undeclare()

        big_id = "f" * 40
        big = other.liveliness().declare_token(keys.geometry_claim("tie", big_id))
        released_at: list[float] = []

        def withdraw() -> None:
            # The larger claimant sees the smaller claim and withdraws (here: after a short while).
            time.sleep(0.3)
            released_at.append(time.monotonic())
            big.undeclare()

        t = threading.Thread(target=withdraw)
        t.start()
        won = claim(me_own, me, "tie", timeout_s=10)
        t.join()
        assert released_at and time.monotonic() >= released_at[0]
        assert won.zid == zid_of(me)
        # While it holds its claim, a server presence makes any newcomer back off at once.
        token = declare_presence(me, "tie", "geometry", "server")
        wait_for_roles(other, "tie", [("geometry", "server")], timeout_s=10)  # (before: "starting", as in a race)
        with pytest.raises(ServerRunning, match=f"already running in cell tie .*zenoh id {won.zid}"):
            claim(other_own, other, "tie", timeout_s=5)
        token.undeclare()
        won.release()


def test_a_claimant_that_never_decides_is_named_after_the_timeout(router) -> None:
    with _session(router) as me, _session(router) as other, _claim_session(router) as me_own:
        stuck = other.liveliness().declare_token(keys.geometry_claim("stuck", "f" * 40))
        t0 = time.monotonic()
        with pytest.raises(ClaimStuck, match="f{40} in cell stuck did not resolve within 0.5 s"):
            claim(me_own, me, "stuck", timeout_s=0.5)
        assert time.monotonic() - t0 < 5
        stuck.undeclare()
        # It withdrew its own claim on the way out: the next attempt is not blocked by it.
        claim(me_own, me, "stuck", timeout_s=5).release()
