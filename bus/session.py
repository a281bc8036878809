"""Opening a Zenoh session with clear errors, a typed publishing helper that stamps every message, and
the watch on a session's link to its router that makes every loss of the bus loud."""

from __future__ import annotations

import json
import logging
import re
import socket
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import zenoh

from bus import codec, keys
from bus.config import BusOptions, build_config, endpoints_of
from bus.errors import BusConnectError, BusError, BusListenError, BusRejectedError, PayloadTooLarge, zenoh_text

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
                 clock_ns: Callable[[], int] = time.time_ns, mode: str = "client") -> None:
        self.session = session
        self.cell = cell
        self.mode = mode          # the session's Zenoh mode: a peer learns routes later than a client
        self._clock_ns = clock_ns
        self._publishers: dict[tuple[str, str], zenoh.Publisher] = {}
        self._seq: dict[str, int] = {}
        self._lock = threading.Lock()
        self.source = session_source(session)
        self._link: LinkWatch | None = None

    def publisher(self, key: str, msg_type: type, *, reliable: bool | None = None) -> zenoh.Publisher:
        """The (cached) publisher for `key` with the encoding of `msg_type`.

        `reliable` selects CongestionControl.BLOCK (True) or DROP (False); by default the key's traffic
        class (bus.keys.traffic) decides.
        """
        if reliable is None:
            reliable = keys.traffic(key) is keys.Traffic.BLOCK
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
        """The payload of `msg` stamped with this process's clock, the key's next sequence number and the
        session's source id; PayloadTooLarge above codec.MAX_PAYLOAD_BYTES (nothing is sent)."""
        n = self.next_seq(key)
        payload = codec.encode(msg, stamp_ns=self._clock_ns(), seq=n, source=self.source)
        if len(payload) > codec.MAX_PAYLOAD_BYTES:
            with self._lock:  # give the number back, so a refused message leaves no hole in the sequence
                if self._seq.get(key) == n:
                    self._seq[key] = n - 1
            raise PayloadTooLarge(key, len(payload), codec.MAX_PAYLOAD_BYTES)
        return payload

    def put(self, key: str, msg: Any, *, reliable: bool | None = None) -> None:
        """Publish a typed message on `key`."""
        self.publisher(key, type(msg), reliable=reliable).put(self.encode(key, msg))

    def close(self) -> None:
        """Stop the link watch and undeclare the publishers (the session is closed by whoever opened it)."""
        with self._lock:
            pubs = list(self._publishers.values())
            self._publishers.clear()
            link, self._link = self._link, None
        if link is not None:
            link.shutdown()
        for pub in pubs:
            try:
                pub.undeclare()
            except zenoh.ZError:
                pass


    def watch_link(self, name: str, **kwargs: Any) -> LinkWatch:
        """The (one) LinkWatch of this bus's session, started on first call; `name` appears in its log lines."""
        with self._lock:
            if self._link is None:
                self._link = LinkWatch(self.session, name, **kwargs).setup()
            return self._link


def session_source(session: zenoh.Session) -> int:
    """The `_src` of a session's messages: its Zenoh id as a number (63 bits, so msgpack packs it as an int)."""
    try:
        return int(str(session.zid()), 16) & ((1 << 63) - 1)
    except (ValueError, AttributeError, zenoh.ZError):
        return 0


@dataclass(frozen=True, slots=True)
class LinkGap:
    """A time during which a session had no router: from the loss to the reconnection (0 while still lost)."""

    start_ns: int
    end_ns: int = 0

    @property
    def duration_s(self) -> float:
        """Seconds without a router (so far, while still lost: then end_ns is 0 and this is 0)."""
        return max(0, self.end_ns - self.start_ns) / 1e9


class LinkWatch:
    """Watches whether a session is connected to a router; logs each loss and reconnection in one line.

    Zenoh reconnects a client by itself and re-declares its subscribers and queryables, but says
    nothing: whatever was published meanwhile is lost to this session without a trace. A thread
    polls `session.info.routers_zid()` (about 1 us a call) every `period_s`, logs
    `<name>: lost the router at <UTC time>` and `<name>: reconnected to the router at <UTC time>
    after <s> s`, keeps the gaps, and calls `on_lost(gap)` / `on_back(gap)`. A session that is a
    router itself, or a peer that never had a router, is never reported lost.
    """

    def __init__(self, session: zenoh.Session, name: str, *, period_s: float = 0.1,
                 on_lost: Callable[[LinkGap], None] | None = None,
                 on_back: Callable[[LinkGap], None] | None = None,
                 clock_ns: Callable[[], int] = time.time_ns) -> None:
        if not period_s > 0:
            raise ValueError(f"LinkWatch period_s must be > 0, got {period_s!r}")
        self._session = session
        self.name = name
        self._period_s = period_s
        self._on_lost = on_lost
        self._on_back = on_back
        self._clock_ns = clock_ns
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._lock = threading.Lock()
        self._gaps: list[LinkGap] = []
        self._had_router = False

    def setup(self) -> LinkWatch:
        """Take the current state and start watching."""
        self._had_router = self._connected()
        self._thread = threading.Thread(target=self._loop, name=f"link-watch-{self.name}", daemon=True)
        self._thread.start()
        return self

    @property
    def connected(self) -> bool:
        """True unless the router is lost right now."""
        with self._lock:
            return not self._gaps or self._gaps[-1].end_ns != 0

    def gaps(self) -> list[LinkGap]:
        """Every loss so far, oldest first (the last has end_ns 0 while it lasts)."""
        with self._lock:
            return list(self._gaps)

    def _connected(self) -> bool:
        try:
            return bool(self._session.info.routers_zid())
        except zenoh.ZError:  # the session is closing
            return False

    def _loop(self) -> None:
        while not self._stop.wait(self._period_s):
            self.poll()

    def poll(self) -> None:
        """Look once (the thread does it every period_s; tests may call it directly)."""
        if self._stop.is_set():
            return
        up = self._connected()
        if up and not self._had_router:
            self._had_router = True  # a first connection (a peer that found its router late): not a gap
        with self._lock:
            lost = bool(self._gaps) and self._gaps[-1].end_ns == 0
            if up == (not lost) or (not up and not self._had_router):
                return
            now = self._clock_ns()
            if not up:
                gap = LinkGap(now)
                self._gaps.append(gap)
            else:
                gap = self._gaps[-1] = LinkGap(self._gaps[-1].start_ns, now)
        if self._stop.is_set():
            return
        if not up:
            log.warning("%s: lost the router at %s", self.name, utc_text(gap.start_ns))
            callback = self._on_lost
        else:
            log.warning("%s: reconnected to the router at %s after %.1f s", self.name, utc_text(gap.end_ns),
                        gap.duration_s)
            callback = self._on_back
        if callback is not None:
            try:
                callback(gap)
            except Exception:  # a watcher's callback must not stop the watch
                log.exception("%s: link callback failed", self.name)

    def shutdown(self) -> None:
        """Stop watching (before the session closes, so closing is not reported as a loss)."""
        self._stop.set()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout=2)
        self._thread = None


def utc_text(t_ns: int) -> str:
    """`2026-12-16T16:40:01.123Z` for a time in ns since the epoch."""
    secs, rest = divmod(t_ns, 1_000_000_000)
    return time.strftime("%Y-%m-%dT%H:%M:%S", time.gmtime(secs)) + f".{rest // 1_000_000:03d}Z"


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
