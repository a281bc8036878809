"""The recorder: every sample of a cell (data keys and presence) written to an MCAP file.

One MCAP channel per (key, Zenoh encoding, sample kind); message encoding `msgpack` with a
`jsonschema` schema per message type; log_time is the receive time, publish_time the sender's
`_ns` stamp. Chunks are zstd-compressed and flushed at least every `flush_period_s`, so a killed
recorder loses at most that much. A payload that does not decode is recorded raw on a channel
marked `raw=true`, counted, and never stops the recorder.
"""

from __future__ import annotations

import json
import logging
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import BinaryIO

import msgpack
import zenoh
from mcap.writer import CompressionType

from bus import codec, keys
from bus.errors import BusConfigError
from bus.mcapwriter import FastWriter
from bus.presence import declare_presence

log = logging.getLogger(__name__)

PROFILE = "geobdi"
SCHEMA_ENCODING = "jsonschema"
MSGPACK = "msgpack"


@dataclass(frozen=True, slots=True)
class RecorderOptions:
    """What to record and how often to make it durable."""

    key_exprs: tuple[str, ...] = ()          # default: cell/<c>/** and the presence keys
    flush_period_s: float = 1.0
    chunk_size_bytes: int = 4 * 1024 * 1024
    name: str = "recorder"


@dataclass(slots=True)
class RecorderStats:
    """Counts kept while recording."""

    messages: int = 0
    undecodable: int = 0
    channels: int = 0
    bytes: int = 0
    per_key: dict[str, int] = field(default_factory=dict)


class Recorder:
    """Subscribes to a cell and writes what it hears; `setup()` starts, `shutdown()` finishes the file."""

    def __init__(self, session: zenoh.Session, cell: str, out: Path, options: RecorderOptions = RecorderOptions(),
                 clock_ns: Callable[[], int] = time.time_ns) -> None:
        self._session = session
        self._cell = cell
        self._out = Path(out)
        self._options = options
        self._clock_ns = clock_ns
        self._lock = threading.Lock()
        self._stats = RecorderStats()
        self._routes: dict[tuple[str, str, bool], _Route] = {}
        self._schemas: dict[str, int] = {}
        self._stream: BinaryIO | None = None
        self._writer: FastWriter | None = None
        self._subs: list[zenoh.Subscriber] = []
        self._token: zenoh.LivelinessToken | None = None
        self._stop = threading.Event()
        self._flusher: threading.Thread | None = None
        self._finished = False

    @property
    def path(self) -> Path:
        """The file being written."""
        return self._out

    def setup(self) -> Recorder:
        """Open the file, subscribe, start the flusher, then declare presence (the readiness signal)."""
        self._out.parent.mkdir(parents=True, exist_ok=True)
        self._stream = open(self._out, "wb")
        self._writer = FastWriter(self._stream, chunk_size=self._options.chunk_size_bytes,
                                  compression=CompressionType.ZSTD)
        self._writer.start(profile=PROFILE, library="geobdi recorder")
        exprs = self._options.key_exprs or (keys.everything(self._cell),)
        for expr in exprs:
            try:
                self._subs.append(self._session.declare_subscriber(expr, self._on_sample))
            except zenoh.ZError as exc:
                raise BusConfigError(f"bad key expression {expr!r}: {exc}") from None
        if not self._options.key_exprs:
            # `**` does not match `@alive`: presence needs its own liveliness subscriber.
            self._subs.append(self._session.liveliness().declare_subscriber(
                keys.alive_all(self._cell), self._on_sample, history=True))
        self._flusher = threading.Thread(target=self._flush_loop, name="recorder-flush", daemon=True)
        self._flusher.start()
        self._token = declare_presence(self._session, self._cell, "recorder", self._options.name)
        return self

    def stats(self) -> RecorderStats:
        """A copy of the counts so far."""
        with self._lock:
            return RecorderStats(self._stats.messages, self._stats.undecodable, self._stats.channels,
                                 self._stats.bytes, dict(self._stats.per_key))

    def _on_sample(self, sample: zenoh.Sample) -> None:
        log_ns = self._clock_ns()
        key = str(sample.key_expr)
        data = sample.payload.to_bytes()
        encoding = str(sample.encoding)
        put = sample.kind == zenoh.SampleKind.PUT
        route = self._routes.get((key, encoding, put))
        if route is None:
            route = self._routes[(key, encoding, put)] = _Route(key, encoding, put)
        publish_ns, seq, raw = log_ns, 0, route.foreign
        if route.has_header:
            publish_ns, seq, raw = _header(data, log_ns)
        try:
            with self._lock:
                if self._writer is None or self._finished:
                    return
                channel = route.raw_channel if raw else route.channel
                if channel < 0:
                    channel = self._register(route, raw)
                self._writer.append_message(channel, log_ns, data, publish_ns, seq)
                st = self._stats
                st.messages += 1
                st.bytes += len(data)
                st.per_key[key] = st.per_key.get(key, 0) + 1
                if raw:
                    st.undecodable += 1
        except Exception:  # a recorder must survive anything a sample brings
            log.exception("could not record a sample on %s", key)

    def _register(self, route: _Route, raw: bool) -> int:
        """Register the MCAP channel (and schema) of a route on first use; called under the lock."""
        key, encoding = route.key, route.encoding
        kind = "put" if route.put else "delete"
        msgpack_channel = route.has_header and not raw
        schema_id = 0
        if msgpack_channel:
            schema_id = self._schemas.get(encoding, -1)
            if schema_id < 0:
                schema_id = self._writer.register_schema(route.schema_name, SCHEMA_ENCODING, _schema_bytes(encoding))
                self._schemas[encoding] = schema_id
        metadata = {"zenoh_encoding": encoding, "kind": kind, "raw": "true" if raw else "false"}
        if route.presence:
            metadata["presence"] = "true"
        channel = self._writer.register_channel(key, MSGPACK if msgpack_channel else "", schema_id, metadata)
        if raw:
            route.raw_channel = channel
            log.warning("%s: payload with encoding %r is not a msgpack message; recorded raw "
                        "(further ones on this key are only counted)", key, encoding)
        else:
            route.channel = channel
        self._stats.channels += 1
        return channel

    def _flush_loop(self) -> None:
        while not self._stop.wait(self._options.flush_period_s):
            self.flush()

    def flush(self) -> None:
        """Close the open chunk and push it to the file."""
        with self._lock:
            if self._writer is not None and not self._finished:
                self._writer.flush()

    def shutdown(self) -> RecorderStats:
        """Stop listening, finish the file (summary and index), and return the final counts."""
        self._stop.set()
        if self._token is not None:
            self._token.undeclare()
            self._token = None
        for sub in self._subs:
            try:
                sub.undeclare()
            except zenoh.ZError:
                pass
        self._subs.clear()
        if self._flusher is not None:
            self._flusher.join(timeout=5)
        with self._lock:
            if self._writer is not None and not self._finished:
                self._writer.finish()
                self._finished = True
            if self._stream is not None:
                self._stream.close()
                self._stream = None
        return self.stats()


