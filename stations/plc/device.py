"""What the PLC needs of a device model (stations/devices/): the physics, the commands, and whether a command is done.

A command may take arguments (`command(toolChanger, lock(gr3))`: command `lock`, arguments `("gr3",)`,
each the text of a constant). The PLC calls, in a scan: `simulate` (the physics under last scan's
outputs), then for a new command `command_outputs` (refused with ValueError for arguments it cannot
take) and, once the interlocks let its outputs through, `begin`; then `logic` (the device's own part of
the PLC program, which may change outputs, e.g. a stop gate closing behind the pallet); then
`progress` of every running command, and `end` for each that finished, however it finished.
`DeviceModel` gives the optional parts a default.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, Protocol

from stations.plc.tags import Value


class Device(Protocol):
    """A simulated field device, driven by outputs of the image and reporting on inputs of it."""

    name: str
    timeout_ns: int
    """Simulated time a command may take before it fails."""

    def commands(self) -> tuple[str, ...]:
        """The commands an agent may give it."""

    def command_outputs(self, command: str, args: tuple[str, ...] = ()) -> dict[str, Value]:
        """The outputs that carry out `command` (KeyError for a command it does not have, ValueError with the
        reason for arguments it cannot take)."""

    def begin(self, command: str, args: tuple[str, ...], sim_ns: int) -> None:
        """The command has passed the interlocks and its outputs are written this scan."""

    def end(self, command: str, how: str) -> None:
        """A command left the PLC: `done`, `fault`, `timeout` or `aborted`."""

    def simulate(self, outputs: Mapping[str, Value], field: dict[str, Value], sim_ns: int) -> None:
        """Advance the physics to sim_ns under the outputs written last scan; write its input signals into `field`."""

    def logic(self, inputs: Mapping[str, Value], outputs: dict[str, Value]) -> None:
        """The device's part of the PLC program: may change `outputs` (after the agent's requests)."""

    def progress(self, command: str, inputs: Mapping[str, Value]) -> str:
        """`busy`, `done` or `fault` for a command given earlier, read from the input image (forces included)."""

    def fault_signal(self) -> str:
        """What reports its fault (an input, or the reason, for messages), or ''."""

    def state(self) -> dict[str, Any]:
        """What the device holds beyond its signals (a tool, a part), for the PLC's snapshot."""


class DeviceModel:
    """Defaults for the optional parts of a Device: no arguments, no begin, no logic, no state."""

    name: str
    timeout_ns: int
    uses_world = False
    """Whether its sensors read the geometry server's world (the PLC then keeps a view of it)."""

    def command_outputs(self, command: str, args: tuple[str, ...] = ()) -> dict[str, Value]:
        if args:
            raise ValueError(f"{self.name} {command} takes no arguments, got {', '.join(args)}")
        return self._outputs(command)

    def _outputs(self, command: str) -> dict[str, Value]:
        raise KeyError(command)

    def setup(self) -> None:
        pass

    def begin(self, command: str, args: tuple[str, ...], sim_ns: int) -> None:
        pass

    def end(self, command: str, how: str) -> None:
        pass

    def logic(self, inputs: Mapping[str, Value], outputs: dict[str, Value]) -> None:
        pass

    def fault_signal(self) -> str:
        return ""

    def state(self) -> dict[str, Any]:
        return {}
