"""One geometry server per cell: the claim a process makes before it serves, and the tie-break of a race.

Two liveliness keys: a claim `cell/<c>/@alive/geometry/server/<zid>` (the claimant's zenoh id) and the
active server's presence `cell/<c>/@alive/geometry/server`, declared when it serves. To serve, a process
1. asks for the presence and every claim: a server present means another one runs (ServerRunning);
2. declares its claim, then asks again: a server present, or a claim with a *smaller* zenoh id, and it
   withdraws its claim (ServerRunning: the other one wins);
3. waits until every claim with a *larger* id seen in step 2 has gone (their holders withdraw when they
   see this claim); if the server presence appears meanwhile, it withdraws (ServerRunning);
then serves, holding its claim for as long as it runs.

Why a race ends with exactly one server: the router orders the declarations and the liveliness queries,
and each process queries after it declared. Of two racers A and B, the one that declared second sees the
other's claim in step 2. If that is the one with the larger id, it withdraws. If it is the one with the
smaller id, say A, then B declared before A and queried before A declared, so B saw no smaller claim
and serves, while A waits in step 3 for B's claim to go, which never happens while B serves: A sees B's
presence and withdraws. A waits only on larger ids, so waits never form a cycle. A claimant that neither
serves nor withdraws (a frozen process) makes the others give up after `timeout_s` with an error naming it.

The argument needs the router to answer the liveliness queries, in order with the claim's declaration.
A Zenoh session that has a liveliness subscriber answers liveliness queries from its own view of the
tokens, which lags (measured: two racers both blind to each other 5 times in 40), so the claim and its
queries go through a session of their own (open_claim_session: client mode, no liveliness subscriber;
0 in 300); wake-ups in step 3 come from a subscriber on the process's main session, and every decision
is re-checked by a query (also every RECHECK_S, in case a wake-up was missed: only while contested).

A standby taking over also waits, as in step 3, for the claim of the server it stood by for (`wait_for`)
to go: a server that stops releases its claim only after its last requests are done and their states
published on the same session, so the standby has the last state when the claim goes.
"""

from __future__ import annotations

import logging
import threading
import time
from dataclasses import replace

import zenoh

from bus import keys
from bus.config import BusOptions
from bus.session import open_session
from bus.errors import GeobdiError

log = logging.getLogger(__name__)

CLAIM_TIMEOUT_S = 30.0   # the longest step 3 waits for the larger claimants to serve or withdraw
QUERY_TIMEOUT_S = 2.0    # a liveliness query (answered by the router from its table, in ms)
RECHECK_S = 1.0          # step 3 asks again at least this often, in case a wake-up was missed


class ServerRunning(GeobdiError):
    """Another geometry server runs in the cell (or is starting, and wins the tie-break)."""

    def __init__(self, cell: str, zids: list[str], *, starting: bool = False, standby_hint: bool = True) -> None:
        self.cell = cell
        self.zids = zids
        ident = f"zenoh id {', '.join(zids)}" if zids else "zenoh id unknown"
        what = (f"another geometry server is starting in cell {cell} ({ident}) and wins the tie-break"
                if starting else
                f"a geometry server is already running in cell {cell} (presence geometry/server, {ident})")
        hint = "; start this one with --standby to take over when it stops" if standby_hint else ""
        super().__init__(what + hint)


class ClaimStuck(GeobdiError):
    """A claimant with a larger zenoh id neither served nor withdrew in time."""

    def __init__(self, cell: str, zids: list[str], timeout_s: float) -> None:
        self.cell = cell
        self.zids = zids
        super().__init__(f"the geometry server claim of zenoh id {', '.join(zids)} in cell {cell} did not resolve "
                         f"within {timeout_s:g} s (a frozen process?); stop it and start again")


