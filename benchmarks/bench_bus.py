"""Bus benchmark: recorded throughput with zero loss vs raw pub/sub, publish->record latency,
replay timing error, and recorder memory over 1 000 000 messages. Prints one JSON object.

    python benchmarks/bench_bus.py [--seconds 10] [--memory-messages 1000000]
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import psutil

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from bus import codec, keys  # noqa: E402
from bus.config import BusOptions  # noqa: E402
from bus.presence import wait_for_roles  # noqa: E402
from bus.session import open_session  # noqa: E402
from bus.logfile import info, iter_records  # noqa: E402
from geobdi.supervise import ProcessGroup, free_port, geobdi_command, wait_for_port  # noqa: E402


def _pct(values: list[float], q: float) -> float:
    s = sorted(values)
    return s[min(len(s) - 1, int(q * len(s)))] if s else float("nan")


def _router(group: ProcessGroup) -> list[str]:
    port = free_port()
    ep = f"tcp/127.0.0.1:{port}"
    group.start("router", geobdi_command("router", "--listen", ep))
    wait_for_port(port, 15)
    return ["--connect", ep, "--cell", "bench"]


def _pub(group: ProcessGroup, flags: list[str], name: str, count: int, rate: float, wait_for: str) -> None:
    group.start(name, [sys.executable, "-m", "bus.probe", "pub", *flags, "--name", name, "--count", str(count),
                       "--rate", str(rate), "--size", "100", "--wait-for", wait_for, "--linger", "0.5"])


def throughput(tmp: Path, seconds: float) -> dict:
    """Flat-out publisher through the router into the recorder, then into a bare sink (raw rate)."""
    out: dict = {}
    # raw: publisher -> router -> sink that only appends
    with ProcessGroup(log_dir=tmp / "raw") as g:
        flags = _router(g)
        n_raw = 300_000
        g.start("sink", [sys.executable, "-m", "bus.probe", "sink", *flags, "--keys", "cell/bench/**",
                         "--count", str(n_raw), "--timeout", "120", "--out", str(tmp / "raw.tsv"), "--times-only"])
        _pub(g, flags, "raw", n_raw, 0, "sink")
        g.get("raw").proc.wait(180)
        g.get("sink").proc.wait(180)
        rows = (tmp / "raw.tsv").read_text().splitlines()
        t = [int(r.split("\t", 1)[0]) for r in rows]
        out["raw_received"] = len(rows)
        out["raw_msgs_per_s"] = round((len(rows) - 1) / ((t[-1] - t[0]) / 1e9), 1) if len(rows) > 1 else 0.0
    # recorded: same publisher, flat out for about `seconds`
    n_rec = int(out["raw_msgs_per_s"] * seconds) or 100_000
    mcap = tmp / "through.mcap"
    with ProcessGroup(log_dir=tmp / "rec") as g:
        flags = _router(g)
        g.start("recorder", geobdi_command("record", "--out", str(mcap), *flags))
        _pub(g, flags, "rec", n_rec, 0, "recorder")
        g.get("rec").proc.wait(600)
        time.sleep(1.0)
        g.stop("recorder", timeout_s=30)
    summary = info(mcap)
    got = summary.per_key().get("cell/bench/probe/rec", 0)
    times = [r.log_ns for r in iter_records(mcap, ["cell/bench/probe/rec"], log_time_order=False)]
    span = (max(times) - min(times)) / 1e9 if times else 0
    out.update({"recorded_published": n_rec, "recorded": got, "recorded_lost": n_rec - got,
                "recorded_seconds": round(span, 2),
                "recorded_msgs_per_s": round(got / span, 1) if span else 0.0})
    out["recorded_over_raw"] = round(out["recorded_msgs_per_s"] / out["raw_msgs_per_s"], 3) if out["raw_msgs_per_s"] else 0
    return out


def latency(tmp: Path) -> dict:
    """1 kHz stream: recorder receive time minus the sender's stamp (same host clock)."""
    mcap = tmp / "latency.mcap"
    with ProcessGroup(log_dir=tmp / "lat") as g:
        flags = _router(g)
        g.start("recorder", geobdi_command("record", "--out", str(mcap), *flags))
        _pub(g, flags, "lat", 3000, 1000, "recorder")
        g.get("lat").proc.wait(60)
        g.stop("recorder", timeout_s=30)
    lat = [(r.log_ns - r.publish_ns) / 1e6 for r in iter_records(mcap, ["cell/bench/probe/lat"])]
    return {"latency_messages": len(lat), "latency_ms_p50": round(_pct(lat, 0.5), 3),
            "latency_ms_p99": round(_pct(lat, 0.99), 3)}


