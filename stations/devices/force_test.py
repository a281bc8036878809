"""The inspection station's force test: the detent force of the assembled hinge, from the parts really in it.

    [stations.inspect.devices.forceTest]
    model = "force_test"
    start = "testStart"            # digital output: a rising edge (or the command `run`) starts a test
    done = "testDone"              # digital input: on once the force is measured, off when start goes off
    force = "forceN"               # analog input: the detent force, N
    present = "palletPresent"      # optional digital input: a test without the pallet here is a fault
    hinge = "leaf1"                # the part the hinge is built on: the hinge is it and all attached to it
    ball_type = "ball"             # catalog types of the detent's parts
    spring_type = "spring"
    base_force_n = 4.0             # the hinge's friction without a detent
    pair_force_n = 12.5            # each ball+spring pair adds this
    noise_n = 0.3                  # standard deviation of the measurement noise
    seed = 0                       # the noise's seed: the n-th test of a run always reads the same
    test_ms = 800                  # simulated time of one test

The hinge's parts are what the geometry server attaches to `hinge`, directly or through others (its
`att` facts); a ball and a spring make a pair, so pairs = min(balls, springs) among them, and the
force is base + pairs × pair_force + noise. The four variants (no pair to three pairs) read apart by
far more than the noise. Command `run`: starts a test; done when `done` comes on (and then `start`
goes off again).
"""

from __future__ import annotations

import random
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from stations.devices.spec import symbol, tag_ref
from stations.plc.device import DeviceModel
from stations.plc.field import Field
from stations.plc.tags import TagSpec, Value
from bus.tomlreader import Reader


@dataclass(frozen=True, slots=True)
class ForceTestSpec:
    name: str
    start: str
    done: str
    force: str
    present: str | None
    hinge: str
    ball_type: str
    spring_type: str
    base_force_n: float
    pair_force_n: float
    noise_n: float
    seed: int
    test_ms: float
    timeout_ms: float


def parse_spec(r: Reader, table: dict[str, Any], key: str, station: str, name: str,
               tags: Mapping[str, TagSpec]) -> ForceTestSpec:
    """The force test of `[stations.STATION.devices.NAME]` with model = "force_test"."""
    r.table(table, key, ["model", "start", "done", "force", "present", "hinge", "ball_type", "spring_type",
                         "base_force_n", "pair_force_n", "noise_n", "seed", "test_ms", "timeout_ms"])

    def tag(f: str, io: str, kind: str, required: bool = True) -> str | None:
        return tag_ref(r, table, key, f, tags, station, io, kind, required)

    def num(f: str, default: float, **kw: Any) -> float:
        return r.number(table.get(f, default), f"{key}.{f}", **kw)

    seed = num("seed", 0, minimum=0)
    if seed != int(seed):
        raise r.fail(f"{key}.seed", f"expected a whole number, got {seed:g}")
    test = num("test_ms", 800.0, positive=True)
    timeout = num("timeout_ms", max(5000.0, 4 * test), positive=True)
    if timeout <= test:
        raise r.fail(f"{key}.timeout_ms", f"must be longer than test_ms ({test:g}), got {timeout:g}")
    return ForceTestSpec(name, tag("start", "out", "bool"), tag("done", "in", "bool"), tag("force", "in", "real"),
                         tag("present", "in", "bool", False), symbol(r, table.get("hinge", "leaf1"), f"{key}.hinge"),
                         r.string(table.get("ball_type", "ball"), f"{key}.ball_type"),
                         r.string(table.get("spring_type", "spring"), f"{key}.spring_type"),
                         num("base_force_n", 4.0, minimum=0), num("pair_force_n", 12.5, minimum=0),
                         num("noise_n", 0.3, minimum=0), int(seed), test, timeout)


def detent_pairs(parts: list[str], types: Mapping[str, str], ball_type: str, spring_type: str) -> int:
    """How many ball+spring pairs these parts hold."""
    balls = sum(1 for p in parts if types.get(p) == ball_type)
    springs = sum(1 for p in parts if types.get(p) == spring_type)
    return min(balls, springs)


class ForceTest(DeviceModel):
    """The simulated force test (see the module doc)."""

    uses_world = True

    def __init__(self, spec: ForceTestSpec, tags: Mapping[str, TagSpec], field: Field | None = None) -> None:
        self.spec = spec
        self.name = spec.name
        self.timeout_ns = int(spec.timeout_ms * 1e6)
        self._field = field or Field(spec.name)
        # random.Random, not numpy: seeded all the same, and the PLC's process stays small
        self._rng = random.Random(spec.seed)
        self._was_start = bool(tags[spec.start].init)
        self._started_ns: int | None = None
        self._ticket = 0
        self._begun = False
        self._stop_start = False
        self._fault = ""
        self.done = False
        self.force_n = float(tags[spec.force].init)
        self.pairs = 0
        self.tests = 0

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
            self._ticket = self._field.world.refresh()   # the hinge as it is now
            if s.present and not field.get(s.present, False):
                self._fault = "no pallet at the inspection stop"
        elif not start:
            self._started_ns = None
            self.done = False
        self._was_start = start
        if self._started_ns is not None and not self.done and not self._fault and \
                sim_ns - self._started_ns >= s.test_ms * 1e6 and self._field.world.fresh(self._ticket):
            self._measure()
        field[s.done] = self.done
        field[s.force] = self.force_n

    def _measure(self) -> None:
        s = self.spec
        parts = [s.hinge, *self._field.world.facts.subtree(s.hinge)]
        self.pairs = detent_pairs(parts, self._field.catalog.types, s.ball_type, s.spring_type)
        noise = self._rng.gauss(0.0, s.noise_n) if s.noise_n > 0 else 0.0
        self.force_n = round(max(0.0, s.base_force_n + self.pairs * s.pair_force_n + noise), 2)
        self.tests += 1
        self.done = True

    def progress(self, command: str, inputs: Mapping[str, Value]) -> str:
        if self._fault:
            return "fault"
        return "done" if inputs[self.spec.done] else "busy"

    def fault_signal(self) -> str:
        return self._fault

    def state(self) -> dict[str, Any]:
        return {"tests": self.tests, "pairs": self.pairs, "force_n": self.force_n}
