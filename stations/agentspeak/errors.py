"""Errors of the AgentSpeak interpreter: located diagnostics, syntax errors, runtime errors."""

from __future__ import annotations

from dataclasses import dataclass

from bus.errors import GeobdiError


@dataclass(frozen=True, slots=True)
class Location:
    """A place in an .asl source: file name, 1-based line and column, and that line's text."""

    file: str
    line: int
    col: int
    text: str = ""

    def __str__(self) -> str:
        return f"{self.file}:{self.line}:{self.col}"


@dataclass(frozen=True, slots=True)
class Diagnostic:
    """One parse error (or lint warning): where, what, and how long the culprit is (for the carets)."""

    loc: Location
    message: str
    length: int = 1
    severity: str = "error"

    def format(self) -> str:
        """``file:line:col: message``, then the source line and carets under the culprit."""
        head = f"{self.loc}: {self.severity}: {self.message}"
        if not self.loc.text:
            return head
        line = self.loc.text.rstrip("\n").expandtabs(1)
        pad = " " * (self.loc.col - 1)
        return f"{head}\n  {line}\n  {pad}{'^' * max(1, self.length)}"


class AslError(GeobdiError):
    """Root of the interpreter's errors."""


class AslSyntaxError(AslError):
    """One or more parse errors in one source; ``diagnostics`` holds them all, in order."""

    def __init__(self, diagnostics: list[Diagnostic]) -> None:
        self.diagnostics = list(diagnostics)
        first = self.diagnostics[0] if self.diagnostics else None
        self.location = first.loc if first else None
        text = "\n".join(d.format() for d in self.diagnostics)
        more = f"\n{len(self.diagnostics)} error(s)" if len(self.diagnostics) > 1 else ""
        super().__init__(text + more)


class AslEvalError(AslError):
    """An expression could not be evaluated (unbound variable, not a number, division by zero)."""


class AslRuntimeError(AslError):
    """A runtime error naming the agent, the plan and the .asl line."""

    def __init__(self, agent: str, message: str, plan: str | None = None,
                 loc: Location | None = None, outcome: str = "") -> None:
        self.agent = agent
        self.plan = plan
        self.loc = loc
        self.problem = message
        self.outcome = outcome
        where = f" at {loc.file}:{loc.line}" if loc else ""
        in_plan = f" in plan {plan}" if plan else ""
        tail = f"; {outcome}" if outcome else ""
        super().__init__(f"[{agent}] {message}{in_plan}{where}{tail}")


class UnknownAgent(AslError):
    """A message was addressed to an agent the transport does not know."""

    def __init__(self, name: str) -> None:
        self.name = name
        super().__init__(f"unknown agent '{name}'")
