"""The agent's actions on its PLC: `setOutput(Tag, Value)`, `command(Device, Command)` and `resetPlc`.

A command may carry constants: `command(toolChanger, lock(gr3))`.

Each returns the PLC's Future, so the intention waits for the scan (or the device) and every other
intention goes on; a refusal fails the action with the PLC's message, e.g. `PLC k1: interlock
noDropInAir refuses gripperClose = false (partInGripper and not overFixture)`.
"""

from __future__ import annotations

from collections.abc import Callable
from concurrent.futures import Future
from typing import Any

from stations.agentspeak.terms import Struct, to_str

ACTIONS = ("setOutput/2", "command/2", "resetPlc/0")


class NotAPlcAction(Exception):
    """The action is none of the PLC's (the station's environment tries its other actions)."""


def _name(t: object) -> str | None:
    return t.functor if type(t) is Struct and not t.args else (t if isinstance(t, str) else None)


def _command(t: object) -> tuple[str | None, tuple[str, ...]]:
    """`close` -> ("close", ()); `lock(gr3)` -> ("lock", ("gr3",)): the arguments as the text of constants."""
    if type(t) is Struct and t.args:
        if not all(type(a) is Struct and not a.args for a in t.args):
            return None, ()
        return t.functor, tuple(a.functor for a in t.args)
    return _name(t), ()


def _value(t: object) -> object:
    if type(t) is Struct and not t.args and t.functor in ("true", "false", "on", "off"):
        return t.functor in ("true", "on")
    return t


def execute(plc: Any, action: Struct, wake: Callable[..., None] | None = None) -> Future:
    """Carry out a PLC action; NotAPlcAction when `action` is not one (ValueError for bad arguments)."""
    f, args = action.functor, action.args
    if f == "setOutput" and len(args) == 2:
        tag = _name(args[0])
        if tag is None:
            raise ValueError(f"setOutput: the tag must be a name, got {to_str(args[0])}")
        fut = plc.set_output(tag, _value(args[1]))
    elif f == "command" and len(args) == 2:
        device, (command, cargs) = _name(args[0]), _command(args[1])
        if device is None or command is None:
            raise ValueError(f"command: the device must be a name and the command a name or name(Args), "
                             f"got {to_str(action)}")
        fut = plc.command(device, command, cargs)
    elif f == "resetPlc" and not args:
        fut = plc.reset()
    else:
        raise NotAPlcAction(to_str(action))
    if wake is not None:
        fut.add_done_callback(wake)
    return fut
