"""Literal text of the facts the geometry server returns: `obsAll(k2,canMov,k1,gr1)[exact]`, `~reachable(k1,gr1,pc)`."""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence

__all__ = ["literal", "term", "substitute", "split_annotation", "is_variable"]

_VAR = re.compile(r"\b([A-Z_][A-Za-z0-9_]*)\b")


def term(value: object) -> str:
    """An AgentSpeak term: constants as they are, numbers in short exact-enough form."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return f"{value:.6g}"
    return str(value)


def literal(pred: str, *args: object, negated: bool = False, annotation: str | None = None) -> str:
    """`pred(a,b)`, with `~` for strong negation and an optional `[annotation]` (Jason's syntax)."""
    body = f"{pred}({','.join(term(a) for a in args)})" if args else pred
    text = f"~{body}" if negated else body
    return f"{text}[{annotation}]" if annotation else text


def is_variable(name: str) -> bool:
    return bool(name) and (name[0].isupper() or name[0] == "_")


def substitute(template: str, bindings: Mapping[str, str]) -> str:
    """Ground a config literal such as `reachable(K,Gr,O)` with the query's constants."""
    return _VAR.sub(lambda m: bindings.get(m.group(1), m.group(1)), template)


def split_annotation(text: str) -> tuple[str, str | None]:
    """`obsAll(k2,canMov,k1,gr1)[exact]` -> (`obsAll(k2,canMov,k1,gr1)`, `exact`)."""
    if text.endswith("]") and "[" in text:
        i = text.rindex("[")
        return text[:i], text[i + 1 : -1]
    return text, None


def strip_reserved(args: Sequence[str]) -> list[str]:
    """The task's arguments as obs facts name them: without `curr` and `null` (paper §5)."""
    return [a for a in args if a not in ("curr", "null")]
