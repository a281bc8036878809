"""Reading recordings: summaries (`log info`), decoded messages (`log cat`) and salvage (`log recover`)."""

from __future__ import annotations

import logging
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import msgpack
import zenoh
from mcap.exceptions import EndOfFile, McapError
from mcap.reader import NonSeekingReader, make_reader
from mcap.records import Channel, Message, Schema
from mcap.writer import CompressionType

from bus import codec
from bus.errors import BusError, zenoh_text
from bus.mcapwriter import FastWriter

log = logging.getLogger(__name__)

MAGIC = b"\x89MCAP0\r\n"


class LogFileError(BusError):
    """A file is not a readable recording; the message says why and what to do."""

    def __init__(self, path: Path, problem: str) -> None:
        self.path = path
        self.problem = problem
        super().__init__(f"{path}: {problem}")


@dataclass(frozen=True, slots=True)
class ChannelInfo:
    """One channel of a recording."""

    key: str
    type_name: str
    kind: str
    count: int
    raw: bool


@dataclass(frozen=True, slots=True)
class GapInfo:
    """A time the recorder had no router, with the messages missing by `_seq` around it, per key."""

    start_ns: int
    end_ns: int
    missed: dict[str, int] = field(default_factory=dict)

    def to_json(self) -> dict[str, Any]:
        """The `--json` form."""
        return {"start_ns": self.start_ns, "end_ns": self.end_ns, "duration_s": (self.end_ns - self.start_ns) / 1e9,
                "missed": dict(sorted(self.missed.items()))}


@dataclass(frozen=True, slots=True)
class LogInfo:
    """What `log info` tells of a recording."""

    path: Path
    messages: int
    start_ns: int
    end_ns: int
    channels: tuple[ChannelInfo, ...] = field(default_factory=tuple)
    missing: dict[str, int] = field(default_factory=dict)     # key -> messages missing by _seq holes
    gaps: tuple[GapInfo, ...] = ()

    @property
    def duration_s(self) -> float:
        """Seconds from the first to the last message."""
        return max(0, self.end_ns - self.start_ns) / 1e9

    def per_key(self) -> dict[str, int]:
        """Message counts per key (channels of one key added up)."""
        out: dict[str, int] = {}
        for ch in self.channels:
            out[ch.key] = out.get(ch.key, 0) + ch.count
        return dict(sorted(out.items()))

    def types(self) -> dict[str, str]:
        """The message type of each key (several types joined with `|`)."""
        out: dict[str, list[str]] = {}
        for ch in self.channels:
            names = out.setdefault(ch.key, [])
            if ch.type_name not in names:
                names.append(ch.type_name)
        return {k: "|".join(v) for k, v in sorted(out.items())}

    def to_json(self) -> dict[str, Any]:
        """The `--json` object."""
        return {"messages": self.messages, "channels": self.per_key(), "types": self.types(),
                "start_ns": self.start_ns, "end_ns": self.end_ns, "duration_s": self.duration_s,
                "missing": dict(sorted(self.missing.items())), "missing_total": sum(self.missing.values()),
                "gaps": [g.to_json() for g in self.gaps]}


@dataclass(frozen=True, slots=True)
class Record:
    """One recorded message, decoded as far as its channel allows."""

    log_ns: int
    publish_ns: int
    key: str
    type_name: str
    kind: str
    payload: bytes
    zenoh_encoding: str
    presence: bool
    internal: bool = False     # written by the recorder itself (losses): never replayed

    def data(self) -> Any:
        """The decoded message fields (without the header), the raw bytes as hex when it is not msgpack,
        or None for a sample without payload (presence and deletes of older recordings).

        Never raises: a payload that does not decode comes back as hex.
        """
        if not self.payload and (self.presence or self.kind == "delete"):
            return None
        if self.type_name == "raw":
            return {"raw_hex": self.payload.hex()}
        try:
            body = msgpack.unpackb(self.payload, raw=False, strict_map_key=False)
        except Exception as exc:  # msgpack raises several types (ExtraData, ValueError, FormatError, ...)
            return {"raw_hex": self.payload.hex(), "undecodable": _why(exc)}
        if isinstance(body, dict):
            for name in codec.HEADER_FIELDS:
                body.pop(name, None)
        return body


