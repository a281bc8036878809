"""What a PLC refuses or reports; each error builds its message from its fields."""

from __future__ import annotations

from bus.errors import GeobdiError


class PlcError(GeobdiError):
    """A request to a PLC failed."""


class UnknownTag(PlcError):
    """The tag is not in the station's I/O image."""

    def __init__(self, station: str, tag: str, known: tuple[str, ...]) -> None:
        self.station = station
        self.tag = tag
        super().__init__(f"PLC {station}: no tag {tag!r} (tags: {', '.join(known) or 'none'})")


class BadTagValue(PlcError):
    """A value that the tag cannot take (wrong type, an input written, out of range)."""

    def __init__(self, station: str, tag: str, problem: str) -> None:
        self.station = station
        self.tag = tag
        self.problem = problem
        super().__init__(f"PLC {station}: tag {tag}: {problem}")


class UnknownDevice(PlcError):
    """No device of that name, or it has no such command."""

    def __init__(self, station: str, what: str, known: tuple[str, ...]) -> None:
        self.station = station
        self.what = what
        super().__init__(f"PLC {station}: no {what} (known: {', '.join(known) or 'none'})")


class BadCommand(PlcError):
    """A device command with arguments the device cannot take (or that make no sense now)."""

    def __init__(self, station: str, device: str, command: str, problem: str) -> None:
        self.station = station
        self.device = device
        self.command = command
        self.problem = problem
        super().__init__(f"PLC {station}: {device} cannot {command}: {problem}")


class InterlockRefused(PlcError):
    """An interlock refused an output, whatever the agent asked."""

    def __init__(self, station: str, interlock: str, tag: str, value: object, condition: str) -> None:
        self.station = station
        self.interlock = interlock
        self.tag = tag
        self.value = value
        self.condition = condition
        super().__init__(f"PLC {station}: interlock {interlock} refuses {tag} = {_show(value)} ({condition})")


class DeviceFault(PlcError):
    """The device reported a fault while it carried out a command."""

    def __init__(self, station: str, device: str, command: str, signal: str) -> None:
        self.station = station
        self.device = device
        self.command = command
        self.signal = signal
        super().__init__(f"PLC {station}: device {device} reports a fault ({signal}) during {command}")


class DeviceTimeout(PlcError):
    """The device did not report done within its time-out (simulated time)."""

    def __init__(self, station: str, device: str, command: str, timeout_ms: float) -> None:
        self.station = station
        self.device = device
        self.command = command
        self.timeout_ms = timeout_ms
        super().__init__(f"PLC {station}: device {device} did not report {command} done within "
                         f"{timeout_ms:g} ms")


class CommandAborted(PlcError):
    """A command that was still running was replaced by another, or stopped by the watchdog."""

    def __init__(self, station: str, device: str, command: str, why: str) -> None:
        self.station = station
        self.device = device
        self.command = command
        self.why = why
        super().__init__(f"PLC {station}: {device} {command} aborted: {why}")


class WatchdogTripped(PlcError):
    """The watchdog has tripped: the outputs are safe and refuse changes until a reset."""

    def __init__(self, station: str, reason: str) -> None:
        self.station = station
        self.reason = reason
        super().__init__(f"PLC {station} is tripped ({reason}): outputs held safe until resetPlc")


def _show(value: object) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    return f"{value:g}" if isinstance(value, float) else str(value)
