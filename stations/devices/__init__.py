"""Device models of the stations, one module each; MODELS maps a config `model` name to its parser and class."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from stations.devices import actuator
from stations.plc.device import Device
from stations.plc.tags import TagSpec

MODELS = {
    "actuator": (actuator.parse_spec, actuator.Actuator),
}
"""model name -> (parse_spec(reader, table, key, station, name, tags) -> spec, class built as cls(spec, tags))."""

_CLASS_OF_SPEC = {actuator.ActuatorSpec: actuator.Actuator}


def build_devices(specs: Mapping[str, Any], tags: Mapping[str, TagSpec]) -> dict[str, Device]:
    """The device models of a station's PLC, from their parsed specs."""
    return {name: _CLASS_OF_SPEC[type(spec)](spec, tags) for name, spec in specs.items()}
