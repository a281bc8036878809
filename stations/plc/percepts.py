"""What an agent perceives of its PLC: its inputs as literals (`source(percept)` is added by the agent).

A digital input that is on is the atom of its name (`toolLocked`), and absent when off; an analog
input is `name(Value)` (`forceN(12.5)`); a text input is `name("text")`, or `name(Term)` for a tag
declared `parse = true` (`toolId(gr3)`, `visionAtt([att(pc,leaf1)])`), and absent while empty; a
tripped watchdog is `plcTripped`.
"""

from __future__ import annotations

from collections.abc import Mapping

import logging

from stations.agentspeak.errors import AslError
from stations.agentspeak.parser import parse_term
from stations.agentspeak.terms import Struct, Term, atom
from stations.plc.tags import TagSpec, Value

log = logging.getLogger(__name__)

TRIPPED = "plcTripped"


def percepts(inputs: Mapping[str, Value], tripped: bool, tags: Mapping[str, TagSpec]) -> list[Struct]:
    """The percepts of an input image (only the tags declared perceivable are given in `inputs`)."""
    out: list[Struct] = []
    for name, value in inputs.items():
        spec = tags[name]
        if spec.type == "bool":
            if value:
                out.append(atom(name))
        elif spec.type == "text":
            if value:
                out.append(Struct(name, (_term(name, value) if spec.parse else value,)))
        else:
            out.append(Struct(name, (float(value),)))
    if tripped:
        out.append(atom(TRIPPED))
    return out


def _term(tag: str, text: str) -> Term | str:
    """The term a parsed text tag holds; the text itself (a string) when it is not one."""
    try:
        return parse_term(text, f"<tag {tag}>")
    except AslError:
        log.warning("tag %s: %r is not an AgentSpeak term; perceived as a string", tag, text)
        return text
