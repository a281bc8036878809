"""exec() in simulated time (paper §4) and motion safety between arms: swept-volume reservations of motions in flight.

Safety policy, and why: two arms whose workspaces overlap (coll(k1, k2) is true in the default cell)
must never touch. Serialising them would be safe but would forbid what the cell is for (k1 at the
rack while k2 works at ws2). Instead every accepted motion *reserves its swept volume*: the arm's
links and carried bodies along its whole trajectory, inflated by `swept_margin_m` (m). A plan for
another arm is accepted only if none of its states come into a reservation in force (and the arm at
rest is checked at its current configuration, as always: two arms at rest may stand closer than m,
e.g. over neighbouring rack slots). The plan is searched on a snapshot of the world without the lock
(so motions keep publishing); under the world lock the service then re-checks it against the world
and every reservation in force and reserves, in one step (service.GeometryService._still_valid). So
at every instant each moving arm is inside its own reservation, and every other arm's path was
checked against it: a moving arm and an arm that moved while it moved never come closer than m. A
reservation ends when its motion ends (the arm then rests at its final configuration, which the
reservation contained). A plan keeps out of the part of each reservation still ahead of its arm
(SweptVolume.ahead: the sections from the one that holds the last sample at or before the pose the motion
last published, service.GeometryService._in_force): the arm goes only forward along its trajectory, so
it never comes back into the part it has left, and act's re-check under the lock, later, sees a part
ahead that lies inside the one the plan was made against.

Discretisation, and why the reservation is not coarser than it must be: a reservation holds the
arm's real collision shapes at sampled configurations, and a probe counts as inside it when it comes
closer than `security_m` = m + δ to one of them (coal's exact security margin, a Minkowski sum with a
ball, not inflated boxes whose corners would stick out). δ = m / 4 (5 mm for 2 cm) bounds how far any
point of an arm moves between two consecutive states (`dense_steps`: each joint step scaled by a
conservative lever arm from that joint to the arm's far end); the reservation is sampled at those
states, and a plan is verified at the same density. So every point of a real motion is within δ/2 of
a sampled state, every point of the other arm's real path within δ/2 of a checked one, and the two
keep m between them, not more. An arm at rest is its one exact sample: a path is checked against it at
2δ (every point within δ of a checked state: m + δ - δ = m; SweptVolume.step_scale).

Why the check is cheap, with the same answers: a reservation is ~3400 sampled shapes, and a path beside
it has ~20 states per joint-space segment. Its stages (SweptVolume.stages) are a broad phase only: one
oriented box per body around CHUNK_SAMPLES consecutive samples (for a state 5-16 cm from the samples, a few
us instead of ~94 us for the ~80 sample pairs the AABB tree hands on), in sections of SECTION_SAMPLES
samples whose sampled shapes are built the first time a probe comes within their boxes (most never are)
and which ahead() drops once passed, with a tree of the boxes in force from each section on. Along a
path (collision.CollisionScene.path_clear) the states go in groups within reach_m of their middle one:
one check against the boxes grown by reach_m clears a group, only a group closer than that is checked
state by state. Every numpy operation of the build holds fewer than ~500 numbers: numpy lets the GIL go
on larger ones, which cost the building thread hundreds of milliseconds beside a planning INT
(collision._Kinematics.frames).
"""

from __future__ import annotations

import copy
import logging
import math
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Protocol

import coal
import numpy as np

from geometry_server.collision import PosedFrames
from geometry_server.planner import Trajectory
from geometry_server.shapes import Shape
from geometry_server.world import World

__all__ = ["Clock", "RealClock", "FakeClock", "SweptVolume", "arm_geometry", "clearance_m", "DenseSteps", "dense_steps", "dense_states",
           "run_motion", "MotionRecord"]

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


STEP_FRACTION = 0.25
"""δ / m: how far (at most) any point of an arm moves between two consecutive states of a motion."""


