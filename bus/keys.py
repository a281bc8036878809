"""The key-expression layout of a cell: every key any process uses is built here.

    cell/<c>/agent/<name>/inbox        messages to an agent (AgentMessage)
    cell/<c>/agent/<name>/events       belief/goal/intention changes (AgentEvent)
    cell/<c>/agent/<name>/mind         the agent's mind, a queryable (-> AgentMind)
    cell/<c>/plc/<station>/in | out    PLC I/O images (PlcImage)
    cell/<c>/plc/<station>/status      PLC health: overruns, watchdog (PlcStatus)
    cell/<c>/geometry/int              the INT queryable (GeometryRequest -> GeometryReply)
    cell/<c>/geometry/world            arm joint states and body poses (WorldState)
    cell/<c>/geometry/audit            every served query with its reply (GeometryAudit)
    cell/<c>/geometry/state            the active server's whole world, at every change (GeometryState);
                                       the active server also answers queries there with the latest one
    cell/<c>/rfid/<reader>             tag events (RfidEvent)
    cell/<c>/orders                    production orders (Order)
    cell/<c>/transfer/state            the transfer system: the pallet carrier's place, gates (TransferState)
    cell/<c>/transfer/stop/<stop>      a stop as its station's PLC drives it: call, release (TransferStop)
    cell/<c>/probe/<name>              test and benchmark traffic (Probe)
    cell/<c>/@alive/<role>/<name>      presence (liveliness tokens; `**` does not match `@` segments)
    cell/<c>/@alive/geometry/server/<zid>   a geometry server's claim to be the cell's one server
                                       (geometry_server.election; 6 segments, so not a presence name)
"""

from __future__ import annotations

import enum

from bus.config import validate_cell

ALIVE = "@alive"


def root(cell: str) -> str:
    """`cell/<c>`, the prefix of every key of the cell."""
    return f"cell/{validate_cell(cell)}"


def everything(cell: str) -> str:
    """All data keys of a cell (not the presence keys)."""
    return f"{root(cell)}/**"


def agent_inbox(cell: str, agent: str) -> str:
    """Messages to one agent."""
    return f"{root(cell)}/agent/{agent}/inbox"


def agent_events(cell: str, agent: str) -> str:
    """Belief, goal and intention changes of one agent."""
    return f"{root(cell)}/agent/{agent}/events"


def agent_mind(cell: str, agent: str) -> str:
    """The queryable that answers with an agent's beliefs, events, intentions and PLC image."""
    return f"{root(cell)}/agent/{agent}/mind"


def plc(cell: str, station: str, direction: str) -> str:
    """A station PLC's input (`in`) or output (`out`) image."""
    if direction not in ("in", "out"):
        raise ValueError(f"PLC direction must be 'in' or 'out', not {direction!r}")
    return f"{root(cell)}/plc/{station}/{direction}"


def plc_status(cell: str, station: str) -> str:
    """A station PLC's health: scans, overruns, the watchdog."""
    return f"{root(cell)}/plc/{station}/status"


def geometry_int(cell: str) -> str:
    """The geometry server's queryable."""
    return f"{root(cell)}/geometry/int"


def geometry_world(cell: str) -> str:
    """Arm joint states and body poses."""
    return f"{root(cell)}/geometry/world"


def geometry_audit(cell: str) -> str:
    """Every query the geometry server served, with its reply."""
    return f"{root(cell)}/geometry/audit"


def geometry_state(cell: str) -> str:
    """The active geometry server's whole world state (for a standby)."""
    return f"{root(cell)}/geometry/state"


def geometry_claim(cell: str, zid: str) -> str:
    """The liveliness token by which the process with zenoh id `zid` claims to be the cell's geometry server."""
    return f"{alive(cell, 'geometry', 'server')}/{zid}"


def geometry_claims(cell: str) -> str:
    """Every geometry server claim of the cell."""
    return f"{alive(cell, 'geometry', 'server')}/*"


def rfid(cell: str, reader: str) -> str:
    """Tag events of one RFID reader."""
    return f"{root(cell)}/rfid/{reader}"


def orders(cell: str) -> str:
    """Production orders."""
    return f"{root(cell)}/orders"


def transfer(cell: str, what: str) -> str:
    """The transfer system's keys (`state`, `stop/<stop>`)."""
    return f"{root(cell)}/transfer/{what}"


def transfer_state(cell: str) -> str:
    """The transfer system's state: where the pallet carrier is, the gates."""
    return transfer(cell, "state")


def transfer_stop(cell: str, stop: str) -> str:
    """One stop of the transfer line, as its station's PLC drives it."""
    return transfer(cell, f"stop/{stop}")


def probe(cell: str, name: str) -> str:
    """Test and benchmark traffic."""
    return f"{root(cell)}/probe/{name}"


def alive(cell: str, role: str, name: str) -> str:
    """The presence token of one process."""
    return f"{root(cell)}/{ALIVE}/{role}/{name}"


def alive_all(cell: str) -> str:
    """Every presence token of the cell."""
    return f"{root(cell)}/{ALIVE}/**"


def parse_alive(key: str) -> tuple[str, str] | None:
    """(role, name) of a presence key, or None if it is not one."""
    parts = key.split("/")
    if len(parts) == 5 and parts[0] == "cell" and parts[2] == ALIVE:
        return parts[3], parts[4]
    return None


def recell(key: str, cell: str) -> str:
    """The same key under another cell id (`cell/a/x` -> `cell/b/x`); other keys unchanged."""
    parts = key.split("/", 2)
    if len(parts) >= 2 and parts[0] == "cell":
        return "/".join(["cell", validate_cell(cell)] + parts[2:])
    return key


class Traffic(enum.StrEnum):
    """What a publisher does when a subscriber (or the router) cannot keep up."""

    BLOCK = "block"
    """Must not be lost: the publisher waits for room. A stalled subscriber can hold it up to Zenoh's
    block limit (`transport/link/tx/queue/congestion_control/block/wait_before_close`, 5 s), after
    which the router closes that subscriber's link; the messages it missed show as a gap and `_seq`
    holes in the recording."""
    DROP = "drop"
    """The newest value supersedes the last and the sender must never wait (a PLC scan, a joint state):
    under congestion samples are dropped; every drop shows as a `_seq` hole in the recording."""


# (segments after cell/<c>/, with * for one segment) -> class, checked in order; the README's key table
# says the same. Anything not listed blocks.
TRAFFIC: tuple[tuple[tuple[str, ...], Traffic], ...] = (
    (("agent", "*", "inbox"), Traffic.BLOCK),
    (("agent", "*", "events"), Traffic.DROP),
    (("plc", "*", "in"), Traffic.DROP),
    (("plc", "*", "out"), Traffic.DROP),
    (("plc", "*", "status"), Traffic.BLOCK),
    (("geometry", "world"), Traffic.DROP),
    (("geometry", "audit"), Traffic.BLOCK),
    (("rfid", "*"), Traffic.BLOCK),
    (("orders",), Traffic.BLOCK),
    (("probe", "*"), Traffic.BLOCK),
)


def traffic(key: str) -> Traffic:
    """The traffic class of a key (BLOCK for a key of no listed kind)."""
    parts = key.split("/")[2:] if key.startswith("cell/") else []
    for pattern, cls in TRAFFIC:
        if len(pattern) == len(parts) and all(p == "*" or p == q for p, q in zip(pattern, parts)):
            return cls
    return Traffic.BLOCK
