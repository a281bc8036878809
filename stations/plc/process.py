"""The PLC as its own controller: the process a station starts for its PLC (`python -m stations.plc.process`).

A real PLC is hardware of its own: it keeps scanning, and its watchdog keeps watching, whatever
happens to the computer that runs the agent. So a station's PLC runs here, in a child process of the
station, with its own Zenoh session: it scans, runs the device models and interlocks, and publishes
its I/O images and status on `cell/<c>/plc/NAME/in|out|status`. It talks to the agent side
(stations.plc.link) over a local pipe (stations.plc.pipe): heartbeats and action requests come in,
completions, perceived input changes and its state go out.

When the agent side stops answering (the station process frozen, SIGSTOP) the heartbeats stop and
the watchdog trips at `watchdog_ms`: outputs safe, published. When the agent side is gone (end of
file on the pipe: the station died) the PLC drives its outputs safe, publishes that, and exits; an
orderly `stop` from the station does the same. SIGINT is ignored (a Ctrl-C in a terminal reaches the
station too, which stops its PLC in order); SIGTERM drives safe and exits.
"""

from __future__ import annotations

import argparse
import json
import logging
import signal
import sys
import threading
import time
from collections.abc import Callable
from concurrent.futures import Future
from pathlib import Path
from typing import Any

import zenoh

from bus import codec, keys
from bus.config import BusOptions
from bus.errors import BusError, DecodeError, GeobdiError
from bus.messages import GeometryAudit
from bus.session import Bus, open_session
from geometry_server.client import GeometryClient
from stations.clock import Clock, SimClock
from stations.config import StationConfig, load_stations_config
from stations.devices import build_devices
from stations.outbox import Outbox
from stations.plc.field import Catalog, Field, read_catalog
from stations.plc.pipe import Pipe, PipeError
from stations.plc.scan import Plc, PlcSnapshot
from stations.plc.world import CHANGES, WorldView

log = logging.getLogger(__name__)

SNAPSHOT_EVERY_NS = 500_000_000
"""The agent side gets the PLC's state on every change, and at least this often (its scan count moves on)."""
TRIP_WAIT_S = 2.0
"""How long the PLC waits, when it ends, for the scan that drives the outputs safe and for that to be published."""

END_REASONS = {
    "eof": "the agent's process is gone (its pipe closed)",
    "stop": "the station stopped",
    "signal": "the PLC process was stopped (SIGTERM)",
    "pipe": "the pipe to the agent carried garbage",
}


