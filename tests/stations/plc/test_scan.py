"""The PLC core, scan by scan on a fake clock: the cycle, outputs, devices, interlocks, the watchdog, percepts."""

from __future__ import annotations

import threading
import time

import pytest

from bus.messages import PlcImage, PlcStatus
from bus.paths import DEFAULT_CELL_CONFIG
from stations.agentspeak import Agent, compile_source
from stations.clock import FakeClock, SimClock
from stations.config import load_stations_config
from stations.devices import build_devices
from stations.outbox import Outbox
from stations.plc import environment
from stations.plc.errors import (CommandAborted, DeviceFault, DeviceTimeout, InterlockRefused, UnknownDevice,
                                 WatchdogTripped)
from stations.plc.percepts import percepts
from stations.plc.scan import Plc

MS = 1_000_000
CONFIG = load_stations_config(DEFAULT_CELL_CONFIG)


class Recorder:
    def __init__(self) -> None:
        self.published: list[tuple[str, object]] = []
        self.inputs: list[tuple[dict, bool]] = []

    def publish(self, kind: str, message: object) -> None:
        self.published.append((kind, message))

    def on_inputs(self, inputs: dict, tripped: bool) -> None:
        self.inputs.append((inputs, tripped))

    def of(self, kind: str) -> list:
        return [m for k, m in self.published if k == kind]


def make_plc(station: str = "k1", speed: float = 1.0):
    cfg = CONFIG.station(station).plc
    clock = FakeClock(speed=speed)
    rec = Recorder()
    plc = Plc(cfg, clock, build_devices(cfg.devices, cfg.tags), publish=rec.publish, on_inputs=rec.on_inputs)
    return plc, clock, rec


def scans(plc: Plc, n: int, start_ns: int | None = None) -> int:
    nxt = plc._clock.monotonic_ns() if start_ns is None else start_ns
    for _ in range(n):
        nxt = plc.cycle(nxt)
    return nxt


def test_the_scan_keeps_its_period_and_counts_an_overrun() -> None:
    plc, clock, rec = make_plc()
    nxt = scans(plc, 5, 0)
    assert nxt == 5 * 10 * MS and list(plc.intervals_ns) == [10 * MS] * 4 and plc.overruns == 0

    class Slow:                       # a device model that takes 25 ms of one scan
        name, timeout_ns = "slow", 10**9

        def simulate(self, outputs, field, sim_ns):
            clock.advance(25 * MS)

        def commands(self):
            return ()

    plc.devices["slow"] = Slow()
    nxt = plc.cycle(nxt)              # starts at 50 ms, ends at 75 ms: the starts at 60 and 70 are missed
    assert plc.overruns == 1 and nxt == 80 * MS and plc.max_scan_ns == 25 * MS
    del plc.devices["slow"]
    plc.cycle(nxt)                    # the next scan publishes the count
    assert rec.of("status")[-1].overruns == 1 and rec.of("status")[-1].max_scan_us == 25_000


def test_an_output_is_written_by_the_next_scan_and_published_on_change() -> None:
    plc, clock, rec = make_plc()
    nxt = scans(plc, 1, 0)
    assert isinstance(rec.of("out")[0], PlcImage) and rec.of("out")[0].signals["drivesEnabled"] is True
    fut = plc.set_output("drivesEnabled", False)
    assert not fut.done()
    nxt = scans(plc, 1, nxt)
    assert fut.result(0) is True and plc.snapshot().outputs["drivesEnabled"] is False
    assert rec.of("out")[-1].signals["drivesEnabled"] is False and len(rec.of("out")) == 2
    scans(plc, 3, nxt)                # nothing changed: nothing new is published (until publish_every_s)
    assert len(rec.of("out")) == 2
    with pytest.raises(Exception, match="is an input"):
        plc.set_output("toolLocked", True).result(0)
    with pytest.raises(Exception, match="takes true or false"):
        plc.set_output("drivesEnabled", 0.5).result(0)


