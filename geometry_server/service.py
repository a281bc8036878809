"""The in-process geometry service: one `handle(request) -> reply` over world, INT, exec/post and the §5 facts (the Zenoh server wraps it).

Requests are plain maps (msgpack-able); see docs/geometry.md for every kind and reply field. A bad
request never raises: it gets `{"ok": False, "error": "<what is wrong>"}`. Only a bug raises.

Concurrency: `handle` may be called from many threads at once. Everything that reads or changes the
shared world (scene, pinocchio Data) runs under `world.lock`, held only briefly: INT and coll run on a
private snapshot (World.clone) without it, so a motion in flight publishes at its rate, and act re-checks
the plan against the world and the reservations in force under the lock when it reserves. A query about
arm R first takes R's own lock, so INT/act of one arm wait while that arm moves, while the other arm plans
and moves freely; a world change takes the locks of the arms it concerns (the carrier of a changed body,
an arm whose act goes to it). Motion safety between arms is the swept-volume reservation of
geometry_server.motion. Every request draws its random numbers from a generator seeded by the request
itself (request_seed), so answers do not depend on what was asked before.
"""

from __future__ import annotations

import hashlib
import logging
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

from bus.errors import GeobdiError
from bus.paths import DEFAULT_CELL_CONFIG
from geometry_server import abstractions as ab
from geometry_server import requests as fields
from geometry_server.budget import Budget, Cancelled
from geometry_server.changes import WAIT_TIMEOUT_S, WorldChanges
from geometry_server.config import CellConfig, load_cell_config
from geometry_server.excerpt import cap, excerpt, listing
from geometry_server.facts import literal, split_annotation
from geometry_server.interface import Interface, IntResult
from geometry_server.motion import Clock, RealClock, SweptVolume, dense_steps, run_motion, world_state
from geometry_server.smp import QueryError, parse_task
from geometry_server.world import World, WorldError

__all__ = ["GeometryService", "KINDS"]

log = logging.getLogger(__name__)

KINDS = ("int", "act", "facts", "attach", "detach", "add_body", "move_body", "set_q", "world", "describe")
FACT_PREDICATES = ("att", "vol", "coll", "near")


