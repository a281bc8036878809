"""The recorder: every sample of a cell (data keys and presence) written to an MCAP file, every loss marked.

One MCAP channel per (key, Zenoh encoding, sample kind), presence put and delete sharing one
channel. Message encoding `msgpack` with a `jsonschema` schema per message type (the full schema
of every type of bus.messages); log_time is the receive time, publish_time the sender's `_ns`
stamp, sequence its `_seq`. Presence samples and DELETE samples, which carry no payload, are written
as `Presence/1` and `Deleted/1` messages. A payload that is not a msgpack map is recorded as is on a
channel marked `raw=true` (message encoding from its Zenoh encoding, no schema), counted, and never
stops the recorder. Chunks are zstd-compressed and flushed at least every `flush_period_s`, so a
killed recorder loses at most that much.

Losses are written too, as `BusLoss/1` messages on the channel `LOSS_TOPIC`: a `gap` when the
recorder's link to the router was lost and came back (bus.session.LinkWatch), and a `hole` whenever a
sender's `_seq` on a key jumps (messages sent that never arrived: dropped under congestion, lost with
a link). `geobdi log info` adds them up per key.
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

import zenoh
from mcap.writer import CompressionType

import bus.messages  # noqa: F401  (registers every message type, so channels carry their full schemas)
from bus import codec, keys
from bus.errors import BusConfigError
from bus.mcapwriter import FastWriter
from bus.messages import BusLoss, Deleted, Presence
from bus.presence import declare_presence
from bus.session import LinkGap, LinkWatch

log = logging.getLogger(__name__)

PROFILE = "geobdi"
SCHEMA_ENCODING = "jsonschema"
MSGPACK = "msgpack"
LOSS_TOPIC = "geobdi/recorder/loss"   # not a key of the cell: replay never republishes it
# What a non-msgpack payload's Zenoh media type says about its MCAP message encoding.
_RAW_ENCODINGS = {"application/json": "json", "text/json": "json", "application/cbor": "cbor",
                  "application/protobuf": "protobuf", "application/cdr": "cdr"}
RAW_ENCODING = "application/octet-stream"


@dataclass(frozen=True, slots=True)
class RecorderOptions:
    """What to record and how often to make it durable."""

    key_exprs: tuple[str, ...] = ()          # default: cell/<c>/** and the presence keys
    flush_period_s: float = 1.0
    chunk_size_bytes: int = 4 * 1024 * 1024
    name: str = "recorder"
    link_period_s: float = 0.1               # how often the link to the router is looked at


@dataclass(slots=True)
class RecorderStats:
    """Counts kept while recording."""

    messages: int = 0
    undecodable: int = 0
    channels: int = 0
    bytes: int = 0
    per_key: dict[str, int] = field(default_factory=dict)
    missed: int = 0                          # messages missing by _seq holes
    gaps: int = 0                            # times the router was lost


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
        self._last: dict[tuple[str, int], tuple[int, int]] = {}   # (key, source) -> (seq, log_ns) of the last
        self._loss_channel = -1
        self._presence_channels: dict[str, int] = {}
        self._loss_seq = 0
        self._stream: BinaryIO | None = None
        self._writer: FastWriter | None = None
        self._subs: list[zenoh.Subscriber] = []
        self._exprs: list[zenoh.KeyExpr] = []
        self._first_match: dict[str, int] = {}
        self._token: zenoh.LivelinessToken | None = None
        self._link: LinkWatch | None = None
        self._stop = threading.Event()
        self._flusher: threading.Thread | None = None
        self._finished = False

    @property
    def path(self) -> Path:
        """The file being written."""
        return self._out

    def setup(self) -> Recorder:
        """Open the file, subscribe, start the flusher and the link watch, then declare presence (readiness)."""
        self._out.parent.mkdir(parents=True, exist_ok=True)
        self._stream = open(self._out, "wb")
        self._writer = FastWriter(self._stream, chunk_size=self._options.chunk_size_bytes,
                                  compression=CompressionType.ZSTD)
        self._writer.start(profile=PROFILE, library="geobdi recorder")
        exprs = self._options.key_exprs or (keys.everything(self._cell),)
        for i, expr in enumerate(exprs):
            try:
                self._exprs.append(zenoh.KeyExpr(expr))
                self._subs.append(self._session.declare_subscriber(
                    expr, lambda sample, i=i: self._on_sample(sample, i)))
            except zenoh.ZError as exc:
                raise BusConfigError(f"bad key expression {expr!r}: {str(exc).split(' at /', 1)[0]}") from None
        if not self._options.key_exprs:
            # `**` does not match `@alive`: presence needs its own liveliness subscriber.
            self._subs.append(self._session.liveliness().declare_subscriber(
                keys.alive_all(self._cell), lambda sample: self._on_sample(sample, -1), history=True))
        self._flusher = threading.Thread(target=self._flush_loop, name="recorder-flush", daemon=True)
        self._flusher.start()
        self._link = LinkWatch(self._session, f"recorder {self._options.name}", period_s=self._options.link_period_s,
                               on_back=self._on_link_back, clock_ns=self._clock_ns).setup()
        self._token = declare_presence(self._session, self._cell, "recorder", self._options.name)
        return self

    def stats(self) -> RecorderStats:
        """A copy of the counts so far."""
        with self._lock:
            st = self._stats
            return RecorderStats(st.messages, st.undecodable, st.channels, st.bytes, dict(st.per_key),
                                 st.missed, st.gaps)

    def _duplicate(self, key: str, sub: int) -> bool:
        """True when an earlier subscription of overlapping `--keys` also receives this key (it records it)."""
        first = self._first_match.get(key)
        if first is None:
            k = zenoh.KeyExpr(key)
            first = next((i for i, e in enumerate(self._exprs) if e.intersects(k)), sub)
            self._first_match[key] = first
        return first != sub

    def _on_sample(self, sample: zenoh.Sample, sub: int) -> None:
        log_ns = self._clock_ns()
        key = str(sample.key_expr)
        if sub > 0 and self._duplicate(key, sub):
            return
        encoding = str(sample.encoding)
        put = sample.kind == zenoh.SampleKind.PUT
        route = self._routes.get((key, encoding, put))
        if route is None:
            route = self._routes[(key, encoding, put)] = _Route(key, encoding, put)
        publish_ns, seq, source, raw = log_ns, 0, 0, route.foreign
        if route.presence:
            role, name = _liveliness_names(key)
            data = codec.encode(Presence(role, name, put), stamp_ns=log_ns, seq=0)
        elif not put:
            data = codec.encode(Deleted(), stamp_ns=log_ns, seq=0)
        else:
            data = sample.payload.to_bytes()
            if route.has_header:
                header = codec.read_header(data)
                if header is None:
                    raw = True
                else:
                    publish_ns = header.stamp_ns if header.stamp_ns else log_ns
                    seq, source = header.seq, header.source
        try:
            with self._lock:
                if self._writer is None or self._finished:
                    return
                channel = route.raw_channel if raw else route.channel
                if channel < 0:
                    channel = self._register(route, raw)
                if seq > 0:
                    self._follow(key, source, seq, log_ns)
                # MCAP's sequence field is 32 bits; the sender's counter wraps there (after ~12 h at 100k msgs/s).
                self._writer.append_message(channel, log_ns, data, publish_ns, seq & 0xFFFFFFFF)
                st = self._stats
                st.messages += 1
                st.bytes += len(data)
                st.per_key[key] = st.per_key.get(key, 0) + 1
                if raw:
                    st.undecodable += 1
        except Exception:  # a recorder must survive anything a sample brings
            log.exception("could not record a sample on %s", key)

    def _follow(self, key: str, source: int, seq: int, log_ns: int) -> None:
        """Track one sender's sequence on a key; a jump is a hole, written at once. Called under the lock."""
        last = self._last.get((key, source))
        self._last[(key, source)] = (seq, log_ns)
        if last is None or seq <= last[0]:
            return  # the first from this sender (recording started later), or the sender started again
        missed = seq - last[0] - 1
        if missed > 0:
            self._stats.missed += missed
            self._write_loss(BusLoss("hole", last[1], log_ns, key, source, last[0], missed), log_ns)
            log.warning("%s: %d message(s) from sender %x missing by _seq (after %d, next %d)", key, missed,
                        source, last[0], seq)

    def _on_link_back(self, gap: LinkGap) -> None:
        with self._lock:
            if self._writer is None or self._finished:
                return
            self._stats.gaps += 1
            self._write_loss(BusLoss("gap", gap.start_ns, gap.end_ns), gap.end_ns)

    def _write_loss(self, loss: BusLoss, log_ns: int) -> None:
        """Append a BusLoss record on the loss channel; called under the lock."""
        if self._loss_channel < 0:
            mt = codec.message_type(BusLoss)
            sid = self._schema_id(mt.encoding)
            self._loss_channel = self._writer.register_channel(
                LOSS_TOPIC, MSGPACK, sid, {"zenoh_encoding": mt.encoding, "kind": "put", "raw": "false",
                                           "geobdi": "loss"})
            self._stats.channels += 1
        self._loss_seq += 1
        self._writer.append_message(self._loss_channel, log_ns,
                                    codec.encode(loss, stamp_ns=log_ns, seq=self._loss_seq), log_ns, self._loss_seq)

    def _schema_id(self, encoding: str) -> int:
        sid = self._schemas.get(encoding, -1)
        if sid < 0:
            _, name, version = codec.parse_encoding(encoding)
            sid = self._writer.register_schema(f"{name}/{version}" if name else "untyped", SCHEMA_ENCODING,
                                               _schema_bytes(encoding))
            self._schemas[encoding] = sid
        return sid

    def _register(self, route: _Route, raw: bool) -> int:
        """Register the MCAP channel (and schema) of a route on first use; called under the lock."""
        key, encoding = route.key, route.encoding
        metadata = {"zenoh_encoding": encoding, "kind": "put" if route.put else "delete",
                    "raw": "true" if raw else "false"}
        if raw:
            media = codec.parse_encoding(encoding)[0]
            schema_id, message_encoding = 0, _RAW_ENCODINGS.get(media, RAW_ENCODING)
        elif route.presence:
            shared = self._presence_channels.get(key)
            if shared is not None:  # put and delete of a presence key share one channel
                route.channel = shared
                return shared
            metadata["presence"] = "true"
            metadata["kind"] = "presence"   # Presence/1's `alive` says whether it is a put or a delete
            schema_id, message_encoding = self._schema_id(codec.encoding_of(Presence)), MSGPACK
        elif not route.put:
            schema_id, message_encoding = self._schema_id(codec.encoding_of(Deleted)), MSGPACK
        else:
            schema_id, message_encoding = self._schema_id(encoding), MSGPACK
        channel = self._writer.register_channel(key, message_encoding, schema_id, metadata)
        if route.presence:
            self._presence_channels[key] = channel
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
        if self._link is not None:
            self._link.shutdown()
            self._link = None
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

    __slots__ = ("key", "encoding", "put", "presence", "has_header", "foreign", "channel", "raw_channel")

    def __init__(self, key: str, encoding: str, put: bool) -> None:
        self.key = key
        self.encoding = encoding
        self.put = put
        self.presence = _is_liveliness(key)
        media = codec.parse_encoding(encoding)[0]
        self.has_header = put and not self.presence and media == codec.MEDIA_TYPE
        self.foreign = put and not self.presence and media != codec.MEDIA_TYPE  # not msgpack: recorded raw
        self.channel = -1
        self.raw_channel = -1


def _is_liveliness(key: str) -> bool:
    """A key under `cell/<c>/@alive/`: presence tokens, and claims such as the geometry server's."""
    parts = key.split("/", 3)
    return len(parts) == 4 and parts[0] == "cell" and parts[2] == keys.ALIVE


def _liveliness_names(key: str) -> tuple[str, str]:
    """(role, name) of a liveliness key; the name keeps any further segments (`server/<zid>`)."""
    parts = key.split("/", 4)
    return (parts[3], parts[4]) if len(parts) == 5 else (parts[3] if len(parts) > 3 else "", "")


def _schema_bytes(encoding: str) -> bytes:
    _, name, version = codec.parse_encoding(encoding)
    for mt in codec.registered_types():
        if mt.name == name and mt.version == version:
            return json.dumps(codec.json_schema(mt), sort_keys=True).encode()
    # A type this build does not know: still a msgpack map with the header; say so and no more.
    return json.dumps({"title": f"{name}/{version}" if name else "untyped msgpack map", "type": "object",
                       "description": "a msgpack map of a message type unknown to this recorder",
                       "properties": {codec.STAMP_FIELD: {"type": "integer"}, codec.SEQ_FIELD: {"type": "integer"}}},
                      sort_keys=True).encode()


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
