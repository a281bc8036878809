"""An agent on the bus: its Zenoh transport, its events publisher, its presence and the loop that runs it.

`AgentHost(bus, agent, clock).setup()` subscribes to the agent's inbox, starts publishing its mind's
changes, declares the presence token (role `station`) — in that order, so that whoever sees the token
reaches the inbox — and starts the agent's loop. A station adds its PLC to this; a test can host a
bare agent with it.
"""

from __future__ import annotations

import logging
from collections.abc import Callable

import zenoh

from bus.presence import PresenceWatch, declare_presence
from bus.session import Bus
from stations.agentspeak.agent import Agent
from stations.agentspeak.plans import CompiledProgram
from stations.agentspeak.transport import Message
from stations.clock import Clock
from stations.events import publish_events
from stations.outbox import Outbox
from stations.runner import AgentRunner
from stations.transport import ROLE, ZenohTransport

log = logging.getLogger(__name__)


class AgentHost:
    """Hosts `agent` (built without a program, so that its initial beliefs are published too) on `bus`.

    `on_cycle` runs on the agent's thread before every cycle and at least every idle tick (the PLC's
    heartbeat); `on_stop` is called there when the loop ends (`.stopMAS`, or a failure of the loop).
    """

    def __init__(self, bus: Bus, agent: Agent, clock: Clock, *, presence: PresenceWatch | None = None,
                 idle_tick_s: float = 0.25, on_cycle: Callable[[], None] | None = None,
                 on_stop: Callable[[], None] | None = None) -> None:
        self.bus = bus
        self.agent = agent
        self.clock = clock
        self._own_presence = presence is None
        self.presence = presence if presence is not None else PresenceWatch(bus.session, bus.cell)
        self.runner = AgentRunner(agent, clock, idle_tick_s=idle_tick_s, on_cycle=on_cycle, on_stop=on_stop)
        self.transport = ZenohTransport(bus, agent.name, self.presence, self._deliver)
        self.outbox = Outbox(bus.put, f"{agent.name}-events")
        self._token: zenoh.LivelinessToken | None = None

    def _deliver(self, message: Message) -> None:
        self.agent.deliver(message)
        self.runner.wake()

    def setup(self, *programs: CompiledProgram) -> AgentHost:
        """Connect the agent to the bus, load `programs` (their initial beliefs are published), declare
        its presence; the agent does not run yet."""
        if self._own_presence:
            self.presence.setup()
        self.transport.setup()
        self.agent.transport = self.transport
        self.outbox.setup()
        publish_events(self.agent, self.outbox, self.bus.cell)
        for program in programs:
            self.agent.load(program)
        self._token = declare_presence(self.bus.session, self.bus.cell, ROLE, self.agent.name)
        return self

    def start(self) -> None:
        """Start the agent's reasoning cycles."""
        self.runner.setup()

    def shutdown(self) -> None:
        """Stop the agent, withdraw its presence, stop receiving and send what is queued."""
        self.runner.shutdown()
        if self._token is not None:
            try:
                self._token.undeclare()
            except zenoh.ZError:
                pass
            self._token = None
        self.transport.close()
        self.outbox.shutdown()
        if self._own_presence:
            self.presence.shutdown()
