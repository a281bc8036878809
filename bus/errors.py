"""Errors of the bus layer, each building its message from its fields."""

from __future__ import annotations

from geobdi.errors import GeobdiError


class BusError(GeobdiError):
    """Something went wrong on the bus."""


class BusConfigError(BusError):
    """The bus flags or the Zenoh config file are not usable."""


class BusConnectError(BusError):
    """No router or peer answered at the given endpoints."""

    def __init__(self, endpoints: tuple[str, ...], detail: str) -> None:
        self.endpoints = endpoints
        self.detail = detail
        where = ", ".join(endpoints) or "(no endpoint)"
        super().__init__(f"cannot reach the bus at {where}: {detail} (is `geobdi router` running there?)")


class BusTimeout(BusError):
    """A wait on the bus ran past its deadline."""

    def __init__(self, what: str, timeout_s: float) -> None:
        self.what = what
        self.timeout_s = timeout_s
        super().__init__(f"timed out after {timeout_s:g} s waiting for {what}")


class DecodeError(BusError):
    """A payload on a key does not decode as the message type its encoding names."""

    def __init__(self, key: str, type_name: str, problem: str) -> None:
        self.key = key
        self.type_name = type_name
        self.problem = problem
        super().__init__(f"{key}: payload of type {type_name or '(none)'} does not decode: {problem}")


class PayloadTooLarge(BusError):
    """A message is larger than the bus carries (bus.codec.MAX_PAYLOAD_BYTES); it was not sent."""

    def __init__(self, key: str, size_bytes: int, limit_bytes: int) -> None:
        self.key = key
        self.size_bytes = size_bytes
        self.limit_bytes = limit_bytes
        super().__init__(f"{key}: a payload of {size_bytes} bytes is larger than the bus carries "
                         f"({limit_bytes} bytes); not sent")
