"""exec() in simulated time (paper §4) and motion safety between arms: swept-volume reservations of motions in flight.

Safety policy, and why: two arms whose workspaces overlap (coll(k1, k2) is true in the default cell)
must never touch. Serialising them would be safe but would forbid what the cell is for (k1 at the
rack while k2 works at ws2). Instead every accepted motion *reserves its swept volume*: the boxes of
the arm's links and carried bodies at configurations sampled densely along the whole trajectory,
inflated by `swept_margin_m`. A plan for another arm is accepted only if none of its states touch a
reservation in force (and the arm at rest is checked at its current configuration, as always). The
plan is searched on a snapshot of the world without the lock (so motions keep publishing); under the
world lock the service then re-checks it against the world and every reservation in force (densely if
the world's layout changed, else against the reservations made since the snapshot) and reserves, in
one step (service.GeometryService._still_valid). So at every instant each
moving arm is inside its own reservation, and every other arm's path was checked against it:
they cannot touch. A reservation ends when its motion ends (the arm then rests at its final
configuration, which the reservation contained). Planning against the whole trajectory rather than
its remaining part is conservative; it keeps the argument simple and needs no time in the check.

Sampling: between two samples no point of the arm moves more than 2 * margin (each joint step is
scaled by a conservative lever arm from that joint to the arm's far end), so every point of the real
swept volume is within `margin` of a sampled box. The boxes are inflated by 2 * margin: one margin
covers that sampling, the other the other arm's own check resolution (plans are re-checked at
resolution_rad / 4, a few millimetres of travel between checks).
"""

from __future__ import annotations

import logging
import math
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Protocol

import coal
import numpy as np

from geometry_server.planner import Trajectory
from geometry_server.shapes import Shape
from geometry_server.world import World

__all__ = ["Clock", "RealClock", "FakeClock", "SweptVolume", "arm_geometry", "run_motion", "MotionRecord"]

log = logging.getLogger(__name__)


class Clock(Protocol):
    """Injected time source: seconds on a monotonic scale, and a way to wait."""

    def now_s(self) -> float: ...

    def sleep(self, seconds: float) -> None: ...


class RealClock:
    """time.monotonic and time.sleep."""

    def now_s(self) -> float:
        return time.monotonic()

    def sleep(self, seconds: float) -> None:
        time.sleep(max(0.0, seconds))


class FakeClock:
    """A clock that only moves when slept on: sleep(s) advances it by s at once (tests)."""

    def __init__(self, start_s: float = 0.0) -> None:
        self._t = start_s
        self._lock = threading.Lock()

    def now_s(self) -> float:
        with self._lock:
            return self._t

    def sleep(self, seconds: float) -> None:
        with self._lock:
            self._t += max(0.0, seconds)
        time.sleep(0)  # let other threads run


def _inflate(shape: Shape, margin_m: float) -> coal.CollisionGeometry:
    if shape.kind == "box":
        return coal.Box(*(s + 2 * margin_m for s in shape.size))
    if shape.kind == "cylinder":
        r, h = shape.size
        return coal.Cylinder(r + margin_m, h + 2 * margin_m)
    return coal.Sphere(shape.size[0] + margin_m)


def _tf(pose: np.ndarray) -> coal.Transform3s:
    return coal.Transform3s(np.ascontiguousarray(pose[:3, :3]), np.ascontiguousarray(pose[:3, 3]))


def arm_geometry(world: World, arm: str, q: np.ndarray) -> list[tuple[str, Shape, np.ndarray]]:
    """(body name, shape, world pose) of an arm's links and of everything it carries, at q."""
    a = world.arms[arm]
    out = [(name, shape, pose) for name, (shape, pose) in a.collision_boxes(q).items()]
    carried = world.carried_by(arm)
    if carried:
        tool_now = a.tool_pose(world.arm_q(arm))
        tool_q = a.tool_pose(q)
        inv_now = np.linalg.inv(tool_now)
        for n in carried:
            out.append((n, world.bodies[n].shape, tool_q @ (inv_now @ world.pose_of(n))))
    return out


def _levers_m(world: World, arm: str) -> np.ndarray:
    """Per joint, a bound on the distance from its axis to any point it moves (links and carried bodies).

    Every point lies within R of joint 1's origin with R = max over bodies of (chain length to the body's
    joint + the body's reach from it) (abstractions.reach_sphere); a point moved by joint j is then
    within R - chain[j] of joint j's origin, hence of its axis.
    """
    from geometry_server.abstractions import reach_sphere

    model = world.arms[arm].model
    chain = [0.0]
    for j in range(2, model.njoints):
        chain.append(chain[-1] + float(np.linalg.norm(model.jointPlacements[j].translation)))
    radius = reach_sphere(world, arm)[1]
    return np.array([radius - c for c in chain])


