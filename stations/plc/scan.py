"""The PLC: a fixed scan cycle over the I/O image, on a thread of its own.

Each scan: the device models advance their physics under the outputs written last scan (the field);
the inputs are read (the field, with forced values on top); the logic runs — the requests queued by
the agent (each output checked against the interlocks), the watchdog, the progress of running
commands; the outputs are written. Then input changes go to `on_inputs` (the agent's percepts) and
changed images to `publish` — which must only queue (stations.outbox): nothing may hold up a scan.

Requests (`set_output`, `command`, `force`, `reset`) may come from any thread; each returns a
Future completed by the scan that carries it out (set_output: the scan that wrote it; command: the
scan at which the device reports done), or failed with a PlcError that says why (an interlock by
name, a device fault, a time-out in simulated time, the watchdog).

A scan that ends after the next one should have started is an overrun: counted, and the missed
starts are skipped (the period stays fixed, as a PLC's does).
"""

from __future__ import annotations

import logging
import threading
from collections import deque
from collections.abc import Callable, Mapping
from concurrent.futures import Future
from dataclasses import dataclass, field
from typing import Any, Protocol

from bus.messages import PlcImage, PlcStatus
from stations.clock import Clock
from stations.plc.config import PlcConfig
from stations.plc.device import Device
from stations.plc.errors import (BadCommand, BadTagValue, CommandAborted, DeviceFault, DeviceTimeout, InterlockRefused,
                                 PlcError, UnknownDevice, UnknownTag, WatchdogTripped)
from stations.plc.interlocks import first_refusal
from stations.plc.tags import Value, coerce
from stations.plc.watchdog import Watchdog

log = logging.getLogger(__name__)

INTERVALS_KEPT = 4096
"""Scan start-to-start intervals kept for stats() (the benchmark reads p50/p99 from them)."""


@dataclass(frozen=True, slots=True)
class PlcSnapshot:
    """A consistent copy of the PLC's state after one scan."""

    station: str
    scan: int
    inputs: dict[str, Value]
    outputs: dict[str, Value]
    forced: dict[str, Value]
    tripped: bool
    reason: str
    overruns: int
    running: dict[str, str]          # device -> the command it is carrying out
    devices: dict[str, dict[str, Any]] = field(default_factory=dict)   # device -> what it holds (a tool, a part)

    def as_dict(self) -> dict[str, Any]:
        """Plain data (the mind's `plc` map; what the PLC process sends its agent)."""
        return {"station": self.station, "scan": self.scan, "inputs": self.inputs, "outputs": self.outputs,
                "forced": self.forced, "tripped": self.tripped, "reason": self.reason, "overruns": self.overruns,
                "running": self.running, "devices": self.devices}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> PlcSnapshot:
        return cls(d["station"], d["scan"], dict(d["inputs"]), dict(d["outputs"]), dict(d["forced"]),
                   bool(d["tripped"]), d["reason"], d["overruns"], dict(d["running"]), dict(d.get("devices", {})))


@dataclass
class _Running:
    device: Device
    command: str
    args: tuple[str, ...]
    future: Future
    deadline_sim_ns: int

    @property
    def text(self) -> str:
        return f"{self.command}({','.join(self.args)})" if self.args else self.command


class Sensors(Protocol):
    """Field readings that come from elsewhere (the geometry server's world) and can be asked afresh."""

    def refresh(self) -> int:
        """Ask for a fresh reading; a ticket for fresh()."""

    def fresh(self, ticket: int) -> bool:
        """Whether a reading asked for at or after `ticket` has arrived (or the asking has failed)."""


FRESH_WAIT_NS = 500_000_000
"""A request for an output that an interlock guards waits, on a PLC with sensors fed from the bus (the
geometry server's world), for a reading taken after the request came — at most this long (real time),
then it is checked on the newest reading there is. Such a sensor may lag the agent's own news by a few
milliseconds (the arm has just left the fixture); an interlock must not judge on a reading older than
the request, in either direction."""


