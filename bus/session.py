"""Opening a Zenoh session with clear errors, and a typed publishing helper that stamps every message."""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from typing import Any

import zenoh

from bus import codec
from bus.config import BusOptions, build_config
from bus.errors import BusConnectError

log = logging.getLogger(__name__)


def open_session(options: BusOptions, mode: str | None = None) -> zenoh.Session:
    """Open a session (mode default: options.mode); a client with no reachable router raises BusConnectError."""
    conf = build_config(options, mode=mode)
    try:
        return zenoh.open(conf)
    except zenoh.ZError as exc:
        raise BusConnectError(options.connect or _configured_endpoints(conf), _short(str(exc))) from None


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
                                           f"{_short(str(exc))}") from None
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


def _configured_endpoints(conf: zenoh.Config) -> tuple[str, ...]:
    try:
        import json
        return tuple(json.loads(conf.get_json("connect/endpoints")))
    except Exception:
        return ()


def _short(text: str) -> str:
    # zenoh appends the Rust source location; the user does not need it.
    return text.split(" at /", 1)[0].strip()
