"""msgpack codec: typed, versioned message classes and the Zenoh encoding that names them.

A payload is a msgpack map: first the header — `_ns` (the sender's clock in integer nanoseconds),
`_seq` (the sender's sequence number on that key, 1, 2, ...) and `_src` (a number that identifies the
sending session, so a receiver can follow each sender's sequence on a key that several senders share)
— then the message's fields. The header comes first so that a receiver can read it without decoding a
large body. No payload may exceed MAX_PAYLOAD_BYTES. The Zenoh
encoding is `application/msgpack;<Type>/<version>`, so a receiver knows the type before decoding.
Payloads of unregistered types still decode, as plain maps, so the recorder and `log cat` handle
any message.
"""

from __future__ import annotations

import dataclasses
import functools
import types
import typing
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, TypeVar

import msgpack

from bus.errors import DecodeError

MEDIA_TYPE = "application/msgpack"
STAMP_FIELD = "_ns"
SEQ_FIELD = "_seq"
SOURCE_FIELD = "_src"
HEADER_FIELDS = (STAMP_FIELD, SEQ_FIELD, SOURCE_FIELD)
# The largest payload a geobdi process sends (4 MiB). A plan with its audit is tens of kB and a world
# state a few kB, so anything near this is a bug or abuse; it is refused at the sender with a clear
# error instead of being queued, copied and recorded (or silently dropped somewhere on the way).
MAX_PAYLOAD_BYTES = 4 * 1024 * 1024
# Below this size decoding the whole map is cheaper than reading the header entry by entry.
_SMALL_PAYLOAD_BYTES = 512

T = TypeVar("T")


@dataclass(frozen=True, slots=True)
class MessageType:
    """A registered message class with its wire name and version."""

    name: str
    version: int
    cls: type

    @property
    def encoding(self) -> str:
        """The Zenoh encoding string, e.g. `application/msgpack;AgentMessage/1`."""
        return f"{MEDIA_TYPE};{self.name}/{self.version}"

    @property
    def schema_name(self) -> str:
        """The name used for the MCAP schema, e.g. `AgentMessage/1`."""
        return f"{self.name}/{self.version}"


@dataclass(frozen=True, slots=True)
class Envelope:
    """One decoded payload: the message (a class instance, or a dict for unknown types) and its header."""

    key: str
    type_name: str
    version: int
    stamp_ns: int
    seq: int
    message: Any
    source: int = 0

    def data(self) -> dict[str, Any]:
        """The message fields as a plain map, whatever its type."""
        if isinstance(self.message, dict):
            return self.message
        return {name: getattr(self.message, name) for name in _field_names(type(self.message))}


_BY_NAME: dict[tuple[str, int], MessageType] = {}
_BY_CLASS: dict[type, MessageType] = {}


def message(name: str, version: int = 1) -> Callable[[type[T]], type[T]]:
    """Class decorator: register a frozen dataclass as message type `name`/`version`."""

    def register(cls: type[T]) -> type[T]:
        if not dataclasses.is_dataclass(cls):
            raise TypeError(f"{cls.__name__} must be a dataclass to be a message")
        for f in dataclasses.fields(cls):
            if f.name.startswith("_"):
                raise TypeError(f"{cls.__name__}.{f.name}: field names starting with _ are reserved")
        mt = MessageType(name, version, cls)
        if (name, version) in _BY_NAME and _BY_NAME[(name, version)].cls is not cls:
            raise TypeError(f"message type {name}/{version} is registered twice")
        _BY_NAME[(name, version)] = mt
        _BY_CLASS[cls] = mt
        return cls

    return register


def message_type(cls_or_obj: Any) -> MessageType:
    """The registration of a message class or instance."""
    cls = cls_or_obj if isinstance(cls_or_obj, type) else type(cls_or_obj)
    try:
        return _BY_CLASS[cls]
    except KeyError:
        raise TypeError(f"{cls.__name__} is not a registered message type") from None


def registered_types() -> list[MessageType]:
    """Every registered message type, sorted by name and version."""
    return sorted(_BY_NAME.values(), key=lambda m: (m.name, m.version))


def encoding_of(cls_or_obj: Any) -> str:
    """The Zenoh encoding string of a message class or instance."""
    return message_type(cls_or_obj).encoding


_ZENOH_ENCODINGS: dict[str, Any] = {}


def zenoh_encoding(cls_or_obj: Any) -> Any:
    """The (cached) zenoh.Encoding object of a message class or instance."""
    text = message_type(cls_or_obj).encoding
    enc = _ZENOH_ENCODINGS.get(text)
    if enc is None:
        import zenoh  # the codec itself does not need zenoh; only this helper does

        enc = _ZENOH_ENCODINGS[text] = zenoh.Encoding(text)
    return enc


