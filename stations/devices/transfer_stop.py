"""A station's stop on the linear transfer line: call the pallet carrier here, release it from here, see it arrive.

    [stations.ws1.devices.stop]
    model = "transfer_stop"
    stop = "ws1"                   # the stop's name on the line ([transfer.stops] of the cell config)
    call = "palletCall"            # digital output: the pallet is wanted here
    release = "gateRelease"        # digital output: the stop gate lets the pallet go
    present = "palletPresent"      # digital input: the pallet stands at this stop
    gate_open = "gateOpen"         # optional digital input: the transfer system has opened this gate
    timeout_ms = 60000             # simulated time a call or a release may take

The transfer system (`geobdi transfer`, stations.transfer) is equipment of its own: this device
publishes the stop's two outputs as a `TransferStop/1` on `cell/<c>/transfer/stop/<stop>` when they
change (and every second, so a transfer system that starts late learns them), and reads the
`TransferState/1` the transfer system publishes. Commands: `call` (done when the pallet stands here)
and `release` (done when the gate is open, or the pallet is not here). Its logic: a call is dropped
once the pallet has come, and the gate closes again behind the pallet once it has left. Interlocks of
the station keep the gate from releasing a clamped pallet.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from bus import keys
from bus.messages import TransferState, TransferStop
from stations.devices.spec import symbol, tag_ref
from stations.plc.device import DeviceModel
from stations.plc.field import Field
from stations.plc.tags import TagSpec, Value
from bus.tomlreader import Reader

REPUBLISH_NS = 1_000_000_000


@dataclass(frozen=True, slots=True)
class TransferStopSpec:
    name: str
    stop: str
    call: str
    release: str
    present: str
    gate_open: str | None
    timeout_ms: float


def parse_spec(r: Reader, table: dict[str, Any], key: str, station: str, name: str,
               tags: Mapping[str, TagSpec]) -> TransferStopSpec:
    """The stop of `[stations.STATION.devices.NAME]` with model = "transfer_stop"."""
    r.table(table, key, ["model", "stop", "call", "release", "present", "gate_open", "timeout_ms"])

    def tag(f: str, io: str, required: bool = True) -> str | None:
        return tag_ref(r, table, key, f, tags, station, io, "bool", required)

    timeout = r.number(table.get("timeout_ms", 60000.0), f"{key}.timeout_ms", positive=True)
    return TransferStopSpec(name, symbol(r, table.get("stop", station), f"{key}.stop"), tag("call", "out"),
                            tag("release", "out"), tag("present", "in"), tag("gate_open", "in", False), timeout)


class TransferStopDevice(DeviceModel):
    """The station's side of one stop of the transfer line."""

    def __init__(self, spec: TransferStopSpec, tags: Mapping[str, TagSpec], field: Field | None = None) -> None:
        self.spec = spec
        self.name = spec.name
        self.timeout_ns = int(spec.timeout_ms * 1e6)
        self._field = field or Field(spec.name)
        self._key = keys.transfer_stop(self._field.cell, spec.stop)
        self.state_seen: TransferState | None = None
        self._sent: tuple[bool, bool] | None = None
        self._sent_ns = 0
        self._was_present = False

    def setup(self) -> None:
        self._field.subscribe(keys.transfer_state(self._field.cell), self._on_state)

    def _on_state(self, message: Any) -> None:
        if isinstance(message, TransferState):
            self.state_seen = message   # replaced whole: the scan reads it without a lock

    def commands(self) -> tuple[str, ...]:
        return ("call", "release")

    def _outputs(self, command: str) -> dict[str, Value]:
        if command == "call":
            return {self.spec.call: True}
        if command == "release":
            return {self.spec.release: True}
        raise KeyError(command)

    def _here(self) -> bool:
        st = self.state_seen
        return st is not None and st.at == self.spec.stop and not st.moving

    def _gate_open(self) -> bool:
        st = self.state_seen
        return st is not None and self.spec.stop in st.released

    def simulate(self, outputs: Mapping[str, Value], field: dict[str, Value], sim_ns: int) -> None:
        s = self.spec
        field[s.present] = self._here()
        if s.gate_open:
            field[s.gate_open] = self._gate_open()
        levels = (bool(outputs[s.call]), bool(outputs[s.release]))
        now = self._field.now_ns()
        if levels != self._sent or now - self._sent_ns >= REPUBLISH_NS:
            self._sent, self._sent_ns = levels, now
            self._field.publish(self._key, TransferStop(s.stop, *levels), True)

    def logic(self, inputs: Mapping[str, Value], outputs: dict[str, Value]) -> None:
        s = self.spec
        present = bool(inputs[s.present])
        if outputs[s.call] and present:
            outputs[s.call] = False            # served
        if outputs[s.release] and self._was_present and not present:
            outputs[s.release] = False         # the gate closes behind the pallet
        self._was_present = present

    def progress(self, command: str, inputs: Mapping[str, Value]) -> str:
        if command == "call":
            return "done" if inputs[self.spec.present] else "busy"
        return "done" if self._gate_open() or not inputs[self.spec.present] else "busy"

    def state(self) -> dict[str, Any]:
        st = self.state_seen
        return {"pallet": (st.at or (f"moving to {st.target}" if st.moving else "between stops")) if st else "unknown"}