class Plc:
    """One station's PLC. Build (no I/O, no thread), `setup()` starts the scan thread, `shutdown()` stops it.

    `publish(kind, message)` gets PlcImage for kind "in"/"out" and PlcStatus for "status";
    `on_inputs(inputs, tripped)` gets the perceivable inputs whenever one of them changed (beyond its deadband);
    `on_scan(snapshot)` the state after every scan. All are called on the scan thread and must return at once.
    The futures of a scan are completed at its end, after its inputs went to `on_inputs`.
    """

    def __init__(self, config: PlcConfig, clock: Clock, devices: Mapping[str, Device] | None = None, *,
                 publish: Callable[[str, Any], None] | None = None,
                 on_inputs: Callable[[dict[str, Value], bool], None] | None = None,
                 on_scan: Callable[[PlcSnapshot], None] | None = None, sensors: Sensors | None = None) -> None:
        self.config = config
        self.station = config.station
        self._clock = clock
        self.devices: dict[str, Device] = dict(devices or {})
        self._publish = publish
        self._on_inputs = on_inputs
        self._on_scan = on_scan
        self._sensors = sensors
        self._held: list[tuple[str, tuple, Future, int, int]] = []   # waiting for fresh readings
        self._guarded = frozenset(lock.output for lock in config.interlocks)
        self._failures: list[tuple[Future, PlcError]] = []
        self._period_ns = int(config.scan_period_ms * 1e6)
        self._publish_every_ns = int(config.publish_every_s * 1e9)
        self.watchdog = Watchdog(int(config.watchdog_ms * 1e6))
        self._field: dict[str, Value] = {t.name: t.init for t in config.inputs()}
        self._inputs: dict[str, Value] = dict(self._field)
        self._outputs: dict[str, Value] = {t.name: t.init for t in config.outputs()}
        self._forced: dict[str, Value] = {}
        self._perceived: dict[str, Value] = {t.name: t.init for t in config.inputs() if t.percept}
        self._requests: deque[tuple[str, tuple, Future, bool]] = deque()
        self._running: dict[str, _Running] = {}
        self._heartbeat_ns: int | None = None
        self._reason = ""
        self._perceived_tripped = False
        self._snapshot: PlcSnapshot | None = None   # replaced whole after each scan: readers need no lock
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.scans = 0
        self.overruns = 0
        self.max_scan_ns = 0
        self.intervals_ns: deque[int] = deque(maxlen=INTERVALS_KEPT)
        self._last_start_ns: int | None = None
        self._last_published_ns: dict[str, int] = {}
        self._dirty = {"in": True, "out": True, "status": True}
        self._inputs_changed = True

    # ------------------------------------------------------------------------------------------
    # requests, from any thread
    def set_output(self, tag: str, value: object) -> Future:
        """Write an output; done at the scan that wrote it, or failed (interlock, tripped, bad value)."""
        spec = self.config.tags.get(tag)
        if spec is None:
            return _failed(UnknownTag(self.station, tag, tuple(t.name for t in self.config.outputs())))
        if not spec.is_output:
            return _failed(BadTagValue(self.station, tag, "is an input: the field writes it, not the agent"))
        try:
            v = coerce(self.station, spec, value)
        except PlcError as exc:
            return _failed(exc)
        return self._request("set", (tag, v))

    def command(self, device: str, command: str, args: tuple[str, ...] = ()) -> Future:
        """Give a device a command (with arguments: `lock(gr3)`); done when the device reports it done, failed
        on a bad argument, an interlock, a fault or a time-out."""
        d = self.devices.get(device)
        if d is None:
            return _failed(UnknownDevice(self.station, f"device {device!r}", tuple(self.devices)))
        if command not in d.commands():
            return _failed(UnknownDevice(self.station, f"command {command!r} of {device}", d.commands()))
        return self._request("command", (device, command, tuple(args)))

    def force(self, tag: str, value: object | None) -> Future:
        """Force an input to `value` whatever the field says (None releases the force), as a PLC's I/O forcing."""
        spec = self.config.tags.get(tag)
        if spec is None or spec.is_output:
            return _failed(UnknownTag(self.station, tag, tuple(t.name for t in self.config.inputs())))
        try:
            v = None if value is None else coerce(self.station, spec, value)
        except PlcError as exc:
            return _failed(exc)
        return self._request("force", (tag, v))

    def reset(self) -> Future:
        """Clear a watchdog trip (fails while the heartbeat is still missing)."""
        return self._request("reset", ())

    def trip(self, reason: str, level: int = logging.WARNING) -> Future:
        """Drive the outputs safe at the next scan and latch, as the watchdog does (the agent's process is
        gone, the station stops); done at that scan, logged at `level`. A PLC already tripped keeps its
        first reason."""
        return self._request("trip", (reason, level))

    def heartbeat(self) -> None:
        """The agent is alive (called from its loop)."""
        self._heartbeat_ns = self._clock.monotonic_ns()

    def _request(self, kind: str, args: tuple) -> Future:
        fut: Future = Future()
        fut.set_running_or_notify_cancel()
        self._requests.append((kind, args, fut, False))
        return fut

    # ------------------------------------------------------------------------------------------
    # the scan
    def scan_once(self) -> None:
        """One scan: field -> read inputs -> logic (requests, watchdog, commands) -> write outputs -> report."""
        clock = self._clock
        sim = clock.sim_ns()
        now = clock.monotonic_ns()
        # refused requests whose fresh readings have come (taken before the physics reads them)
        held = self._held
        due = []
        if held:
            sensors = self._sensors
            due = [h for h in held if now >= h[4] or (sensors is not None and sensors.fresh(h[3]))]
            self._held = [h for h in held if h not in due]
        # the field: physics under the outputs written last scan
        for d in self.devices.values():
            d.simulate(self._outputs, self._field, sim)
        # read inputs
        inputs = dict(self._field)
        inputs.update(self._forced)
        outputs = dict(self._outputs)
        written: list[Future] = []
        # logic: the watchdog first (a request in the scan that trips is refused), then the agent's requests
        hb = self._heartbeat_ns
        if hb is not None:
            self.watchdog.feed(hb)
        if self.watchdog.check(now):
            self._trip(f"no heartbeat from the agent for {self.watchdog.starved_ns(now) / 1e6:.0f} ms "
                       f"(watchdog {self.config.watchdog_ms:g} ms)", outputs)
        requests = self._requests
        for h in due:
            requests.appendleft((h[0], h[1], h[2], True))
        while requests:
            kind, args, fut, waited = requests.popleft()
            if not waited and self._sensors is not None and self._guarded and self._wants_fresh(kind, args):
                self._held.append((kind, args, fut, self._sensors.refresh(), now + FRESH_WAIT_NS))
                continue
            try:
                if kind == "set":
                    self._check_writable(args[0], args[1], inputs, outputs)
                    outputs[args[0]] = args[1]
                    written.append(fut)
                elif kind == "command":
                    self._start_command(args[0], args[1], args[2], fut, inputs, outputs, sim)
                elif kind == "force":
                    tag, v = args
                    if v is None:
                        self._forced.pop(tag, None)
                        inputs[tag] = self._field[tag]
                    else:
                        self._forced[tag] = inputs[tag] = v
                    self._dirty["status"] = True
                    written.append(fut)
                elif kind == "reset":
                    self._reset(now)
                    written.append(fut)
                elif kind == "trip":
                    if not self.watchdog.tripped:
                        self.watchdog.force_trip()
                        self._trip(args[0], outputs, args[0], level=args[1])
                    written.append(fut)
            except PlcError as exc:
                self._fail(fut, exc)
        # the devices' own logic
        for d in self.devices.values():
            d.logic(inputs, outputs)
        # running commands
        for name, run in list(self._running.items()):
            state = run.device.progress(run.command, inputs)
            if state == "done":
                del self._running[name]
                written.append(run.future)
                run.device.end(run.command, "done")
            elif state == "fault":
                del self._running[name]
                self._fail(run.future, DeviceFault(self.station, name, run.text, run.device.fault_signal()))
                run.device.end(run.command, "fault")
            elif sim > run.deadline_sim_ns:
                del self._running[name]
                self._fail(run.future, DeviceTimeout(self.station, name, run.text, run.device.timeout_ns / 1e6))
                run.device.end(run.command, "timeout")
        # write outputs
        if outputs != self._outputs:
            self._dirty["out"] = True
        self._outputs = outputs
        if inputs != self._inputs:
            self._dirty["in"] = True
            self._inputs_changed = True
        self._inputs = inputs
        self.scans += 1
        self._report(now)
        # completions last: whoever waits on one sees this scan's inputs already perceived and published
        for fut in written:
            fut.set_result(True)
        failed, self._failures = self._failures, []
        for fut, exc in failed:
            fut.set_exception(exc)
        if self._on_scan is not None:
            self._on_scan(self._snapshot)

    def _wants_fresh(self, kind: str, args: tuple) -> bool:
        """Whether the request writes an output some interlock guards."""
        if kind == "set":
            return args[0] in self._guarded
        if kind == "command":
            try:
                writes = self.devices[args[0]].command_outputs(args[1], args[2])
            except (KeyError, ValueError):
                return False    # refused as it is, at once
            return any(t in self._guarded for t in writes)
        return False

    def _fail(self, fut: Future, exc: PlcError) -> None:
        self._failures.append((fut, exc))

    def _check_writable(self, tag: str, value: Value, inputs: dict, outputs: dict) -> None:
        if self.watchdog.tripped:
            raise WatchdogTripped(self.station, self._reason)
        lock = first_refusal(self.config.interlocks, tag, value, {**inputs, **outputs})
        if lock is not None:
            raise InterlockRefused(self.station, lock.name, tag, value, lock.condition_text)

    def _start_command(self, name: str, command: str, args: tuple[str, ...], fut: Future, inputs: dict,
                       outputs: dict, sim: int) -> None:
        device = self.devices[name]
        try:
            writes = device.command_outputs(command, args)
        except ValueError as exc:
            raise BadCommand(self.station, name, command, str(exc)) from None
        for tag, value in writes.items():
            self._check_writable(tag, value, inputs, outputs)
        run = _Running(device, command, args, fut, sim + device.timeout_ns)
        old = self._running.pop(name, None)
        if old is not None:
            self._fail(old.future, CommandAborted(self.station, name, old.text, f"replaced by {run.text}"))
            device.end(old.command, "aborted")
        outputs.update(writes)
        device.begin(command, args, sim)
        self._running[name] = run

    def _trip(self, reason: str, outputs: dict, why: str = "the watchdog tripped", level: int = logging.WARNING) -> None:
        self._reason = reason
        for spec in self.config.outputs():
            if spec.safe is not None:
                outputs[spec.name] = spec.safe
        for name, run in list(self._running.items()):
            self._fail(run.future, CommandAborted(self.station, name, run.text, why))
            run.device.end(run.command, "aborted")
        self._running.clear()
        self._dirty["status"] = True
        self._inputs_changed = True  # the agent perceives the trip
        log.log(level, "PLC %s tripped: %s; outputs driven safe", self.station, reason)

    def _reset(self, now: int) -> None:
        if not self.watchdog.tripped:
            return
        if not self.watchdog.reset(now):
            raise WatchdogTripped(self.station, "the agent's heartbeat is still missing")
        log.info("PLC %s: watchdog reset", self.station)
        self._reason = ""
        self._dirty["status"] = True
        self._inputs_changed = True

    def _report(self, now: int) -> None:
        if self._inputs_changed:
            self._inputs_changed = False
            changed = self._perceive()
            if changed and self._on_inputs is not None:
                self._on_inputs(dict(self._perceived), self.watchdog.tripped)
        self._snapshot = PlcSnapshot(self.station, self.scans, dict(self._inputs), dict(self._outputs),
                                     dict(self._forced), self.watchdog.tripped, self._reason, self.overruns,
                                     {n: r.text for n, r in self._running.items()},
                                     {n: st for n, d in self.devices.items() if (st := d.state())})
        if self._publish is None:
            return
        every = self._publish_every_ns
        for kind in ("in", "out", "status"):
            last = self._last_published_ns.get(kind)
            if self._dirty[kind] or last is None or now - last >= every:
                self._dirty[kind] = False
                self._last_published_ns[kind] = now
                self._publish(kind, self._message(kind))

    def _perceive(self) -> bool:
        """Update what the agent perceives from the inputs (analog ones beyond their deadband); True if it changed."""
        changed = False
        tags = self.config.tags
        for name, old in self._perceived.items():
            new = self._inputs[name]
            if new == old:
                continue
            spec = tags[name]
            if spec.type == "real" and abs(new - old) < spec.deadband:
                continue
            self._perceived[name] = new
            changed = True
        tripped = self.watchdog.tripped
        if tripped != self._perceived_tripped:
            self._perceived_tripped = tripped
            changed = True
        return changed

    def _message(self, kind: str) -> Any:
        if kind == "in":
            return PlcImage(self.station, self.scans, dict(self._inputs))
        if kind == "out":
            return PlcImage(self.station, self.scans, dict(self._outputs))
        p50, p99 = self.period_percentiles_ms()
        return PlcStatus(self.station, self.scans, self.config.scan_period_ms, self.overruns,
                         self.max_scan_ns / 1e3, self.watchdog.tripped, self._reason, dict(self._forced), p50, p99)

    def period_percentiles_ms(self) -> tuple[float, float]:
        """p50 and p99 of the scan's start-to-start intervals kept (0 before two scans)."""
        iv = sorted(self.intervals_ns)
        if not iv:
            return 0.0, 0.0
        return round(iv[len(iv) // 2] / 1e6, 3), round(iv[min(len(iv) - 1, (len(iv) * 99) // 100)] / 1e6, 3)

    def perceived(self) -> tuple[dict[str, Value], bool]:
        """What the agent perceives now (scan thread; the station reads it once at start)."""
        return dict(self._perceived), self.watchdog.tripped

    def snapshot(self) -> PlcSnapshot:
        """A consistent copy of the state after the last scan (any thread); before the first scan, the initial state."""
        snap = self._snapshot
        if snap is None:
            return PlcSnapshot(self.station, 0, dict(self._inputs), dict(self._outputs), {}, False, "", 0, {})
        return snap

    # ------------------------------------------------------------------------------------------
    # the thread
    def cycle(self, next_start_ns: int) -> int:
        """Wait for next_start_ns, run one scan, count an overrun; returns the next start (tests drive this)."""
        clock = self._clock
        clock.sleep_until_ns(next_start_ns)
        start = clock.monotonic_ns()
        if self._last_start_ns is not None:
            self.intervals_ns.append(start - self._last_start_ns)
        self._last_start_ns = start
        try:
            self.scan_once()
        except Exception:  # noqa: BLE001 - a bug in a device model must not stop the PLC; it is logged loudly
            log.exception("PLC %s: scan %d failed", self.station, self.scans)
        end = clock.monotonic_ns()
        took = end - start
        if took > self.max_scan_ns:
            self.max_scan_ns = took
        period = self._period_ns
        nxt = next_start_ns + period
        if end > nxt:
            missed = (end - nxt) // period + 1
            self.overruns += 1
            self._dirty["status"] = True
            nxt += missed * period
        return nxt

    def setup(self) -> Plc:
        """Start scanning."""
        for d in self.devices.values():
            d.setup()
        self._thread = threading.Thread(target=self._run, name=f"plc-{self.station}", daemon=True)
        self._thread.start()
        return self

    def _run(self) -> None:
        nxt = self._clock.monotonic_ns()
        while not self._stop.is_set():
            nxt = self.cycle(nxt)

    def shutdown(self, timeout_s: float = 2.0) -> None:
        """Stop scanning (after the current scan)."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout_s)
            self._thread = None


def _failed(exc: BaseException) -> Future:
    fut: Future = Future()
    fut.set_running_or_notify_cancel()
    fut.set_exception(exc)
    return fut
