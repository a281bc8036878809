"""Messages between agents and the transport seam (in-process here; Zenoh in the stations issue)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

from stations.agentspeak.errors import UnknownAgent
from stations.agentspeak.terms import Term

PERFORMATIVES = ("tell", "untell", "achieve", "unachieve", "askOne", "askAll", "tellHow",
                 "untellHow", "askHow")


@dataclass(frozen=True, slots=True)
class Message:
    """One KQML-style message; ``content`` is a term (a plan's text for tellHow)."""

    performative: str
    sender: str
    receiver: str
    content: Term
    msg_id: str
    in_reply_to: str | None = None


class Transport(Protocol):
    """What an agent needs to talk: send one message, know who is there."""

    def send(self, message: Message) -> None:
        """Deliver (or queue for delivery) ``message``; UnknownAgent if the receiver is unknown."""

    def names(self) -> list[str]:
        """Names of the agents reachable, in a stable order (for .broadcast)."""


class InProcessTransport:
    """Direct delivery into the receiver's mailbox, for agents living in one process."""

    def __init__(self) -> None:
        self._boxes: dict[str, Callable[[Message], None]] = {}
        self.sent = 0

    def register(self, name: str, deliver: Callable[[Message], None]) -> None:
        self._boxes[name] = deliver

    def unregister(self, name: str) -> None:
        self._boxes.pop(name, None)

    def send(self, message: Message) -> None:
        box = self._boxes.get(message.receiver)
        if box is None:
            raise UnknownAgent(message.receiver)
        self.sent += 1
        box(message)

    def names(self) -> list[str]:
        return list(self._boxes)