def encode(msg: Any, *, stamp_ns: int, seq: int, source: int = 0) -> bytes:
    """The msgpack payload of `msg` with the sender's header first (`_src` only when `source` is set)."""
    mt = message_type(msg)  # fail early on unregistered classes
    body: dict[str, Any] = {STAMP_FIELD: stamp_ns, SEQ_FIELD: seq}
    if source:
        body[SOURCE_FIELD] = source
    for name in _field_names(mt.cls):
        body[name] = getattr(msg, name)
    return msgpack.packb(body, use_bin_type=True, default=_default)


@dataclass(frozen=True, slots=True)
class Header:
    """The sender's header of a payload: its clock, its sequence number on the key, its session."""

    stamp_ns: int
    seq: int
    source: int


def read_header(payload: bytes) -> Header | None:
    """The header of a msgpack message payload without decoding its body; None if it is not a msgpack map.

    Missing or ill-typed header fields read as 0 (a foreign sender's map is still a message).
    """
    fields: dict[Any, Any]
    try:
        if len(payload) <= _SMALL_PAYLOAD_BYTES:
            fields = msgpack.unpackb(payload, raw=False, strict_map_key=False)
            if not isinstance(fields, dict):
                return None
        else:
            up = msgpack.Unpacker(raw=False, strict_map_key=False, max_buffer_size=len(payload))
            up.feed(payload)
            n = up.read_map_header()
            fields = {}
            for _ in range(n):
                k = up.unpack()
                if k in HEADER_FIELDS:
                    fields[k] = up.unpack()
                    if len(fields) == len(HEADER_FIELDS):
                        break
                else:
                    up.skip()
    except Exception:  # not msgpack, not a map, truncated: the caller records it raw
        return None
    return Header(_uint(fields.get(STAMP_FIELD)), _uint(fields.get(SEQ_FIELD)), _uint(fields.get(SOURCE_FIELD)))


def _uint(value: Any) -> int:
    return value if type(value) is int and 0 <= value < 1 << 64 else 0


def parse_encoding(encoding: str) -> tuple[str, str, int]:
    """Split `application/msgpack;Type/1` into (media type, type name, version); missing parts are ''/0."""
    media, _, schema = encoding.partition(";")
    name, _, ver = schema.rpartition("/")
    if not name:
        name, ver = schema, ""
    try:
        version = int(ver) if ver else 0
    except ValueError:
        name, version = schema, 0
    return media, name, version


def decode(key: str, payload: bytes, encoding: str) -> Envelope:
    """Decode and validate a payload received on `key`; raise DecodeError naming the key and type."""
    media, name, version = parse_encoding(encoding)
    if media != MEDIA_TYPE:
        raise DecodeError(key, name or encoding, f"encoding is {encoding!r}, expected {MEDIA_TYPE};<Type>/<version>")
    try:
        body = msgpack.unpackb(payload, raw=False, strict_map_key=False)
    except Exception as exc:
        raise DecodeError(key, name, f"not msgpack ({exc})") from None
    if not isinstance(body, dict):
        raise DecodeError(key, name, f"expected a msgpack map, got {type(body).__name__}")
    stamp = body.pop(STAMP_FIELD, 0)
    seq = body.pop(SEQ_FIELD, 0)
    source = body.pop(SOURCE_FIELD, 0)
    if not isinstance(stamp, int) or not isinstance(seq, int) or not isinstance(source, int):
        raise DecodeError(key, name, "header fields _ns, _seq and _src must be integers")
    mt = _BY_NAME.get((name, version))
    if mt is None:
        return Envelope(key, name, version, stamp, seq, body, source)
    return Envelope(key, name, version, stamp, seq, _build(mt, key, body), source)


def to_message(mt: MessageType, data: dict[str, Any], key: str = "") -> Any:
    """Validate a plain map against a message type and build the instance."""
    return _build(mt, key, dict(data))


def json_schema(mt: MessageType) -> dict[str, Any]:
    """A JSON Schema (draft 2020-12) describing the decoded payload of a message type."""
    hints = typing.get_type_hints(mt.cls)
    props: dict[str, Any] = {}
    required: list[str] = []
    for f in dataclasses.fields(mt.cls):
        props[f.name] = _schema_of(hints[f.name])
        if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
            required.append(f.name)
    props[STAMP_FIELD] = {"type": "integer", "description": "sender clock, ns"}
    props[SEQ_FIELD] = {"type": "integer", "description": "sender sequence number on this key"}
    props[SOURCE_FIELD] = {"type": "integer", "description": "sending session (follows _seq per sender)"}
    return {"$schema": "https://json-schema.org/draft/2020-12/schema", "title": mt.schema_name,
            "type": "object", "properties": props, "required": required}