class PlcController:
    """One station's PLC in its own process: the scan, its bus publishing and the pipe to its agent.

    Build (no I/O), `setup()` starts publishing, scanning and reading the pipe and tells the agent side
    `ready`; `wait()` returns why it ended (a key of END_REASONS); `shutdown(why)` drives the outputs
    safe, publishes that, and stops.
    """

    def __init__(self, config: StationConfig, bus: Bus, pipe: Pipe, clock: Clock, *,
                 catalog: Catalog | None = None) -> None:
        self.config = config
        self.name = config.name
        self.bus = bus
        self._pipe = pipe
        cell = bus.cell
        self._keys = {"in": keys.plc(cell, self.name, "in"), "out": keys.plc(cell, self.name, "out"),
                      "status": keys.plc_status(cell, self.name)}
        self.outbox = Outbox(bus.put, f"{self.name}-plc")
        self._to_agent = Outbox(self._send, f"{self.name}-pipe")
        self.geometry = GeometryClient(bus, requester=f"{self.name}-plc")
        self.world = WorldView(self.geometry.ask_async)
        self._subs: list[zenoh.Subscriber] = []
        self.field = Field(self.name, cell, self.world, self.geometry.ask_async, self._publish_field,
                           self._subscribe, catalog or Catalog())
        pc = config.plc
        self.plc = Plc(pc, clock, build_devices(pc.devices, pc.tags, self.field), publish=self._publish,
                       on_inputs=self._on_inputs, on_scan=self._on_scan, sensors=self.world)
        self._last_state: tuple | None = None
        self._last_snap_ns = 0
        self._ended = threading.Event()
        self._why = ""
        self._reader: threading.Thread | None = None

    # ---- toward the agent ------------------------------------------------------------------------
    def _send(self, _key: str, message: dict[str, Any]) -> None:
        try:
            self._pipe.send(message)
        except OSError:
            pass  # the agent side is gone: the reader sees the end of file and ends the PLC

    def _publish(self, kind: str, message: object) -> None:
        # I/O images: the newest supersedes one not yet sent (DROP traffic); status changes all go out
        if kind == "status":
            self.outbox.post(self._keys[kind], message)
        else:
            self.outbox.post_latest(self._keys[kind], message)

    def _publish_field(self, key: str, message: object, latest: bool = True) -> None:
        if latest:
            self.outbox.post_latest(key, message)
        else:
            self.outbox.post(key, message)

    def _subscribe(self, key: str, callback: Callable[[Any], None]) -> None:
        def on_sample(sample: zenoh.Sample) -> None:
            try:
                env = codec.decode(str(sample.key_expr), sample.payload.to_bytes(), str(sample.encoding))
            except DecodeError as exc:
                log.warning("PLC %s: %s", self.name, exc)
                return
            callback(env.message)

        self._subs.append(self.bus.session.declare_subscriber(key, on_sample))

    def _on_audit(self, message: Any) -> None:
        # a world change served to anyone: the sensors that look at the world read it again
        if isinstance(message, GeometryAudit) and isinstance(message.request, dict) \
                and message.request.get("kind") in CHANGES:
            self.world.changed()

    def _on_inputs(self, inputs: dict, tripped: bool) -> None:
        self._to_agent.post("pipe", {"t": "inputs", "inputs": inputs, "tripped": tripped})

    def _on_scan(self, snap: PlcSnapshot) -> None:
        self.world.tick()
        state = (snap.inputs, snap.outputs, snap.forced, snap.tripped, snap.reason, snap.overruns, snap.running)
        now = time.monotonic_ns()
        if state != self._last_state or now - self._last_snap_ns >= SNAPSHOT_EVERY_NS:
            self._last_state = state
            self._last_snap_ns = now
            self._to_agent.post_latest("snap", {"t": "snap", "snapshot": snap.as_dict()})

    # ---- from the agent --------------------------------------------------------------------------
    def _read(self) -> None:
        pipe, plc = self._pipe, self.plc
        while True:
            try:
                message = pipe.recv()
            except PipeError as exc:
                log.error("PLC %s: %s", self.name, exc)
                self.end("pipe")
                return
            if message is None:
                self.end("eof")
                return
            t = message.get("t")
            if t == "hb":
                plc.heartbeat()
            elif t == "req":
                self._request(message)
            elif t == "stop":
                self.end("stop")
                return
            else:
                log.warning("PLC %s: unknown message %r from the agent", self.name, t)

    def _request(self, message: dict[str, Any]) -> None:
        rid, kind, args = message.get("id"), message.get("kind"), list(message.get("args", ()))
        plc = self.plc
        try:
            if kind == "set":
                fut = plc.set_output(args[0], args[1])
            elif kind == "command":
                fut = plc.command(args[0], args[1], tuple(args[2]) if len(args) > 2 else ())
            elif kind == "reset":
                fut = plc.reset()
            elif kind == "force":
                fut = plc.force(args[0], args[1])
            else:
                raise ValueError(f"unknown request {kind!r}")
        except (IndexError, TypeError, ValueError) as exc:
            self._to_agent.post("pipe", {"t": "done", "id": rid, "error": f"PLC {self.name}: bad request: {exc}",
                                         "error_type": "PlcError"})
            return

        def done(f: Future) -> None:
            exc = f.exception()
            reply: dict[str, Any] = {"t": "done", "id": rid}
            if exc is not None:
                reply.update(error=str(exc), error_type=type(exc).__name__)
            self._to_agent.post("pipe", reply)

        fut.add_done_callback(done)

    # ---- life ------------------------------------------------------------------------------------
    def setup(self) -> PlcController:
        """Start publishing, scanning and reading the pipe; tell the agent side `ready`."""
        self.outbox.setup()
        self._to_agent.setup()
        if self._uses_world():
            self._subscribe(keys.geometry_audit(self.bus.cell), self._on_audit)
        else:
            self.world.tick = lambda: None   # nothing here looks at the world: ask the geometry server nothing
        inputs, tripped = self.plc.perceived()
        self._to_agent.post("pipe", {"t": "ready", "snapshot": self.plc.snapshot().as_dict(), "inputs": inputs,
                                     "tripped": tripped})
        self.plc.setup()
        self._reader = threading.Thread(target=self._read, name=f"plc-pipe-{self.name}", daemon=True)
        self._reader.start()
        return self

    def end(self, why: str) -> None:
        """Make wait() return `why` (the first reason given wins)."""
        if not self._ended.is_set():
            self._why = why
            self._ended.set()

    def wait(self, timeout_s: float | None = None) -> str:
        """Block until the PLC must end; returns why (a key of END_REASONS), or '' on time-out."""
        self._ended.wait(timeout_s)
        return self._why

    def shutdown(self, why: str) -> None:
        """Drive the outputs safe (published), then stop scanning and publishing."""
        try:
            level = logging.INFO if why == "stop" else logging.WARNING   # an orderly stop is no alarm
            self.plc.trip(END_REASONS.get(why, why), level).result(TRIP_WAIT_S)
        except Exception as exc:  # noqa: BLE001 - the scan thread is gone: nothing left to drive
            log.warning("PLC %s: could not drive the outputs safe: %s", self.name, exc)
        self.outbox.flush(TRIP_WAIT_S)
        self.plc.shutdown()
        for sub in self._subs:
            try:
                sub.undeclare()
            except zenoh.ZError:
                pass
        self.geometry.close()
        self.outbox.shutdown()
        self._to_agent.shutdown(0.5)

    def _uses_world(self) -> bool:
        return any(getattr(d, "uses_world", False) for d in self.plc.devices.values())


