"""An arm's gripper: jaws that close on a part and open to set it down, and say what they hold.

    [stations.k1.devices.gripper]
    model = "gripper"
    arm = "k1"
    output = "gripperClose"    # digital output: true = close
    closed = "gripperClosed"   # digital inputs: the jaws' end positions
    open = "gripperOpen"
    fault = "gripperFault"     # optional digital input: on while a command has failed
    holding = "partInGripper"  # digital input: a part is held
    part = "heldPart"          # optional text input: which part ("" when none), e.g. parse = true
    over_fixture = "overFixture"   # optional digital input: the arm is at a place a part may be set down
    places = ["fix1", "fix2", "pc", "leaf1", "leaf2"]   # those places (fixtures, the pallet, parts to build on)
    travel_ms = 200

Commands `close` / `close(P)` and `open` / `open(F)`. The geometry server is the truth of what is
held: when the jaws have closed, the gripper asks it to `attach` the part P (default: the part the arm
is at) to the tool on the arm's flange — with no part there, or one the server will not attach, it
has closed on nothing (`partInGripper` stays off; an explicit `close(P)` that the server refuses is a
fault); when the jaws start to open it asks to `detach` the part onto F (default: the place the arm is
at, if it is one of `places`). `close` is done when the jaws are closed and the server has answered,
`open` when they are open and the part is let go. Between commands what it holds is the server's: the
part attached to its tool. The interlock that keeps a part from being dropped in the air reads
`partInGripper` and `overFixture`.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping
from concurrent.futures import Future
from dataclasses import dataclass
from typing import Any

from stations.devices.actuator import Travel
from stations.devices.spec import symbol, symbols, tag_ref, times
from stations.plc.device import DeviceModel
from stations.plc.field import Field, reply_problem
from stations.plc.tags import TagSpec, Value
from bus.tomlreader import Reader

log = logging.getLogger(__name__)


@dataclass(frozen=True, slots=True)
class GripperSpec:
    name: str
    arm: str
    output: str
    closed: str
    open: str
    fault: str | None
    holding: str
    part: str | None
    over_fixture: str | None
    places: tuple[str, ...]
    travel_ms: float
    timeout_ms: float


def parse_spec(r: Reader, table: dict[str, Any], key: str, station: str, name: str,
               tags: Mapping[str, TagSpec]) -> GripperSpec:
    """The gripper of `[stations.STATION.devices.NAME]` with model = "gripper"."""
    r.table(table, key, ["model", "arm", "output", "closed", "open", "fault", "holding", "part", "over_fixture",
                         "places", "travel_ms", "timeout_ms"])

    def tag(f: str, io: str, kind: str, required: bool) -> str | None:
        return tag_ref(r, table, key, f, tags, station, io, kind, required)

    arm = symbol(r, table.get("arm", station), f"{key}.arm")
    travel, timeout = times(r, table, key, None, 5000.0)
    places = symbols(r, table.get("places", []), f"{key}.places")
    return GripperSpec(name, arm, tag("output", "out", "bool", True), tag("closed", "in", "bool", True),
                       tag("open", "in", "bool", True), tag("fault", "in", "bool", False),
                       tag("holding", "in", "bool", True), tag("part", "in", "text", False),
                       tag("over_fixture", "in", "bool", False), places, travel, timeout)


class Gripper(DeviceModel):
    """The simulated gripper (see the module doc)."""

    uses_world = True

    def __init__(self, spec: GripperSpec, tags: Mapping[str, TagSpec], field: Field | None = None) -> None:
        self.spec = spec
        self.name = spec.name
        self.timeout_ns = int(spec.timeout_ms * 1e6)
        self._field = field or Field(spec.arm)
        self.travel = Travel(spec.travel_ms, bool(tags[spec.output].init))
        self.holding: str | None = None
        self._cmd: str | None = None
        self._arg: str | None = None
        self._ticket = 0
        self._pending: Future | None = None
        self._target: str | None = None
        self._confirmed = False
        self._fault = ""
        self._begun = False

    def commands(self) -> tuple[str, ...]:
        return ("close", "open")

    def command_outputs(self, command: str, args: tuple[str, ...] = ()) -> dict[str, Value]:
        if command not in ("close", "open"):
            raise KeyError(command)
        if len(args) > 1:
            raise ValueError(f"{command} takes at most one argument ({'the part' if command == 'close' else 'where'})")
        return {self.spec.output: command == "close"}

    def begin(self, command: str, args: tuple[str, ...], sim_ns: int) -> None:
        self._cmd, self._arg = command, (args[0] if args else None)
        self._ticket = self._field.world.refresh()
        self._pending = None
        self._confirmed = False
        self._fault = ""
        self._begun = True      # this scan's fault input is from before the command

    def end(self, command: str, how: str) -> None:
        self._cmd = None

    def simulate(self, outputs: Mapping[str, Value], field: dict[str, Value], sim_ns: int) -> None:
        s = self.spec
        self.travel.advance(bool(outputs[s.output]), sim_ns)
        world = self._field.world
        facts = world.facts
        if self._cmd is None:
            if world.available:
                tool = facts.tool_of(s.arm)
                held = facts.children(tool) if tool else []
                self.holding = held[0] if held else None
        elif not self._confirmed and not self._fault:
            self._grasp(facts, world.fresh(self._ticket))
        field[s.closed] = self.travel.at_on
        field[s.open] = self.travel.at_off
        field[s.holding] = self.holding is not None
        if s.fault:
            field[s.fault] = bool(self._fault)
        if s.part:
            field[s.part] = self.holding or ""
        if s.over_fixture:
            field[s.over_fixture] = facts.place_of(s.arm) in s.places
        self._begun = False

    def _grasp(self, facts, fresh: bool) -> None:
        """The geometric half of close/open: ask the server to attach or detach the part, then take its answer."""
        s = self.spec
        if self._pending is not None:
            if not self._pending.done():
                return
            problem = reply_problem(self._pending)
            self._pending = None
            if problem is None:
                self.holding = self._target if self._cmd == "close" else None
            elif self._cmd == "close" and self._arg is None:
                log.info("%s: closed on nothing (%s)", self.name, problem)   # nothing graspable between the jaws
                self.holding = None
            else:
                self._fault = problem
                return
            self._confirmed = True
            return
        if not fresh:
            return
        if self._cmd == "close" and self.travel.at_on:
            target = self._arg
            if target is None:
                place = facts.place_of(s.arm)
                target = place if place and facts.class_of(place) == "part" else None
            tool = facts.tool_of(s.arm)
            if target is None:
                self.holding, self._confirmed = None, True
            elif tool is None:
                self._fault = f"no tool on {s.arm} to grip {target} with"
            else:
                self._target = target
                self._pending = self._field.geometry("attach", child=target, parent=tool)
        elif self._cmd == "open" and not self.travel.at_on:
            if self.holding is None:
                self._confirmed = True
                return
            to = self._arg
            if to is None:
                place = facts.place_of(s.arm)
                to = place if place in s.places else None
            params = {"child": self.holding} if to is None else {"child": self.holding, "to": to}
            self._pending = self._field.geometry("detach", **params)

    def progress(self, command: str, inputs: Mapping[str, Value]) -> str:
        stuck = self.spec.fault and inputs[self.spec.fault] and not self._begun   # forced on: a broken sensor
        if self._fault or stuck:
            return "fault"
        if not self._confirmed:
            return "busy"
        done = inputs[self.spec.closed] if command == "close" else inputs[self.spec.open]
        return "done" if done else "busy"

    def fault_signal(self) -> str:
        return self._fault or self.spec.fault or ""

    def state(self) -> dict[str, Any]:
        return {"holding": self.holding or ""}
