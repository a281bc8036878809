"""The PLC part of a station's config: tags, devices, interlocks and the scan/watchdog settings (frozen)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from stations.plc.interlocks import Interlock
from stations.plc.tags import TagSpec

DEFAULT_SCAN_PERIOD_MS = 10.0
DEFAULT_WATCHDOG_MS = 1000.0
DEFAULT_PUBLISH_EVERY_S = 1.0


@dataclass(frozen=True, slots=True)
class PlcConfig:
    """One station's PLC."""

    station: str
    tags: Mapping[str, TagSpec]
    devices: Mapping[str, Any] = field(default_factory=dict)     # name -> the model's spec (stations.devices)
    interlocks: tuple[Interlock, ...] = ()
    scan_period_ms: float = DEFAULT_SCAN_PERIOD_MS
    watchdog_ms: float = DEFAULT_WATCHDOG_MS
    publish_every_s: float = DEFAULT_PUBLISH_EVERY_S
    """I/O images and the status are published on change, and at least this often."""

    def inputs(self) -> list[TagSpec]:
        return [t for t in self.tags.values() if t.io == "in"]

    def outputs(self) -> list[TagSpec]:
        return [t for t in self.tags.values() if t.io == "out"]