def check_file(path: Path) -> None:
    """Fail with LogFileError unless `path` exists and starts like an MCAP file."""
    try:
        with open(path, "rb") as f:
            head = f.read(len(MAGIC))
    except OSError as exc:
        raise LogFileError(path, exc.strerror or str(exc)) from None
    if head != MAGIC:
        raise LogFileError(path, "not an MCAP file (bad magic bytes)")


def has_footer(path: Path) -> bool:
    """True when the file ends with the MCAP magic, as a finished recording does."""
    try:
        with open(path, "rb") as f:
            f.seek(0, 2)
            if f.tell() < 2 * len(MAGIC):
                return False
            f.seek(-len(MAGIC), 2)
            return f.read(len(MAGIC)) == MAGIC
    except OSError:
        return False


def _unreadable(path: Path, exc: BaseException | None) -> LogFileError:
    if not has_footer(path):
        return LogFileError(path, f"no MCAP footer yet: still being written? (if its writer was killed, "
                                  f"`geobdi log recover {path}` saves what it flushed)")
    if exc is None:
        return LogFileError(path, f"MCAP has no summary (writer did not finish); try `geobdi log recover {path}`")
    return LogFileError(path, f"damaged or truncated MCAP ({_why(exc)}); try `geobdi log recover {path}`")


def info(path: Path) -> LogInfo:
    """Summary of an intact recording; a damaged one raises LogFileError pointing at `log recover`."""
    path = Path(path)
    check_file(path)
    try:
        with open(path, "rb") as f:
            summary = make_reader(f).get_summary()
    except (McapError, ValueError, OSError, KeyError, AssertionError) as exc:
        raise _unreadable(path, exc) from None
    if summary is None or summary.statistics is None:
        raise _unreadable(path, None)
    st = summary.statistics
    chans = []
    loss_channels = []
    for cid, ch in sorted(summary.channels.items()):
        if ch.metadata.get("geobdi") == "loss":
            loss_channels.append(ch.topic)
            continue
        schema = summary.schemas.get(ch.schema_id)
        chans.append(ChannelInfo(ch.topic, _type_name(ch, schema), ch.metadata.get("kind", "put"),
                                 st.channel_message_counts.get(cid, 0), ch.metadata.get("raw") == "true"))
    missing, gaps = _losses(path, loss_channels) if loss_channels else ({}, ())
    loss_count = sum(st.channel_message_counts.get(cid, 0) for cid, ch in summary.channels.items()
                     if ch.metadata.get("geobdi") == "loss")
    return LogInfo(path, st.message_count - loss_count, st.message_start_time, st.message_end_time, tuple(chans),
                   missing, gaps)


def _losses(path: Path, topics: list[str]) -> tuple[dict[str, int], tuple[GapInfo, ...]]:
    """Messages missing by _seq per key, and the gaps with the holes that overlap each, from the loss channel."""
    holes: list[dict[str, Any]] = []
    gap_spans: list[tuple[int, int]] = []
    try:
        with open(path, "rb") as f:
            for _, _, msg in make_reader(f).iter_messages(topics=topics, log_time_order=True):
                body = msgpack.unpackb(msg.data, raw=False, strict_map_key=False)
                if body.get("kind") == "gap":
                    gap_spans.append((int(body.get("start_ns", 0)), int(body.get("end_ns", 0))))
                elif body.get("kind") == "hole":
                    holes.append(body)
    except (McapError, ValueError, KeyError, AssertionError, AttributeError, TypeError) as exc:
        raise LogFileError(path, f"damaged loss records ({_why(exc)})") from None
    missing: dict[str, int] = {}
    for h in holes:
        missing[h["key"]] = missing.get(h["key"], 0) + int(h.get("missed", 0))
    gaps = []
    for start, end in gap_spans:
        per_key: dict[str, int] = {}
        for h in holes:  # a hole belongs to a gap when the gap lies between its two messages
            if h.get("start_ns", 0) <= end and h.get("end_ns", 0) >= start:
                per_key[h["key"]] = per_key.get(h["key"], 0) + int(h.get("missed", 0))
        gaps.append(GapInfo(start, end, per_key))
    return missing, tuple(gaps)


def iter_records(path: Path, key_exprs: Sequence[str] = (), *, log_time_order: bool = True) -> Iterator[Record]:
    """The messages of an intact recording, in log-time order, optionally filtered by key expressions."""
    path = Path(path)
    check_file(path)
    if not has_footer(path):
        raise _unreadable(path, None)
    matcher = KeyFilter(key_exprs)
    try:
        with open(path, "rb") as f:
            reader = make_reader(f)
            for schema, channel, msg in reader.iter_messages(log_time_order=log_time_order):
                if matcher.matches(channel.topic):
                    yield _record(schema, channel, msg)
    except (McapError, ValueError, KeyError, AssertionError) as exc:
        raise _unreadable(path, exc) from None