class GeometryService(WorldChanges):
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
        self.seed = int(seed)
        self.speed_factor = speed_factor
        self.clock: Clock = clock if clock is not None else RealClock()
        self.on_world = on_world
        self._reservations: dict[str, SweptVolume] = {}
        self._progress: dict[str, float] = {}  # arm -> trajectory time of the pose its motion last set
        self._targets: dict[str, frozenset[str]] = {}  # arm -> bodies of the target of its act in progress
        # arm -> (world.layout_version, snapshot): INT reads a snapshot only, and INTs of one arm are serialised
        # by its lock, so an arm's last snapshot serves its next INT as long as nothing but the joints of arms
        # in their reserved motions has changed (those it takes over).
        self._snapshots: dict[str, tuple[int, World]] = {}
        self._changed = threading.Condition(world.lock)  # a reservation ended / the world changed
        self._stop = threading.Event()  # shutdown(): every request in progress gives up
        self._arm_locks = {a: threading.Lock() for a in world.arms}
        self.interface = Interface(world, self.config.planner, np.random.default_rng(seed),
                                   reservations=lambda: list(self._reservations.values()))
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
        """Load the cell config (default: bus.paths.DEFAULT_CELL_CONFIG) and build the world."""
        config = load_cell_config(DEFAULT_CELL_CONFIG if path is None else path)
        return cls(World.from_config(config), seed=seed, speed_factor=speed_factor, clock=clock, on_world=on_world)

    # ---- the one entry point ------------------------------------------------------------------------
    def handle(self, request: dict[str, Any]) -> dict[str, Any]:
        """Serve one request; bad requests get an error reply naming the problem."""
        t0 = time.perf_counter()
        try:
            req = fields.normalise(request)
            kind = req.get("kind")
            if not isinstance(kind, str) or kind not in KINDS:
                raise QueryError(f"unknown request kind {excerpt(kind)} (known: {', '.join(KINDS)})")
            reply = getattr(self, f"_do_{kind}")(req)
        except (GeobdiError, ValueError, TypeError, KeyError) as exc:
            if not isinstance(exc, GeobdiError):
                # Most of these are missing or mistyped request fields, but a bug raises them too:
                # keep the traceback in the server log so one is never mistaken for a bad request.
                log.warning("request %s answered as bad (%s)", excerpt(request), type(exc).__name__, exc_info=True)
            msg = exc.args[0] if isinstance(exc, KeyError) and exc.args else str(exc)
            if isinstance(exc, KeyError):
                msg = f"missing field {excerpt(msg)}"
            msg = cap(str(msg))  # whatever raised it, a reply never echoes unbounded input
            return {"ok": False, "error": msg, "facts": [], "plan": None, "reason": msg,
                    "planning_ms": (time.perf_counter() - t0) * 1e3}
        reply.setdefault("facts", [])
        reply.setdefault("plan", None)
        reply.setdefault("reason", "")
        reply.setdefault("planning_ms", (time.perf_counter() - t0) * 1e3)
        reply["error"] = ""
        return reply

    # ---- determinism ----------------------------------------------------------------------------------
    def request_seed(self, kind: str, pred: str, args: Sequence[str]) -> int:
        """The seed of one request: a function of (service seed, planner seed, kind, pred, args) only, so the
        same request in the same world gets the same answer whatever was asked before. INT and act share it
        (kind "int"), so act executes the plan INT returned."""
        text = repr((self.seed, self.config.planner.seed, kind, pred, tuple(args)))
        return int.from_bytes(hashlib.blake2b(text.encode(), digest_size=8).digest(), "little") % 2_147_483_000

    # ---- INT and act ------------------------------------------------------------------------------
    def lane(self, request: Any) -> str:
        """Which queue a request waits in at the Zenoh server, so that no request stalls unrelated ones:
        "quick" (describe, world, att/vol/near, and anything malformed: answered at once), "arm:<R>" (INT
        and act of arm R, which take R's lock in turn anyway), "coll" (sampling, up to its time budget) and
        "change" (world changes, which may wait for an arm to stop moving). Never raises."""
        try:
            req = fields.normalise(request)
            kind = req.get("kind")
            if kind in ("int", "act"):
                pred = self.config.predicates.get(req.get("pred"))
                args = req.get("args")
                if pred is not None and isinstance(args, (list, tuple)) and pred.arm_index < len(args):
                    arm = args[pred.arm_index]
                    if isinstance(arm, str) and arm in self.world.arms:
                        return f"arm:{arm}"
                return "quick"  # it names no arm: an error reply, at once
            if kind == "facts":
                return "coll" if req.get("pred") == "coll" else "quick"
            if kind in ("attach", "detach", "add_body", "move_body", "set_q"):
                return "change"
        except Exception:  # a malformed request is the service's to answer, quickly
            pass
        return "quick"

    def _task(self, req: dict, world: World | None = None):
        pred = req.get("pred")
        if not isinstance(pred, str) or not pred:
            raise QueryError("missing 'pred' (the geometric predicate, e.g. canMov)")
        return parse_task(self.world if world is None else world, pred, fields.args_of(req))

    def _evaluate(self, req: dict) -> tuple[IntResult, World, list[SweptVolume]]:
        """INT on a private snapshot of the world, without holding the world lock (so motions in flight keep
        publishing at their rate). The caller holds the arm's lock."""
        with self.world.lock:
            arm = self._task(req).arm
            w = self.world
            cached = self._snapshots.get(arm)
            if cached is not None and cached[0] == w.layout_version:
                # Nothing changed since but the joints of arms that followed their reserved motions: reuse it
                # (and the collision checkers it has built) with those arms where they are now. A clone per
                # question while the other arm moves (~5 ms with the checkers it rebuilds) was a third of INT.
                snap = cached[1]
                for other in w.arms:
                    q = w.arm_q(other)
                    if not np.array_equal(q, snap.arm_q(other)):
                        snap.set_arm_q(other, q, in_reservation=True)
                snap.version = w.version
            else:
                snap = w.clone()
                self._snapshots[arm] = (w.layout_version, snap)
            reservations = self._in_force()
        task = self._task(req, snap)
        seed = self.request_seed("int", task.pred.name, task.args)
        iface = self.interface.bound(snap, rng=np.random.default_rng(seed), seed=seed, reservations=reservations,
                                     budget=self.budget())
        return iface.evaluate(task), snap, reservations

    def _in_force(self) -> list[SweptVolume]:
        """Under world.lock: what each motion in flight still reserves, the part of its reservation ahead of
        where its arm is now (SweptVolume.ahead). Its arm only goes forward, so a plan made against this part
        keeps the margin from that motion, whenever it starts."""
        return [sv.ahead(self._progress.get(a)) for a, sv in self._reservations.items()]

    def _do_int(self, req: dict) -> dict:
        with self.world.lock:
            task = self._task(req)  # validate before waiting on the arm
        with self._holding(self._arm_locks[task.arm], f"waiting for {task.arm}"):
            result, _, _ = self._evaluate(req)
        return _int_reply(result)

    # ---- budgets and shutdown (geometry_server.budget) ------------------------------------------------
    def budget(self) -> Budget:
        """A fresh time budget for one computation (limits.request_time_s), ended early by shutdown()."""
        return Budget(self.config.limits.request_time_s, self._stop)

    @contextmanager
    def _holding(self, lock: threading.Lock, what: str) -> Iterator[None]:
        """Hold `lock`; waiting for it ends with Cancelled when the service shuts down."""
        while not lock.acquire(timeout=0.1):
            if self._stop.is_set():
                raise Cancelled(what)
        try:
            yield
        finally:
            lock.release()

    def shutdown(self) -> None:
        """Give up every request in progress: computations end at their next budget check (within ~50 ms),
        waits at once, motions at their next tick (the arm stays where it is)."""
        self._stop.set()
        with self.world.lock:
            self._changed.notify_all()

    @property
    def stopping(self) -> bool:
        return self._stop.is_set()

    def _fine_rad(self) -> float:
        """The resolution plans are verified at (and their reservations sampled at, with motion.dense_steps)."""
        return self.interface.options.resolution_rad / self.interface.options.verify_factor

    def _target_bodies(self, task) -> frozenset[str]:
        t = task.target
        return frozenset() if t in self.config.arms[task.arm].poses_rad else frozenset(self.world.bodies_of(t))

    def _target_pose(self, world: World, task) -> np.ndarray | None:
        t = task.target
        return None if t in self.config.arms[task.arm].poses_rad else world.object_pose(t)

    def _still_valid(self, task, result: IntResult, snap: World, seen: list[SweptVolume]) -> bool:
        """Under world.lock: does the plan found on `snap` hold in the world as it is now, with every
        reservation now in force? (The atomicity of INT + reserve.)"""
        w, arm = self.world, task.arm
        if not np.allclose(w.arm_q(arm), snap.arm_q(arm), atol=1e-12):
            return False
        before, now = self._target_pose(snap, task), self._target_pose(w, task)
        if (before is None) != (now is None) or (before is not None and not np.allclose(before, now, atol=1e-9)):
            return False  # the target moved: the goals are stale
        fine = self._fine_rad()
        if w.layout_version != snap.layout_version:
            iface = self.interface.bound(w, rng=np.random.default_rng(0), seed=0, reservations=self._in_force())
            iface.clearance = dict(result.details.get("clearance_m", {}))  # what the plan was made to keep
            return iface.path_check(arm)(result.path)
        # Only arms following reserved motions moved since the snapshot, and the plan avoids those
        # reservations. Check what it has not seen: reservations made since, and an arm that is somewhere
        # else than in the snapshot without a reservation the plan saw (it moved and stopped meanwhile).
        unseen = [sv for sv in self._in_force() if sv.arm != arm and all(sv.origin is not o.origin for o in seen)]
        for other in w.arms:
            if other == arm or other in self._reservations:
                continue
            q = w.arm_q(other)
            if not np.allclose(q, snap.arm_q(other), atol=1e-12) and \
                    not any(o.arm == other and np.allclose(q, o.final_q, atol=1e-9) for o in seen):
                return False
        return not unseen or w.scene.path_clear(arm, result.path, unseen, dense_steps(w, arm, fine))

    def _do_act(self, req: dict) -> dict:
        """INT, then exec SOL and post(): one atomic step for the arm (paper §4). Replies after the motion."""
        with self.world.lock:
            task = self._task(req)
        wait_s = fields.number(req, "wait_s", WAIT_TIMEOUT_S, minimum=0.0, maximum=self.config.limits.max_wait_s,
                               bound="limits.max_wait_s")
        wait = fields.flag(req, "wait", True)
        arm = task.arm
        waited = 0.0
        with self._holding(self._arm_locks[arm], f"waiting for {arm}"):
            with self.world.lock:
                # From here on, world changes to the target wait for this act (see _change).
                self._targets[arm] = self._target_bodies(task)
            try:
                deadline = time.monotonic() + wait_s
                while True:
                    result, snap, seen = self._evaluate(req)
                    if result.ok:
                        assert result.trajectory is not None
                        # Depends only on the arm and what it carries, which cannot change while we hold its lock.
                        sv = SweptVolume(snap, arm, result.trajectory, self.config.motion.swept_margin_m,
                                         dense_steps(snap, arm, self._fine_rad()))
                        with self.world.lock:
                            if self._still_valid(task, result, snap, seen):
                                self._reservations[arm] = sv
                                target_pose = self._target_pose(self.world, task)
                                break
                        if time.monotonic() >= deadline:
                            raise WorldError(f"the world kept changing under {arm}'s plan for {wait_s:.1f} s")
                        continue  # the world changed under the plan: ask again
                    moving = [o for o in _obstacles(result) if any(sv.arm == o for sv in seen)]
                    if not moving or not wait or time.monotonic() >= deadline:
                        reply = _int_reply(result)
                        reply["waited_s"] = waited
                        return reply
                    # Blocked only by a motion in flight: wait for it to end, then ask again.
                    t_wait = time.monotonic()
                    with self.world.lock:
                        while any(o in self._reservations for o in moving) and time.monotonic() < deadline:
                            if self._stop.is_set():
                                raise Cancelled(f"waiting for {', '.join(moving)} to stop moving")
                            self._changed.wait(timeout=0.5)
                    waited += time.monotonic() - t_wait
                record = None
                try:
                    record = run_motion(self.world, arm, result.trajectory, clock=self.clock,
                                        speed_factor=self.speed_factor, publish_hz=self.config.motion.publish_hz,
                                        on_world=self.on_world, epoch_s=self._epoch_s, stop=self._stop,
                                        on_tick=lambda t: self._progress.__setitem__(arm, t))
                finally:
                    with self.world.lock:
                        if record is not None and not record.stopped:
                            self.world.set_arm_q(arm, result.trajectory.waypoints[-1], in_reservation=True)
                        else:  # cut short: the arm rests where the motion left it, inside the reservation
                            self._at[arm] = None
                        del self._reservations[arm]
                        self._progress.pop(arm, None)
                        self._changed.notify_all()
                if record.stopped:
                    raise Cancelled(f"{arm}'s motion, stopped {record.duration_s:.2f} s into it")
                with self.world.lock:
                    post, note = self._post(task, target_pose)
                    self.motions += 1
            finally:
                with self.world.lock:
                    self._targets.pop(arm, None)
                    self._changed.notify_all()
        reply = _int_reply(result)
        reply["facts"] = post + reply["facts"]
        if note:
            reply["reason"] = f"{note}; {reply['reason']}" if reply["reason"] else note
        reply.update(waited_s=waited, duration_s=record.duration_s, wall_s=record.wall_s, ticks=record.ticks,
                     swept_boxes=sv.boxes)
        return reply

    def _post(self, task, target_pose: np.ndarray | None) -> tuple[list[str], str]:
        """post() after exec: the new pose as symbols (at(R, X)) and what stopped holding. at(R, X) is posted
        only if X is still where it was planned to (else the arm is at no named place)."""
        arm, target = task.arm, task.target
        prev = self._at.get(arm)
        now = self._target_pose(self.world, task)
        if target_pose is not None and (now is None or not np.allclose(now, target_pose, atol=1e-6)):
            self._at[arm] = None
            facts = [literal("at", arm, prev, negated=True)] if prev is not None else []
            return facts, f"{target} moved during the motion: {arm} is not at it"
        self._at[arm] = target
        facts = [literal("at", arm, target)]
        if prev is not None and prev != target:
            facts.append(literal("at", arm, prev, negated=True))
        return facts, ""

    def _named_pose(self, arm: str) -> str | None:
        q = self.world.arm_q(arm)
        for name, p in self.config.arms[arm].poses_rad.items():
            if np.allclose(p, q, atol=1e-9):
                return name
        return None

    # ---- facts ------------------------------------------------------------------------------------
    def _do_facts(self, req: dict) -> dict:
        pred = req.get("pred")
        args = fields.args_of(req)
        if not isinstance(pred, str) or pred not in FACT_PREDICATES:
            raise QueryError(f"unknown fact predicate {excerpt(pred)} (known: att/0..2, vol/1, coll/2, near/0..2)")
        with self.world.lock:
            w = self.world
            for a in args:
                if a not in w.symbols():
                    raise QueryError(f"unknown object {excerpt(a)} (known: {listing(w.symbols())})")
            if pred == "att":
                if len(args) > 2:
                    raise QueryError(f"att takes 0, 1 or 2 arguments, got {len(args)}")
                if len(args) == 2:
                    holds = ab.att_holds(w, args[0], args[1])
                    return {"ok": holds, "facts": [literal("att", *args, negated=not holds)]}
                pairs = ab.att_pairs(w, args[0] if args else None)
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
                raise QueryError(f"coll takes 2 different objects, got {excerpt(args)}")
            samples = fields.count(req, "samples", None, maximum=self.config.limits.max_samples, bound="limits.max_samples")
            rng = np.random.default_rng(self.request_seed("facts", "coll", args))
            ans = ab.coll(w, args[0], args[1], rng, samples=0)  # the proofs are cheap: no snapshot needed
            if ans.status is ab.CollStatus.UNKNOWN and samples != 0:
                snap = w.clone()  # sampling can take a while: not under the lock
            else:
                snap = None
        if snap is not None:
            ans = ab.coll(snap, args[0], args[1], np.random.default_rng(self.request_seed("facts", "coll", args)),
                          samples=samples, budget=self.budget())
        return {"ok": ans.status is ab.CollStatus.TRUE, "facts": ans.facts(), "status": str(ans.status),
                "witness": ans.witness, "touching": list(ans.touching) if ans.touching else None,
                "proof": ans.proof, "samples": ans.samples,
                "reason": ans.proof if ans.status is not ab.CollStatus.TRUE else f"{ans.touching[0]} touches {ans.touching[1]}"}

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
        with self.world.lock:
            symbols = list(self.world.symbols())
        return {"ok": True, "facts": [], "predicates": preds, "symbols": symbols}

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