class Claim:
    """This process's claim to be the cell's geometry server; `release()` withdraws it."""

    def __init__(self, token: zenoh.LivelinessToken, zid: str) -> None:
        self._token: zenoh.LivelinessToken | None = token
        self.zid = zid

    def release(self) -> None:
        """Withdraw the claim (the process stops serving)."""
        if self._token is not None:
            try:
                self._token.undeclare()
            except zenoh.ZError:
                pass  # the session is closed already: the claim went with it
            self._token = None


def open_claim_session(options: BusOptions) -> zenoh.Session:
    """The session for claims (and the state stream): client mode, through the router; declare no liveliness
    subscriber on it (see the module docstring)."""
    return open_session(replace(options, mode="client", listen=()))


def zid_of(session: zenoh.Session) -> str:
    """The session's zenoh id as text (hex)."""
    return str(session.info.zid())


def claim(own: zenoh.Session, watch: zenoh.Session, cell: str, *, wait_for: str | None = None,
          timeout_s: float = CLAIM_TIMEOUT_S, standby_hint: bool = True) -> Claim:
    """Claim the cell's geometry server role (steps 1-3 above) on `own` (from open_claim_session) for the process
    whose main session is `watch` (its zenoh id names the claim); raise ServerRunning when another one has it.
    `wait_for`: the zenoh id of a stopping server whose claim must go first (a standby taking over)."""
    me = zid_of(watch)
    server_key = keys.alive(cell, "geometry", "server")
    wake = threading.Event()
    # Declared before the first query, so no change after it goes unnoticed; `server/**` matches the
    # presence `server` itself and every claim `server/<zid>`.
    sub = watch.liveliness().declare_subscriber(f"{server_key}/**", lambda _sample: wake.set())
    token: zenoh.LivelinessToken | None = None
    try:
        present, claims = _ask(own, cell)
        if present:
            raise ServerRunning(cell, sorted(claims), standby_hint=standby_hint)
        token = own.liveliness().declare_token(keys.geometry_claim(cell, me))
        present, claims = _ask(own, cell)
        others = claims - {me}
        if present:
            raise ServerRunning(cell, sorted(others), standby_hint=standby_hint)
        smaller = sorted(z for z in others if _order(z) < _order(me) and z != wait_for)
        if smaller:
            raise ServerRunning(cell, smaller, starting=True, standby_hint=standby_hint)
        larger = {z for z in others if _order(z) > _order(me) or z == wait_for}
        if larger:
            log.info("geometry server claims %s: waiting for them to go", sorted(larger))
        deadline = time.monotonic() + timeout_s
        while larger:
            wake.wait(max(0.0, min(RECHECK_S, deadline - time.monotonic())))
            wake.clear()
            present, claims = _ask(own, cell)
            if present:
                raise ServerRunning(cell, sorted(larger & claims) or sorted(claims - {me}), standby_hint=standby_hint)
            larger &= claims
            if larger and time.monotonic() >= deadline:
                raise ClaimStuck(cell, sorted(larger), timeout_s)
        log.info("claimed the geometry server of cell %s (zenoh id %s)", cell, me)
        result = Claim(token, me)
        token = None
        return result
    finally:
        if token is not None:
            token.undeclare()
        sub.undeclare()


def _ask(session: zenoh.Session, cell: str) -> tuple[bool, set[str]]:
    """(is the server presence there, the zenoh ids of every claim), from the router's token table."""
    server_key = keys.alive(cell, "geometry", "server")
    present = False
    claims: set[str] = set()
    for reply in session.liveliness().get(f"{server_key}/**", timeout=QUERY_TIMEOUT_S):
        sample = reply.ok
        if sample is None:
            continue
        key = str(sample.key_expr)
        if key == server_key:
            present = True
        elif key.startswith(server_key + "/"):
            claims.add(key.rsplit("/", 1)[1])
    return present, claims


def _order(zid: str) -> int:
    """Zenoh ids compare as numbers (their hex text has no fixed width)."""
    try:
        return int(zid, 16)
    except ValueError:
        return int.from_bytes(zid.encode(), "big")
