"""The geometry service's world as plain data, and loading it into another service (a standby taking over).

What is captured is what world-changing requests change: arm joint states, every movable body (with the
ones add_body made: shape, class, symbol, catalog type, EPC) with its parent and its pose in the parent's
frame, the named place each arm is at, and the count of motions. Static bodies and everything else come
from the cell config, which both servers load. Poses travel unrounded, so the loaded world is the same
to the last bit, not merely close.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from geometry_server.shapes import Shape
from geometry_server.world import World, WorldError

__all__ = ["capture", "restore"]


def capture(service: Any) -> dict[str, Any]:
    """The service's world as a map with the fields of GeometryState that describe the world."""
    w: World = service.world
    with w.lock:
        bodies = {}
        for n, b in w.bodies.items():
            if not b.movable:
                continue
            bodies[n] = {
                "shape": b.shape.kind, "size": [float(x) for x in b.shape.size], "class": b.cls,
                "symbol": b.symbol, "type": b.type_name, "epc": b.epc, "volume_m3": b.volume_m3,
                "parent": b.parent, "rel_pose": [float(x) for x in np.asarray(b.rel_pose).reshape(16)],
            }
        return {
            "joints": {a: [float(x) for x in w.arm_q(a)] for a in w.arms},
            "bodies": bodies,
            "at": dict(service._at),
            "motions": int(service.motions),
        }


def restore(service: Any, state: dict[str, Any]) -> None:
    """Make the service's world the one `state` describes (a map with capture()'s fields).

    Meant for a service that has not served yet (a standby's): nothing may be moving. Raises WorldError
    when the state does not fit this service's cell (an unknown arm, a parent that does not exist).
    """
    w: World = service.world
    joints = state.get("joints", {})
    bodies: dict[str, dict[str, Any]] = state.get("bodies", {})
    with w.lock:
        for arm, q in joints.items():
            if arm not in w.arms:
                raise WorldError(f"the published state names an arm {arm!r} this cell does not have")
            w.set_arm_q(arm, np.asarray(q, dtype=float))
        # Bodies this world has but the state has not (none today: no request removes a body), leaves first.
        gone = [n for n, b in w.bodies.items() if b.movable and n not in bodies]
        for n in sorted(gone, key=lambda n: -len(w._ancestors(n))):
            for child in w.children(n):
                w._set_parent(child, None, None, None)
            w.remove_body(n)
        for n, b in bodies.items():
            if n not in w.bodies:  # added at run time (e.g. gr7): put it in the world first, placed below
                w.add_body(n, Shape(b["shape"], tuple(b["size"])), cls=b["class"], symbol=b["symbol"],
                           pose=np.eye(4), type_name=b.get("type"), epc=b.get("epc"),
                           volume_m3=b.get("volume_m3"))
        for n in _parents_first(bodies, w):
            b = bodies[n]
            parent = b.get("parent")
            rel = np.asarray(b["rel_pose"], dtype=float).reshape(4, 4)
            if parent is not None and parent not in w.bodies and parent not in w.arms:
                raise WorldError(f"the published state puts {n} on {parent!r}, which this cell does not have")
            if parent is None:
                if w.bodies[n].parent is not None:
                    w._set_parent(n, None, None, None)
                w.set_body_pose(n, rel)
            else:
                w._set_parent(n, parent, rel, None)
        service._at.clear()
        service._at.update(state.get("at", {}))
        service.motions = int(state.get("motions", 0))
        service._snapshots.clear()


def _parents_first(bodies: dict[str, dict[str, Any]], world: World) -> list[str]:
    """The state's bodies ordered so that every parent that is itself in the state comes before its children."""
    order: list[str] = []
    placed: set[str] = set()

    def visit(n: str, path: tuple[str, ...]) -> None:
        if n in placed:
            return
        if n in path:
            raise WorldError(f"the published state has an attachment cycle through {n}")
        parent = bodies[n].get("parent")
        if parent in bodies:
            visit(parent, path + (n,))
        placed.add(n)
        order.append(n)

    for n in bodies:
        visit(n, ())
    return order
