"""An MCAP writer with a faster message path for the recorder.

`mcap.writer.Writer.add_message` builds a record object and serialises it field by field (~3.5 µs
a message in CPython); at 100k msgs/s that is a third of the recorder's budget. `FastWriter`
appends the same Message record with one struct.pack and keeps the same chunk, message-index and
statistics bookkeeping, so `finish()`, `flush()` and every reader work unchanged (~1.1 µs a
message). It relies on the Writer's private state of mcap 1.6 (pinned in pyproject.toml); if that
state is not found, it falls back to the library's own add_message.
"""

from __future__ import annotations

import logging
import struct
from typing import Any

from mcap.opcode import Opcode
from mcap.records import MessageIndex
from mcap.writer import Writer

log = logging.getLogger(__name__)

# opcode, record length, channel id, sequence, log time, publish time (MCAP spec, Message record)
_MESSAGE = struct.Struct("<BQHIQQ")
_MESSAGE_FIELDS_BYTES = 2 + 4 + 8 + 8


class FastWriter(Writer):
    """mcap's Writer plus `append_message`, a faster `add_message` for chunked files."""

    def __init__(self, output: Any, **kwargs: Any) -> None:
        super().__init__(output, **kwargs)
        self._fast = all(hasattr(self, name) for name in
                         ("_Writer__statistics", "_Writer__chunk_builder", "_Writer__chunk_size",
                          "_Writer__finalize_chunk")) and self._Writer__chunk_builder is not None
        if not self._fast:
            log.debug("mcap Writer internals not as expected: using its own add_message")
        if isinstance(getattr(self, "_Writer__summary_offsets", None), list):
            # The stock writer lists a summary offset for every group, empty ones too (no metadata, no
            # attachments); an offset to a group of zero records is an error to MCAP checkers.
            self._Writer__summary_offsets = _NonEmptyGroups(self._Writer__summary_offsets)

    def append_message(self, channel_id: int, log_time: int, data: bytes, publish_time: int,
                       sequence: int = 0) -> None:
        """Same effect as add_message(channel_id, log_time, data, publish_time, sequence)."""
        if not self._fast:
            self.add_message(channel_id, log_time, data, publish_time, sequence)
            return
        st = self._Writer__statistics
        if st.message_count == 0 or log_time < st.message_start_time:
            st.message_start_time = log_time
        if log_time > st.message_end_time:
            st.message_end_time = log_time
        st.channel_message_counts[channel_id] += 1
        st.message_count += 1
        cb = self._Writer__chunk_builder
        if cb.num_messages == 0 or log_time < cb.message_start_time:
            cb.message_start_time = log_time
        if log_time > cb.message_end_time:
            cb.message_end_time = log_time
        buf = cb.record_writer._buffer
        index = cb.message_indices.get(channel_id)
        if index is None:
            index = cb.message_indices[channel_id] = MessageIndex(channel_id=channel_id, records=[])
        index.records.append((log_time, buf.tell()))
        cb.num_messages += 1
        buf.write(_MESSAGE.pack(Opcode.MESSAGE, _MESSAGE_FIELDS_BYTES + len(data), channel_id, sequence,
                                log_time, publish_time))
        buf.write(data)
        if buf.tell() > self._Writer__chunk_size:
            self._Writer__finalize_chunk()


class _NonEmptyGroups(list):
    """The writer's summary-offset list, keeping only offsets of groups that hold records."""

    def append(self, offset: Any) -> None:
        if getattr(offset, "group_length", 1) > 0:
            super().append(offset)
