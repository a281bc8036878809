"""A slot of the tool rack: an occupancy sensor and an RFID reader that reads the tag of the tool resting in it.

    [stations.rack.devices.slot1]
    model = "rack_slot"
    slot = "slot1"                 # the slot (a symbol of the geometry server)
    occupied = "slot1Occupied"     # digital input: a tool rests in the slot
    epc = "slot1Epc"               # optional text input: the EPC the reader reads ("" when none)
    reader = "slot1"               # the reader's name on the bus (default: the slot)

What rests in the slot is what the geometry server attaches to it (`att(slot1, gr1)`); the reader
reads that body's EPC from the cell config (`[bodies.gr1] epc = ...`; a body without one reads as an
unknown tag, `unknown:<symbol>`). Each change is also published as an `RfidEvent/1` on
`cell/<c>/rfid/<reader>` (a tag that came, `present = true`, or went). A sensor: it takes no command.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from bus import keys
from bus.messages import RfidEvent
from stations.devices.spec import symbol, tag_ref
from stations.plc.device import DeviceModel
from stations.plc.field import Field
from stations.plc.tags import TagSpec, Value
from bus.tomlreader import Reader


@dataclass(frozen=True, slots=True)
class RackSlotSpec:
    name: str
    slot: str
    number: int
    occupied: str
    epc: str | None
    reader: str


def parse_spec(r: Reader, table: dict[str, Any], key: str, station: str, name: str,
               tags: Mapping[str, TagSpec]) -> RackSlotSpec:
    """The slot of `[stations.STATION.devices.NAME]` with model = "rack_slot"."""
    r.table(table, key, ["model", "slot", "occupied", "epc", "reader", "number"])
    slot = symbol(r, table.get("slot"), f"{key}.slot")
    m = re.search(r"(\d+)$", slot)
    number = int(r.number(table["number"], f"{key}.number", minimum=1)) if "number" in table else \
        int(m[1]) if m else 0
    reader = symbol(r, table.get("reader", slot), f"{key}.reader")
    return RackSlotSpec(name, slot, number, tag_ref(r, table, key, "occupied", tags, station, "in", "bool", True),
                        tag_ref(r, table, key, "epc", tags, station, "in", "text", False), reader)


class RackSlot(DeviceModel):
    """The simulated slot: its sensors look at the world."""

    uses_world = True

    def __init__(self, spec: RackSlotSpec, tags: Mapping[str, TagSpec], field: Field | None = None) -> None:
        self.spec = spec
        self.name = spec.name
        self.timeout_ns = 0
        self._field = field or Field(spec.name)
        self._key = keys.rfid(self._field.cell, spec.reader)
        self.tool: str | None = None
        self.epc = ""
        self._known = False     # until the world is first read, the sensor shows its configured init value
        self._init = bool(tags[spec.occupied].init)

    def commands(self) -> tuple[str, ...]:
        return ()

    def simulate(self, outputs: Mapping[str, Value], field: dict[str, Value], sim_ns: int) -> None:
        s = self.spec
        world = self._field.world
        if world.available:
            held = world.facts.children(s.slot)
            tool = held[0] if held else None
            self._known = True
            if tool != self.tool:
                self._read(tool)
        field[s.occupied] = self.tool is not None if self._known else self._init
        if s.epc:
            field[s.epc] = self.epc

    def _read(self, tool: str | None) -> None:
        """The reader sees the tag go and the new one come."""
        s = self.spec
        if self.epc:
            self._field.publish(self._key, RfidEvent(s.reader, s.number, self.epc, False), False)
        self.tool = tool
        self.epc = "" if tool is None else self._field.catalog.epcs.get(tool, f"unknown:{tool}")
        if self.epc:
            self._field.publish(self._key, RfidEvent(s.reader, s.number, self.epc, True), False)

    def progress(self, command: str, inputs: Mapping[str, Value]) -> str:
        return "fault"

    def state(self) -> dict[str, Any]:
        return {"tool": self.tool or "", "epc": self.epc}