def replay_timing(tmp: Path) -> dict:
    """Replay a recorded 1 kHz stream at speed 1 into another cell; gap error at a sink process."""
    from mcap.writer import Writer

    from bus.messages import Probe

    src = tmp / "stream.mcap"
    n = 3000
    with open(src, "wb") as f:
        w = Writer(f)
        w.start()
        sid = w.register_schema("Probe/1", "jsonschema", b"{}")
        cid = w.register_channel(keys.probe("bench", "s"), "msgpack", sid,
                                 {"zenoh_encoding": codec.encoding_of(Probe), "kind": "put", "raw": "false"})
        for i in range(n):
            t = 1_700_000_000_000_000_000 + i * 1_000_000
            w.add_message(cid, t, codec.encode(Probe(i + 1, "x" * 80), stamp_ns=t, seq=i + 1), t, i + 1)
        w.finish()
    recv = tmp / "replay.tsv"
    with ProcessGroup(log_dir=tmp / "rep") as g:
        flags = _router(g)
        g.start("sink", [sys.executable, "-m", "bus.probe", "sink", "--connect", flags[1], "--cell", "sim",
                         "--keys", "cell/sim/**", "--count", str(n), "--timeout", "60", "--out", str(recv)])
        with open_session(BusOptions(cell="sim", connect=(flags[1],))) as s:
            wait_for_roles(s, "sim", [("sink", "sink")], timeout_s=30)
        g.start("replay", geobdi_command("replay", str(src), "--connect", flags[1], "--cell", "sim"))
        g.get("replay").proc.wait(60)
        g.get("sink").proc.wait(60)
    t = [int(line.split("\t", 1)[0]) for line in recv.read_text().splitlines()]
    err = [abs((b - a) - 1_000_000) / 1e6 for a, b in zip(t, t[1:])]
    return {"replay_delivered": len(t), "replay_expected": n, "replay_gap_error_ms_p50": round(_pct(err, 0.5), 3),
            "replay_gap_error_ms_p99": round(_pct(err, 0.99), 3)}


def memory(tmp: Path, total: int) -> dict:
    """Recorder RSS while it records `total` messages, sampled against the file size."""
    mcap = tmp / "memory.mcap"
    samples = []
    with ProcessGroup(log_dir=tmp / "mem") as g:
        flags = _router(g)
        rec = g.start("recorder", geobdi_command("record", "--out", str(mcap), *flags))
        _pub(g, flags, "mem", total, 0, "recorder")
        p = psutil.Process(rec.proc.pid)
        pub = g.get("mem").proc
        while pub.poll() is None:
            time.sleep(1.0)
            samples.append((mcap.stat().st_size if mcap.exists() else 0, p.memory_info().rss))
        time.sleep(1.0)
        samples.append((mcap.stat().st_size, p.memory_info().rss))
        g.stop("recorder", timeout_s=60)
    got = info(mcap).per_key().get("cell/bench/probe/mem", 0)
    rss = [s[1] / 2**20 for s in samples]
    half = len(rss) // 2
    return {"memory_messages": got, "memory_lost": total - got, "recorder_rss_mb_max": round(max(rss), 1),
            "recorder_rss_mb_first_half_max": round(max(rss[:half] or rss), 1),
            "recorder_rss_mb_second_half_max": round(max(rss[half:]), 1),
            "file_mb": round(samples[-1][0] / 2**20, 1)}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--seconds", type=float, default=10.0)
    parser.add_argument("--memory-messages", type=int, default=1_000_000)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="bench-bus-") as d:
        tmp = Path(d)
        result = {"benchmark": "bus", "payload_bytes": 100}
        result.update(throughput(tmp, args.seconds))
        result.update(latency(tmp))
        result.update(replay_timing(tmp))
        result.update(memory(tmp, args.memory_messages))
    result["targets"] = {
        "recorded_msgs_per_s>=50000_with_0_lost": result["recorded_msgs_per_s"] >= 50_000 and result["recorded_lost"] == 0,
        "recorded_over_raw>=0.5": result["recorded_over_raw"] >= 0.5,
        "replay_p99_ms<5": result["replay_gap_error_ms_p99"] < 5,
        "replay_all_delivered": result["replay_delivered"] == result["replay_expected"],
        "recorder_rss_mb<200_and_flat": result["recorder_rss_mb_max"] < 200
        and result["recorder_rss_mb_second_half_max"] <= result["recorder_rss_mb_first_half_max"] * 1.2 + 5,
    }
    print(json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