def clearance_m(margin_m: float) -> float:
    """The security margin of a volume: the clearance m plus δ for the two discretisations (module docstring)."""
    return margin_m * (1.0 + STEP_FRACTION)


def _geometry(shape: Shape) -> coal.CollisionGeometry:
    if shape.kind == "box":
        return coal.Box(*shape.size)
    if shape.kind == "cylinder":
        r, h = shape.size
        return coal.Cylinder(r, h)
    return coal.Sphere(shape.size[0])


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


class DenseSteps:
    """How finely a straight joint-space segment q0 -> q1 of one arm is checked (and reserved): in equal steps
    in which no joint moves more than `fine_rad` and no point of the arm (with what it carries now) more
    than `step_m`; `travel_m` bounds how far any point moves along the whole segment."""

    def __init__(self, levers_m: np.ndarray, fine_rad: float, step_m: float) -> None:
        self.levers_m = levers_m
        self.fine_rad = fine_rad
        self.step_m = step_m

    def travel_m(self, q0: np.ndarray, q1: np.ndarray) -> float:
        return float(np.abs(np.asarray(q1, dtype=float) - np.asarray(q0, dtype=float)) @ self.levers_m)

    def __call__(self, q0: np.ndarray, q1: np.ndarray) -> int:
        d = np.abs(np.asarray(q1, dtype=float) - np.asarray(q0, dtype=float))
        return max(1, math.ceil(max(float(d.max()) / self.fine_rad, float(d @ self.levers_m) / self.step_m) - 1e-12))

    def travel(self, dq: np.ndarray) -> np.ndarray:
        """travel_m for many segments at once (dq holds one q1 - q0 per row)."""
        return np.abs(np.asarray(dq, dtype=float)) @ self.levers_m

    def counts(self, dq: np.ndarray, scale: float = 1.0) -> np.ndarray:
        """__call__ for many segments at once (dq holds one q1 - q0 per row), with steps `scale` times longer."""
        d = np.abs(np.asarray(dq, dtype=float))
        n = np.ceil(np.maximum(d.max(axis=1) / self.fine_rad, d @ self.levers_m / self.step_m) / scale - 1e-12)
        return np.maximum(1, n).astype(int)


def dense_steps(world: World, arm: str, fine_rad: float | None = None) -> DenseSteps:
    """The DenseSteps of `arm` in `world`: step δ = STEP_FRACTION * swept_margin_m, joints at most `fine_rad`
    (default: the planner's resolution / its verify factor)."""
    from geometry_server.planner import PlannerOptions

    if fine_rad is None:
        fine_rad = world.config.planner.resolution_rad / PlannerOptions().verify_factor
    return DenseSteps(_levers_m(world, arm), fine_rad, STEP_FRACTION * world.config.motion.swept_margin_m)


def dense_states(path: Sequence[np.ndarray], steps: DenseSteps) -> list[np.ndarray]:
    """The states of a path at `steps` per segment, the first waypoint included."""
    out = [np.asarray(path[0], dtype=float)]
    for q0, q1 in zip(path, path[1:]):
        q0, q1 = np.asarray(q0, dtype=float), np.asarray(q1, dtype=float)
        n = steps(q0, q1)
        out.extend(q0 + (q1 - q0) * (i / n) for i in range(1, n + 1))
    return out


def dense_timed_states(trajectory: Trajectory, steps: DenseSteps) -> tuple[list[np.ndarray], np.ndarray]:
    """dense_states of a trajectory's waypoints, with the trajectory time at which the arm is at each."""
    wps, times = trajectory.waypoints, trajectory.times_s
    out = [np.asarray(wps[0], dtype=float)]
    at = [float(times[0])]
    for k, (q0, q1) in enumerate(zip(wps, wps[1:])):
        q0, q1 = np.asarray(q0, dtype=float), np.asarray(q1, dtype=float)
        n = steps(q0, q1)
        out.extend(q0 + (q1 - q0) * (i / n) for i in range(1, n + 1))
        at.extend(times[k] + (times[k + 1] - times[k]) * (i / n) for i in range(1, n + 1))
    return out, np.array(at)


