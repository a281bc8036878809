"""The workspaces' clamps and transfer stops, the rack's slots, the inspection's force and vision tests, on a fake clock."""

from __future__ import annotations

import pytest

from bus.messages import RfidEvent, TransferState, TransferStop
from stations.devices.force_test import detent_pairs
from stations.plc.errors import DeviceFault, InterlockRefused
from tests.stations.devices.rig import FakeGeometry, rig

HINGE_PARTS = {"leaf1": "part", "leaf2": "part", "pin": "part", "ball1": "part", "ball2": "part", "ball3": "part",
               "spring1": "part", "spring2": "part", "spring3": "part", "retainer": "part", "pc": "carrier"}


def _stops(r) -> list[TransferStop]:
    return [m for k, m in r.published if isinstance(m, TransferStop)]


def test_a_workspace_clamps_its_fixture_and_the_pallet_and_keeps_a_clamped_pallet_at_its_stop() -> None:
    geo = FakeGeometry(att={("fix1", "leaf2")})
    r = rig("ws1", geo)
    assert r.inputs()["partInFixture"] and not r.inputs()["palletPresent"]
    r.until(r.plc.command("clamp", "close"))
    assert r.inputs()["clampClosed"] and r.plc.snapshot().devices["clamp"] == {"holds": ["leaf2"]}
    # no pallet here: its fixture cannot be clamped
    with pytest.raises(InterlockRefused, match="interlock noClampWithoutPallet"):
        r.until(r.plc.command("palletClamp", "close"))
    # call the pallet: the stop says so on the bus; the transfer system brings it
    fut = r.plc.command("stop", "call")
    r.scan(2)
    assert _stops(r)[-1] == TransferStop("ws1", call=True, release=False) and not fut.done()
    r.deliver("transfer/state", TransferState("pc", at="", moving=True, target="ws1", calls=("ws1",)))
    r.scan(3)
    assert not fut.done()
    r.deliver("transfer/state", TransferState("pc", at="ws1"))
    r.until(fut)
    r.scan(1)
    assert r.inputs()["palletPresent"] and r.outputs()["palletCall"] is False      # served: the call drops
    assert _stops(r)[-1] == TransferStop("ws1", call=False, release=False)
    r.until(r.plc.command("palletClamp", "close"))
    # the transfer gate does not release while the pallet's fixture is clamped
    with pytest.raises(InterlockRefused, match=r"interlock noReleaseClamped refuses gateRelease = true "
                                               r"\(not palletUnclamped\)"):
        r.until(r.plc.set_output("gateRelease", True))
    with pytest.raises(InterlockRefused, match="interlock noReleaseClamped"):
        r.until(r.plc.command("stop", "release"))
    assert _stops(r)[-1].release is False
    r.until(r.plc.command("palletClamp", "open"))
    fut = r.plc.command("stop", "release")
    r.scan(3)      # the request waits for a fresh reading of the world; the stop publishes the next scan
    assert _stops(r)[-1] == TransferStop("ws1", call=False, release=True) and not fut.done()
    r.deliver("transfer/state", TransferState("pc", at="ws1", released=("ws1",), calls=("ws2",)))
    r.until(fut)
    assert r.inputs()["gateOpen"]
    # the pallet leaves: the gate closes behind it
    r.deliver("transfer/state", TransferState("pc", at="", moving=True, target="ws2"))
    r.scan(2)
    assert r.outputs()["gateRelease"] is False and not r.inputs()["palletPresent"]
    assert _stops(r)[-1] == TransferStop("ws1", call=False, release=False)


def test_the_stop_republishes_its_levels_every_second() -> None:
    r = rig("ws2")
    n = len(_stops(r))
    r.scan(50)
    assert len(_stops(r)) == n
    r.scan(60)
    assert len(_stops(r)) == n + 1 and _stops(r)[-1] == TransferStop("ws2")