@dataclass(frozen=True, slots=True)
class RecoverResult:
    """What `log recover` saved."""

    source: Path
    out: Path
    messages: int
    channels: int
    complete: bool      # True when the source was intact to its end


def recover(path: Path, out: Path) -> RecoverResult:
    """Stream every message of every complete chunk of `path` into a new, indexed file `out`."""
    path, out = Path(path), Path(out)
    check_file(path)
    if path.resolve() == out.resolve():
        raise LogFileError(path, "the recovered file must not overwrite its source; give -o OUT")
    count, complete = 0, True
    schema_ids: dict[int, int] = {}
    channel_ids: dict[int, int] = {}
    try:
        dst = open(out, "wb")
    except OSError as exc:
        raise LogFileError(out, f"cannot write: {exc.strerror or exc}") from None
    with open(path, "rb") as src, dst:
        writer = FastWriter(dst, compression=CompressionType.ZSTD)
        writer.start(profile="geobdi", library="geobdi log recover")
        try:
            for schema, channel, msg in NonSeekingReader(src).iter_messages(log_time_order=False):
                if channel.id not in channel_ids:
                    sid = 0
                    if schema is not None and schema.id != 0:
                        if schema.id not in schema_ids:
                            schema_ids[schema.id] = writer.register_schema(schema.name, schema.encoding, schema.data)
                        sid = schema_ids[schema.id]
                    channel_ids[channel.id] = writer.register_channel(channel.topic, channel.message_encoding,
                                                                      sid, dict(channel.metadata))
                writer.append_message(channel_ids[channel.id], msg.log_time, msg.data, msg.publish_time,
                                      msg.sequence)
                count += 1
        except EndOfFile:
            complete = False
        except (McapError, ValueError, KeyError, AssertionError) as exc:
            log.info("%s: stopped at damaged data (%s)", path, _why(exc))
            complete = False
        writer.finish()
    return RecoverResult(path, out, count, len(channel_ids), complete)


class KeyFilter:
    """Matches keys against Zenoh key expressions (no expression: everything)."""

    def __init__(self, key_exprs: Iterable[str]) -> None:
        try:
            self._exprs = [zenoh.KeyExpr(e) for e in key_exprs]
        except zenoh.ZError as exc:
            raise BusError(f"bad key expression in {list(key_exprs)}: {zenoh_text(str(exc))}") from None
        self._cache: dict[str, bool] = {}

    def matches(self, key: str) -> bool:
        """True when `key` is in one of the expressions."""
        if not self._exprs:
            return True
        hit = self._cache.get(key)
        if hit is None:
            k = zenoh.KeyExpr(key)
            hit = any(e.intersects(k) for e in self._exprs)
            self._cache[key] = hit
        return hit


def _record(schema: Schema | None, channel: Channel, msg: Message) -> Record:
    kind = channel.metadata.get("kind", "put")
    if kind == "presence":  # one channel for appearing and vanishing: the Presence/1 message says which
        try:
            alive = msgpack.unpackb(msg.data, raw=False, strict_map_key=False).get("alive", True)
        except Exception:
            alive = True
        kind = "put" if alive else "delete"
    return Record(msg.log_time, msg.publish_time, channel.topic, _type_name(channel, schema),
                  kind, msg.data, channel.metadata.get("zenoh_encoding", ""),
                  channel.metadata.get("presence") == "true", channel.metadata.get("geobdi") == "loss")


def _type_name(channel: Channel, schema: Schema | None) -> str:
    if channel.metadata.get("presence") == "true":
        return "presence" if channel.metadata.get("kind") != "delete" else "presence-gone"
    if channel.metadata.get("geobdi") == "loss":
        return "loss"
    if channel.metadata.get("raw") == "true":
        return "raw"
    if channel.metadata.get("kind") == "delete":
        return "delete"
    if schema is not None and schema.name:
        return schema.name
    name = codec.parse_encoding(channel.metadata.get("zenoh_encoding", ""))[1]
    return name or "unknown"


def _why(exc: BaseException) -> str:
    text = str(exc).strip()
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__
