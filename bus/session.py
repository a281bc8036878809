"""Opening a Zenoh session with clear errors, and a typed publishing helper that stamps every message."""

from __future__ import annotations

import json
import logging
import re
import socket
import threading
import time
from collections.abc import Callable
from typing import Any

import zenoh

from bus import codec
from bus.config import BusOptions, build_config, endpoints_of
from bus.errors import BusConnectError, BusError, BusListenError, BusRejectedError, zenoh_text

log = logging.getLogger(__name__)


def open_session(options: BusOptions, mode: str | None = None) -> zenoh.Session:
    """Open a session (mode default: options.mode); failures raise BusConnectError, BusRejectedError or
    BusListenError, each saying which of the three it is."""
    return open_config(build_config(options, mode=mode))


def open_config(conf: zenoh.Config) -> zenoh.Session:
    """zenoh.open(conf), with a ZError turned into the BusError that names what failed."""
    try:
        return zenoh.open(conf)
    except zenoh.ZError as exc:
        raise session_error(conf, str(exc)) from None


def session_error(conf: zenoh.Config, text: str) -> BusError:
    """The error to show for a session that did not open: a listen failure, a rejection, or no router."""
    text = zenoh_text(text)
    m = _LISTEN_FAILED.search(text)
    if m:
        return BusListenError(m["endpoint"], _listen_reason(m["detail"]))
    connect = endpoints_of(conf, "connect/endpoints")
    # Zenoh says "Unable to connect" both when nothing listens and when the router refused the
    # handshake (a wrong usrpwd login): something accepting TCP at the address tells them apart.
    if any(_accepts_tcp(e) for e in connect):
        user = _config_value(conf, "transport/auth/usrpwd/user")
        return BusRejectedError(connect, user if isinstance(user, str) and user else None)
    if text.startswith("Unable to connect to any of"):
        text = "no router answers"
    return BusConnectError(connect, text)


def open_session_or_router(options: BusOptions) -> tuple[zenoh.Session, bool]:
    """Open a client session; when no router answers at the *default* endpoint, become the router there.

    Lets a newcomer run a server (`geobdi geometry`) in one terminal and clients in another without
    starting `geobdi router` first. Returns (session, embedded). Explicit --connect or a config file
    never fall back: a wrong address stays an error.
    """
    try:
        return open_session(options), False
    except BusConnectError:
        if options.connect or options.zenoh_config is not None or options.mode != "client":
            raise
    import os

    from bus.config import DEFAULT_ENDPOINT, ENDPOINT_ENV, router_config

    endpoint = os.environ.get(ENDPOINT_ENV, DEFAULT_ENDPOINT)
    try:
        session = zenoh.open(router_config([endpoint], options))
    except zenoh.ZError as exc:
        raise BusConnectError((endpoint,), f"no router answers and this process cannot listen there either: "
                                           f"{zenoh_text(str(exc))}") from None
    log.info("no router at %s: this process is the cell's router there", endpoint)
    return session, True


class Bus:
    """One process's view of the bus: a session, its cell, and stamped, sequenced typed puts."""

    def __init__(self, session: zenoh.Session, cell: str,
                 clock_ns: Callable[[], int] = time.time_ns) -> None:
        self.session = session
        self.cell = cell
        self._clock_ns = clock_ns
        self._publishers: dict[tuple[str, str], zenoh.Publisher] = {}
        self._seq: dict[str, int] = {}
        self._lock = threading.Lock()

    def publisher(self, key: str, msg_type: type, *, reliable: bool = True) -> zenoh.Publisher:
        """The (cached) publisher for `key` with the encoding of `msg_type`.

        `reliable` selects CongestionControl.BLOCK: the default DROP loses samples under load.
        """
        encoding = codec.encoding_of(msg_type)
        with self._lock:
            pub = self._publishers.get((key, encoding))
            if pub is None:
                cc = zenoh.CongestionControl.BLOCK if reliable else zenoh.CongestionControl.DROP
                pub = self.session.declare_publisher(key, encoding=zenoh.Encoding(encoding),
                                                     congestion_control=cc)
                self._publishers[(key, encoding)] = pub
        return pub

    def next_seq(self, key: str) -> int:
        """The next sequence number on `key` (1, 2, ...)."""
        with self._lock:
            n = self._seq.get(key, 0) + 1
            self._seq[key] = n
            return n

    def encode(self, key: str, msg: Any) -> bytes:
        """The payload of `msg` stamped with this process's clock and the key's next sequence number."""
        return codec.encode(msg, stamp_ns=self._clock_ns(), seq=self.next_seq(key))

    def put(self, key: str, msg: Any, *, reliable: bool = True) -> None:
        """Publish a typed message on `key`."""
        self.publisher(key, type(msg), reliable=reliable).put(self.encode(key, msg))

    def close(self) -> None:
        """Undeclare the publishers (the session is closed by whoever opened it)."""
        with self._lock:
            pubs = list(self._publishers.values())
            self._publishers.clear()
        for pub in pubs:
            try:
                pub.undeclare()
            except zenoh.ZError:
                pass


def sample_encoding(sample: zenoh.Sample) -> str:
    """The encoding of a received sample as text."""
    return str(sample.encoding)


_LISTEN_FAILED = re.compile(r"Can not create a new (?:\w+ )?listener bound to (?P<endpoint>\S+?):? (?P<detail>.*)$")


def _listen_reason(detail: str) -> str:
    """`[127.0.0.1:7447: Address already in use (os error 98)]` -> `address already in use`."""
    detail = re.sub(r"\s*\(os error \d+\)", "", detail.strip().strip("[]")).strip()
    if ": " in detail:
        detail = detail.rsplit(": ", 1)[1]
    return detail[:1].lower() + detail[1:] if detail else "refused"


def _accepts_tcp(endpoint: str, timeout_s: float = 0.5) -> bool:
    proto, _, address = endpoint.partition("/")
    if proto not in ("tcp", "tls", "ws"):
        return False
    host, _, port = address.split("?", 1)[0].split("#", 1)[0].rpartition(":")
    if not port.isdigit() or not host:
        return False
    try:
        with socket.create_connection((host.strip("[]"), int(port)), timeout=timeout_s):
            return True
    except OSError:
        return False


def _config_value(conf: zenoh.Config, key: str) -> Any:
    try:
        return json.loads(conf.get_json(key))
    except Exception:
        return None
