"""The msgpack codec: typed round trips, encodings, errors that name the key and the type."""

from __future__ import annotations

import msgpack
import pytest
from hypothesis import given
from hypothesis import strategies as st

from bus import codec
from bus.errors import DecodeError
from bus.messages import AgentMessage, GeometryReply, Probe


def test_round_trip_keeps_fields_and_header() -> None:
    msg = AgentMessage("tell", "k1", "rack", "at(k1,gr1)", msg_id="m1")
    payload = codec.encode(msg, stamp_ns=123, seq=7)
    env = codec.decode("cell/c/agent/rack/inbox", payload, codec.encoding_of(msg))
    assert env.message == msg
    assert (env.type_name, env.version, env.stamp_ns, env.seq) == ("AgentMessage", 1, 123, 7)


def test_encoding_names_type_and_version() -> None:
    assert codec.encoding_of(Probe) == "application/msgpack;Probe/1"
    assert codec.parse_encoding("application/msgpack;Probe/1") == ("application/msgpack", "Probe", 1)


def test_tuples_come_back_as_tuples() -> None:
    reply = GeometryReply(ok=False, facts=("obsAll(k2,canMov,k1,gr1)",), reason="blocked")
    env = codec.decode("k", codec.encode(reply, stamp_ns=1, seq=1), codec.encoding_of(reply))
    assert env.message == reply


def test_unknown_type_decodes_as_plain_map() -> None:
    payload = msgpack.packb({"x": 1, "_ns": 5, "_seq": 2})
    env = codec.decode("cell/c/any", payload, "application/msgpack;Mystery/3")
    assert env.message == {"x": 1}
    assert (env.type_name, env.version, env.stamp_ns, env.seq) == ("Mystery", 3, 5, 2)


def test_not_msgpack_names_key_and_type() -> None:
    with pytest.raises(DecodeError) as err:
        codec.decode("cell/c/probe/p", b"\xc1garbage", "application/msgpack;Probe/1")
    assert "cell/c/probe/p" in str(err.value) and "Probe" in str(err.value)


def test_wrong_field_type_is_reported_with_the_field() -> None:
    payload = msgpack.packb({"n": "seven", "_ns": 1, "_seq": 1})
    with pytest.raises(DecodeError, match=r"cell/c/probe/p.*Probe/1.*field 'n'"):
        codec.decode("cell/c/probe/p", payload, "application/msgpack;Probe/1")


def test_missing_field_is_reported() -> None:
    payload = msgpack.packb({"_ns": 1, "_seq": 1})
    with pytest.raises(DecodeError, match="missing field 'n'"):
        codec.decode("k", payload, "application/msgpack;Probe/1")


def test_other_media_type_is_an_error() -> None:
    with pytest.raises(DecodeError, match="expected application/msgpack"):
        codec.decode("k", b"{}", "application/json")


def test_json_schema_lists_fields() -> None:
    schema = codec.json_schema(codec.message_type(Probe))
    assert schema["properties"]["n"] == {"type": "integer"}
    assert schema["required"] == ["n"]


@given(n=st.integers(min_value=-(2**63), max_value=2**63 - 1), text=st.text(max_size=50),
       stamp=st.integers(min_value=0, max_value=2**63 - 1), seq=st.integers(min_value=0, max_value=2**32))
def test_probe_round_trip_property(n: int, text: str, stamp: int, seq: int) -> None:
    env = codec.decode("k", codec.encode(Probe(n, text), stamp_ns=stamp, seq=seq), codec.encoding_of(Probe))
    assert env.message == Probe(n, text) and env.stamp_ns == stamp and env.seq == seq


def test_header_comes_first_and_reads_without_the_body() -> None:
    import msgpack

    from bus.messages import Probe
    for text in ("short", "x" * 5000):  # both paths of read_header: whole map, entry by entry
        payload = codec.encode(Probe(3, text), stamp_ns=11, seq=7, source=99)
        assert list(msgpack.unpackb(payload))[:3] == ["_ns", "_seq", "_src"]
        assert codec.read_header(payload) == codec.Header(11, 7, 99)
        env = codec.decode("k", payload, codec.encoding_of(Probe))
        assert (env.stamp_ns, env.seq, env.source, env.message) == (11, 7, 99, Probe(3, text))
    # an older or foreign sender: header last, or missing, or not a map at all
    late = msgpack.packb({"n": 1, "text": "y" * 3000, "_ns": 5, "_seq": 2})
    assert codec.read_header(late) == codec.Header(5, 2, 0)
    assert codec.read_header(msgpack.packb({"a": 1})) == codec.Header(0, 0, 0)
    assert codec.read_header(msgpack.packb([1, 2])) is None
    assert codec.read_header(b"\xc1 not msgpack" * 100) is None


def test_traffic_classes_follow_the_key_table() -> None:
    from bus import keys
    assert keys.traffic(keys.plc("c", "ws1", "in")) is keys.Traffic.DROP       # a scan never waits
    assert keys.traffic(keys.geometry_world("c")) is keys.Traffic.DROP
    assert keys.traffic(keys.agent_inbox("c", "k1")) is keys.Traffic.BLOCK     # messages must not be lost
    assert keys.traffic(keys.orders("c")) is keys.Traffic.BLOCK
    assert keys.traffic("cell/c/something/new") is keys.Traffic.BLOCK
