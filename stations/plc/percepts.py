"""What an agent perceives of its PLC: its inputs as literals (`source(percept)` is added by the agent).

A digital input that is on is the atom of its name (`toolLocked`), and absent when off; an analog
input is `name(Value)` (`forceN(12.5)`); a tripped watchdog is `plcTripped`.
"""

from __future__ import annotations

from collections.abc import Mapping

from stations.agentspeak.terms import Struct, atom
from stations.plc.tags import TagSpec, Value

TRIPPED = "plcTripped"


def percepts(inputs: Mapping[str, Value], tripped: bool, tags: Mapping[str, TagSpec]) -> list[Struct]:
    """The percepts of an input image (only the tags declared perceivable are given in `inputs`)."""
    out: list[Struct] = []
    for name, value in inputs.items():
        if tags[name].type == "bool":
            if value:
                out.append(atom(name))
        else:
            out.append(Struct(name, (float(value),)))
    if tripped:
        out.append(atom(TRIPPED))
    return out
