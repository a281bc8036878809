"""The key-expression layout of a cell: every key any process uses is built here.

    cell/<c>/agent/<name>/inbox        messages to an agent (AgentMessage)
    cell/<c>/agent/<name>/events       belief/goal/intention changes (AgentEvent)
    cell/<c>/plc/<station>/in | out    PLC I/O images (PlcImage)
    cell/<c>/geometry/int              the INT queryable (GeometryRequest -> GeometryReply)
    cell/<c>/geometry/world            arm joint states and body poses (WorldState)
    cell/<c>/geometry/audit            every served query with its reply (GeometryAudit)
    cell/<c>/geometry/state            the active server's whole world, at every change (GeometryState);
                                       the active server also answers queries there with the latest one
    cell/<c>/rfid/<reader>             tag events (RfidEvent)
    cell/<c>/orders                    production orders (Order)
    cell/<c>/transfer/<what>           the transfer system
    cell/<c>/probe/<name>              test and benchmark traffic (Probe)
    cell/<c>/@alive/<role>/<name>      presence (liveliness tokens; `**` does not match `@` segments)
    cell/<c>/@alive/geometry/server/<zid>   a geometry server's claim to be the cell's one server
                                       (geometry_server.election; 6 segments, so not a presence name)
"""

from __future__ import annotations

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


def plc(cell: str, station: str, direction: str) -> str:
    """A station PLC's input (`in`) or output (`out`) image."""
    if direction not in ("in", "out"):
        raise ValueError(f"PLC direction must be 'in' or 'out', not {direction!r}")
    return f"{root(cell)}/plc/{station}/{direction}"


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
    """The transfer system's keys (e.g. `carrier`, `command`)."""
    return f"{root(cell)}/transfer/{what}"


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
