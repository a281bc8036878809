"""A two-position actuator with end-position feedback: a gripper, a tool-changer lock, a fixture clamp, a stop gate.

One digital output drives it (`output`, true = towards the `on` end). It travels between the ends in
`travel_ms` of simulated time; the inputs `on` / `off` (either may be absent) report that it has
reached an end, and an optional `fault` input reports a fault. A command (`commands = {close =
true, open = false}`) is done when the feedback of its end is on — read from the input image, so a
forced feedback input behaves as a stuck sensor — and fails when the fault input is on or after
`timeout_ms` of simulated time.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from stations.devices.spec import tag_ref
from stations.plc.device import DeviceModel
from stations.plc.tags import TagSpec, Value
from bus.tomlreader import Reader


@dataclass(frozen=True, slots=True)
class ActuatorSpec:
    name: str
    output: str
    on: str | None
    off: str | None
    fault: str | None
    commands: Mapping[str, bool]
    travel_ms: float
    timeout_ms: float


def parse_spec(r: Reader, table: dict[str, Any], key: str, station: str, name: str,
               tags: Mapping[str, TagSpec]) -> ActuatorSpec:
    """The actuator of `[stations.STATION.devices.NAME]` with model = "actuator"."""
    r.table(table, key, ["model", "output", "on", "off", "fault", "commands", "travel_ms", "timeout_ms"])

    def tag(field: str, io: str, required: bool) -> str | None:
        return tag_ref(r, table, key, field, tags, station, io, "bool", required)

    output = tag("output", "out", True)
    on, off, fault = tag("on", "in", False), tag("off", "in", False), tag("fault", "in", False)
    commands = r.table(table.get("commands"), f"{key}.commands")
    if not commands:
        raise r.fail(f"{key}.commands", "no commands (e.g. { close = true, open = false })")
    for c, v in commands.items():
        if not c[:1].islower() or not c.replace("_", "").isalnum():
            raise r.fail(f"{key}.commands.{c}", "a command is a lower-case name (letters, digits, _)")
        r.boolean(v, f"{key}.commands.{c}")
    travel = r.number(table.get("travel_ms"), f"{key}.travel_ms", positive=True)
    timeout = r.number(table.get("timeout_ms", max(1000.0, 4 * travel)), f"{key}.timeout_ms", positive=True)
    if timeout <= travel:
        raise r.fail(f"{key}.timeout_ms", f"must be longer than travel_ms ({travel:g}), got {timeout:g}")
    assert output is not None
    return ActuatorSpec(name, output, on, off, fault, dict(commands), travel, timeout)


class Travel:
    """A mechanism driven by one digital output between two ends: position 0 (off end) to 1 (on end) in travel_ms."""

    def __init__(self, travel_ms: float, on: bool) -> None:
        self._travel_ns = travel_ms * 1e6
        self.position = 1.0 if on else 0.0
        self._last_ns: int | None = None

    def advance(self, drive_on: bool, sim_ns: int) -> None:
        """Move towards the end the output drives it to, for the simulated time since the last call."""
        last, self._last_ns = self._last_ns, sim_ns
        if last is not None and sim_ns > last:
            step = (sim_ns - last) / self._travel_ns
            self.position = min(1.0, self.position + step) if drive_on else max(0.0, self.position - step)

    @property
    def at_on(self) -> bool:
        return self.position >= 1.0

    @property
    def at_off(self) -> bool:
        return self.position <= 0.0


class Actuator(DeviceModel):
    """The simulated actuator; its position runs from 0 (the `off` end) to 1 (the `on` end)."""

    def __init__(self, spec: ActuatorSpec, tags: Mapping[str, TagSpec], field: object = None) -> None:
        self.spec = spec
        self.name = spec.name
        self.timeout_ns = int(spec.timeout_ms * 1e6)
        self.travel = Travel(spec.travel_ms, bool(tags[spec.output].init))

    @property
    def position(self) -> float:
        return self.travel.position

    def commands(self) -> tuple[str, ...]:
        return tuple(self.spec.commands)

    def _outputs(self, command: str) -> dict[str, Value]:
        return {self.spec.output: self.spec.commands[command]}

    def simulate(self, outputs: Mapping[str, Value], field: dict[str, Value], sim_ns: int) -> None:
        self.travel.advance(bool(outputs[self.spec.output]), sim_ns)
        if self.spec.on:
            field[self.spec.on] = self.travel.at_on
        if self.spec.off:
            field[self.spec.off] = self.travel.at_off

    def progress(self, command: str, inputs: Mapping[str, Value]) -> str:
        s = self.spec
        if s.fault and inputs[s.fault]:
            return "fault"
        want = s.commands[command]
        feedback = s.on if want else s.off
        if feedback is not None:
            return "done" if inputs[feedback] else "busy"
        return "done" if self.position == (1.0 if want else 0.0) else "busy"

    def fault_signal(self) -> str:
        return self.spec.fault or ""
