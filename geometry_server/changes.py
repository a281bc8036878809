"""World changes of the geometry service: attach, detach, add_body, move_body and set_q (GeometryService's other half).

A change takes the locks of every arm it concerns (`_change`), so no moving arm's carried geometry or
target changes under it, and never puts a body into the swept volume of a motion in flight
(`_apply_clear`). The methods use GeometryService's state (world, config, arm locks, reservations,
the targets of acts in progress, the named pose of each arm, the stop event that ends every wait when the
server shuts down); see geometry_server.service.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from geometry_server import abstractions as ab
from geometry_server import requests as fields
from geometry_server.budget import Cancelled
from geometry_server.config import pose_from_list
from geometry_server.excerpt import excerpt, listing
from geometry_server.facts import literal
from geometry_server.motion import arm_geometry
from geometry_server.shapes import Shape
from geometry_server.smp import QueryError
from geometry_server.world import WorldError, shape_gap_m

WAIT_TIMEOUT_S = 120.0  # the longest a request waits for arms to stop moving or the world to settle


class WorldChanges:
    """The world-change requests; mixed into GeometryService, whose state they read and change."""

    def _body_name(self, ref: Any, field: str, *, arm_ok: bool = False) -> str:
        """The body a request field names (a symbol or a body name); an arm only where `arm_ok`. Caller holds world.lock."""
        w = self.world
        if not isinstance(ref, str) or not ref:
            raise QueryError(f"{field!r} must name an object (a symbol or a body name), got {excerpt(ref)}")
        if ref in w.arms:
            if arm_ok:
                return ref
            raise QueryError(f"{field!r} must name a movable body; {excerpt(ref)} is an arm")
        arm = ref.split("/", 1)[0]
        if arm in w.arms and ref not in w.bodies:
            raise QueryError(f"{field!r} must name a movable body; {excerpt(ref)} is a link of {arm}")
        if ref in w.bodies:
            return ref
        bodies = w.bodies_of(ref)
        if not bodies:
            raise QueryError(f"unknown object {excerpt(ref)} in {field!r} (known: {listing(w.symbols())})")
        return bodies[0]

    def _sym(self, body: str) -> str:
        return body if body in self.world.arms else (self.world.bodies[body].symbol or body)

    def _concerned(self, names: Sequence[str]) -> set[str]:
        """The arms a change of these bodies concerns (caller holds world.lock): an arm named, the arm that
        carries one of them, and an arm whose act in progress goes to one of them."""
        w = self.world
        out: set[str] = set()
        for n in names:
            if n in w.arms:
                out.add(n)
            elif n in w.bodies:
                carrier = w.carrier_arm(n)
                if carrier is not None:
                    out.add(carrier)
        out.update(a for a, bodies in self._targets.items() if any(n in bodies for n in names))
        return out

    def _change(self, names: Callable[[], Sequence[str]], fn: Callable[[], dict]) -> dict:
        """Run a world change holding the locks of every arm it concerns, so no moving arm's carried
        geometry or target changes under it. Which arms is decided under world.lock; their locks are taken
        (in one global order, without world.lock: act takes an arm lock, then world.lock); then, under
        world.lock again, re-checked — a concurrent attach or act may have changed it — and retried if so."""
        deadline = time.monotonic() + WAIT_TIMEOUT_S
        while True:
            with self.world.lock:
                arms = self._concerned(names())
            locks = [self._arm_locks[a] for a in sorted(arms)]
            taken: list[threading.Lock] = []
            try:
                for lk in locks:
                    while not lk.acquire(timeout=min(0.1, max(0.0, deadline - time.monotonic()))):
                        if self._stop.is_set():
                            raise Cancelled("waiting for an arm to stop moving")
                        if time.monotonic() >= deadline:
                            raise WorldError(f"waited {WAIT_TIMEOUT_S:.0f} s for {', '.join(sorted(arms))} to stop moving")
                    taken.append(lk)
                with self.world.lock:
                    if self._concerned(names()) <= arms:
                        return fn()
            finally:
                for lk in reversed(taken):
                    lk.release()
            if time.monotonic() >= deadline:
                raise WorldError("the world kept changing under the request")

    def _do_attach(self, req: dict) -> dict:
        with self.world.lock:
            child = self._body_name(req.get("child"), "child")
            parent = self._body_name(req.get("parent"), "parent", arm_ok=True)
        return self._change(lambda: [*self.world.subtree(child), parent], lambda: self._reparent(child, parent))

    def _do_detach(self, req: dict) -> dict:
        to = req.get("to")
        with self.world.lock:
            child = self._body_name(req.get("child"), "child")
            parent = self._body_name(to, "to", arm_ok=True) if to is not None else None
        return self._change(lambda: [*self.world.subtree(child), *([parent] if parent else [])],
                            lambda: self._reparent(child, parent))

    def _reparent(self, child: str, parent: str | None) -> dict:
        with self.world.lock:
            w = self.world
            old = w.bodies[child].parent
            old_in_rack = old is not None and old in w.bodies and w.bodies[old].cls == "slot"
            old_rel = w.bodies[child].rel_pose.copy()

            def apply() -> None:
                w.detach(child) if parent is None else w.attach(child, parent)

            def revert() -> None:
                w._set_parent(child, old, old_rel, None)

            self._apply_clear(apply, revert, lambda: w.subtree(child))
            facts = []
            c = self._sym(child)
            if old is not None:
                facts.append(literal("att", self._sym(old), c, negated=True))
            if parent is not None:
                facts.append(literal("att", self._sym(parent), c))
            now_in_rack = parent is not None and parent in w.bodies and w.bodies[parent].cls == "slot"
            if old_in_rack and not now_in_rack:
                facts.append(literal("inToolRack", c, negated=True))
            if now_in_rack and not old_in_rack:
                facts.append(literal("inToolRack", c))
            self._publish()
            return {"ok": True, "facts": facts}

    def _apply_clear(self, apply: Callable[[], None], revert: Callable[[], None], bodies: Callable[[], list[str]]) -> None:
        """Change the world, unless a body would land in the swept volume of a motion in flight: then undo,
        wait for that motion to end and try again (caller holds the world lock). Every reservation counts:
        the callers hold the lock of any arm that carries a changed body, so that arm is not moving."""
        w = self.world
        deadline = time.monotonic() + WAIT_TIMEOUT_S
        while True:
            apply()
            names = bodies()
            posed = [(n, w.bodies[n].shape, w.pose_of(n)) for n in names]
            hit = [a for a, sv in self._reservations.items() if sv.hits(posed)]
            if not hit:
                return
            revert()
            if self._stop.is_set():
                raise Cancelled("waiting for a motion in flight to end")
            if time.monotonic() >= deadline:
                raise WorldError(f"{names[0]} would land in the path of {hit[0]}'s motion in flight")
            self._changed.wait(timeout=0.5)

    def _do_add_body(self, req: dict) -> dict:
        w = self.world
        cat = self.config.catalog
        type_name = req.get("type")
        epc = req.get("epc")
        if type_name is not None and not isinstance(type_name, str):
            raise QueryError(f"'type' must be a catalog type name, got {excerpt(type_name)}")
        if epc is not None and not isinstance(epc, str):
            raise QueryError(f"'epc' must be an EPC string, got {excerpt(epc)}")
        if type_name is None and epc is not None:
            spec = cat.type_of_epc(epc)
            if spec is None:
                raise QueryError(f"EPC {excerpt(epc)} is not in the catalog {cat.path}")
            type_name = spec.name
        spec = cat.types.get(type_name) if type_name is not None else None
        if type_name is not None and spec is None:
            raise QueryError(f"unknown type {excerpt(type_name)} (known: {', '.join(sorted(cat.types))})")
        if "shape" in req:
            kind = req["shape"]
            if kind not in ("box", "cylinder", "sphere"):
                raise QueryError(f"'shape' must be box, cylinder or sphere, got {excerpt(kind)}")
            size = fields.size(req, "size", self.config)
            shape = Shape(kind, tuple(size))
        elif spec is not None:
            shape = spec.shape
        else:
            raise QueryError("add_body needs a 'type', an 'epc' or a 'shape' with 'size'")
        cls = fields.identifier(req, "class", spec.cls if spec else "obstacle")
        # `symbol` "" or null: none, a body of geometry only (as in the config); absent: a default (below)
        anonymous = "symbol" in req and req["symbol"] in (None, "")
        symbol_req = fields.identifier(req, "symbol", None)
        name_req = fields.name(req, "name")
        movable = fields.flag(req, "movable", True)
        pose = None
        if "pose" in req:  # relative to the parent when there is one (checked again once placed)
            pose = pose_from_list(fields.pose(req, "pose", self.config, relative="parent" in req or "slot" in req))
        with self.world.lock:
            parent = None
            if "slot" in req:
                slot = req["slot"]
                if isinstance(slot, bool) or not isinstance(slot, (int, str)):
                    raise QueryError(f"'slot' must be a slot number or a slot symbol, got {excerpt(slot)}")
                parent = f"rack/slot{slot}" if isinstance(slot, int) else self._body_name(slot, "slot")
                if parent not in w.bodies or w.bodies[parent].cls != "slot":
                    raise QueryError(f"no rack slot {excerpt(slot)}")
            elif "parent" in req:
                parent = self._body_name(req["parent"], "parent", arm_ok=True)

        def change() -> dict:
            if epc is not None:
                # One tag is one physical object: a second sighting must not make a second body.
                holder = next((b for b in w.bodies.values() if b.epc == epc), None)
                if holder is not None:
                    raise QueryError(f"EPC {excerpt(epc)} is already {holder.symbol or holder.name}")
            if anonymous:
                symbol = None
            elif symbol_req is not None:
                symbol = symbol_req
            elif cls == "gripper":
                symbol = w.next_symbol("gr")  # a new tool from the rack: gr7 after gr1..gr6
            else:  # the name is the symbol when it is a constant; a name like "cell/plate" is geometry only
                symbol = name_req if name_req is not None and fields.IDENT_RE.fullmatch(name_req) else None
            name = name_req or symbol
            if not name:
                raise QueryError("add_body needs a 'name' or a 'symbol'" if not anonymous
                                 else "add_body without a symbol needs a 'name'")

            def apply() -> None:  # World.add_body checks everything before it changes anything
                w.add_body(name, shape, cls=cls, symbol=symbol, parent=parent, pose=pose, type_name=type_name,
                           epc=epc, movable=movable)
                xyz = w.pose_of(name)[:3, 3]
                if not self.config.in_workspace(xyz):
                    w.remove_body(name)
                    raise QueryError(f"{name} would be at {[round(float(x), 3) for x in xyz]} m, outside the cell's "
                                     f"workspace {list(self.config.workspace_min_m)} .. {list(self.config.workspace_max_m)} m")

            self._apply_clear(apply, lambda: w.remove_body(name), lambda: [name])
            facts = [literal(cls, symbol)] if symbol else []
            if symbol and parent is not None:
                if parent in w.bodies and w.bodies[parent].cls == "slot":
                    facts.append(literal("inToolRack", symbol))
                psym = self._sym(parent) if parent in w.arms else w.bodies[parent].symbol
                if psym:
                    facts.append(literal("att", psym, symbol))
            if symbol:
                facts.extend(literal("near", a, b) for a, b in ab.near_pairs(w, symbol))
            self._publish()
            return {"ok": True, "facts": facts, "name": name, "symbol": symbol}

        return self._change(lambda: [parent] if parent else [], change)

    def _do_move_body(self, req: dict) -> dict:
        """Put a free body elsewhere (the transfer system moving pc). A body that still touches its parent
        there (within attach_distance_m) stays attached; otherwise it is released (~att, ~inToolRack)."""
        target = pose_from_list(fields.pose(req, "pose", self.config))
        with self.world.lock:
            body = self._body_name(req.get("body"), "body")

        def change() -> dict:
            w = self.world
            carrier = w.carrier_arm(body)
            if carrier is not None:
                raise QueryError(f"{body} is carried by {carrier}; move the arm instead")
            b = w.bodies[body]
            if not b.movable:
                raise WorldError(f"{body} is static")
            before, old, old_rel = w.pose_of(body), b.parent, b.rel_pose.copy()
            keep = old is not None and shape_gap_m(b.shape, target, w.bodies[old].shape, w.pose_of(old)) \
                <= self.config.motion.attach_distance_m

            def apply() -> None:
                if old is not None and not keep:
                    w.detach(body)
                w.set_body_pose(body, target)

            def revert() -> None:
                if old is None:
                    w.set_body_pose(body, before)
                else:
                    w._set_parent(body, old, old_rel, None)

            self._apply_clear(apply, revert, lambda: w.subtree(body))
            facts = []
            moved = {w.bodies[n].symbol for n in w.subtree(body)} - {None}
            for a, at in self._at.items():
                if at in moved:  # the arm stayed where the body was
                    self._at[a] = None
                    facts.append(literal("at", a, at, negated=True))
            if old is not None and not keep and b.symbol and w.bodies[old].symbol:
                facts.append(literal("att", w.bodies[old].symbol, b.symbol, negated=True))
                if w.bodies[old].cls == "slot":
                    facts.append(literal("inToolRack", b.symbol, negated=True))
            self._publish()
            return {"ok": True, "facts": facts}

        return self._change(lambda: self.world.subtree(body), change)

    def _do_set_q(self, req: dict) -> dict:
        """Simulation/test facility: put an arm at a joint vector (rad) or a named pose, no motion."""
        arm = req.get("arm")
        if not isinstance(arm, str) or arm not in self.world.arms:
            raise QueryError(f"'arm' must be one of {', '.join(self.world.arms)}, got {excerpt(arm)}")
        q = req.get("q")
        if isinstance(q, str):
            poses = self.config.arms[arm].poses_rad
            if q not in poses:
                raise QueryError(f"unknown pose {excerpt(q)} of {arm} (known: {', '.join(poses)})")
            qv = np.array(poses[q], dtype=float)
        else:
            qv = np.array(fields.numbers(req, "q", 6, what="joint angles (rad) or a pose name"))

        def change() -> dict:
            a = self.world.arms[arm]
            if not a.within_limits(qv):
                raise QueryError(f"q is outside {arm}'s joint limits")
            for other, sv in self._reservations.items():
                if other != arm and sv.hits(arm_geometry(self.world, arm, qv)):
                    raise WorldError(f"{arm} would be put into {other}'s motion in flight")
            self.world.set_arm_q(arm, qv)
            self._at[arm] = q if isinstance(q, str) else None
            valid = self.world.scene.is_valid(arm, qv)
            self._publish()
            return {"ok": True, "facts": [], "valid": valid,
                    "colliding": [] if valid else [list(p) for p in self.world.scene.colliding_pairs(arm, qv)]}

        return self._change(lambda: [arm, *self.world.carried_by(arm)], change)
