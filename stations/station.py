"""A station: one agent, its simulated PLC and its bus adapter.

The agent and its bus adapter run in this process; the PLC runs in a child process of its own
(stations.plc.process, reached through stations.plc.link), as a real PLC is hardware of its own: a
frozen agent process cannot freeze the PLC's scan or its watchdog. Users still see one station: one
presence token, one `mind`, one process to start and stop.

`Station(config, bus, clock, program, plc=PlcLink(...))` builds everything (no I/O); `setup()` connects
it in an order that needs no sleeping: the PLC first (its process scans, its I/O image exists,
percepts are ready), then the agent's inbox, events and presence token (role `station`: peers that
see it can reach it), then the agent's cycles start. The agent talks to

* its PLC through actions (`setOutput`, `command`, `resetPlc`) that return the PLC's futures, and
  through percepts (its inputs, `source(percept)`);
* other agents through the Zenoh transport;
* the geometry server through the §4 encapsulation (`!e_p`: INT, exec, post);
* an inspector through its `mind` queryable (stations.mind, `geobdi inspect`).

Its loop feeds the PLC's watchdog (a heartbeat down the pipe) on every cycle and at least every idle
tick; a pending INT, a PLC action or a message round trip suspends only the intention that waits on
it. If the PLC process ends by itself, the station stops with an error (`plc_lost`).
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from concurrent.futures import Future
from pathlib import Path

from bus.session import Bus
from geometry_server.client import GeometryClient
from stations.agentspeak.agent import Agent
from stations.agentspeak.plans import CompiledProgram
from stations.agentspeak.terms import Struct, to_str
from stations.clock import Clock
from stations.config import StationConfig
from stations.encapsulation import GeometricPredicate, GeometryBridge, encapsulation_program
from stations.host import AgentHost
from stations.mind import MindServer
from stations.plc import environment
from stations.plc.link import PlcLink
from stations.plc.percepts import percepts

log = logging.getLogger(__name__)

IDLE_TICK_S = 0.1
"""An idle agent's loop wakes at least this often, to feed its PLC's watchdog (1 s by default)."""


class UnknownAction(Exception):
    """An action that is neither an action-rule nor one of the station's (the PLC's)."""

    def __init__(self, station: str, action: Struct) -> None:
        super().__init__(f"{station} has no action {to_str(action)} (the PLC's: {', '.join(environment.ACTIONS)})")


class StationEnvironment:
    """The agent's environment: the PLC's actions, each a future that wakes the agent when it completes."""

    def __init__(self, name: str, plc: PlcLink, wake: Callable[..., None]) -> None:
        self._name = name
        self._plc = plc
        self._wake = wake

    def execute(self, agent_name: str, action: Struct) -> Future:
        try:
            return environment.execute(self._plc, action, self._wake)
        except environment.NotAPlcAction:
            raise UnknownAction(self._name, action) from None


class Station:
    """Agent + PLC + bus adapter of one station."""

    def __init__(self, config: StationConfig, bus: Bus, clock: Clock, program: CompiledProgram,
                 predicates: tuple[GeometricPredicate, ...] = (), *, plc: PlcLink,
                 out: Callable[[str], None] | None = None, on_stop: Callable[[], None] | None = None) -> None:
        self.config = config
        self.name = config.name
        self.bus = bus
        self.clock = clock
        self._program = program
        self._predicates = predicates
        self._on_stop = on_stop
        self.plc = plc
        plc.on_inputs = self._on_inputs
        plc.on_lost = self._plc_lost
        self.plc_lost = False
        self.agent = Agent(self.name, None, clock=clock.sim_ns, out=out, warn=self._warn)
        self.host = AgentHost(bus, self.agent, clock, idle_tick_s=IDLE_TICK_S, on_cycle=self.plc.heartbeat,
                              on_stop=on_stop)
        self.agent.environment = StationEnvironment(self.name, self.plc, self.host.runner.wake)
        self.geometry = GeometryClient(bus, requester=self.name)
        self.mind = MindServer(bus, self.agent, self.host.runner, self.plc.snapshot)
        self.bridge = GeometryBridge(self.geometry.ask_async, timeout_s=config.geometry_timeout_s,
                                     act_timeout_s=config.act_timeout_s, wake=self.host.runner.wake)

    def _warn(self, line: str) -> None:
        log.warning("%s", line)

    def _plc_lost(self, code: int | None) -> None:
        log.error("station %s: its PLC process ended (code %s); the station stops", self.name, code)
        self.plc_lost = True
        if self._on_stop is not None:
            self._on_stop()

    def _on_inputs(self, inputs: dict, tripped: bool) -> None:
        self.agent.set_percepts(percepts(inputs, tripped, self.config.plc.tags))
        self.host.runner.wake()

    def setup(self) -> Station:
        """Connect and start: the PLC process (scanning), the agent (inbox, events, presence, cycles), link watch."""
        self.plc.setup()
        self._on_inputs(*self.plc.perceived())     # the agent starts with its PLC's inputs perceived
        self.plc.arm()                             # watched from before anyone can see the station
        programs = [self._program]
        if self._predicates:
            self.bridge.register(self.agent, self._predicates)
            programs.append(encapsulation_program(self._predicates))
        self.mind.setup()
        self.host.setup(*programs)
        self.bus.watch_link(f"station {self.name}")
        self.host.start()
        return self

    @property
    def runner(self):
        return self.host.runner

    def shutdown(self) -> None:
        """Stop the agent (its presence goes), then the PLC (it drives its outputs safe and exits)."""
        self.mind.shutdown()
        self.host.shutdown()
        self.plc.shutdown()
        self.geometry.close()


def program_path(config: StationConfig, override: Path | None = None) -> Path:
    """The agent program of a station: `override`, else the config's (default agents/NAME.asl)."""
    return override if override is not None else config.program
