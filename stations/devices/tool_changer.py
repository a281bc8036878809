"""An arm's tool changer: a lock on the flange that couples a tool (lock/unlock), and says which tool it holds.

    [stations.k1.devices.toolChanger]
    model = "tool_changer"
    arm = "k1"                 # the arm whose flange it is (a symbol of the geometry server)
    output = "toolLock"        # digital output: true = lock
    locked = "toolLocked"      # digital inputs: the lock's end positions
    unlocked = "toolUnlocked"
    tool = "toolId"            # optional text input: the tool coupled now ("" when none), e.g. parse = true
    over_slot = "overSlot"     # optional digital input: the arm is at a rack slot
    slots = ["slot1", ...]     # what counts as a slot (default slot1..slot6)
    travel_ms = 300            # simulated time of the lock's travel

Commands `lock` / `lock(T)` and `unlock` / `unlock(S)`. The geometry server is the truth of what is
coupled: when the lock has closed, the changer asks it to `attach` the tool T (default: the tool the
arm is at, its `at`) to the arm's flange; when the lock starts to open it asks to `detach` the tool
into the slot S (default: the slot the arm is at; none: it drops free — an interlock on `overSlot`
keeps that from happening). `lock` is done when the lock is closed and the server has coupled the
tool, `unlock` when the lock is open and the server has let it go; a refusal of the server (the tool
too far from the flange, say) is the command's fault, with the server's reason. Between commands the
tool it reports is the server's.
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

DEFAULT_SLOTS = tuple(f"slot{i}" for i in range(1, 7))


@dataclass(frozen=True, slots=True)
class ToolChangerSpec:
    name: str
    arm: str
    output: str
    locked: str
    unlocked: str
    tool: str | None
    over_slot: str | None
    slots: tuple[str, ...]
    travel_ms: float
    timeout_ms: float


def parse_spec(r: Reader, table: dict[str, Any], key: str, station: str, name: str,
               tags: Mapping[str, TagSpec]) -> ToolChangerSpec:
    """The tool changer of `[stations.STATION.devices.NAME]` with model = "tool_changer"."""
    r.table(table, key, ["model", "arm", "output", "locked", "unlocked", "tool", "over_slot", "slots", "travel_ms",
                         "timeout_ms"])

    def tag(f: str, io: str, kind: str, required: bool) -> str | None:
        return tag_ref(r, table, key, f, tags, station, io, kind, required)

    arm = symbol(r, table.get("arm", station), f"{key}.arm")
    travel, timeout = times(r, table, key, None, 5000.0)
    slots = symbols(r, table["slots"], f"{key}.slots") if "slots" in table else DEFAULT_SLOTS
    return ToolChangerSpec(name, arm, tag("output", "out", "bool", True), tag("locked", "in", "bool", True),
                           tag("unlocked", "in", "bool", True), tag("tool", "in", "text", False),
                           tag("over_slot", "in", "bool", False), slots, travel, timeout)


class ToolChanger(DeviceModel):
    """The simulated tool changer (see the module doc)."""

    uses_world = True

    def __init__(self, spec: ToolChangerSpec, tags: Mapping[str, TagSpec], field: Field | None = None) -> None:
        self.spec = spec
        self.name = spec.name
        self.timeout_ns = int(spec.timeout_ms * 1e6)
        self._field = field or Field(spec.arm)
        self.travel = Travel(spec.travel_ms, bool(tags[spec.output].init))
        self.tool: str | None = None
        self._cmd: str | None = None
        self._arg: str | None = None
        self._ticket = 0
        self._pending: Future | None = None
        self._target: str | None = None
        self._confirmed = False
        self._fault = ""

    def commands(self) -> tuple[str, ...]:
        return ("lock", "unlock")

    def command_outputs(self, command: str, args: tuple[str, ...] = ()) -> dict[str, Value]:
        if command not in ("lock", "unlock"):
            raise KeyError(command)
        if len(args) > 1:
            raise ValueError(f"{command} takes at most one argument ({'the tool' if command == 'lock' else 'the slot'})")
        return {self.spec.output: command == "lock"}

    def begin(self, command: str, args: tuple[str, ...], sim_ns: int) -> None:
        self._cmd, self._arg = command, (args[0] if args else None)
        self._ticket = self._field.world.refresh()   # where the arm is, after its last motion
        self._pending = None
        self._confirmed = False
        self._fault = ""

    def end(self, command: str, how: str) -> None:
        self._cmd = None

    def simulate(self, outputs: Mapping[str, Value], field: dict[str, Value], sim_ns: int) -> None:
        s = self.spec
        self.travel.advance(bool(outputs[s.output]), sim_ns)
        world = self._field.world
        facts = world.facts
        if self._cmd is None:
            if world.available:
                self.tool = facts.tool_of(s.arm)
        elif not self._confirmed and not self._fault:
            self._couple(facts, world.fresh(self._ticket))
        field[s.locked] = self.travel.at_on
        field[s.unlocked] = self.travel.at_off
        if s.tool:
            field[s.tool] = self.tool or ""
        if s.over_slot:
            field[s.over_slot] = facts.place_of(s.arm) in s.slots

    def _couple(self, facts, fresh: bool) -> None:
        """The geometric half of a lock or unlock: ask the server, then take its answer."""
        s = self.spec
        if self._pending is not None:
            if not self._pending.done():
                return
            problem = reply_problem(self._pending)
            self._pending = None
            if problem is not None:
                self._fault = problem
                return
            self.tool = self._target if self._cmd == "lock" else None
            self._confirmed = True
            return
        if not fresh:
            return
        if self._cmd == "lock" and self.travel.at_on:
            target = self._arg
            if target is None:
                place = facts.place_of(s.arm)
                target = place if place and facts.class_of(place) == "gripper" else None
            if target is None:
                self._fault = f"nothing to lock: {s.arm} is at no tool (say which: lock(T))"
            elif facts.tool_of(s.arm) == target:
                self.tool, self._confirmed = target, True
            else:
                self._target = target
                self._pending = self._field.geometry("attach", child=target, parent=s.arm)
        elif self._cmd == "unlock" and not self.travel.at_on:
            tool = facts.tool_of(s.arm) or self.tool
            if tool is None:
                self.tool, self._confirmed = None, True
                return
            to = self._arg
            if to is None:
                place = facts.place_of(s.arm)
                to = place if place in s.slots else None
            self._target = None
            params = {"child": tool} if to is None else {"child": tool, "to": to}
            self._pending = self._field.geometry("detach", **params)

    def progress(self, command: str, inputs: Mapping[str, Value]) -> str:
        if self._fault:
            return "fault"
        if not self._confirmed:
            return "busy"
        done = inputs[self.spec.locked] if command == "lock" else inputs[self.spec.unlocked]
        return "done" if done else "busy"

    def fault_signal(self) -> str:
        return self._fault

    def state(self) -> dict[str, Any]:
        return {"tool": self.tool or ""}