# --- internals -------------------------------------------------------------------------------

def _default(value: Any) -> Any:
    """msgpack's hook for what it cannot pack itself: nested dataclasses and numpy values."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: getattr(value, f.name) for f in dataclasses.fields(value)}
    if hasattr(value, "tolist"):  # numpy arrays and scalars
        return value.tolist()
    if isinstance(value, set | frozenset):
        return sorted(value)
    raise TypeError(f"cannot encode a {type(value).__name__} in a message")


@functools.cache
def _field_names(cls: type) -> tuple[str, ...]:
    return tuple(f.name for f in dataclasses.fields(cls))


@functools.cache
def _field_specs(cls: type) -> tuple[tuple[str, Any, bool, bool, frozenset[type] | None], ...]:
    """(name, type hint, required, is tuple, accepted value types) per field, computed once per class
    (get_type_hints is slow); the accepted types make validating a decoded value one set look-up."""
    hints = typing.get_type_hints(cls)
    return tuple((f.name, hints[f.name],
                  f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING,
                  _is_tuple(hints[f.name]), _accepted(hints[f.name])) for f in dataclasses.fields(cls))


def _accepted(hint: Any) -> frozenset[type] | None:
    """The exact Python types msgpack may decode to for `hint`; None accepts anything."""
    if hint is Any:
        return None
    origin = typing.get_origin(hint)
    if origin in (typing.Union, types.UnionType):
        parts = [_accepted(h) for h in typing.get_args(hint)]
        return None if any(p is None for p in parts) else frozenset().union(*parts)
    simple = {str: {str}, int: {int}, float: {int, float}, bool: {bool}, bytes: {bytes}, type(None): {type(None)}}
    if hint in simple:
        return frozenset(simple[hint])
    if origin in (list, tuple) or hint in (list, tuple):
        return frozenset({list, tuple})
    if origin is dict or hint is dict:
        return frozenset({dict})
    return None


_CHECKS: dict[Any, tuple[type, ...]] = {str: (str,), int: (int,), float: (int, float), bool: (bool,),
                                        bytes: (bytes,)}


def _build(mt: MessageType, key: str, body: dict[str, Any]) -> Any:
    kwargs: dict[str, Any] = {}
    for name, hint, required, is_tuple, accepted in _field_specs(mt.cls):
        if name not in body:
            if required:
                raise DecodeError(key, mt.schema_name, f"missing field {name!r}")
            continue
        value = body.pop(name)
        if accepted is not None and type(value) not in accepted:
            raise DecodeError(key, mt.schema_name, f"field {name!r}: {_type_problem(hint, value) or 'wrong type'}")
        kwargs[name] = tuple(value) if is_tuple and isinstance(value, list) else value
    # Fields we do not know come from a newer sender of the same version: ignore them, like protobuf.
    return mt.cls(**kwargs)


def _is_tuple(hint: Any) -> bool:
    return typing.get_origin(hint) is tuple or hint is tuple


def _type_problem(hint: Any, value: Any) -> str:
    origin = typing.get_origin(hint)
    if hint is Any:
        return ""
    if origin in (typing.Union, types.UnionType):
        options = typing.get_args(hint)
        if any(not _type_problem(h, value) for h in options):
            return ""
        return f"expected {hint}, got {type(value).__name__}"
    if hint is type(None):
        return "" if value is None else f"expected nil, got {type(value).__name__}"
    if hint in _CHECKS:
        ok = isinstance(value, _CHECKS[hint]) and not (hint is not bool and isinstance(value, bool))
        return "" if ok else f"expected {hint.__name__}, got {type(value).__name__}"
    if origin in (list, tuple) or hint in (list, tuple):
        return "" if isinstance(value, list | tuple) else f"expected an array, got {type(value).__name__}"
    if origin is dict or hint is dict:
        return "" if isinstance(value, dict) else f"expected a map, got {type(value).__name__}"
    return ""


def _schema_of(hint: Any) -> dict[str, Any]:
    origin = typing.get_origin(hint)
    if origin in (typing.Union, types.UnionType):
        return {"anyOf": [_schema_of(h) for h in typing.get_args(hint)]}
    simple = {str: "string", int: "integer", float: "number", bool: "boolean", type(None): "null"}
    if hint in simple:
        return {"type": simple[hint]}
    if hint is bytes:
        return {"type": "string", "contentEncoding": "msgpack-bin"}
    if origin in (list, tuple) or hint in (list, tuple):
        args = typing.get_args(hint)
        item = args[0] if args and args[-1] is not Ellipsis or len(args) == 2 else None
        return {"type": "array", "items": _schema_of(item)} if item is not None else {"type": "array"}
    if origin is dict or hint is dict:
        return {"type": "object"}
    return {}
