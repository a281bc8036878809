"""What the PLC needs of a device model (stations/devices/): the physics, the commands, and whether a command is done."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Protocol

from stations.plc.tags import Value


class Device(Protocol):
    """A simulated field device, driven by outputs of the image and reporting on inputs of it."""

    name: str
    timeout_ns: int
    """Simulated time a command may take before it fails."""

    def commands(self) -> tuple[str, ...]:
        """The commands an agent may give it."""

    def command_outputs(self, command: str) -> dict[str, Value]:
        """The outputs that carry out `command` (KeyError for a command it does not have)."""

    def simulate(self, outputs: Mapping[str, Value], field: dict[str, Value], sim_ns: int) -> None:
        """Advance the physics to sim_ns under the outputs written last scan; write its input signals into `field`."""

    def progress(self, command: str, inputs: Mapping[str, Value]) -> str:
        """`busy`, `done` or `fault` for a command given earlier, read from the input image (forces included)."""

    def fault_signal(self) -> str:
        """The input that reports its fault (for messages), or ''."""
