"""A fixture clamp: a two-position actuator on a fixture, with a sensor that sees whether a part sits in the fixture.

    [stations.ws1.devices.clamp]
    model = "clamp"
    output = "clamp"               # digital output: true = close
    on = "clampClosed"             # digital inputs: the clamp's end positions
    off = "clampOpen"
    fixture = "fix1"               # optional: the fixture (a symbol of the geometry server) ...
    part = "partInFixture"         # ... and the digital input that is on while something is attached to it
    travel_ms = 150
    commands = { close = true, open = false }   # the default

The part sensor reads the geometry server's `att` facts (stations.plc.world), so a part placed into
the fixture by an arm (`detach ... to fix1`) is seen. The same model clamps the pallet carrier's
fixture at a transfer stop (no part sensor needed there).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from stations.devices.actuator import Actuator, ActuatorSpec
from stations.devices.actuator import parse_spec as parse_actuator
from stations.devices.spec import symbol, tag_ref
from stations.plc.field import Field
from stations.plc.tags import TagSpec, Value
from bus.tomlreader import Reader


@dataclass(frozen=True, slots=True)
class ClampSpec:
    actuator: ActuatorSpec
    fixture: str | None
    part: str | None


def parse_spec(r: Reader, table: dict[str, Any], key: str, station: str, name: str,
               tags: Mapping[str, TagSpec]) -> ClampSpec:
    """The clamp of `[stations.STATION.devices.NAME]` with model = "clamp"."""
    rest = {k: v for k, v in table.items() if k not in ("fixture", "part")}
    rest.setdefault("commands", {"close": True, "open": False})
    actuator = parse_actuator(r, rest, key, station, name, tags)
    fixture = symbol(r, table["fixture"], f"{key}.fixture") if "fixture" in table else None
    part = tag_ref(r, table, key, "part", tags, station, "in", "bool", False)
    if (fixture is None) != (part is None):
        raise r.fail(f"{key}.{'part' if part is None else 'fixture'}", "fixture and part go together (the part sensor "
                                                                       "of that fixture)")
    return ClampSpec(actuator, fixture, part)


class Clamp(Actuator):
    """The simulated clamp; its part sensor looks at the world."""

    def __init__(self, spec: ClampSpec, tags: Mapping[str, TagSpec], field: Field | None = None) -> None:
        super().__init__(spec.actuator, tags)
        self.clamp_spec = spec
        self._field = field or Field(spec.actuator.name)
        self.uses_world = spec.fixture is not None

    def simulate(self, outputs: Mapping[str, Value], field: dict[str, Value], sim_ns: int) -> None:
        super().simulate(outputs, field, sim_ns)
        s = self.clamp_spec
        if s.part:
            field[s.part] = bool(self._field.world.facts.children(s.fixture))

    def state(self) -> dict[str, Any]:
        s = self.clamp_spec
        return {"holds": self._field.world.facts.children(s.fixture)} if s.fixture else {}