def test_a_command_completes_when_the_device_reports_done_in_simulated_time() -> None:
    plc, clock, rec = make_plc(speed=10.0)     # 200 ms of gripper travel = 20 ms of real time
    nxt = scans(plc, 1, 0)
    fut = plc.command("gripper", "close")
    nxt = scans(plc, 2, nxt)
    assert not fut.done() and plc.snapshot().running == {"gripper": "close"}
    assert plc.snapshot().inputs["gripperOpen"] is False       # left its end: neither end reports
    scans(plc, 2, nxt)
    assert fut.result(0) is True and plc.snapshot().inputs["gripperClosed"] is True
    assert rec.inputs[-1][0]["gripperClosed"] is True          # the change went to the agent
    with pytest.raises(UnknownDevice, match="no command 'fly' of gripper"):
        plc.command("gripper", "fly").result(0)


def test_a_device_fault_and_a_stuck_sensor_fail_the_command() -> None:
    plc, clock, rec = make_plc(speed=10.0)
    nxt = scans(plc, 1, 0)
    fut = plc.command("gripper", "close")
    plc.force("gripperFault", True)
    nxt = scans(plc, 2, nxt)                 # the fault input as read after the command began
    with pytest.raises(DeviceFault, match="device gripper reports a fault \\(gripperFault\\) during close"):
        fut.result(0)
    plc.force("gripperFault", None)
    plc.force("gripperOpen", False)          # the jaws' feedback stuck off: open never reports done
    fut = plc.command("gripper", "open")
    nxt = scans(plc, 1, nxt)
    assert rec.of("status")[-1].forced == {"gripperOpen": False}
    scans(plc, 510, nxt)                     # 5.1 s of real time = 51 s simulated > timeout_ms (5000 ms)
    with pytest.raises(DeviceTimeout, match="gripper did not report open done within 5000 ms"):
        fut.result(0)


def test_an_interlock_refuses_an_unsafe_output_whatever_the_agent_asks() -> None:
    plc, clock, rec = make_plc(speed=10.0)
    plc.force("partInGripper", True)
    nxt = scans(plc, 1, 0)
    fut = plc.command("gripper", "open")
    nxt = scans(plc, 1, nxt)
    with pytest.raises(InterlockRefused) as err:
        fut.result(0)
    assert err.value.interlock == "noDropInAir"
    assert str(err.value) == ("PLC k1: interlock noDropInAir refuses gripperClose = false "
                              "(partInGripper and not overFixture)")
    with pytest.raises(InterlockRefused, match="noUnlockHolding"):
        fut = plc.set_output("toolLock", False)
        scans(plc, 1, nxt)
        fut.result(0)
    assert plc.snapshot().outputs["toolLock"] is True          # refused outputs were never written
    plc.force("overFixture", True)                             # over a fixture the gripper may open
    fut = plc.command("gripper", "open")
    scans(plc, 3, nxt + 10 * MS)
    assert fut.result(0) is True


def test_the_watchdog_drives_outputs_safe_latches_and_resets() -> None:
    plc, clock, rec = make_plc()
    nxt = scans(plc, 150, 0)                 # no heartbeat yet: not armed, never trips
    assert not plc.watchdog.tripped
    plc.heartbeat()
    running = plc.command("gripper", "close")
    nxt = scans(plc, 50, nxt)                # 500 ms without a heartbeat: still fine
    assert not plc.watchdog.tripped and running.result(0)
    nxt = scans(plc, 48, nxt)
    running = plc.command("gripper", "open")  # 200 ms of travel: the trip comes first
    nxt = scans(plc, 5, nxt)                  # past 1000 ms: tripped
    snap = plc.snapshot()
    assert snap.tripped and "no heartbeat from the agent" in snap.reason
    assert snap.outputs["drivesEnabled"] is False              # safe = false
    assert snap.outputs["toolLock"] is True                     # safe = "hold"
    status = rec.of("status")[-1]
    assert isinstance(status, PlcStatus) and status.tripped and "watchdog 1000 ms" in status.reason
    assert rec.of("out")[-1].signals["drivesEnabled"] is False and rec.inputs[-1][1] is True
    with pytest.raises(CommandAborted, match="the watchdog tripped"):
        running.result(0)
    refused = plc.set_output("drivesEnabled", True)
    nxt = scans(plc, 1, nxt)
    with pytest.raises(WatchdogTripped, match="outputs held safe until resetPlc"):
        refused.result(0)
    with pytest.raises(WatchdogTripped, match="heartbeat is still missing"):
        fut = plc.reset()
        nxt = scans(plc, 1, nxt)
        fut.result(0)
    plc.heartbeat()                          # the agent is back: a reset clears the trip
    fut = plc.reset()
    nxt = scans(plc, 1, nxt)
    assert fut.result(0) and not plc.snapshot().tripped and rec.of("status")[-1].tripped is False
    assert plc.snapshot().outputs["drivesEnabled"] is False     # outputs stay safe until the agent sets them