def test_the_rack_slots_sense_the_tools_and_read_their_tags() -> None:
    geo = FakeGeometry(att={("slot1", "gr1"), ("slot3", "gr3"), ("k1", "gr5"), ("slot2", "gr9")})
    r = rig("rack", geo)
    ins = r.inputs()
    assert [ins[f"slot{i}Occupied"] for i in range(1, 7)] == [True, True, True, False, False, False]
    assert ins["slot1Epc"] == "urn:epc:id:sgtin:4012345.066601.1" and ins["slot2Epc"] == "unknown:gr9"
    assert ins["slot5Epc"] == ""
    # k1 puts gr5 into slot5, takes gr3
    r.geometry.refuse.clear()
    r.geometry._handle("detach", {"child": "gr5", "to": "slot5"})
    r.geometry._handle("attach", {"child": "gr3", "parent": "k1"})
    r.scan(3)
    ins = r.inputs()
    assert ins["slot5Occupied"] and ins["slot5Epc"] == "urn:epc:id:sgtin:4012345.066601.3"
    assert not ins["slot3Occupied"] and ins["slot3Epc"] == ""
    events = [(k.rsplit("/", 1)[1], m) for k, m in r.published if isinstance(m, RfidEvent)]
    assert events[-2:] == [("slot3", RfidEvent("slot3", 3, "urn:epc:id:sgtin:4012345.066602.1", False)),
                           ("slot5", RfidEvent("slot5", 5, "urn:epc:id:sgtin:4012345.066601.3", True))]
    assert r.plc.snapshot().devices["slot5"] == {"tool": "gr5", "epc": "urn:epc:id:sgtin:4012345.066601.3"}


def _inspect(pairs: int) -> object:
    """The inspection with the hinge on leaf1 holding `pairs` ball+spring pairs (and a third ball alone when pairs < 3)."""
    att = {("pc", "leaf1"), ("leaf1", "leaf2"), ("leaf1", "pin"), ("leaf1", "retainer"), ("leaf1", "ball3")}
    for i in range(1, pairs + 1):
        att |= {("leaf1", f"ball{i}"), ("ball{i}".format(i=i), f"spring{i}")}
    r = rig("inspect", FakeGeometry(att=att, classes=dict(HINGE_PARTS)))
    r.deliver("transfer/state", TransferState("pc", at="inspect"))
    r.scan(2)
    return r


def test_the_force_test_reads_the_detent_of_the_pairs_really_in_the_hinge() -> None:
    forces = []
    for pairs in (0, 1, 2, 3):
        r = _inspect(pairs)
        r.until(r.plc.command("forceTest", "run"))
        assert r.plc.snapshot().devices["forceTest"]["pairs"] == pairs
        forces.append(r.inputs()["forceN"])
        r.scan(2)
        assert r.outputs()["testStart"] is False and not r.inputs()["testDone"]   # ready for the next test
    for pairs, f in enumerate(forces):
        assert abs(f - (4.0 + 12.5 * pairs)) < 1.5, forces      # the variants read apart, noise 0.3 N
    again = _inspect(2)
    again.until(again.plc.command("forceTest", "run"))
    assert again.inputs()["forceN"] == forces[2]                 # seeded: the first test of a run reads the same
    assert detent_pairs(["ball1", "ball2", "spring1"], {"ball1": "ball", "ball2": "ball", "spring1": "spring"},
                        "ball", "spring") == 1


def test_the_agent_can_also_drive_the_force_test_by_its_start_signal() -> None:
    r = _inspect(1)
    r.until(r.plc.set_output("testStart", True))
    r.scan(10)                                                   # 800 ms simulated at speed 10
    assert r.inputs()["testDone"] and abs(r.inputs()["forceN"] - 16.5) < 1.5


def test_a_test_without_the_pallet_is_a_fault() -> None:
    r = rig("inspect", FakeGeometry(att={("pc", "leaf1")}))
    with pytest.raises(DeviceFault, match=r"forceTest reports a fault \(no pallet at the inspection stop\) during run"):
        r.until(r.plc.command("forceTest", "run"))


def test_the_vision_test_sees_the_parts_and_what_is_attached_to_what() -> None:
    r = _inspect(1)
    r.until(r.plc.command("vision", "run"))
    ins = r.inputs()
    assert ins["visionParts"] == "[ball1,ball3,leaf1,leaf2,pin,retainer,spring1]"
    assert ins["visionAtt"] == ("[att(ball1,spring1),att(leaf1,ball1),att(leaf1,ball3),att(leaf1,leaf2),"
                                "att(leaf1,pin),att(leaf1,retainer),att(pc,leaf1)]")
    assert ins["visionOk"]
    from stations.plc.percepts import percepts
    seen = {str(p) for p in percepts({"visionAtt": ins["visionAtt"]}, False, r.plc.config.tags)}
    assert len(seen) == 1 and next(iter(seen)).startswith("visionAtt([att(ball1,spring1)")
