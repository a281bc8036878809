"""The message types that travel on the bus; one frozen dataclass per kind, each with a version."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from bus.codec import message


@message("AgentMessage", 1)
@dataclass(frozen=True, slots=True)
class AgentMessage:
    """A message between agents, with Jason's performatives (tell, achieve, askOne, ...)."""

    performative: str
    sender: str
    receiver: str
    content: str               # the AgentSpeak term as text
    msg_id: str = ""
    in_reply_to: str = ""


@message("AgentEvent", 1)
@dataclass(frozen=True, slots=True)
class AgentEvent:
    """A change inside an agent (belief, goal, intention), published for observability."""

    agent: str
    kind: str                  # e.g. "+belief", "-belief", "+!goal", "-!goal", "intention_dropped"
    literal: str
    detail: str = ""


@message("PlcImage", 1)
@dataclass(frozen=True, slots=True)
class PlcImage:
    """A PLC I/O image (inputs or outputs) at one scan."""

    station: str
    scan: int
    signals: dict[str, Any] = field(default_factory=dict)


@message("RfidEvent", 1)
@dataclass(frozen=True, slots=True)
class RfidEvent:
    """A tag seen (or lost) by an RFID reader of the rack."""

    reader: str
    slot: int
    epc: str
    present: bool = True


@message("Order", 1)
@dataclass(frozen=True, slots=True)
class Order:
    """A production order: a hinge variant and a quantity."""

    order_id: str
    variant: str
    quantity: int = 1


@message("GeometryRequest", 1)
@dataclass(frozen=True, slots=True)
class GeometryRequest:
    """A query to the geometry server: INT, act, a fact, or a world change."""

    kind: str                  # "int", "act", "facts", "attach", "detach", "add_body", "world"
    pred: str = ""
    args: tuple[str, ...] = ()
    requester: str = ""
    params: dict[str, Any] = field(default_factory=dict)
    request_id: str = ""       # unique per request (GeometryClient fills `<requester>-<uuid4 hex>`); a repeat
                               # of a world-changing request with the same id gets the first reply again


@message("GeometryReply", 1)
@dataclass(frozen=True, slots=True)
class GeometryReply:
    """The geometry server's answer; `error` is set when the request itself was bad."""

    ok: bool
    facts: tuple[str, ...] = ()
    plan: dict[str, Any] | None = None     # {"waypoints": [[q1..q6], ...], "times": [s, ...]}
    reason: str = ""
    planning_ms: float = 0.0
    error: str = ""
    extra: dict[str, Any] = field(default_factory=dict)


@message("GeometryAudit", 1)
@dataclass(frozen=True, slots=True)
class GeometryAudit:
    """One served query and its reply, published so recordings hold the query traffic too."""

    request: dict[str, Any]
    reply: dict[str, Any]
    served_ns: int = 0
    duration_ns: int = 0


@message("WorldState", 1)
@dataclass(frozen=True, slots=True)
class WorldState:
    """Arm joint states and moving body poses at one instant of simulated time."""

    sim_time_ns: int
    joints: dict[str, list[float]] = field(default_factory=dict)     # arm -> 6 joint angles, rad
    bodies: dict[str, list[float]] = field(default_factory=dict)     # body -> x y z qx qy qz qw


@message("GeometryState", 1)
@dataclass(frozen=True, slots=True)
class GeometryState:
    """The active geometry server's whole world, published at every world change so a standby can take over.

    `bodies` holds every movable body (added ones too): shape, class, symbol, type, EPC, volume, parent and
    its pose in the parent's frame (16 numbers, a row-major 4x4; the world frame when parent is nil).
    `replies` are the latest world-changing requests served: {"id", "kind", "fingerprint", "done_ns", "reply"}.
    """

    server: str                                                      # the publisher's presence name
    zid: str                                                         # its zenoh id (hex)
    seq: int                                                         # 1, 2, ... per change; a standby continues it
    joints: dict[str, list[float]] = field(default_factory=dict)     # arm -> 6 joint angles, rad
    bodies: dict[str, dict[str, Any]] = field(default_factory=dict)  # movable body -> its placement (see above)
    at: dict[str, Any] = field(default_factory=dict)                 # arm -> the named place it is at, or nil
    motions: int = 0                                                 # acts executed so far
    replies: list[dict[str, Any]] = field(default_factory=list)      # recent request ids and their replies
    router: bool = False                                             # the publisher is also the cell's router


@message("Probe", 1)
@dataclass(frozen=True, slots=True)
class Probe:
    """A test and benchmark message: a counter and a filler (and, from the echo probe, how long it held the query)."""

    n: int
    text: str = ""
    held_ns: int = 0