class _Route:
    """What the recorder knows of one (key, encoding, kind): parsed once, channels registered on first use."""

    __slots__ = ("key", "encoding", "put", "presence", "has_header", "foreign", "schema_name", "channel",
                 "raw_channel")

    def __init__(self, key: str, encoding: str, put: bool) -> None:
        self.key = key
        self.encoding = encoding
        self.put = put
        self.presence = keys.parse_alive(key) is not None
        media, name, version = codec.parse_encoding(encoding)
        self.has_header = put and not self.presence and media == codec.MEDIA_TYPE
        self.foreign = put and not self.presence and media != codec.MEDIA_TYPE  # not msgpack: recorded raw
        self.schema_name = f"{name}/{version}"
        self.channel = -1
        self.raw_channel = -1


def _header(data: bytes, log_ns: int) -> tuple[int, int, bool]:
    """(publish_ns, seq, raw) of a msgpack payload; raw when it is not a msgpack message map."""
    try:
        body = msgpack.unpackb(data, raw=False, strict_map_key=False)
    except Exception:
        return log_ns, 0, True
    if not isinstance(body, dict):
        return log_ns, 0, True
    stamp, seq = body.get(codec.STAMP_FIELD), body.get(codec.SEQ_FIELD)
    publish = stamp if isinstance(stamp, int) and 0 < stamp < 1 << 64 else log_ns
    # MCAP's sequence field is 32 bits; the sender's counter wraps there (after ~12 h at 100k msgs/s).
    return publish, seq & 0xFFFFFFFF if isinstance(seq, int) and seq >= 0 else 0, False


def _schema_bytes(encoding: str) -> bytes:
    _, name, version = codec.parse_encoding(encoding)
    for mt in codec.registered_types():
        if mt.name == name and mt.version == version:
            return json.dumps(codec.json_schema(mt), sort_keys=True).encode()
    # An unknown type: still a msgpack map; say so and no more.
    return json.dumps({"title": f"{name}/{version}", "type": "object"}).encode()


def default_output(cell: str, directory: Path, now_s: float | None = None) -> Path:
    """`<directory>/<cell>-<UTC time>.mcap`."""
    stamp = time.strftime("%Y%m%dT%H%M%SZ", time.gmtime(now_s if now_s is not None else time.time()))
    return directory / f"{cell}-{stamp}.mcap"


def record_until(recorder: Recorder, stop: threading.Event,
                 on_tick: Callable[[RecorderStats], None] | None = None, tick_s: float = 0.25) -> RecorderStats:
    """Run a set-up recorder until `stop` is set, calling `on_tick` with the counts; then shut down."""
    try:
        while not stop.wait(tick_s):
            if on_tick:
                on_tick(recorder.stats())
    finally:
        stats = recorder.shutdown()
    return stats


__all__: Sequence[str] = ["Recorder", "RecorderOptions", "RecorderStats", "default_output", "record_until"]
