"""What a cell is doing, one row per process: the table `geobdi launch` keeps live and `geobdi status` prints.

`CellView` is fed from the bus — presence, the agents' events or minds, the PLCs' status, the
transfer system's state, the geometry server's audit — and `rows()` gives, for each process, whether
it is alive, its state (`idle`, `busy`, `TRIPPED: ...`, `at ws2`, `moving to ws1`, ...) and what it
does (an agent's current intention — the goal that started it and the formula it is at — or its
last one). `render_table` makes a rich Table of the rows; `row_line` one plain line.
"""

from __future__ import annotations

import re
import threading
from dataclasses import dataclass, field
from typing import Any

from bus.messages import AgentEvent, AgentMind, GeometryAudit, PlcStatus, TransferState

ROLE_ORDER = ("router", "recorder", "geometry", "transfer", "station")
_INTENTION = re.compile(r"^intention (\d+)")


@dataclass(frozen=True, slots=True)
class Row:
    """One process of the cell."""

    role: str
    name: str
    alive: bool
    state: str = ""
    doing: str = ""

    def as_dict(self) -> dict[str, Any]:
        return {"role": self.role, "name": self.name, "alive": self.alive, "state": self.state, "doing": self.doing}


@dataclass
class _Agent:
    intentions: dict[int, str] = field(default_factory=dict)     # id -> the goal that started it
    top: dict[int, str] = field(default_factory=dict)            # id -> its innermost goal now
    last: str = ""
    doing: str = ""                                              # from a mind snapshot
    busy: bool | None = None