def bus_options_text(options: BusOptions) -> str:
    """The station's bus options for its PLC process (a JSON map; the PLC never listens where the station does)."""
    return json.dumps({"cell": options.cell, "connect": list(options.connect), "mode": options.mode,
                       "zenoh_config": str(options.zenoh_config) if options.zenoh_config else None})


def _bus_options(text: str) -> BusOptions:
    d = json.loads(text)
    mode = d.get("mode", "client")
    listen = '["tcp/127.0.0.1:0"]' if mode == "peer" else "[]"
    return BusOptions(cell=d["cell"], connect=tuple(d.get("connect", ())), mode=mode,
                      zenoh_config=Path(d["zenoh_config"]) if d.get("zenoh_config") else None,
                      extra={"listen/endpoints": listen})


def main(argv: list[str] | None = None) -> int:
    """The PLC process: started by the station with the socket of its pipe as `--fd`."""
    p = argparse.ArgumentParser(prog="python -m stations.plc.process")
    p.add_argument("--station", required=True)
    p.add_argument("--config", required=True, type=Path)
    p.add_argument("--speed", type=float, default=1.0)
    p.add_argument("--fd", type=int, required=True)
    p.add_argument("--bus", required=True, help="the station's bus options, JSON")
    p.add_argument("--log-level", type=int, default=logging.WARNING)
    args = p.parse_args(argv)
    logging.basicConfig(level=args.log_level, stream=sys.stderr,
                        format=f"%(levelname)s plc {args.station} %(name)s: %(message)s")
    pipe = Pipe.from_fd(args.fd)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    controller_box: list[PlcController] = []
    early_stop = threading.Event()

    def on_term(*_: object) -> None:
        early_stop.set()
        if controller_box:
            controller_box[0].end("signal")

    signal.signal(signal.SIGTERM, on_term)
    try:
        config = load_stations_config(args.config).station(args.station)
        session = open_session(_bus_options(args.bus))
    except (GeobdiError, BusError) as exc:
        _say_failed(pipe, str(exc))
        return 2
    with session:
        bus = Bus(session, _bus_options(args.bus).cell)
        controller = PlcController(config, bus, pipe, SimClock(args.speed), catalog=read_catalog(args.config))
        controller_box.append(controller)
        if early_stop.is_set():
            controller.end("signal")
        try:
            controller.setup()
            why = controller.wait()
        finally:
            controller.shutdown(controller.wait(0) or "signal")
        bus.close()
    log.info("PLC %s: ended: %s", args.station, END_REASONS.get(why, why))
    return 0


def _say_failed(pipe: Pipe, error: str) -> None:
    try:
        pipe.send({"t": "failed", "error": error})
    except OSError:
        pass


if __name__ == "__main__":
    sys.exit(main())
