"""The key layout: one module builds every key; cells partition them."""

from __future__ import annotations

import pytest

from bus import keys
from bus.errors import BusConfigError


def test_layout() -> None:
    assert keys.agent_inbox("hinge", "k1") == "cell/hinge/agent/k1/inbox"
    assert keys.plc("hinge", "ws1", "out") == "cell/hinge/plc/ws1/out"
    assert keys.geometry_int("hinge") == "cell/hinge/geometry/int"
    assert keys.alive("hinge", "station", "k1") == "cell/hinge/@alive/station/k1"


def test_recell_rewrites_only_the_cell_segment() -> None:
    assert keys.recell("cell/hinge/agent/k1/inbox", "sim-01") == "cell/sim-01/agent/k1/inbox"
    assert keys.recell("other/key", "sim-01") == "other/key"


def test_parse_alive() -> None:
    assert keys.parse_alive("cell/hinge/@alive/station/k1") == ("station", "k1")
    assert keys.parse_alive("cell/hinge/agent/k1/inbox") is None


@pytest.mark.parametrize("bad", ["", "a/b", "x*", "@cell", "c$"])
def test_bad_cell_ids_are_refused(bad: str) -> None:
    with pytest.raises(BusConfigError, match="bad cell id"):
        keys.root(bad)


def test_plc_direction_checked() -> None:
    with pytest.raises(ValueError):
        keys.plc("hinge", "ws1", "sideways")
