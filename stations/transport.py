"""The Zenoh transport of the interpreter: agents in different processes talk as agents in one process do.

A message to agent NAME is an `AgentMessage/1` on `cell/<c>/agent/NAME/inbox` (BLOCK traffic: never
dropped), its content the AgentSpeak text of the term (`to_str`, read back with `parse_term`: the
same term, variables renamed). Who can be reached is who is alive: the presence tokens of role
`station`. A `.send` to a name without a token fails the sending formula at once with UnknownAgent
(the interpreter reports "cannot send to NAME: unknown agent", as Jason's receiver-not-found), so a
goal never waits on an answer that cannot come.

Order: one sender's messages to one receiver arrive in the order sent (one publisher per inbox key,
Zenoh keeps the order on a link). A process must declare its inbox subscriber (`setup`) before its
presence token: then a peer that sees the token reaches the inbox.
"""

from __future__ import annotations

import logging
from collections.abc import Callable

import zenoh

from bus import codec, keys
from bus.errors import DecodeError
from bus.messages import AgentMessage
from bus.presence import PresenceWatch
from bus.session import Bus
from stations.agentspeak.errors import AslError, UnknownAgent
from stations.agentspeak.parser import parse_term
from stations.agentspeak.terms import Term, to_str
from stations.agentspeak.transport import Message

log = logging.getLogger(__name__)

ROLE = "station"
"""The presence role of a process that hosts an agent."""


def to_wire(message: Message) -> AgentMessage:
    """The bus message of an interpreter message (content as AgentSpeak text)."""
    return AgentMessage(message.performative, message.sender, message.receiver, content_text(message.content),
                        message.msg_id, message.in_reply_to or "")


def from_wire(message: AgentMessage, file: str = "<message>") -> Message:
    """The interpreter message of a bus message; AslSyntaxError when its content does not parse."""
    return Message(message.performative, message.sender, message.receiver, parse_term(message.content, file),
                   message.msg_id, message.in_reply_to or None)


def content_text(content: Term) -> str:
    """A message content as text: a term as Jason writes it (a string quoted, a list `[a,b]`, a plan `{...}`)."""
    return to_str(content)


class ZenohTransport:
    """The interpreter's Transport over Zenoh, for the agent `name`; `deliver` gets every message for it.

    `deliver` is called on Zenoh's network thread (keep it short: append to the agent's mailbox and
    wake its loop). Messages to `name` itself are delivered directly, without the bus.
    """

    def __init__(self, bus: Bus, name: str, presence: PresenceWatch,
                 deliver: Callable[[Message], None]) -> None:
        self._bus = bus
        self.name = name
        self._presence = presence
        self._deliver = deliver
        self._sub: zenoh.Subscriber | None = None
        self.sent = 0
        self.received = 0
        self.rejected = 0
        """Messages on the inbox that did not decode or parse (logged, never fatal)."""

    def setup(self) -> ZenohTransport:
        """Subscribe to this agent's inbox (before the process declares its presence)."""
        self._sub = self._bus.session.declare_subscriber(keys.agent_inbox(self._bus.cell, self.name), self._on_sample)
        return self

    def send(self, message: Message) -> None:
        """Publish `message` to its receiver's inbox; UnknownAgent when no station of that name is alive."""
        receiver = message.receiver
        if receiver == self.name:
            self.sent += 1
            self._deliver(message)
            return
        if not self.alive(receiver):
            raise UnknownAgent(receiver)
        self._bus.put(keys.agent_inbox(self._bus.cell, receiver), to_wire(message))
        self.sent += 1

    def alive(self, name: str) -> bool:
        """Whether an agent called `name` is alive in the cell (its presence token, role station)."""
        return name == self.name or (ROLE, name) in self._presence.present()

    def names(self) -> list[str]:
        """The agents alive now (this one included), sorted: the receivers of `.broadcast`."""
        found = {name for role, name in self._presence.present() if role == ROLE}
        found.add(self.name)
        return sorted(found)

    def _on_sample(self, sample: zenoh.Sample) -> None:
        key = str(sample.key_expr)
        try:
            env = codec.decode(key, sample.payload.to_bytes(), str(sample.encoding))
            if not isinstance(env.message, AgentMessage):
                raise DecodeError(key, env.type_name, "expected an AgentMessage")
            message = from_wire(env.message, f"<message {env.message.msg_id} from {env.message.sender}>")
        except (DecodeError, AslError) as exc:
            self.rejected += 1
            log.warning("%s: message dropped: %s", self.name, exc)
            return
        self.received += 1
        self._deliver(message)

    def close(self) -> None:
        """Stop receiving."""
        if self._sub is not None:
            try:
                self._sub.undeclare()
            except zenoh.ZError:
                pass
            self._sub = None
