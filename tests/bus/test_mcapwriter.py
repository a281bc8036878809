"""FastWriter writes the same file content as mcap's own Writer, read back by mcap's reader."""

from __future__ import annotations

import io

from hypothesis import given, settings
from hypothesis import strategies as st
from mcap.reader import NonSeekingReader, make_reader
from mcap.writer import CompressionType, Writer

from bus.mcapwriter import FastWriter

messages = st.lists(st.tuples(st.integers(0, 2), st.integers(0, 2**40), st.binary(max_size=300),
                              st.integers(0, 2**40), st.integers(0, 2**32 - 1)), max_size=300)


def _write(cls, msgs, chunk_size: int) -> bytes:
    f = io.BytesIO()
    w = cls(f, chunk_size=chunk_size, compression=CompressionType.ZSTD)
    w.start(profile="t", library="t")
    sid = w.register_schema("S/1", "jsonschema", b"{}")
    chans = [w.register_channel(f"k{i}", "msgpack", sid, {"i": str(i)}) for i in range(3)]
    add = w.append_message if cls is FastWriter else w.add_message
    for i, (c, log_t, data, pub_t, seq) in enumerate(msgs):
        add(chans[c], log_t, data, pub_t, seq)
        if i % 97 == 96:
            w.flush()
    w.finish()
    return f.getvalue()


def _content(blob: bytes):
    r = make_reader(io.BytesIO(blob))
    summary = r.get_summary()
    ordered = [(c.topic, m.log_time, m.publish_time, m.sequence, m.data) for _, c, m in r.iter_messages()]
    raw = [(c.topic, m.log_time, m.data) for _, c, m in
           NonSeekingReader(io.BytesIO(blob)).iter_messages(log_time_order=False)]
    st_ = summary.statistics
    stats = (st_.message_count, st_.message_start_time, st_.message_end_time,
             dict(st_.channel_message_counts), st_.chunk_count)
    indexes = [(ci.message_start_time, ci.message_end_time, sorted(ci.message_index_offsets))
               for ci in summary.chunk_indexes]
    return ordered, raw, stats, len(indexes)


@settings(max_examples=40, deadline=None)
@given(msgs=messages, chunk_size=st.sampled_from([64, 1024, 1 << 20]))
def test_same_content_as_the_library_writer(msgs, chunk_size) -> None:
    assert _content(_write(FastWriter, msgs, chunk_size)) == _content(_write(Writer, msgs, chunk_size))


def test_fast_path_is_in_use() -> None:
    w = FastWriter(io.BytesIO())
    assert w._fast  # if mcap's internals change, this fails here instead of silently slowing down
