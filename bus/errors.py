"""The project's root exception and the errors of the bus layer, each building its message from its fields.

GeobdiError and ConfigError live here, in the lowest layer, because every package (bus, stations,
geometry_server and the geobdi CLI) derives its errors from them and the lower layers must not import
the CLI; `geobdi.errors` re-exports both.
"""

from __future__ import annotations

import re


class GeobdiError(Exception):
    """Root of every error geobdi raises on purpose; its message is meant for the user."""


class ConfigError(GeobdiError):
    """A configuration value is missing or wrong; names the file and the key path."""

    def __init__(self, path: str, key: str, problem: str) -> None:
        self.path = path
        self.key = key
        self.problem = problem
        where = f"{path}: {key}" if key else path
        super().__init__(f"{where}: {problem}")


# Zenoh appends the Rust source location to its messages (" at /root/.cargo/.../tcp.rs:61."), sometimes
# several times, and wraps config errors in `Json5Err(Message { msg: "...", location: ... })`.
_RUST_LOCATION = re.compile(r"\s+at\s+/\S+?\.rs:\d+\.?")
_JSON5_WRAPPER = re.compile(r'^Json5Err\(Message \{ msg: "(?P<msg>.*?)", location: .*$', re.S)


def zenoh_text(text: str) -> str:
    """A Zenoh error message as a user should read it: no Rust source paths, no Rust debug wrappers."""
    text = _RUST_LOCATION.sub("", str(text))
    m = _JSON5_WRAPPER.match(text.strip())
    if m:
        text = m["msg"]
    return " ".join(text.split())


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


class BusListenError(BusError):
    """This process could not listen on an endpoint (address in use, not an address of this host, ...)."""

    def __init__(self, endpoint: str, reason: str) -> None:
        self.endpoint = endpoint
        self.reason = reason
        super().__init__(f"cannot listen on {endpoint}: {reason}")


class BusRejectedError(BusError):
    """Something accepts connections at the endpoints but opened no Zenoh session: a rejected login."""

    def __init__(self, endpoints: tuple[str, ...], user: str | None) -> None:
        self.endpoints = endpoints
        self.user = user
        where = ", ".join(endpoints)
        if user:
            text = (f"the router at {where} rejected the login of user {user!r}: wrong user or password? "
                    f"(transport/auth/usrpwd in the --zenoh-config)")
        else:
            text = (f"{where} accepts connections but opens no Zenoh session: the router there may require "
                    f"a login (transport/auth/usrpwd in a --zenoh-config), or it is not a Zenoh router")
        super().__init__(text)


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