SECTION_SAMPLES = 64
"""Consecutive samples of a reservation one of its sections holds: what SweptVolume.ahead drops, whole, once
the moving arm has passed it."""

REACH_FRACTION = 1.0
"""reach_m / m: how far the states of a path may be from the middle of their group (CollisionScene.path_clear),
and how much more the boxes of a volume's outer stage are grown for it."""

CHUNK_SAMPLES = 16
"""Consecutive samples of a body that one box of a reservation's coarse stage covers (SweptVolume.stages).
A divisor of SECTION_SAMPLES, so that each section has its own chunks."""


class _Section:
    """SECTION_SAMPLES consecutive samples of a swept volume: the boxes of their chunks (`coarse`, built with the
    volume) and their sampled shapes (`exact()`, built the first time a probe comes within the coarse stage —
    most sections of a motion never are — once for every thread)."""

    def __init__(self, volume: SweptVolume, first: int, last: int, chunks: list[coal.CollisionObject]) -> None:
        self.first = first
        self.last = last
        self.chunks = chunks
        self.coarse = _tree(chunks) if chunks else None
        self._volume = volume
        self._exact: coal.DynamicAABBTreeCollisionManager | None = None
        self._objects: list[coal.CollisionObject] = []

    def exact(self) -> coal.DynamicAABBTreeCollisionManager:
        if self._exact is None:
            with self._volume._lock:
                if self._exact is None:
                    self._objects = self._volume._shapes(self.first, self.last)
                    self._exact = _tree(self._objects)
        return self._exact

    @property
    def objects(self) -> list[coal.CollisionObject]:
        self.exact()
        return self._objects


