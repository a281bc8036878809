"""The whole cell as supervised processes: router, recorder, geometry server, transfer system, the six stations.

`Launcher(LaunchOptions(...)).run()` starts, in this order, the router (unless the bus options
connect to one), the recorder (so the recording holds everything that follows; unless recording is
off), the geometry server, the transfer system and every station of the cell config, each a process
of its own (stations.supervise.ProcessGroup), and waits until each is alive — its presence token —
within `timeout_s`. It then watches the cell (stations.cellview: a live table on a terminal, plain
lines otherwise), runs the scenario if one is given, and stops when the scenario has ended, on
`request_stop()` (the CLI's SIGINT/SIGTERM), or when a child dies, which is reported by name with its
exit code and the last lines of its log. Stopping goes in order: the stations (together), the
transfer system, the geometry server, the recorder (its MCAP is finished), the router.

Exit codes of run(): 0 stopped on request or scenario done; 1 a child died, did not come up in time,
or the scenario failed.
"""

from __future__ import annotations

import logging
import os
import shutil
import sys
import tempfile
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import zenoh

from bus import codec, keys
from bus.config import BusOptions
from bus.errors import BusError, BusTimeout, DecodeError, GeobdiError
from bus.messages import AgentEvent, AgentMessage, PlcImage
from bus.presence import PresenceWatch
from bus.session import Bus, open_session
from stations.cellview import CellView, Row, render_table, row_line
from stations.config import load_stations_config
from stations.supervise import ChildExited, NotReady, ProcessGroup, geobdi_command

log = logging.getLogger(__name__)

POLL_S = 0.1
STOP_TIMEOUT_S = 5.0


@dataclass(frozen=True, slots=True)
class Scenario:
    """A goal given to one agent once the cell is up, and what the cell must have read before it is given."""

    name: str
    agent: str
    goal: str
    ready: Callable[[dict[str, dict[str, Any]]], bool]
    """ready(images): whether the PLCs' input images (station -> signals) show the cell ready for it."""
    what: str
    timeout_s: float = 300.0


def _tools_read(images: dict[str, dict[str, Any]]) -> bool:
    """k1's tool changer has read its tool and the rack's readers their tags (the world is readable)."""
    rack = images.get("rack", {})
    return bool(images.get("k1", {}).get("toolId")) and any(rack.get(f"slot{i}Epc") for i in range(1, 7))


SCENARIOS = {
    "fetch-tool": Scenario("fetch-tool", "k1", "fetchTool(pneumatic)", _tools_read,
                           "k1 fetches a free pneumatic gripper from the rack"),
}


class LaunchError(GeobdiError):
    """A launch that cannot start as asked (its recording exists, an unknown scenario)."""


@dataclass(frozen=True, slots=True)
class LaunchOptions:
    """What `geobdi launch` runs."""

    config: Path
    bus: BusOptions
    speed: float = 1.0
    record: Path | None = None
    timeout_s: float = 60.0
    scenario: str | None = None
    live: bool = False
    router_listen: tuple[str, ...] = ()
    """Where the launched router listens (default: the bus's default endpoint); ignored with bus.connect."""
    log_dir: Path | None = None


