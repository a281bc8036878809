"""The agent side of a PLC that runs in its own process: the station starts it, talks to it over a pipe, stops it.

`PlcLink(...)` builds (no I/O); `setup()` starts the PLC process (stations.plc.process) with one end
of a socket pair, and returns once the PLC says `ready` (its bus session is open and it scans);
`shutdown()` tells it to stop and waits for it (killing it if it does not go). In between it offers
what the agent's actions need of a PLC — `set_output`, `command`, `reset`, `force`, each a Future
completed when the PLC reports the request done or failed — and keeps the PLC's last state
(`snapshot()`, for the mind inspector) and what the agent perceives (`perceived()`, `on_inputs`).

`heartbeat()` is called from the agent's loop on every cycle; a beat goes down the pipe at most every
`heartbeat_every_s`. Writing never blocks the caller: a thread of its own writes the pipe. If the
PLC process ends unexpectedly, `on_lost(returncode)` is called once and every pending request fails.
"""

from __future__ import annotations

import itertools
import logging
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from concurrent.futures import Future
from pathlib import Path
from typing import Any

from bus.config import BusOptions
from bus.errors import GeobdiError
from stations.outbox import Outbox
from stations.plc.errors import PlcError
from stations.plc.pipe import Pipe, PipeError
from stations.plc.process import bus_options_text
from stations.plc.scan import PlcSnapshot
from stations.plc.tags import Value

log = logging.getLogger(__name__)

READY_TIMEOUT_S = 30.0
STOP_TIMEOUT_S = 5.0


class PlcStartFailed(GeobdiError):
    """The PLC process did not come up."""

    def __init__(self, station: str, why: str) -> None:
        self.station = station
        self.why = why
        super().__init__(f"the PLC of station {station} did not start: {why}")


class RemotePlcError(PlcError):
    """A request the PLC process refused or failed; `kind` is the PLC's error class (InterlockRefused, ...)."""

    def __init__(self, message: str, kind: str) -> None:
        self.kind = kind
        super().__init__(message)


class PlcGone(PlcError):
    """The PLC process ended while a request was pending."""

    def __init__(self, station: str) -> None:
        self.station = station
        super().__init__(f"PLC {station}: its process ended")