class SweptVolume:
    """The space a moving arm keeps: its bodies at sampled configurations, which nothing may come closer to than
    `security_m` (module docstring): the reservation of a motion, its trajectory's states at `steps` per
    segment (default dense_steps), or the part of it still ahead of the arm (`ahead`). Read-only once
    built, so threads may share it."""

    def __init__(self, world: World, arm: str, trajectory: Trajectory, margin_m: float,
                 steps: DenseSteps | None = None) -> None:
        self.trajectory: Trajectory | None = trajectory
        states, times = dense_timed_states(trajectory, steps if steps is not None else dense_steps(world, arm))
        self._build(world, arm, states, times, margin_m)

    @classmethod
    def at_rest(cls, world: World, arm: str, margin_m: float) -> SweptVolume:
        """The volume of an arm standing where it is (what a plan of another arm keeps its clearance from)."""
        out = object.__new__(cls)
        out.trajectory = None
        out._build(world, arm, [world.arm_q(arm)], np.zeros(1), margin_m)
        return out

    def with_security(self, security_m: float) -> SweptVolume:
        """The same volume kept at a smaller distance (shares the trees, whose boxes are grown for the largest)."""
        if not 0.0 <= security_m <= self._grown_m:
            raise ValueError(f"security {security_m} m outside [0, {self._grown_m}] m")
        out = copy.copy(self)
        out.security_m = security_m
        return out

    def ahead(self, t_s: float | None) -> SweptVolume:
        """What is still ahead of the arm when its motion is at trajectory time `t_s` (None: not started): the
        sections from the one that holds the last sample at or before t_s. The arm is between that sample and
        the next one, and goes only forward along its trajectory, so it never again comes into the samples
        before: a plan kept out of this part keeps the margin from the rest of the motion. Shares the trees;
        `origin` is the whole reservation."""
        if t_s is None or self.trajectory is None:
            return self
        i = max(0, int(np.searchsorted(self.sample_times, t_s, side="right")) - 1)
        k = i // SECTION_SAMPLES
        if k <= self._from:
            return self
        out = copy.copy(self)
        out._from = k
        return out

    def _build(self, world: World, arm: str, samples: list[np.ndarray], times: np.ndarray, margin_m: float) -> None:
        self.arm = arm
        self.margin_m = margin_m
        self.security_m = self._grown_m = clearance_m(margin_m)
        self.samples = samples
        self.sample_times = times
        self.final_q = np.array(self.samples[-1], dtype=float)
        self.origin = self
        self._from = 0  # the first section in force (ahead())
        self._lock = threading.Lock()  # building a section's exact stage
        self.reach_m = REACH_FRACTION * margin_m
        outer_grow = self.security_m + self.reach_m  # the boxes of the outer stage, for path_clear's groups
        base = world.arms[arm].link_names[0]
        self._posed = posed = world.scene.posed_frames(arm, self.samples)
        for g in posed.geometries:
            g.computeLocalAABB()  # once here, not for each of its thousands of objects
        self._moving = [b for b, name in enumerate(posed.names) if name != base]
        self._base = next((b for b, name in enumerate(posed.names) if name == base), None)
        chunked = len(self.samples) > CHUNK_SAMPLES  # an arm at rest: nothing to gain
        self._sections: list[_Section] = []
        for first in range(0, len(self.samples), SECTION_SAMPLES):
            last = min(first + SECTION_SAMPLES, len(self.samples))
            chunks = _chunks(posed, self._moving, first, last, outer_grow) if chunked else []
            if chunks and last == len(self.samples) and self._base is not None:
                chunks.append(self._shape(0, self._base, outer_grow))  # the base, exact: a box of its own
            self._sections.append(_Section(self, first, last, chunks))
        # The chunks of the sections from each one on, in one tree each: what is in force from that section on
        # (ahead()), coarse.
        self._coarse = [_tree([c for sec in self._sections[k:] for c in sec.chunks]) for k in range(len(self._sections))] \
            if chunked else []
        if not chunked:
            # Nothing coarse to stop at (an arm at rest: one sample): every probe goes to the samples, whose boxes
            # are grown for the outer stage too.
            for sec in self._sections:
                sec._objects = self._shapes(sec.first, sec.last, outer_grow)
                sec._exact = _tree(sec._objects)

    @property
    def coarse(self) -> coal.BroadPhaseCollisionManager | None:
        """The chunks' boxes of the part in force in one tree (None: an arm at rest, no coarse stage)."""
        return self._coarse[self._from] if self._coarse else None

    @property
    def outer(self) -> coal.BroadPhaseCollisionManager:
        """A tree that holds the part in force, its boxes grown for security_m + reach_m (outer_callback)."""
        return self._coarse[self._from] if self._coarse else self._sections[0].exact()

    def _shape(self, k: int, b: int, grow_m: float) -> coal.CollisionObject:
        posed = self._posed
        return _grown(coal.CollisionObject(posed.geometries[b], posed.rot[k, b], posed.pos[k, b], False), grow_m)

    def _shapes(self, first: int, last: int, grow_m: float | None = None) -> list[coal.CollisionObject]:
        """The sampled shapes of samples first..last-1 (their AABBs grown by the security margin, or grow_m). The
        base does not move: once is enough, in the last section, which every part ahead keeps."""
        grow = self._grown_m if grow_m is None else grow_m
        out = [self._shape(k, b, grow) for k in range(first, last) for b in self._moving]
        if last == len(self.samples) and self._base is not None:
            out.append(self._shape(0, self._base, grow))
        return out

    @property
    def boxes(self) -> int:
        """How many sampled shapes the whole reservation holds."""
        return len(self.samples) * len(self._moving) + (self._base is not None)

    @property
    def objects(self) -> list[coal.CollisionObject]:
        """The sampled shapes in force (their AABBs grown by the security margin)."""
        return [o for sec in self._sections[self._from:] for o in sec.objects]

    @property
    def moving(self) -> bool:
        """A reservation of a motion in flight (else: an arm at rest)."""
        return self.trajectory is not None

    @property
    def step_scale(self) -> float:
        """How much farther apart than δ (dense_steps) the states of another arm's path may be checked against
        this volume: 1 for a motion (its samples are δ apart too: δ/2 + δ/2 of the m + δ security go to the
        two discretisations); 2 for an arm at rest at the full security, which is exactly where its one sample
        is (states 2δ apart: every point of the path within δ of a checked state, m + δ - δ = m). An arm at rest
        kept at a smaller distance (with_security) keeps δ: that distance is what it started at."""
        return 2.0 if self.trajectory is None and self.security_m == self._grown_m else 1.0

    @property
    def stages(self) -> tuple[coal.BroadPhaseCollisionManager | None, Sequence[_Section]]:
        """(first, sections), with the callback's security margin: a probe clear of `first` (the chunks' boxes of
        the part in force, when not None) is clear of the volume; else it is clear when, for each section in
        force, it is clear of its `coarse` stage (its chunks' boxes, when not None) or of its `exact()` one (its
        sampled shapes)."""
        return self.coarse, self._sections[self._from:]

    def callback(self) -> coal.CollisionCallBackDefault:
        """A fresh broad-phase callback that applies the security margin (one per thread: it holds results)."""
        cb = coal.CollisionCallBackDefault()
        cb.data.request.security_margin = self.security_m
        return cb

    def outer_callback(self) -> coal.CollisionCallBackDefault:
        """A fresh callback for `outer`: the security margin + reach_m. A probe clear of `outer` with it is farther
        than that from the part in force, so any probe within reach_m of it (every point) is clear of the volume:
        a group of states of a path at one check (CollisionScene.path_clear)."""
        cb = coal.CollisionCallBackDefault()
        cb.data.request.security_margin = self.security_m + self.reach_m
        return cb

    def hits(self, bodies: Sequence[tuple[str, Shape, np.ndarray]]) -> bool:
        """Does any of these posed shapes come closer than security_m to the volume (in force)?"""
        cb = self.callback()
        first, sections = self.stages
        for _, shape, pose in bodies:
            obj = _grown(coal.CollisionObject(_geometry(shape), _tf(pose)), 0.0)
            if first is not None and not _meets(first, obj, cb):
                continue
            if any((sec.coarse is None or _meets(sec.coarse, obj, cb)) and _meets(sec.exact(), obj, cb) for sec in sections):
                return True
        return False

    def hits_arm(self, world: World, arm: str, q: np.ndarray) -> bool:
        return self.hits(arm_geometry(world, arm, q))