class CellView:
    """The latest of what the bus says about each process (thread-safe: fed from the bus's threads)."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self.present: set[tuple[str, str]] = set()
        self.seen: set[tuple[str, str]] = set()
        self._agents: dict[str, _Agent] = {}
        self._plc: dict[str, PlcStatus] = {}
        self._transfer: TransferState | None = None
        self._served = 0
        self.notes: dict[tuple[str, str], str] = {}
        """Extra state text per process (the launcher's: `recording to FILE`, `listening on ...`)."""

    # ---- feeding --------------------------------------------------------------------------------
    def set_present(self, present: set[tuple[str, str]]) -> None:
        with self._lock:
            self.present = set(present)
            self.seen |= self.present

    def on_message(self, message: Any) -> str | None:
        """Take one decoded bus message; returns a line worth logging when something notable changed."""
        with self._lock:
            if isinstance(message, AgentEvent):
                return self._on_event(message)
            if isinstance(message, PlcStatus):
                old = self._plc.get(message.station)
                self._plc[message.station] = message
                if message.tripped and (old is None or not old.tripped):
                    return f"{message.station}: PLC TRIPPED: {message.reason}"
                if old is not None and old.tripped and not message.tripped:
                    return f"{message.station}: PLC reset"
                return None
            if isinstance(message, TransferState):
                old, self._transfer = self._transfer, message
                if old is None or (old.at, old.moving, old.target) != (message.at, message.moving, message.target):
                    return f"transfer: {_transfer_state(message)}"
                return None
            if isinstance(message, GeometryAudit):
                self._served += 1
                return None
            if isinstance(message, AgentMind):
                self._on_mind(message)
        return None

    def _on_event(self, ev: AgentEvent) -> str | None:
        a = self._agents.setdefault(ev.agent, _Agent())
        m = _INTENTION.match(ev.detail)
        iid = int(m[1]) if m else 0
        if ev.kind == "+intention":
            a.intentions[iid] = a.top[iid] = ev.literal
            return f"{ev.agent}: {_plain(ev.literal)}"
        if ev.kind == "+goal" and iid in a.intentions:
            a.top[iid] = ev.literal
            return None
        if ev.kind in ("intention_done", "intention_dropped") and iid in a.intentions:
            goal = a.intentions.pop(iid)
            a.top.pop(iid, None)
            how = "done" if ev.kind == "intention_done" else "dropped"
            a.last = f"{how}: {_plain(goal)}"
            return f"{ev.agent}: {a.last}" + (f" ({ev.detail.split(': ', 1)[-1]})" if how == "dropped" else "")
        return None

    def _on_mind(self, mind: AgentMind) -> None:
        a = self._agents.setdefault(mind.agent, _Agent())
        live = [it for it in mind.intentions if it.get("stack")]
        a.busy = bool(live)
        if live:
            stack = live[0]["stack"]
            goal = stack[0].get("trigger", "")
            at = stack[-1].get("at", "")
            a.doing = _plain(goal.lstrip("+!")) + (f" > {at}" if at else "")
        else:
            a.doing = ""
        if mind.plc:
            p = mind.plc
            self._plc[mind.agent] = PlcStatus(mind.agent, p.get("scan", 0), 0.0, p.get("overruns", 0), 0.0,
                                              bool(p.get("tripped")), p.get("reason", ""), p.get("forced", {}))

    # ---- reading --------------------------------------------------------------------------------
    def rows(self, expected: list[tuple[str, str]] | None = None) -> list[Row]:
        """A row for every process expected or seen, in the order router, recorder, geometry, transfer, stations."""
        with self._lock:
            names = list(expected or [])
            names += [p for p in sorted(self.seen) if p not in names]
            order = {p: i for i, p in enumerate(names)}
            names.sort(key=lambda p: (ROLE_ORDER.index(p[0]) if p[0] in ROLE_ORDER else len(ROLE_ORDER), order[p]))
            return [self._row(role, name) for role, name in names]

    def _row(self, role: str, name: str) -> Row:
        alive = (role, name) in self.present
        note = self.notes.get((role, name), "")
        if role == "station":
            a = self._agents.get(name, _Agent())
            plc = self._plc.get(name)
            busy = a.busy if a.busy is not None else bool(a.intentions)
            if plc is not None and plc.tripped:
                state = f"TRIPPED: {plc.reason}"
            else:
                state = "busy" if busy else "idle"
            if a.intentions:
                iid = min(a.intentions)
                doing = _plain(a.intentions[iid])
                top = a.top.get(iid, "")
                if top and top != a.intentions[iid]:
                    doing += f" > !{_plain(top)}"
            else:
                doing = a.doing or (f"last {a.last}" if a.last else "")
            return Row(role, name, alive, state if alive else "gone", doing)
        if role == "transfer":
            st = self._transfer
            return Row(role, name, alive, (_transfer_state(st) if st else note) if alive else "gone")
        if role == "geometry":
            return Row(role, name, alive, (f"{self._served} requests served" if self._served else note or "serving")
                       if alive else "gone")
        return Row(role, name, alive, (note or "running") if alive else "gone")


def _transfer_state(st: TransferState) -> str:
    if st.blocked:
        return f"blocked: {st.blocked}"
    if st.moving:
        return f"moving {st.carrier} to {st.target}"
    return f"{st.carrier} at {st.at}" if st.at else f"{st.carrier} between stops"


def _plain(literal: str) -> str:
    """A goal's text without its `[source(...)]` annotation."""
    return re.sub(r"\[source\([^)]*\)\]$", "", literal)


def row_line(row: Row) -> str:
    """One row as a plain line."""
    alive = "alive" if row.alive else "GONE "
    doing = f"  {row.doing}" if row.doing else ""
    return f"{row.role:<9} {row.name:<9} {alive} {row.state}{doing}"


def render_table(rows: list[Row], title: str = "") -> Any:
    """The rows as a rich Table."""
    from rich.table import Table

    table = Table(title=title or None, expand=False)
    for col in ("process", "role", "alive", "state", "intention / last action"):
        table.add_column(col)
    for r in rows:
        alive = "[green]yes[/green]" if r.alive else "[red]no[/red]"
        state = f"[red]{r.state}[/red]" if r.state.startswith(("TRIPPED", "gone", "blocked")) else r.state
        table.add_row(r.name, r.role, alive, state, r.doing)
    return table
