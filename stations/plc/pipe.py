"""The local pipe between a station's agent process and its PLC process: msgpack maps, each framed by its length.

One end of a `socket.socketpair()`; the PLC process gets the other as an inherited file descriptor.
`send` may be called from any thread (a lock keeps frames whole); `recv` is called by one reader
thread and returns None at end of file — the other process has closed its end or died, which is
how each side learns that the other is gone. Nothing here ever decides for either side: it carries
maps.

Messages, agent → PLC: `hb` (a heartbeat), `req` (id, kind: set/command/reset/force, args), `stop`.
PLC → agent: `ready` (the first snapshot and the perceived inputs), `inputs` (perceived inputs
changed), `snap` (the PLC's state changed), `done` (id, and `error`/`error_type` when the request
failed).
"""

from __future__ import annotations

import socket
import struct
import threading
from typing import Any

import msgpack

_LEN = struct.Struct("!I")
MAX_FRAME_BYTES = 16 * 1024 * 1024


class PipeError(Exception):
    """A frame that cannot be read (too large, or not msgpack): the other side is not a PLC pipe."""


class Pipe:
    """Framed msgpack maps over a connected stream socket."""

    def __init__(self, sock: socket.socket) -> None:
        self.sock = sock
        self._send_lock = threading.Lock()
        self._buf = bytearray()

    @classmethod
    def from_fd(cls, fd: int) -> Pipe:
        """The pipe on an inherited socket file descriptor."""
        return cls(socket.socket(fileno=fd))

    def send(self, message: dict[str, Any]) -> None:
        """Write one map; OSError (BrokenPipeError, ...) when the other side is gone."""
        data = msgpack.packb(message, use_bin_type=True)
        with self._send_lock:
            self.sock.sendall(_LEN.pack(len(data)) + data)

    def recv(self) -> dict[str, Any] | None:
        """The next map, or None at end of file (or when the connection broke)."""
        try:
            header = self._read(_LEN.size)
            if header is None:
                return None
            (n,) = _LEN.unpack(header)
            if n > MAX_FRAME_BYTES:
                raise PipeError(f"a frame of {n} bytes (at most {MAX_FRAME_BYTES})")
            body = self._read(n)
        except OSError:
            return None
        if body is None:
            return None
        try:
            message = msgpack.unpackb(body, raw=False, strict_map_key=False)
        except (ValueError, msgpack.UnpackException) as exc:
            raise PipeError(f"a frame that is not msgpack: {exc}") from None
        if not isinstance(message, dict):
            raise PipeError(f"a frame that is not a map: {type(message).__name__}")
        return message

    def _read(self, n: int) -> bytes | None:
        buf = self._buf
        while len(buf) < n:
            chunk = self.sock.recv(65536)
            if not chunk:
                return None
            buf.extend(chunk)
        out = bytes(buf[:n])
        del buf[:n]
        return out

    def close(self) -> None:
        """Close this end (the other side's recv returns None)."""
        try:
            self.sock.shutdown(socket.SHUT_RDWR)
        except OSError:
            pass
        self.sock.close()