def _meets(tree: coal.BroadPhaseCollisionManager, obj: coal.CollisionObject, cb: coal.CollisionCallBackDefault) -> bool:
    cb.data.clear()
    tree.collide(obj, cb)
    return cb.data.result.isCollision()


def _grown(obj: coal.CollisionObject, grow_m: float) -> coal.CollisionObject:
    """The object with the box the broad phase sorts it by grown by grow_m: the broad phase must hand every pair
    closer than the security margin to the narrow phase, which applies the exact margin (getAABB is a reference
    into obj, its AABB computed when it was made)."""
    if grow_m:
        obj.getAABB().expand(grow_m)
    return obj


def _tree(objects: list[coal.CollisionObject]) -> coal.DynamicAABBTreeCollisionManager:
    tree = coal.DynamicAABBTreeCollisionManager()
    tree.registerObjects(objects)
    tree.setup()
    return tree


def _half_extents(geometry: coal.CollisionGeometry) -> np.ndarray:
    """Half sizes of a box around the shape, in its own frame (exact for a box)."""
    if isinstance(geometry, coal.Box):
        return np.asarray(geometry.halfSide, dtype=float)
    if isinstance(geometry, coal.Cylinder):
        return np.array([geometry.radius, geometry.radius, geometry.halfLength])
    if isinstance(geometry, coal.Sphere):
        return np.full(3, geometry.radius)
    raise TypeError(f"no bounding box for {type(geometry).__name__}")


