"""The in-process geometry service: one `handle(request) -> reply` over world, INT, exec/post and the §5 facts (the Zenoh server wraps it).

Requests are plain maps (msgpack-able); see docs/geometry.md for every kind and reply field. A bad
request never raises: it gets `{"ok": False, "error": "<what is wrong>"}`. Only a bug raises.

Concurrency: `handle` may be called from many threads at once. Everything that reads or changes the
shared world (scene, pinocchio Data, RNG) runs under `world.lock`; a query about arm R first takes R's
own lock, so INT/act of one arm wait while that arm moves, while the other arm plans and moves freely.
Motion safety between arms is the swept-volume reservation of geometry_server.motion.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from geobdi.errors import GeobdiError
from geobdi.paths import DEFAULT_CELL_CONFIG
from geometry_server import abstractions as ab
from geometry_server.config import CellConfig, load_cell_config, pose_from_list
from geometry_server.facts import literal, split_annotation
from geometry_server.interface import Interface, IntResult
from geometry_server.motion import Clock, RealClock, SweptVolume, arm_geometry, run_motion, world_state
from geometry_server.shapes import Shape
from geometry_server.smp import QueryError, parse_task
from geometry_server.world import World, WorldError

__all__ = ["GeometryService", "KINDS"]

log = logging.getLogger(__name__)

KINDS = ("int", "act", "facts", "attach", "detach", "add_body", "move_body", "set_q", "world", "describe")
FACT_PREDICATES = ("att", "vol", "coll", "near")
_WAIT_TIMEOUT_S = 120.0


class GeometryService:
    """World + INT + exec/post + facts behind one request/reply function. Build with from_config()."""

    def __init__(
        self,
        world: World,
        *,
        seed: int = 0,
        speed_factor: float = 1.0,
        clock: Clock | None = None,
        on_world: Callable[[dict], None] | None = None,
    ) -> None:
        if not speed_factor > 0:
            raise GeobdiError(f"speed_factor must be > 0, got {speed_factor}")
        self.world = world
        self.config: CellConfig = world.config
        self.rng = np.random.default_rng(seed)
        self.speed_factor = speed_factor
        self.clock: Clock = clock if clock is not None else RealClock()
        self.on_world = on_world
        self._reservations: dict[str, SweptVolume] = {}
        self._changed = threading.Condition(world.lock)  # a reservation ended / the world changed
        self._arm_locks = {a: threading.Lock() for a in world.arms}
        self.interface = Interface(world, self.config.planner, self.rng, reservations=lambda: list(self._reservations.values()))
        self._epoch_s = self.clock.now_s()
        self._at: dict[str, str | None] = {a: self._named_pose(a) for a in world.arms}
        self.motions = 0

    @classmethod
    def from_config(
        cls,
        path: str | Path | None = None,
        *,
        seed: int = 0,
        speed_factor: float = 1.0,
        clock: Clock | None = None,
        on_world: Callable[[dict], None] | None = None,
    ) -> GeometryService:
        """Load the cell config (default: geobdi.paths.DEFAULT_CELL_CONFIG) and build the world."""
        config = load_cell_config(DEFAULT_CELL_CONFIG if path is None else path)
        return cls(World.from_config(config), seed=seed, speed_factor=speed_factor, clock=clock, on_world=on_world)

    # ---- the one entry point ------------------------------------------------------------------------
    def handle(self, request: dict[str, Any]) -> dict[str, Any]:
        """Serve one request; bad requests get an error reply naming the problem."""
        t0 = time.perf_counter()
        try:
            req = _normalise(request)
            kind = req.get("kind")
            if kind not in KINDS:
                raise QueryError(f"unknown request kind {kind!r} (known: {', '.join(KINDS)})")
            reply = getattr(self, f"_do_{kind}")(req)
        except (GeobdiError, ValueError, TypeError, KeyError) as exc:
            if not isinstance(exc, GeobdiError):
                # Most of these are missing or mistyped request fields, but a bug raises them too:
                # keep the traceback in the server log so one is never mistaken for a bad request.
                log.warning("request %r answered as bad (%s)", request, type(exc).__name__, exc_info=True)
            msg = exc.args[0] if isinstance(exc, KeyError) and exc.args else str(exc)
            if isinstance(exc, KeyError):
                msg = f"missing field {msg!r}"
            return {"ok": False, "error": str(msg), "facts": [], "plan": None, "reason": str(msg),
                    "planning_ms": (time.perf_counter() - t0) * 1e3}
        reply.setdefault("facts", [])
        reply.setdefault("plan", None)
        reply.setdefault("reason", "")
        reply.setdefault("planning_ms", (time.perf_counter() - t0) * 1e3)
        reply["error"] = ""
        return reply

    # ---- INT and act ------------------------------------------------------------------------------
    def _task(self, req: dict):
        pred = req.get("pred")
        if not isinstance(pred, str) or not pred:
            raise QueryError("missing 'pred' (the geometric predicate, e.g. canMov)")
        return parse_task(self.world, pred, _args(req))

    def _do_int(self, req: dict) -> dict:
        with self.world.lock:
            task = self._task(req)  # validate before waiting on the arm
        with self._arm_locks[task.arm], self.world.lock:
            result = self.interface.evaluate(self._task(req))
        return _int_reply(result)

    def _do_act(self, req: dict) -> dict:
        """INT, then exec SOL and post(): one atomic step for the arm (paper §4). Replies after the motion."""
        with self.world.lock:
            task = self._task(req)
        waited = 0.0
        with self._arm_locks[task.arm]:
            deadline = time.monotonic() + float(req.get("wait_s", _WAIT_TIMEOUT_S))
            while True:
                with self.world.lock:
                    result = self.interface.evaluate(self._task(req))
                    moving = [o for o in _obstacles(result) if o in self._reservations]
                    if result.ok:
                        assert result.trajectory is not None
                        sv = SweptVolume(self.world, task.arm, result.trajectory, self.config.motion.swept_margin_m)
                        self._reservations[task.arm] = sv
                        break
                    if not moving or not req.get("wait", True) or time.monotonic() >= deadline:
                        reply = _int_reply(result)
                        reply["waited_s"] = waited
                        return reply
                    # Blocked only by a motion in flight: wait for it to end, then ask again.
                    t_wait = time.monotonic()
                    while any(o in self._reservations for o in moving) and time.monotonic() < deadline:
                        self._changed.wait(timeout=0.5)
                    waited += time.monotonic() - t_wait
            try:
                record = run_motion(self.world, task.arm, result.trajectory, clock=self.clock,
                                    speed_factor=self.speed_factor, publish_hz=self.config.motion.publish_hz,
                                    on_world=self.on_world, epoch_s=self._epoch_s)
            finally:
                with self.world.lock:
                    self.world.set_arm_q(task.arm, result.trajectory.waypoints[-1])
                    del self._reservations[task.arm]
                    self._changed.notify_all()
            with self.world.lock:
                post = self._post(task.arm, task.target)
                self.motions += 1
        reply = _int_reply(result)
        reply["facts"] = post + reply["facts"]
        reply.update(waited_s=waited, duration_s=record.duration_s, wall_s=record.wall_s, ticks=record.ticks,
                     swept_boxes=sv.boxes)
        return reply

    def _post(self, arm: str, target: str) -> list[str]:
        """post() after exec: the new pose as symbols (at(R, X)) and what stopped holding."""
        prev = self._at.get(arm)
        self._at[arm] = target
        facts = [literal("at", arm, target)]
        if prev is not None and prev != target:
            facts.append(literal("at", arm, prev, negated=True))
        return facts

    def _named_pose(self, arm: str) -> str | None:
        q = self.world.arm_q(arm)
        for name, p in self.config.arms[arm].poses_rad.items():
            if np.allclose(p, q, atol=1e-9):
                return name
        return None

    # ---- facts ------------------------------------------------------------------------------------
    def _do_facts(self, req: dict) -> dict:
        pred = req.get("pred")
        args = _args(req)
        if pred not in FACT_PREDICATES:
            raise QueryError(f"unknown fact predicate {pred!r} (known: att/0..2, vol/1, coll/2, near/0..2)")
        with self.world.lock:
            w = self.world
            for a in args:
                if a not in w.symbols():
                    raise QueryError(f"unknown object {a!r} (known: {', '.join(w.symbols())})")
            if pred == "att":
                if len(args) > 2:
                    raise QueryError(f"att takes 0, 1 or 2 arguments, got {len(args)}")
                pairs = ab.att_pairs(w, args[0] if args else None)
                if len(args) == 2:
                    holds = (args[0], args[1]) in pairs
                    return {"ok": holds, "facts": [literal("att", *args, negated=not holds)]}
                return {"ok": True, "facts": [literal("att", a, b) for a, b in pairs]}
            if pred == "vol":
                if len(args) != 1:
                    raise QueryError(f"vol takes 1 argument (the object), got {len(args)}")
                v = ab.volume_m3(w, args[0])
                return {"ok": True, "facts": [literal("vol", args[0], v)], "volume_m3": v}
            if pred == "near":
                if len(args) > 2:
                    raise QueryError(f"near takes 0, 1 or 2 arguments, got {len(args)}")
                pairs = ab.near_pairs(w, args[0] if args else None)
                if len(args) == 2:
                    holds = (args[0], args[1]) in pairs
                    return {"ok": holds, "facts": [literal("near", *args, negated=not holds)]}
                return {"ok": True, "facts": [literal("near", a, b) for a, b in pairs]}
            if len(args) != 2 or args[0] == args[1]:
                raise QueryError(f"coll takes 2 different objects, got {args}")
            ans = ab.coll(w, args[0], args[1], self.rng, samples=req.get("samples"))
            return {"ok": ans.status is ab.CollStatus.TRUE, "facts": ans.facts(), "status": str(ans.status),
                    "witness": ans.witness, "touching": list(ans.touching) if ans.touching else None,
                    "proof": ans.proof, "samples": ans.samples,
                    "reason": ans.proof if ans.status is not ab.CollStatus.TRUE else f"{ans.touching[0]} touches {ans.touching[1]}"}

    # ---- world changes ------------------------------------------------------------------------------
    def _body_name(self, ref: Any, field: str) -> str:
        if not isinstance(ref, str) or not ref:
            raise QueryError(f"{field!r} must name an object")
        w = self.world
        if ref in w.bodies or ref in w.arms:
            return ref
        bodies = w.bodies_of(ref)
        if not bodies:
            raise QueryError(f"unknown object {ref!r} in {field!r} (known: {', '.join(w.symbols())})")
        return bodies[0]

    def _sym(self, body: str) -> str:
        return body if body in self.world.arms else (self.world.bodies[body].symbol or body)

    def _arm_lock_for(self, body: str) -> threading.Lock | None:
        arm = body if body in self.world.arms else self.world.carrier_arm(body) if body in self.world.bodies else None
        return self._arm_locks.get(arm) if arm else None

    def _do_attach(self, req: dict) -> dict:
        child = self._body_name(req.get("child"), "child")
        parent = self._body_name(req.get("parent"), "parent")
        locks = [lk for lk in {self._arm_lock_for(child), self._arm_lock_for(parent)} if lk is not None]
        return self._with_locks(locks, lambda: self._reparent(child, parent))

    def _do_detach(self, req: dict) -> dict:
        child = self._body_name(req.get("child"), "child")
        to = req.get("to")
        parent = self._body_name(to, "to") if to else None
        locks = [lk for lk in {self._arm_lock_for(child), self._arm_lock_for(parent) if parent else None} if lk is not None]
        return self._with_locks(locks, lambda: self._reparent(child, parent))

    def _with_locks(self, locks: list[threading.Lock], fn: Callable[[], dict]) -> dict:
        locks = sorted(locks, key=id)  # one global order: no deadlock between two attach requests
        for lk in locks:
            lk.acquire()
        try:
            return fn()
        finally:
            for lk in reversed(locks):
                lk.release()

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
        wait for that motion to end and try again (caller holds the world lock)."""
        w = self.world
        deadline = time.monotonic() + _WAIT_TIMEOUT_S
        while True:
            apply()
            names = bodies()
            posed = [(n, w.bodies[n].shape, w.pose_of(n)) for n in names]
            carrier = w.carrier_arm(names[0]) if names else None
            hit = [a for a, sv in self._reservations.items() if a != carrier and sv.hits(posed)]
            if not hit:
                return
            revert()
            if time.monotonic() >= deadline:
                raise WorldError(f"{names[0]} would land in the path of {hit[0]}'s motion in flight")
            self._changed.wait(timeout=0.5)

    def _do_add_body(self, req: dict) -> dict:
        w = self.world
        cat = self.config.catalog
        type_name = req.get("type")
        epc = req.get("epc")
        if type_name is None and epc is not None:
            spec = cat.type_of_epc(str(epc))
            if spec is None:
                raise QueryError(f"EPC {epc!r} is not in the catalog {cat.path}")
            type_name = spec.name
        spec = cat.types.get(type_name) if type_name is not None else None
        if type_name is not None and spec is None:
            raise QueryError(f"unknown type {type_name!r} (known: {', '.join(sorted(cat.types))})")
        if "shape" in req:
            size = req.get("size")
            if not isinstance(size, (list, tuple)):
                raise QueryError("'size' must be a list of numbers for the shape")
            shape = Shape(str(req["shape"]), tuple(float(s) for s in size))
        elif spec is not None:
            shape = spec.shape
        else:
            raise QueryError("add_body needs a 'type', an 'epc' or a 'shape' with 'size'")
        cls = str(req.get("class", spec.cls if spec else "obstacle"))
        with self.world.lock:
            if epc is not None:
                # One tag is one physical object: a second sighting must not make a second body.
                holder = next((b for b in w.bodies.values() if b.epc == str(epc)), None)
                if holder is not None:
                    raise QueryError(f"EPC {epc!r} is already {holder.symbol or holder.name}")
            symbol = req.get("symbol") or (w.next_symbol("gr") if cls == "gripper" else req.get("name"))
            name = str(req.get("name") or symbol)
            if not name:
                raise QueryError("add_body needs a 'name' or a 'symbol'")
            parent = None
            pose = None
            if "slot" in req:
                slot = req["slot"]
                parent = f"rack/slot{slot}" if isinstance(slot, int) else self._body_name(slot, "slot")
                if parent not in w.bodies or w.bodies[parent].cls != "slot":
                    raise QueryError(f"no rack slot {slot!r}")
            elif "parent" in req:
                parent = self._body_name(req["parent"], "parent")
            if "pose" in req:
                p = req["pose"]
                if not isinstance(p, (list, tuple)) or len(p) != 6:
                    raise QueryError("'pose' must be 6 numbers: x, y, z (m), roll, pitch, yaw (deg)")
                pose = pose_from_list([float(v) for v in p])
            def apply() -> None:
                w.add_body(name, shape, cls=cls, symbol=symbol, parent=parent, pose=pose, type_name=type_name,
                           epc=str(epc) if epc else None, movable=bool(req.get("movable", True)))

            self._apply_clear(apply, lambda: w.remove_body(name), lambda: [name])
            facts = [literal(cls, symbol)] if symbol else []
            if symbol and parent is not None and w.bodies[parent].cls == "slot":
                facts.append(literal("inToolRack", symbol))
                facts.append(literal("att", self._sym(parent), symbol))
            if symbol:
                facts.extend(literal("near", a, b) for a, b in ab.near_pairs(w, symbol))
            self._publish()
            return {"ok": True, "facts": facts, "name": name, "symbol": symbol}

    def _do_move_body(self, req: dict) -> dict:
        body = self._body_name(req.get("body"), "body")
        p = req.get("pose")
        if not isinstance(p, (list, tuple)) or len(p) != 6:
            raise QueryError("'pose' must be 6 numbers: x, y, z (m), roll, pitch, yaw (deg)")
        with self.world.lock:
            if self.world.carrier_arm(body) is not None:
                raise QueryError(f"{body} is carried by {self.world.carrier_arm(body)}; move the arm instead")
            w = self.world
            before = w.pose_of(body)
            target = pose_from_list([float(v) for v in p])
            self._apply_clear(lambda: w.set_body_pose(body, target), lambda: w.set_body_pose(body, before),
                              lambda: w.subtree(body))
            self._publish()
        return {"ok": True, "facts": []}

    def _do_set_q(self, req: dict) -> dict:
        """Simulation/test facility: put an arm at a joint vector (rad) or a named pose, no motion."""
        arm = req.get("arm")
        if arm not in self.world.arms:
            raise QueryError(f"'arm' must be one of {', '.join(self.world.arms)}, got {arm!r}")
        q = req.get("q")
        with self._arm_locks[arm], self.world.lock:
            if isinstance(q, str):
                poses = self.config.arms[arm].poses_rad
                if q not in poses:
                    raise QueryError(f"unknown pose {q!r} of {arm} (known: {', '.join(poses)})")
                qv = poses[q]
            else:
                if not isinstance(q, (list, tuple)) or len(q) != 6:
                    raise QueryError("'q' must be 6 joint angles (rad) or a pose name")
                qv = np.array([float(x) for x in q])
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

    def _do_world(self, req: dict) -> dict:
        with self.world.lock:
            snap = self.world.snapshot()
            snap["moving"] = sorted(self._reservations)
            snap["at"] = dict(self._at)
            return {"ok": True, "facts": ab.att_facts(self.world), "world": snap}

    def _do_describe(self, req: dict) -> dict:
        """The declared geometric predicates with their Φ⊤/Φ⊥ (for generating the §4 encapsulation)."""
        preds = [{"name": p.name, "params": list(p.params), "phi_true": list(p.phi_true), "phi_false": list(p.phi_false)}
                 for p in self.config.predicates.values()]
        return {"ok": True, "facts": [], "predicates": preds, "symbols": list(self.world.symbols())}

    def _publish(self) -> None:
        if self.on_world is not None:
            try:
                self.on_world(world_state(self.world, (self.clock.now_s() - self._epoch_s) * self.speed_factor))
            except Exception:
                log.exception("world callback failed")

    def reservations(self) -> dict[str, SweptVolume]:
        """The motions in flight (arm -> its reservation); a copy."""
        with self.world.lock:
            return dict(self._reservations)


