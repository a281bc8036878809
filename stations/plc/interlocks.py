"""Interlocks: named rules that refuse an output while a condition over the I/O image holds.

An interlock `{name, output, value, when}` refuses setting `output` to `value` (any value when it is
not given) while every condition of `when` holds. A condition is `tag` (a digital tag is on, a text
tag is not empty), `not tag`, or `tag OP number` with OP one of `< <= > >= == !=` (an analog tag). Interlocks are the
PLC's, not the agent's: they hold whatever the agent asks.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from dataclasses import dataclass

from stations.plc.tags import TagSpec, Value

_CONDITION = re.compile(r"^\s*(?:(?P<not>not)\s+)?(?P<tag>[a-z][A-Za-z0-9_]*)\s*"
                        r"(?:(?P<op><=|>=|==|!=|<|>)\s*(?P<num>[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?))?\s*$")
_OPS = {"<": float.__lt__, "<=": float.__le__, ">": float.__gt__, ">=": float.__ge__,
        "==": float.__eq__, "!=": float.__ne__}


@dataclass(frozen=True, slots=True)
class Condition:
    """`tag`, `not tag` or `tag OP number`."""

    tag: str
    op: str                 # "on", "off", or a comparison operator
    number: float = 0.0

    def holds(self, image: Mapping[str, Value]) -> bool:
        v = image[self.tag]
        if self.op == "on":
            return bool(v)
        if self.op == "off":
            return not v
        return _OPS[self.op](float(v), self.number)

    @property
    def text(self) -> str:
        if self.op == "on":
            return self.tag
        if self.op == "off":
            return f"not {self.tag}"
        return f"{self.tag} {self.op} {self.number:g}"


def parse_condition(text: str, tags: Mapping[str, TagSpec]) -> Condition:
    """One condition; ValueError with the reason when it is not one (unknown tag, wrong kind of tag)."""
    m = _CONDITION.match(text) if isinstance(text, str) else None
    if m is None:
        raise ValueError(f"expected 'tag', 'not tag' or 'tag OP number' (OP: < <= > >= == !=), got {text!r}")
    tag = m["tag"]
    spec = tags.get(tag)
    if spec is None:
        raise ValueError(f"no tag {tag!r} (tags: {', '.join(tags) or 'none'})")
    if m["op"] is None:
        if spec.type == "real":
            raise ValueError(f"{tag} is analog: compare it with a number ({tag} > 1.5)")
        return Condition(tag, "off" if m["not"] else "on")
    if m["not"]:
        raise ValueError(f"write the comparison the other way instead of 'not' ({text!r})")
    if spec.type != "real":
        raise ValueError(f"{tag} is {'digital' if spec.type == 'bool' else 'text'}: write '{tag}' or 'not {tag}'")
    return Condition(tag, m["op"], float(m["num"]))


@dataclass(frozen=True, slots=True)
class Interlock:
    """Refuses `output` = `value` (any value when None) while every condition holds."""

    name: str
    output: str
    value: Value | None
    when: tuple[Condition, ...]

    def refuses(self, tag: str, value: Value, image: Mapping[str, Value]) -> bool:
        """Whether this interlock refuses writing `value` to `tag` in the state `image`."""
        if tag != self.output or (self.value is not None and value != self.value):
            return False
        return all(c.holds(image) for c in self.when)

    @property
    def condition_text(self) -> str:
        return " and ".join(c.text for c in self.when) or "always"


def first_refusal(interlocks: tuple[Interlock, ...], tag: str, value: Value,
                  image: Mapping[str, Value]) -> Interlock | None:
    """The first interlock (in config order) that refuses `tag` = `value`, if any."""
    for lock in interlocks:
        if lock.refuses(tag, value, image):
            return lock
    return None
