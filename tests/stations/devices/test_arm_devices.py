"""An arm's tool changer and gripper, scan by scan on a fake clock, against a fake geometry server."""

from __future__ import annotations

import pytest

from stations.plc.errors import DeviceFault, InterlockRefused
from tests.stations.devices.rig import FakeGeometry, rig

CLASSES = {"gr3": "gripper", "gr4": "gripper", "gr5": "gripper", "leaf1": "part", "pin": "part", "pc": "carrier"}


def _k1() -> tuple:
    geo = FakeGeometry(att={("k1", "gr5"), ("slot3", "gr3"), ("slot4", "gr4"), ("pc", "leaf1"), ("pc", "pin")},
                       at={"k1": None}, classes=dict(CLASSES))
    return rig("k1", geo), geo


def test_the_tool_changer_unlocks_into_a_slot_and_locks_the_tool_the_arm_is_at() -> None:
    r, geo = _k1()
    assert r.inputs()["toolId"] == "gr5" and r.inputs()["toolLocked"] and not r.inputs()["overSlot"]
    # nowhere near a slot: the tool is not dropped
    with pytest.raises(InterlockRefused, match="interlock noDropTool refuses toolLock = false "
                                               r"\(toolId and not overSlot\)"):
        r.until(r.plc.command("toolChanger", "unlock"))
    assert r.outputs()["toolLock"] is True and geo.kinds() == []
    # the arm has just arrived over slot5; the PLC's reading of the world is older than the request:
    # the interlock's refusal is checked once more on a fresh reading, and lets it through
    geo.at["k1"] = "slot5"
    r.until(r.plc.command("toolChanger", "unlock"))
    assert ("slot5", "gr5") in geo.att and r.inputs()["toolUnlocked"] and r.inputs()["toolId"] == ""
    assert geo.last().kind == "detach" and geo.last().params == {"child": "gr5", "to": "slot5"}
    # at gr3: lock takes the tool the arm is at
    geo.at["k1"] = "gr3"
    r.until(r.plc.command("toolChanger", "lock"))
    assert ("k1", "gr3") in geo.att and r.inputs()["toolId"] == "gr3" and r.inputs()["toolLocked"]
    assert geo.last().params == {"child": "gr3", "parent": "k1"}
    assert r.plc.snapshot().devices["toolChanger"] == {"tool": "gr3"}


def test_the_tool_changer_reports_the_servers_refusal_as_its_fault() -> None:
    r, geo = _k1()
    geo.at["k1"] = "slot5"
    r.until(r.plc.command("toolChanger", "unlock"))
    geo.refuse["gr4"] = "gr4 is 0.741 m from the mount point of k1 (at most 0.4 m to lock): bring it there first"
    with pytest.raises(DeviceFault, match=r"device toolChanger reports a fault \(gr4 is 0.741 m .*\) during lock\(gr4\)"):
        r.until(r.plc.command("toolChanger", "lock", ("gr4",)))
    assert r.inputs()["toolId"] == "" and ("slot4", "gr4") in geo.att


def test_the_gripper_grips_the_part_it_is_at_and_sets_it_down_only_on_a_place() -> None:
    r, geo = _k1()
    assert not r.inputs()["partInGripper"] and r.inputs()["gripperOpen"]
    geo.at["k1"] = "leaf1"
    r.until(r.plc.command("gripper", "close"))
    assert ("gr5", "leaf1") in geo.att and r.inputs()["partInGripper"] and r.inputs()["heldPart"] == "leaf1"
    # holding a part: the tool stays locked
    with pytest.raises(InterlockRefused, match="interlock noUnlockHolding"):
        r.until(r.plc.command("toolChanger", "unlock"))
    # lifted into the air: the gripper does not open
    geo.at["k1"] = None
    with pytest.raises(InterlockRefused, match=r"interlock noDropInAir refuses gripperClose = false "
                                               r"\(partInGripper and not overFixture\)"):
        r.until(r.plc.command("gripper", "open"))
    assert r.inputs()["gripperClosed"] and r.inputs()["partInGripper"]
    # over the fixture: it sets the part down there
    geo.at["k1"] = "fix1"
    r.until(r.plc.command("gripper", "open"))
    assert ("fix1", "leaf1") in geo.att and not r.inputs()["partInGripper"] and r.inputs()["heldPart"] == ""
    assert geo.last().params == {"child": "leaf1", "to": "fix1"}
    # nothing between the jaws: it closes on nothing
    n = len(geo.kinds())
    r.until(r.plc.command("gripper", "close"))
    assert r.inputs()["gripperClosed"] and not r.inputs()["partInGripper"] and len(geo.kinds()) == n


def test_an_explicit_grip_the_server_refuses_is_a_fault() -> None:
    r, geo = _k1()
    geo.refuse["pin"] = "pin is 0.500 m from gr5 (at most 0.01 m to attach)"
    with pytest.raises(DeviceFault, match=r"gripper reports a fault \(pin is 0.500 m from gr5 .*\) during close\(pin\)"):
        r.until(r.plc.command("gripper", "close", ("pin",)))
    assert r.inputs()["gripperFault"] and not r.inputs()["partInGripper"]
    r.until(r.plc.command("gripper", "open"))          # a new command clears the fault
    assert not r.inputs()["gripperFault"]


def test_a_grip_waits_for_the_servers_answer() -> None:
    r, geo = _k1()
    geo.at["k1"] = "leaf1"
    geo.held = True
    fut = r.plc.command("gripper", "close")
    r.scan(20)                                         # the jaws closed long ago; the server has not answered
    assert not fut.done() and r.inputs()["gripperClosed"] and not r.inputs()["partInGripper"]
    geo.release()
    r.until(fut)
    assert r.inputs()["partInGripper"]