def _normalise(request: Any) -> dict:
    if not isinstance(request, dict):
        raise QueryError(f"a request is a map with a 'kind', got {type(request).__name__}")
    req = dict(request)
    params = req.pop("params", None)
    if isinstance(params, dict):  # the bus message carries extra fields under params
        for k, v in params.items():
            req.setdefault(k, v)
    return req


def _args(req: dict) -> list[str]:
    args = req.get("args", [])
    if not isinstance(args, (list, tuple)) or not all(isinstance(a, str) for a in args):
        raise QueryError(f"'args' must be a list of constants (strings), got {args!r}")
    return list(args)


def _obstacles(result: IntResult) -> list[str]:
    out = []
    for f in result.facts:
        text, _ = split_annotation(f)
        if text.startswith(("obsAll(", "obsSome(")):
            out.append(text[text.index("(") + 1 : text.index(",")])
    return out


def _int_reply(result: IntResult) -> dict:
    plan = None
    if result.ok and result.trajectory is not None:
        plan = {"waypoints": [[float(x) for x in q] for q in result.trajectory.waypoints],
                "times": [float(t) for t in result.trajectory.times_s]}
    d = result.details
    return {
        "ok": result.ok,
        "facts": list(result.facts),
        "plan": plan,
        "reason": result.reason,
        "planning_ms": float(result.planning_ms),
        "phi": list(result.phi),
        "details": {k: (float(v) if isinstance(v, (float, np.floating)) else v) for k, v in d.items()},
    }
