"""Tags: the named digital (`bool`), analog (`real`) and text (`text`) signals of a station's I/O image.

A text signal is what a PLC reads as a STRING: an RFID reader's EPC, a tool changer's tool code, a
camera's result. Empty text is "nothing".
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from stations.plc.errors import BadTagValue

Value = bool | float | str


@dataclass(frozen=True, slots=True)
class TagSpec:
    """One signal of the I/O image, as declared in `[stations.NAME.tags]`."""

    name: str
    io: str                     # "in" (read from the field) or "out" (written by the PLC)
    type: str                   # "bool" (digital), "real" (analog) or "text"
    init: Value
    safe: Value | None = None   # outputs: what the watchdog drives it to; None holds the current value
    deadband: float = 0.0       # real inputs: the smallest change that makes a new percept
    percept: bool = True        # inputs: whether the agent perceives it
    unit: str = ""
    min: float = -math.inf      # real: the range it may take
    max: float = math.inf
    parse: bool = False         # text inputs: perceived as the AgentSpeak term the text is (gr3, [a,b]), not a string

    @property
    def is_output(self) -> bool:
        return self.io == "out"


def coerce(station: str, spec: TagSpec, value: object) -> Value:
    """`value` as the tag's type, or BadTagValue saying why not (a bool tag takes true/false or 1/0)."""
    if spec.type == "text":
        if isinstance(value, str):
            return value
        raise BadTagValue(station, spec.name, f"a text tag takes a string, not {value!r}")
    if spec.type == "bool":
        if isinstance(value, bool):
            return value
        if isinstance(value, (int, float)) and value in (0, 1):
            return bool(value)
        raise BadTagValue(station, spec.name, f"a digital tag takes true or false, not {value!r}")
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise BadTagValue(station, spec.name, f"an analog tag takes a finite number, not {value!r}")
    value = float(value)
    if not spec.min <= value <= spec.max:
        raise BadTagValue(station, spec.name, f"{value:g} is outside its range {spec.min:g} .. {spec.max:g}")
    return value