@dataclass
class Launcher:
    """Starts, watches and stops the cell's processes (see the module doc)."""

    options: LaunchOptions
    out: Callable[[str], None] = field(default=lambda line: print(line, flush=True))

    def __post_init__(self) -> None:
        o = self.options
        if o.scenario is not None and o.scenario not in SCENARIOS:
            raise LaunchError(f"unknown scenario {o.scenario!r} (known: {', '.join(SCENARIOS)})")
        if o.record is not None and o.record.exists():
            raise LaunchError(f"{o.record} exists: choose another --record (or remove it)")
        self.stations = list(load_stations_config(o.config).stations)
        self.view = CellView()
        self._stop = threading.Event()
        self._result: tuple[bool, str] | None = None
        self._images: dict[str, dict[str, Any]] = {}
        self._images_lock = threading.Lock()
        self._subs: list[zenoh.Subscriber] = []
        self.group: ProcessGroup | None = None
        self.started_s = 0.0
        self.alive_s: float | None = None
        self._router_name = f"launch-{os.getpid()}"
        self._logged: dict[tuple[str, str], bool] = {}

    # ---- what runs -----------------------------------------------------------------------------
    @property
    def own_router(self) -> bool:
        return not self.options.bus.connect

    def endpoints(self) -> tuple[str, ...]:
        """Where every process connects."""
        o = self.options
        if o.bus.connect:
            return o.bus.connect
        from bus.config import DEFAULT_ENDPOINT, ENDPOINT_ENV
        return o.router_listen or (os.environ.get(ENDPOINT_ENV, DEFAULT_ENDPOINT),)

    def expected(self) -> list[tuple[str, str]]:
        """Every (role, name) that must be alive."""
        out = [("router", self._router_name)] if self.own_router else []
        if self.options.record is not None:
            out.append(("recorder", "recorder"))
        out += [("geometry", "server"), ("transfer", "transfer")]
        return out + [("station", s) for s in self.stations]

    def _flags(self) -> list[str]:
        o = self.options
        flags = [f for e in self.endpoints() for f in ("--connect", e)] + ["--cell", o.bus.cell, "--mode", o.bus.mode]
        if o.bus.zenoh_config is not None:
            flags += ["--zenoh-config", str(o.bus.zenoh_config)]
        return flags

    # ---- running ---------------------------------------------------------------------------------
    def request_stop(self) -> None:
        """Stop the cell (any thread, a signal handler)."""
        self._stop.set()

    def run(self) -> int:
        """Start, watch, stop; the exit code (see the module doc)."""
        o = self.options
        logs = o.log_dir or Path(tempfile.mkdtemp(prefix="geobdi-launch-"))
        code = 1
        with ProcessGroup(log_dir=logs) as group:
            self.group = group
            session: zenoh.Session | None = None
            try:
                self.started_s = time.monotonic()
                session = self._start_router()
                self._watch(session)
                self._start_rest()
                code = self._supervise(session)
            except ChildExited as exc:
                self.out(f"launch: {exc}")
            except _Stopped:
                code = 0
            except NotReady as exc:
                missing = [f"{r}/{n}" for r, n in self.expected() if (r, n) not in self.view.present]
                self.out(f"launch: {exc} (missing: {', '.join(missing) or 'none'})")
            finally:
                self._stop_in_order()
                for sub in self._subs:
                    try:
                        sub.undeclare()
                    except zenoh.ZError:
                        pass
                if session is not None:
                    session.close()
        if code == 0 and o.log_dir is None:
            shutil.rmtree(logs, ignore_errors=True)
        else:
            self.out(f"launch: process logs kept in {logs}")
        return code

    def _start_router(self) -> zenoh.Session:
        group = self.group
        assert group is not None
        o = self.options
        if self.own_router:
            argv = ["router", "--cell", o.bus.cell, "--name", self._router_name]
            for e in self.endpoints():
                argv += ["--listen", e]
            if o.bus.zenoh_config is not None:
                argv += ["--zenoh-config", str(o.bus.zenoh_config)]
            group.start("router", geobdi_command(*argv))
        opts = BusOptions(cell=o.bus.cell, connect=self.endpoints(), zenoh_config=o.bus.zenoh_config)
        box: list[zenoh.Session] = []

        def connected(wait_s: float) -> bool:
            try:
                box.append(open_session(opts))
                return True
            except BusError:
                time.sleep(wait_s)
                return False

        group.wait_until(connected, o.timeout_s, f"the router at {', '.join(self.endpoints())}",
                         ["router"] if self.own_router else [])
        self.out(f"launch: cell {o.bus.cell} on {', '.join(self.endpoints())}"
                 + ("" if self.own_router else " (its router is not ours)"))
        return box[0]

    def _watch(self, session: zenoh.Session) -> None:
        cell = self.options.bus.cell
        self._presence = PresenceWatch(session, cell).setup()
        for key in (f"{keys.root(cell)}/agent/*/events", f"{keys.root(cell)}/plc/*/status",
                    f"{keys.root(cell)}/plc/*/in", keys.transfer_state(cell), keys.geometry_audit(cell)):
            self._subs.append(session.declare_subscriber(key, self._on_sample))
        if self.own_router:
            self._wait_present([("router", self._router_name)], "the router's presence")

    def _start_rest(self) -> None:
        group = self.group
        assert group is not None
        o = self.options
        flags = self._flags()
        speed = repr(float(o.speed))
        if o.record is not None:
            group.start("recorder", geobdi_command("record", "--out", str(o.record), *flags))
            self.view.notes[("recorder", "recorder")] = f"recording to {o.record}"
            self._wait_present([("recorder", "recorder")], "the recorder")
        group.start("geometry", geobdi_command("geometry", "--config", str(o.config), "--speed-factor", speed,
                                               *flags))
        group.start("transfer", geobdi_command("transfer", "--config", str(o.config), "--speed", speed, *flags))
        for s in self.stations:
            group.start(s, geobdi_command("station", s, "--config", str(o.config), "--speed", speed, *flags))
        if self.own_router:
            self.view.notes[("router", self._router_name)] = f"listening on {', '.join(self.endpoints())}"
        self._wait_present(self.expected(), "every process of the cell", live=True)
        self.alive_s = time.monotonic() - self.started_s
        self.out(f"launch: all {len(self.expected())} processes alive in {self.alive_s:.1f} s")

    def _wait_present(self, wanted: list[tuple[str, str]], what: str, live: bool = False) -> None:
        group = self.group
        assert group is not None

        def ready(wait_s: float) -> bool:
            self._note_presence()
            if self._stop.is_set():
                raise _Stopped()
            try:
                self._presence.wait_for(wanted, wait_s)
                return True
            except BusTimeout:
                return False

        group.wait_until(ready, self.options.timeout_s, what)
        self._note_presence()

    def _note_presence(self) -> None:
        present = set(self._presence.present())
        self.view.set_present(present)
        if self.options.live:
            return
        for p in self.expected():
            now = p in present
            if self._logged.get(p) != now and (now or p in self._logged):
                self.out(f"launch: {p[1]} ({p[0]}) {'alive' if now else 'GONE'}")
            self._logged[p] = now

    def _on_sample(self, sample: zenoh.Sample) -> None:
        try:
            env = codec.decode(str(sample.key_expr), sample.payload.to_bytes(), str(sample.encoding))
        except DecodeError:
            return
        msg = env.message
        if isinstance(msg, PlcImage):
            if str(sample.key_expr).endswith("/in"):
                with self._images_lock:
                    self._images[msg.station] = dict(msg.signals)
            return
        if isinstance(msg, AgentEvent):
            self._scenario_event(msg)
        line = self.view.on_message(msg)
        if line and not self.options.live and not self._stop.is_set():
            self.out(f"launch: {line}")

    # ---- the scenario ------------------------------------------------------------------------------
    def _scenario_event(self, ev: AgentEvent) -> None:
        sc = SCENARIOS.get(self.options.scenario or "")
        if sc is None or ev.agent != sc.agent or self._result is not None:
            return
        if ev.kind == "goal_achieved" and ev.literal == f"{sc.goal}[source(launch)]":
            self._result = (True, "")
        elif ev.kind == "goal_failed" and ev.literal.startswith(sc.goal.split("(")[0] + "("):
            self._result = (False, ev.detail.split(": ", 1)[-1])

    def _scenario(self, session: zenoh.Session) -> int:
        sc = SCENARIOS[self.options.scenario or ""]
        group = self.group
        assert group is not None

        def ready(wait_s: float) -> bool:
            self._note_presence()
            with self._images_lock:
                ok = sc.ready(self._images)
            if not ok:
                time.sleep(wait_s)
            return ok

        group.wait_until(ready, self.options.timeout_s, f"scenario {sc.name}: the cell reading its world")
        self.out(f"launch: scenario {sc.name}: {sc.what} ({sc.agent}: !{sc.goal})")
        t0 = time.monotonic()
        bus = Bus(session, self.options.bus.cell)
        bus.put(keys.agent_inbox(bus.cell, sc.agent), AgentMessage("achieve", "launch", sc.agent, sc.goal,
                                                                   "launch.1"))
        deadline = t0 + sc.timeout_s
        while self._result is None:
            if self._stop.is_set():
                return 0
            group.check_running()
            self._note_presence()
            if time.monotonic() > deadline:
                self.out(f"launch: scenario {sc.name}: not done after {sc.timeout_s:g} s")
                return 1
            time.sleep(POLL_S)
        ok, why = self._result
        took = time.monotonic() - t0
        if ok:
            self.out(f"launch: scenario {sc.name}: done in {took:.1f} s ({sc.agent} achieved {sc.goal})")
            return 0
        self.out(f"launch: scenario {sc.name}: FAILED after {took:.1f} s: {why}")
        return 1

    # ---- watching and stopping -------------------------------------------------------------------
    def _supervise(self, session: zenoh.Session) -> int:
        group = self.group
        assert group is not None
        try:
            if self.options.live:
                return self._supervise_live(session)
            if self.options.scenario is not None:
                return self._scenario(session)
            while not self._stop.wait(POLL_S):
                group.check_running()
                self._note_presence()
            return 0
        except _Stopped:
            return 0

    def _supervise_live(self, session: zenoh.Session) -> int:
        from rich.console import Console
        from rich.live import Live

        group = self.group
        assert group is not None
        title = f"cell {self.options.bus.cell}"
        with Live(render_table(self.rows(), title), console=Console(), refresh_per_second=4) as live:
            def update() -> None:
                live.update(render_table(self.rows(), title))

            self.out = lambda line: live.console.print(line)
            if self.options.scenario is not None:
                updater = threading.Thread(target=self._refresh, args=(update,), daemon=True)
                updater.start()
                return self._scenario(session)
            while not self._stop.wait(0.25):
                group.check_running()
                self._note_presence()
                update()
            return 0

    def _refresh(self, update: Callable[[], None]) -> None:
        while not self._stop.wait(0.25) and self._result is None:
            update()

    def rows(self) -> list[Row]:
        self._note_presence()
        return self.view.rows(self.expected())

    def _stop_in_order(self) -> None:
        group = self.group
        if group is None:
            return
        self._stop.set()
        started = {c.name for c in group.children}
        for names in ([s for s in self.stations if s in started], ["transfer"], ["geometry"], ["recorder"], ["router"]):
            names = [n for n in names if n in started]
            if not names:
                continue
            codes = group.stop_together(names, STOP_TIMEOUT_S)
            if "recorder" in codes:
                summary = group.tail("recorder", 2)
                if codes["recorder"] == 0:
                    self.out("launch: " + summary.splitlines()[-1].removeprefix("geobdi record: ") if summary else
                             f"launch: recording finished: {self.options.record}")
                else:
                    self.out(f"launch: the recorder ended with code {codes['recorder']}: {summary}")


class _Stopped(Exception):
    """A stop was requested while the cell was coming up."""


def plain_rows(rows: list[Row]) -> str:
    """The table as plain lines (no terminal)."""
    return "\n".join(row_line(r) for r in rows)


def is_terminal() -> bool:
    return sys.stdout.isatty()