def _chunks(posed: PosedFrames, moving: list[int], first: int, last: int, grow_m: float) -> list[coal.CollisionObject]:
    """The coarse stage of samples first..last-1 of a swept volume: per moving body, one oriented box around
    its shape at each CHUNK_SAMPLES consecutive samples (in the frame of the chunk's middle sample, around the
    body's bounding box at each of them). Every sampled shape lies inside a box of this stage,
    so a probe farther than the margin from all of them is farther from every sample: the exact check of
    the ~80 sample pairs an arm beside a motion has is then skipped for a few chunk pairs (measured for states
    5-16 cm from the samples: ~94 us -> a few us). One chunk and body per numpy operation (~400
    numbers): numpy lets the GIL go on larger arrays, which costs a thread its turn (collision._Kinematics)."""
    out = []
    for b in moving:
        half = _half_extents(posed.geometries[b])
        for c0 in range(first, last, CHUNK_SAMPLES):
            c1 = min(c0 + CHUNK_SAMPLES, last)
            mid = (c0 + c1) // 2
            r, p = posed.rot[mid, b], posed.pos[mid, b]
            # each sample's box in the middle sample's frame: centre, and the half sizes of its bounding box there
            centres = (posed.pos[c0:c1, b] - p) @ r
            extents = np.abs(r.T @ posed.rot[c0:c1, b]) @ half
            lo, hi = (centres - extents).min(axis=0), (centres + extents).max(axis=0)
            box = coal.Box(*(hi - lo + 2e-9))  # a hair larger than the corners' box, against rounding on its faces
            out.append(_grown(coal.CollisionObject(box, r, p + r @ ((lo + hi) / 2)), grow_m))
    return out


@dataclass(frozen=True, slots=True)
class MotionRecord:
    """What exec() did: the arm, the simulated duration and the wall time it took, the callbacks made."""

    arm: str
    duration_s: float
    wall_s: float
    ticks: int
    stopped: bool = False
    """The motion was cut short (the server is stopping): the arm rests where it was then."""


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
    stop: threading.Event | None = None,
    on_tick: Callable[[float], None] | None = None,
) -> MotionRecord:
    """Follow the timed trajectory: set the arm's joints at `publish_hz` (clock time) and report the world.

    Simulated time runs `speed_factor` times faster than the clock. Carried bodies follow the arm (the
    world moves them with set_arm_q). Takes world.lock only for each update, so other arms keep moving.
    `stop` set: the motion ends at the next tick, where the arm is (MotionRecord.stopped). `on_tick(t)`, called
    under world.lock with each pose set, gets the trajectory time t of that pose (SweptVolume.ahead).
    """
    start = clock.now_s()
    epoch = start if epoch_s is None else epoch_s
    period = 1.0 / publish_hz
    ticks = 0
    duration = trajectory.duration_s
    t_sim = 0.0
    while True:
        t_sim = min(duration, (clock.now_s() - start) * speed_factor)
        t_traj = trajectory.times_s[0] + t_sim
        q = trajectory.at(t_traj)
        with world.lock:
            world.set_arm_q(arm, q, in_reservation=True)
            if on_tick is not None:
                on_tick(t_traj)
            state = world_state(world, (clock.now_s() - epoch) * speed_factor) if on_world is not None else None
        if on_world is not None and state is not None:
            try:
                on_world(state)
            except Exception:  # a broken subscriber must not stop the arm mid-way
                log.exception("world callback failed")
        ticks += 1
        if t_sim >= duration:
            break
        if stop is not None and stop.is_set():
            return MotionRecord(arm, t_sim, clock.now_s() - start, ticks, stopped=True)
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
