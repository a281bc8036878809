"""The inspection station's vision test: which parts are on the pallet and what is attached to what.

    [stations.inspect.devices.vision]
    model = "vision"
    start = "visionStart"          # digital output: a rising edge (or the command `run`) takes a picture
    done = "visionDone"            # digital input: on once the result is in, off when start goes off
    parts = "visionParts"          # text input, parse = true: the parts seen, e.g. [leaf1,leaf2,pin]
    links = "visionAtt"            # text input, parse = true: what is attached to what, [att(pc,leaf1),att(leaf1,pin)]
    ok = "visionOk"                # optional digital input: every expected attachment was seen
    present = "palletPresent"      # optional digital input: a picture without the pallet here is a fault
    root = "pc"                    # what is looked at: the pallet carrier and everything on it
    expect = ["att(leaf1,leaf2)"]  # the attachments a good hinge shows (default: none)
    test_ms = 300

What the camera sees is the geometry server's `att` facts below `root`: the parts are everything
attached to it (directly or through others), the links each direct attachment among them, parent
first — the facts an agent reasons about before the pallet moves (`att(pc, leaf1)`,
`att(leaf1, retainer)`). Command `run`: takes a picture; done when `done` comes on.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from stations.devices.spec import symbol, tag_ref
from stations.plc.device import DeviceModel
from stations.plc.field import Field
from stations.plc.tags import TagSpec, Value
from bus.tomlreader import Reader

_ATT = re.compile(r"^att\(([a-z][A-Za-z0-9_]*),([a-z][A-Za-z0-9_]*)\)$")


@dataclass(frozen=True, slots=True)
class VisionSpec:
    name: str
    start: str
    done: str
    parts: str
    links: str
    ok: str | None
    present: str | None
    root: str
    expect: tuple[tuple[str, str], ...]
    test_ms: float
    timeout_ms: float


def parse_spec(r: Reader, table: dict[str, Any], key: str, station: str, name: str,
               tags: Mapping[str, TagSpec]) -> VisionSpec:
    """The vision test of `[stations.STATION.devices.NAME]` with model = "vision"."""
    r.table(table, key, ["model", "start", "done", "parts", "links", "ok", "present", "root", "expect", "test_ms",
                         "timeout_ms"])

    def tag(f: str, io: str, kind: str, required: bool = True) -> str | None:
        return tag_ref(r, table, key, f, tags, station, io, kind, required)

    expect = []
    for i, text in enumerate(r.strings(table.get("expect", []), f"{key}.expect")):
        m = _ATT.match(text.replace(" ", ""))
        if m is None:
            raise r.fail(f"{key}.expect[{i}]", f"expected att(Parent,Child) with two constants, got {text!r}")
        expect.append((m[1], m[2]))
    test = r.number(table.get("test_ms", 300.0), f"{key}.test_ms", positive=True)
    timeout = r.number(table.get("timeout_ms", max(5000.0, 4 * test)), f"{key}.timeout_ms", positive=True)
    if timeout <= test:
        raise r.fail(f"{key}.timeout_ms", f"must be longer than test_ms ({test:g}), got {timeout:g}")
    return VisionSpec(name, tag("start", "out", "bool"), tag("done", "in", "bool"), tag("parts", "in", "text"),
                      tag("links", "in", "text"), tag("ok", "in", "bool", False), tag("present", "in", "bool", False),
                      symbol(r, table.get("root", "pc"), f"{key}.root"), tuple(expect), test, timeout)


class Vision(DeviceModel):
    """The simulated camera (see the module doc)."""

    uses_world = True

    def __init__(self, spec: VisionSpec, tags: Mapping[str, TagSpec], field: Field | None = None) -> None:
        self.spec = spec
        self.name = spec.name
        self.timeout_ns = int(spec.timeout_ms * 1e6)
        self._field = field or Field(spec.name)
        self._was_start = bool(tags[spec.start].init)
        self._started_ns: int | None = None
        self._ticket = 0
        self._begun = False
        self._stop_start = False
        self._fault = ""
        self.done = False
        self.parts: list[str] = []
        self.links: list[tuple[str, str]] = []
        self.ok = False

    def commands(self) -> tuple[str, ...]:
        return ("run",)

    def _outputs(self, command: str) -> dict[str, Value]:
        if command != "run":
            raise KeyError(command)
        return {self.spec.start: True}

    def begin(self, command: str, args: tuple[str, ...], sim_ns: int) -> None:
        self._begun = True
        self._fault = ""

    def end(self, command: str, how: str) -> None:
        self._stop_start = True

    def logic(self, inputs: Mapping[str, Value], outputs: dict[str, Value]) -> None:
        if self._stop_start:
            self._stop_start = False
            outputs[self.spec.start] = False

    def simulate(self, outputs: Mapping[str, Value], field: dict[str, Value], sim_ns: int) -> None:
        s = self.spec
        start = bool(outputs[s.start])
        if start and (not self._was_start or self._begun):
            self._begun = False
            self._started_ns = sim_ns
            self.done = False
            self._ticket = self._field.world.refresh()
            if s.present and not field.get(s.present, False):
                self._fault = "no pallet at the inspection stop"
        elif not start:
            self._started_ns = None
            self.done = False
        self._was_start = start
        if self._started_ns is not None and not self.done and not self._fault and \
                sim_ns - self._started_ns >= s.test_ms * 1e6 and self._field.world.fresh(self._ticket):
            self._look()
        field[s.done] = self.done
        field[s.parts] = "[" + ",".join(self.parts) + "]" if self.done else ""
        field[s.links] = "[" + ",".join(f"att({p},{c})" for p, c in self.links) + "]" if self.done else ""
        if s.ok:
            field[s.ok] = self.done and self.ok

    def _look(self) -> None:
        s = self.spec
        facts = self._field.world.facts
        self.parts = facts.subtree(s.root)
        seen = {s.root, *self.parts}
        self.links = sorted((p, c) for p, c in facts.att if p in seen and c in seen)
        self.ok = bool(self.parts) and all(e in self.links for e in s.expect)
        self.done = True

    def progress(self, command: str, inputs: Mapping[str, Value]) -> str:
        if self._fault:
            return "fault"
        return "done" if inputs[self.spec.done] else "busy"

    def fault_signal(self) -> str:
        return self._fault

    def state(self) -> dict[str, Any]:
        return {"parts": self.parts, "ok": self.ok} if self.done else {}
