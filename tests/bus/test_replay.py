"""Replay options: key filters, start offset, max speed, loop, deletes; through a real router."""

from __future__ import annotations

import threading
import time
from pathlib import Path

import zenoh
from mcap.writer import Writer

from bus import codec, keys
from bus.config import BusOptions
from bus.messages import Probe
from bus.replay import Replayer, ReplayOptions
from bus.session import open_session
from tests.conftest import announce_subscribed

T0 = 1_700_000_000_000_000_000


def _recording(path: Path) -> None:
    """Two keys at 100 Hz for 1 s, then a delete on the first key."""
    with open(path, "wb") as f:
        w = Writer(f)
        w.start()
        sid = w.register_schema("Probe/1", "jsonschema", b"{}")
        meta = {"zenoh_encoding": codec.encoding_of(Probe), "kind": "put", "raw": "false"}
        a = w.register_channel(keys.probe("rec", "a"), "msgpack", sid, meta)
        b = w.register_channel(keys.probe("rec", "b"), "msgpack", sid, meta)
        d = w.register_channel(keys.probe("rec", "a"), "", 0, {"zenoh_encoding": "zenoh/bytes", "kind": "delete",
                                                               "raw": "false"})
        p = w.register_channel(keys.alive("rec", "probe", "a"), "", 0,
                               {"zenoh_encoding": "zenoh/bytes", "kind": "put", "raw": "false", "presence": "true"})
        w.add_message(p, T0, b"", T0, 0)
        for i in range(100):
            t = T0 + i * 10_000_000
            w.add_message(a, t, codec.encode(Probe(i), stamp_ns=t, seq=i + 1), t, i + 1)
            w.add_message(b, t + 1, codec.encode(Probe(1000 + i), stamp_ns=t, seq=i + 1), t, i + 1)
        w.add_message(d, T0 + 1_000_000_000, b"", T0 + 1_000_000_000, 0)
        w.finish()


class _Collector:
    def __init__(self, session: zenoh.Session, expr: str) -> None:
        self.items: list[tuple[str, str, int | None]] = []
        self.cond = threading.Condition()
        self.sub = session.declare_subscriber(expr, self._on)

    def _on(self, s: zenoh.Sample) -> None:
        with self.cond:
            if s.kind == zenoh.SampleKind.DELETE:
                self.items.append((str(s.key_expr), "delete", None))
            else:
                env = codec.decode(str(s.key_expr), s.payload.to_bytes(), str(s.encoding))
                self.items.append((str(s.key_expr), "put", env.message.n))
            self.cond.notify_all()

    def wait(self, n: int, timeout_s: float = 10) -> list:
        deadline = time.monotonic() + timeout_s
        with self.cond:
            while len(self.items) < n and time.monotonic() < deadline:
                self.cond.wait(0.1)
            return list(self.items)


def _sessions(router):
    opts = BusOptions(cell="rec", connect=(router.endpoint,))
    return open_session(opts), open_session(opts)


def test_max_speed_filter_and_recell_with_delete(router, tmp_path: Path) -> None:
    src = tmp_path / "r.mcap"
    _recording(src)
    pub_s, sub_s = _sessions(router)
    with pub_s, sub_s:
        col = _Collector(sub_s, "cell/out/**")
        announce_subscribed(sub_s, pub_s, "out", "collector")
        started = time.monotonic()
        stats = Replayer(pub_s, src, ReplayOptions(max_speed=True, key_exprs=("cell/rec/probe/a",),
                                                   cell="out")).run()
        assert time.monotonic() - started < 0.8  # the recording spans 1 s
        got = col.wait(101)
        assert stats.published == 101  # 100 puts + the delete; presence is not replayed
        assert [g[2] for g in got[:100]] == list(range(100))
        assert got[-1] == ("cell/out/probe/a", "delete", None)
        assert {g[0] for g in got} == {"cell/out/probe/a"}


def test_start_offset_skips_the_beginning(router, tmp_path: Path) -> None:
    src = tmp_path / "r.mcap"
    _recording(src)
    pub_s, sub_s = _sessions(router)
    with pub_s, sub_s:
        col = _Collector(sub_s, "cell/off/probe/b")
        announce_subscribed(sub_s, pub_s, "off", "collector")
        Replayer(pub_s, src, ReplayOptions(speed=4.0, start_offset_s=0.5, key_exprs=("cell/rec/probe/b",),
                                           cell="off")).run()
        got = col.wait(50)
        assert [g[2] for g in got] == list(range(1050, 1100))


def test_loop_repeats_until_stopped(router, tmp_path: Path) -> None:
    src = tmp_path / "r.mcap"
    _recording(src)
    pub_s, sub_s = _sessions(router)
    with pub_s, sub_s:
        col = _Collector(sub_s, "cell/lp/probe/a")
        announce_subscribed(sub_s, pub_s, "lp", "collector")
        stop = threading.Event()
        rep = Replayer(pub_s, src, ReplayOptions(max_speed=True, loop=True, key_exprs=("cell/rec/probe/a",),
                                                 cell="lp"))
        t = threading.Thread(target=rep.run, args=(stop,))
        t.start()
        col.wait(350)
        stop.set()
        t.join(5)
        assert not t.is_alive()
        assert rep.stats.passes >= 3
        puts = [g[2] for g in col.items if g[1] == "put"]
        assert puts[:200] == list(range(100)) * 2