def test_analog_inputs_are_perceived_beyond_their_deadband() -> None:
    plc, clock, rec = make_plc("inspect")
    nxt = scans(plc, 1, 0)
    n = len(rec.inputs)
    plc.force("forceN", 0.3)
    nxt = scans(plc, 1, nxt)
    assert len(rec.inputs) == n and rec.of("in")[-1].signals["forceN"] == 0.3   # published, not perceived
    plc.force("forceN", 12.5)
    scans(plc, 1, nxt)
    assert rec.inputs[-1][0]["forceN"] == 12.5


def test_an_input_change_arrives_as_a_belief_with_source_percept() -> None:
    lines: list[str] = []
    agent = Agent("k1", compile_source("+partInGripper[source(percept)] <- .print(\"got a part\")."),
                  out=lines.append)
    cfg = CONFIG.station("k1").plc
    plc = Plc(cfg, FakeClock(), build_devices(cfg.devices, cfg.tags),
              on_inputs=lambda inputs, tripped: agent.set_percepts(percepts(inputs, tripped, cfg.tags)))
    plc.force("partInGripper", True)
    scans(plc, 1, 0)
    for _ in range(5):
        agent.step()
    assert agent.query("partInGripper[source(percept)]") == [{}]
    assert agent.query("toolLocked[source(percept)]") == [{}]
    assert agent.query("gripperClosed") == []                  # a digital input that is off is no belief
    assert lines == ["[k1] got a part"]


def test_the_agents_plc_action_fails_naming_the_interlock() -> None:
    plc, clock, rec = make_plc()
    lines: list[str] = []

    class Env:
        def execute(self, name, action):
            return environment.execute(plc, action)

    agent = Agent("k1", compile_source("""
        +!release <- command(gripper, open).
        -!release[error_msg(M)] <- .print(M).
        +!disable <- setOutput(drivesEnabled, false); .print("disabled").
    """), environment=Env(), out=lines.append)
    plc.force("partInGripper", True)
    agent.achieve("release")
    agent.achieve("disable")
    nxt = 0
    for _ in range(20):
        agent.step()
        nxt = plc.cycle(nxt)
    assert "[k1] disabled" in lines
    assert any("interlock noDropInAir refuses gripperClose = false" in ln for ln in lines), lines
    with pytest.raises(environment.NotAPlcAction):
        environment.execute(plc, compile_source("a(fly).").beliefs[0])


def test_publishing_never_holds_up_the_scan() -> None:
    gate = threading.Event()
    box = Outbox(lambda key, msg: gate.wait(5), "stalled").setup()
    cfg = CONFIG.station("k1").plc
    clock = FakeClock()
    plc = Plc(cfg, clock, build_devices(cfg.devices, cfg.tags), publish=box.post_latest)
    try:
        start = time.perf_counter()
        nxt = 0
        for i in range(200):
            plc.force("overFixture", bool(i % 2))     # every scan changes the image
            nxt = plc.cycle(nxt)
        assert time.perf_counter() - start < 1.0 and plc.scans == 200
        assert box.superseded > 100                   # the stalled bus only lost stale images
    finally:
        gate.set()
        box.shutdown()


def test_the_scan_thread_holds_its_period_on_the_real_clock() -> None:
    cfg = CONFIG.station("k1").plc
    plc = Plc(cfg, SimClock(), build_devices(cfg.devices, cfg.tags)).setup()
    try:
        deadline = time.monotonic() + 5
        while len(plc.intervals_ns) < 30 and time.monotonic() < deadline:
            time.sleep(0.02)
    finally:
        plc.shutdown()
    intervals = sorted(plc.intervals_ns)
    assert len(intervals) >= 30
    assert 8 * MS <= intervals[len(intervals) // 2] <= 13 * MS   # loose: this machine is shared (see the benchmark)