class SweptVolume:
    """The reservation of one motion in flight: inflated boxes of the arm along its whole trajectory."""

    def __init__(self, world: World, arm: str, trajectory: Trajectory, margin_m: float) -> None:
        self.arm = arm
        self.trajectory = trajectory
        self.margin_m = margin_m
        levers = _levers_m(world, arm)
        samples: list[np.ndarray] = [trajectory.waypoints[0]]
        for q0, q1 in zip(trajectory.waypoints, trajectory.waypoints[1:]):
            travel = float(np.abs(q1 - q0) @ levers)  # upper bound on any point's displacement
            n = max(1, math.ceil(travel / (2.0 * margin_m)))
            samples.extend(q0 + (q1 - q0) * (i / n) for i in range(1, n + 1))
        self.samples = samples
        self._tree = coal.DynamicAABBTreeCollisionManager()
        self._objects: list[coal.CollisionObject] = []  # keep them alive as long as the tree
        geoms: dict[str, coal.CollisionGeometry] = {}
        for q in samples:
            for name, shape, pose in arm_geometry(world, arm, q):
                g = geoms.get(name)
                if g is None:
                    g = geoms[name] = _inflate(shape, 2.0 * margin_m)
                obj = coal.CollisionObject(g, _tf(pose))
                obj.computeAABB()
                self._objects.append(obj)
                self._tree.registerObject(obj)
        self._tree.setup()
        self._probe_geoms: dict[tuple[str, tuple], coal.CollisionGeometry] = {}

    @property
    def boxes(self) -> int:
        return len(self._objects)

    def hits(self, bodies: Sequence[tuple[str, Shape, np.ndarray]]) -> bool:
        """Does any of these posed shapes touch the reservation?"""
        for name, shape, pose in bodies:
            key = (shape.kind, shape.size)
            g = self._probe_geoms.get(key)  # type: ignore[arg-type]
            if g is None:
                g = self._probe_geoms[key] = _inflate(shape, 0.0)  # type: ignore[index]
            obj = coal.CollisionObject(g, _tf(pose))
            obj.computeAABB()
            cb = coal.CollisionCallBackDefault()
            self._tree.collide(obj, cb)
            if cb.data.result.isCollision():
                return True
        return False

    def hits_arm(self, world: World, arm: str, q: np.ndarray) -> bool:
        return self.hits(arm_geometry(world, arm, q))


@dataclass(frozen=True, slots=True)
class MotionRecord:
    """What exec() did: the arm, the simulated duration and the wall time it took, the callbacks made."""

    arm: str
    duration_s: float
    wall_s: float
    ticks: int


def run_motion(
    world: World,
    arm: str,
    trajectory: Trajectory,
    *,
    clock: Clock,
    speed_factor: float,
    publish_hz: float,
    on_world: Callable[[dict], None] | None,
    epoch_s: float | None = None,
) -> MotionRecord:
    """Follow the timed trajectory: set the arm's joints at `publish_hz` (clock time) and report the world.

    Simulated time runs `speed_factor` times faster than the clock. Carried bodies follow the arm (the
    world moves them with set_arm_q). Takes world.lock only for each update, so other arms keep moving.
    """
    start = clock.now_s()
    epoch = start if epoch_s is None else epoch_s
    period = 1.0 / publish_hz
    ticks = 0
    duration = trajectory.duration_s
    t_sim = 0.0
    while True:
        t_sim = min(duration, (clock.now_s() - start) * speed_factor)
        q = trajectory.at(trajectory.times_s[0] + t_sim)
        with world.lock:
            world.set_arm_q(arm, q, in_reservation=True)
            state = world_state(world, (clock.now_s() - epoch) * speed_factor) if on_world is not None else None
        if on_world is not None and state is not None:
            try:
                on_world(state)
            except Exception:  # a broken subscriber must not stop the arm mid-way
                log.exception("world callback failed")
        ticks += 1
        if t_sim >= duration:
            break
        remaining_wall = (duration - t_sim) / speed_factor
        clock.sleep(min(period, remaining_wall))
    return MotionRecord(arm, duration, clock.now_s() - start, ticks)


def world_state(world: World, sim_time_s: float) -> dict:
    """The world stream's message: joints of every arm and the poses (x y z qx qy qz qw) of movable bodies."""
    import pinocchio as pin

    bodies = {}
    for n, b in world.bodies.items():
        if not b.movable:
            continue
        p = world.pose_of(n)
        quat = pin.Quaternion(p[:3, :3])
        bodies[n] = [float(p[0, 3]), float(p[1, 3]), float(p[2, 3]), float(quat.x), float(quat.y), float(quat.z), float(quat.w)]
    return {
        "sim_time_ns": int(round(sim_time_s * 1e9)),
        "joints": {a: [float(x) for x in world.arm_q(a)] for a in world.arms},
        "bodies": bodies,
    }
