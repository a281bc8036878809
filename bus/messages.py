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


@message("AgentMind", 1)
@dataclass(frozen=True, slots=True)
class AgentMind:
    """An agent's mind at one cycle, the answer of its `mind` queryable (`geobdi inspect`)."""

    agent: str
    cycle: int
    beliefs: tuple[str, ...] = ()          # literals as Jason text, annotations included
    events: tuple[str, ...] = ()           # pending events, e.g. "+!moveTo(gr1)[source(ws1)]"
    intentions: tuple[dict[str, Any], ...] = ()   # {"id", "state", "waiting", "stack": [{"plan", "at", "line"}, ...]}
    plc: dict[str, Any] = field(default_factory=dict)   # {"scan", "inputs", "outputs", "forced", "tripped", ...}


@message("PlcImage", 1)
@dataclass(frozen=True, slots=True)
class PlcImage:
    """A PLC I/O image (inputs or outputs) at one scan."""

    station: str
    scan: int
    signals: dict[str, Any] = field(default_factory=dict)


@message("PlcStatus", 1)
@dataclass(frozen=True, slots=True)
class PlcStatus:
    """A PLC's health: scans run, overruns, the watchdog's state and the forced inputs."""

    station: str
    scan: int
    period_ms: float
    overruns: int = 0
    max_scan_us: float = 0.0   # the longest scan so far
    tripped: bool = False      # the watchdog has driven the outputs safe (latched until a reset)
    reason: str = ""           # why it tripped
    forced: dict[str, Any] = field(default_factory=dict)
    period_p50_ms: float = 0.0  # start-to-start scan intervals, over the last few thousand scans
    period_p99_ms: float = 0.0


@message("RfidEvent", 1)
@dataclass(frozen=True, slots=True)
class RfidEvent:
    """A tag seen (or lost) by an RFID reader of the rack."""

    reader: str
    slot: int
    epc: str
    present: bool = True


@message("TransferStop", 1)
@dataclass(frozen=True, slots=True)
class TransferStop:
    """A stop of the transfer line as its station's PLC drives it: the pallet called here, released from here."""

    stop: str
    call: bool = False
    release: bool = False


@message("TransferState", 1)
@dataclass(frozen=True, slots=True)
class TransferState:
    """The transfer system: where the pallet carrier is, whether and where it moves, which gates are open."""

    carrier: str
    at: str = ""                       # the stop it stands at ("" while moving or between stops)
    position_m: float = 0.0            # along the line
    moving: bool = False
    target: str = ""                   # the stop it moves to
    released: tuple[str, ...] = ()     # stops whose gate is open
    calls: tuple[str, ...] = ()        # stops that call the pallet, first caller first
    blocked: str = ""                  # why it cannot move now ("" when it can)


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


# --- written by the recorder itself, never published on the bus -------------------------------------

@message("Presence", 1)
@dataclass(frozen=True, slots=True)
class Presence:
    """A presence token appearing (`alive`) or vanishing, as the recorder saw it (liveliness has no payload)."""

    role: str
    name: str
    alive: bool


@message("Deleted", 1)
@dataclass(frozen=True, slots=True)
class Deleted:
    """A Zenoh DELETE sample on a data key, as the recorder saw it (a delete has no payload)."""


@message("BusLoss", 1)
@dataclass(frozen=True, slots=True)
class BusLoss:
    """A loss the recorder noticed: a time without router (`gap`) or messages missing by `_seq` (`hole`).

    A gap runs from start_ns (router lost) to end_ns (reconnected). A hole on `key` from the sender
    `source` runs from the last message before it (seq `after_seq`, received at start_ns) to the first
    after it (received at end_ns); `missed` messages were sent in between and never arrived.
    """

    kind: str                  # "gap" or "hole"
    start_ns: int
    end_ns: int
    key: str = ""
    source: int = 0
    after_seq: int = 0
    missed: int = 0
