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


def test_start_offset_counts_from_the_recording_start_not_the_first_selected_message(tmp_path: Path) -> None:
    from bus.logfile import info
    from bus.replay import count_selected, selected_records

    src = tmp_path / "late.mcap"
    with open(src, "wb") as f:  # presence at T0; key b only from T0 + 0.5 s, 50 messages 10 ms apart
        w = Writer(f)
        w.start()
        sid = w.register_schema("Probe/1", "jsonschema", b"{}")
        p = w.register_channel(keys.alive("rec", "probe", "b"), "", 0,
                               {"zenoh_encoding": "zenoh/bytes", "kind": "put", "raw": "false", "presence": "true"})
        b = w.register_channel(keys.probe("rec", "b"), "msgpack", sid,
                               {"zenoh_encoding": codec.encoding_of(Probe), "kind": "put", "raw": "false"})
        w.add_message(p, T0, b"", T0, 0)
        for i in range(50):
            t = T0 + 500_000_000 + i * 10_000_000
            w.add_message(b, t, codec.encode(Probe(i), stamp_ns=t, seq=i + 1), t, i + 1)
        w.finish()
    assert info(src).start_ns == T0
    opts = ReplayOptions(key_exprs=("cell/rec/probe/b",), start_offset_s=0.7)
    assert count_selected(src, opts) == 30  # from T0 + 0.7 s; counted from b's first message it would be none
    assert [r.log_ns - T0 for r in selected_records(src, opts, T0)][0] == 700_000_000
    assert count_selected(src, ReplayOptions(start_offset_s=1.0)) == 0
    assert count_selected(src, ReplayOptions()) == 50
    assert count_selected(src, ReplayOptions(include_presence=True)) == 51


def _record_two_bursts(procs, router, out: Path, cell: str) -> None:
    """A real recording: the recorder, then 20 probe messages on `a`, then (another process) 20 on `b`."""
    from geobdi.supervise import geobdi_command
    from tests.conftest import probe_argv

    procs.start("recorder", geobdi_command("record", "--out", str(out), *router.flags(cell)))
    for name in ("a", "b"):  # one after the other, so b's messages come well after the recording's start
        procs.start(name, probe_argv("pub", *router.flags(cell), "--name", name, "--count", "20", "--rate", "100",
                                     "--wait-for", "recorder"))
        assert procs.get(name).proc.wait(30) == 0, procs.output(name)
    assert procs.stop("recorder") == 0, procs.output("recorder")


def test_replay_cli_offset_presence_and_nothing_on_a_real_recording(procs, router, tmp_path: Path) -> None:
    from bus.logfile import info, iter_records
    from tests.conftest import run_geobdi

    out = tmp_path / "real.mcap"
    _record_two_bursts(procs, router, out, "rr")
    start_ns = info(out).start_ns
    b = [r.log_ns for r in iter_records(out) if r.key == "cell/rr/probe/b"]
    assert len(b) == 20 and b[0] - start_ns > 150_000_000  # counting from b's first message would differ
    offset_s = ((b[9] + b[10]) / 2 - start_ns) / 1e9       # between b's 10th and 11th message

    pub_s, sub_s = _sessions(router)
    with pub_s, sub_s:
        col = _Collector(sub_s, "cell/rr2/**")
        events: list[tuple[str, str]] = []
        cond = threading.Condition()

        def on_presence(s: zenoh.Sample) -> None:
            with cond:
                events.append((str(s.key_expr), "put" if s.kind == zenoh.SampleKind.PUT else "delete"))
                cond.notify_all()

        live = sub_s.liveliness().declare_subscriber("cell/rr3/@alive/**", on_presence)
        announce_subscribed(sub_s, pub_s, "rr2", "collector")

        res = run_geobdi("replay", str(out), "--connect", router.endpoint, "--cell", "rr2", "--max-speed",
                         "--keys", "cell/rr/probe/b", "--start-offset", f"{offset_s:.6f}")
        assert res.returncode == 0, res.stderr
        assert "10 messages published" in res.stderr
        assert [g[2] for g in col.wait(10)] == list(range(11, 21))

        res = run_geobdi("replay", str(out), "--connect", router.endpoint, "--cell", "rr3", "--max-speed",
                         "--include-presence")
        assert res.returncode == 0, res.stderr
        assert "presence samples)" in res.stderr
        wanted = {(f"cell/rr3/@alive/probe/{n}", kind) for n in ("a", "b") for kind in ("put", "delete")}
        deadline = time.monotonic() + 10
        with cond:
            while not wanted <= set(events) and time.monotonic() < deadline:
                cond.wait(0.1)
            seen = list(events)
        assert wanted <= set(seen), seen
        assert seen.index(("cell/rr3/@alive/probe/a", "put")) < seen.index(("cell/rr3/@alive/probe/a", "delete"))
        live.undeclare()

    for flags, why in ((["--start-offset", "1000"], "--start-offset 1000 s is past the end of the recording"),
                       (["--keys", "cell/rr/nothing/**"], "no message on cell/rr/nothing/**")):
        res = run_geobdi("replay", str(out), "--connect", router.endpoint, "--cell", "rr4", *flags)
        assert res.returncode == 3
        assert res.stderr.startswith(f"geobdi replay: warning: nothing to replay: {why}")