class PlcLink:
    """A station's PLC in a child process, seen from the agent's process."""

    def __init__(self, station: str, config_path: Path, options: BusOptions, *, speed: float = 1.0,
                 heartbeat_every_s: float = 0.1, log_level: int = logging.WARNING) -> None:
        self.station = station
        self._argv = [sys.executable, "-m", "stations.plc.process", "--station", station, "--config",
                      str(config_path), "--speed", repr(float(speed)), "--bus", bus_options_text(options),
                      "--log-level", str(log_level)]
        self._hb_every_ns = int(heartbeat_every_s * 1e9)
        self._last_hb_ns = 0
        self.on_inputs: Callable[[dict[str, Value], bool], None] | None = None
        self.on_lost: Callable[[int | None], None] | None = None
        self.proc: subprocess.Popen | None = None
        self._pipe: Pipe | None = None
        self._out: Outbox | None = None
        self._reader: threading.Thread | None = None
        self._ids = itertools.count(1)
        self._pending: dict[int, Future] = {}
        self._lock = threading.Lock()
        self._ready = threading.Event()
        self._failed = ""
        self._snapshot: PlcSnapshot | None = None
        self._perceived: tuple[dict[str, Value], bool] = ({}, False)
        self._stopping = False
        self.lost = False

    @property
    def pid(self) -> int | None:
        return self.proc.pid if self.proc is not None else None

    def setup(self, timeout_s: float = READY_TIMEOUT_S) -> PlcLink:
        """Start the PLC process and wait until it scans (PlcStartFailed otherwise)."""
        ours, theirs = socket.socketpair()
        fd = theirs.fileno()
        try:
            self.proc = subprocess.Popen([*self._argv, "--fd", str(fd)], pass_fds=(fd,), stdin=subprocess.DEVNULL)
        finally:
            theirs.close()
        self._pipe = Pipe(ours)
        self._out = Outbox(self._write, f"{self.station}-to-plc").setup()
        self._reader = threading.Thread(target=self._read, name=f"plc-link-{self.station}", daemon=True)
        self._reader.start()
        deadline = time.monotonic() + timeout_s
        while not self._ready.wait(0.05):
            code = self.proc.poll()
            if self._failed or code is not None or time.monotonic() > deadline:
                why = self._failed or (f"its process exited with code {code}" if code is not None
                                       else f"not ready after {timeout_s:g} s")
                if code is None:
                    self.proc.kill()
                self._stop_process()
                raise PlcStartFailed(self.station, why)
        log.info("PLC %s: its process (pid %d) scans", self.station, self.proc.pid)
        return self

    def _write(self, _key: str, message: dict[str, Any]) -> None:
        try:
            self._pipe.send(message)  # type: ignore[union-attr]
        except OSError:
            pass  # the PLC is gone: the reader has seen it

    def _read(self) -> None:
        pipe = self._pipe
        assert pipe is not None
        while True:
            try:
                message = pipe.recv()
            except PipeError as exc:
                log.error("PLC %s: %s", self.station, exc)
                message = None
            if message is None:
                break
            t = message.get("t")
            if t == "done":
                self._done(message)
            elif t == "inputs":
                self._perceived = (dict(message["inputs"]), bool(message["tripped"]))
                if self.on_inputs is not None:
                    self.on_inputs(*self._perceived)
            elif t == "snap":
                self._snapshot = PlcSnapshot.from_dict(message["snapshot"])
            elif t == "ready":
                self._snapshot = PlcSnapshot.from_dict(message["snapshot"])
                self._perceived = (dict(message["inputs"]), bool(message["tripped"]))
                self._ready.set()
            elif t == "failed":
                self._failed = str(message.get("error", "failed"))
        self._gone()

    def _done(self, message: dict[str, Any]) -> None:
        with self._lock:
            fut = self._pending.pop(message.get("id"), None)
        if fut is None:
            return
        if "error" in message:
            fut.set_exception(RemotePlcError(message["error"], message.get("error_type", "PlcError")))
        else:
            fut.set_result(True)

    def _gone(self) -> None:
        self.lost = True
        with self._lock:
            pending, self._pending = list(self._pending.values()), {}
        for fut in pending:
            fut.set_exception(PlcGone(self.station))
        if self._stopping or not self._ready.is_set():
            return
        code = None
        if self.proc is not None:
            try:
                code = self.proc.wait(2.0)
            except subprocess.TimeoutExpired:
                code = None
        log.error("PLC %s: its process ended (code %s)", self.station, code)
        if self.on_lost is not None:
            self.on_lost(code)

    # ---- what the agent's actions need ------------------------------------------------------------
    def _request(self, kind: str, *args: Any) -> Future:
        fut: Future = Future()
        fut.set_running_or_notify_cancel()
        if self.lost:
            fut.set_exception(PlcGone(self.station))
            return fut
        rid = next(self._ids)
        with self._lock:
            self._pending[rid] = fut
        assert self._out is not None
        self._out.post("req", {"t": "req", "id": rid, "kind": kind, "args": list(args)})
        return fut

    def set_output(self, tag: str, value: object) -> Future:
        """Write an output (done at the PLC scan that wrote it)."""
        return self._request("set", tag, value)

    def command(self, device: str, command: str, args: tuple[str, ...] = ()) -> Future:
        """Give a device a command (done when the device reports done)."""
        return self._request("command", device, command, list(args))

    def reset(self) -> Future:
        """Clear a watchdog trip."""
        return self._request("reset")

    def force(self, tag: str, value: object | None) -> Future:
        """Force an input (None releases it)."""
        return self._request("force", tag, value)

    def heartbeat(self) -> None:
        """The agent is alive (called from its loop, as often as it likes)."""
        now = time.monotonic_ns()
        if now - self._last_hb_ns >= self._hb_every_ns and self._out is not None:
            self._last_hb_ns = now
            self._out.post_latest("hb", {"t": "hb"})

    def arm(self, timeout_s: float = 1.0) -> None:
        """Send a first heartbeat now and wait until it is written: the watchdog watches from here on."""
        self._last_hb_ns = time.monotonic_ns()
        if self._out is not None:
            self._out.post_latest("hb", {"t": "hb"})
            self._out.flush(timeout_s)

    def snapshot(self) -> PlcSnapshot:
        """The PLC's state as it last reported it."""
        snap = self._snapshot
        return snap if snap is not None else PlcSnapshot(self.station, 0, {}, {}, {}, False, "", 0, {})

    def perceived(self) -> tuple[dict[str, Value], bool]:
        """What the agent perceives of the PLC now: the perceivable inputs and whether it is tripped."""
        return self._perceived

    # ---- stopping ----------------------------------------------------------------------------------
    def shutdown(self, timeout_s: float = STOP_TIMEOUT_S) -> int | None:
        """Tell the PLC to drive safe and stop; wait for its process (killed after timeout_s). Its exit code."""
        self._stopping = True
        if self._out is not None:
            self._out.post("req", {"t": "stop"})
            self._out.shutdown(1.0)
        return self._stop_process(timeout_s)

    def _stop_process(self, timeout_s: float = STOP_TIMEOUT_S) -> int | None:
        self._stopping = True
        proc = self.proc
        code = None
        if proc is not None:
            try:
                code = proc.wait(timeout_s)
            except subprocess.TimeoutExpired:
                log.warning("PLC %s: its process did not stop within %g s; killed", self.station, timeout_s)
                proc.kill()
                code = proc.wait()
        if self._pipe is not None:
            self._pipe.close()
        if self._reader is not None and self._reader is not threading.current_thread():
            self._reader.join(1.0)
        return code
