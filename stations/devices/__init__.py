"""Device models of the stations, one module each; MODELS maps a config `model` name to its parser and class.

actuator       a two-position actuator with end feedback (a generic gripper, lock, gate)
tool_changer   an arm's tool changer: lock/unlock which tool (the geometry server's attach/detach)
gripper        an arm's gripper: close/open, holding what (attach/detach of the part)
clamp          a fixture clamp with a part sensor (what the world attaches to the fixture)
rack_slot      a rack slot: occupancy and an RFID reader
transfer_stop  a station's stop on the transfer line: call and release the pallet carrier
force_test     the inspection's force test: the detent force from the hinge's ball+spring pairs
vision         the inspection's vision test: parts present, what is attached to what
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from stations.devices import actuator, clamp, force_test, gripper, rack_slot, tool_changer, transfer_stop, vision
from stations.plc.device import Device
from stations.plc.field import Field
from stations.plc.tags import TagSpec

MODELS = {
    "actuator": (actuator.parse_spec, actuator.Actuator),
    "tool_changer": (tool_changer.parse_spec, tool_changer.ToolChanger),
    "gripper": (gripper.parse_spec, gripper.Gripper),
    "clamp": (clamp.parse_spec, clamp.Clamp),
    "rack_slot": (rack_slot.parse_spec, rack_slot.RackSlot),
    "transfer_stop": (transfer_stop.parse_spec, transfer_stop.TransferStopDevice),
    "force_test": (force_test.parse_spec, force_test.ForceTest),
    "vision": (vision.parse_spec, vision.Vision),
}
"""model name -> (parse_spec(reader, table, key, station, name, tags) -> spec, class built as cls(spec, tags, field))."""

_CLASS_OF_SPEC = {
    actuator.ActuatorSpec: actuator.Actuator,
    tool_changer.ToolChangerSpec: tool_changer.ToolChanger,
    gripper.GripperSpec: gripper.Gripper,
    clamp.ClampSpec: clamp.Clamp,
    rack_slot.RackSlotSpec: rack_slot.RackSlot,
    transfer_stop.TransferStopSpec: transfer_stop.TransferStopDevice,
    force_test.ForceTestSpec: force_test.ForceTest,
    vision.VisionSpec: vision.Vision,
}


def build_devices(specs: Mapping[str, Any], tags: Mapping[str, TagSpec], field: Field | None = None) -> dict[str, Device]:
    """The device models of a station's PLC, from their parsed specs, on `field` (the world, the bus)."""
    return {name: _CLASS_OF_SPEC[type(spec)](spec, tags, field) for name, spec in specs.items()}
