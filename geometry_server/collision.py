"""CollisionScene: validity of arm configurations against the cell, the other arm and attached bodies (coal).

Checker choice, by measurement (benchmarks/bench_engine.py, 2-core box, one KR6 vs a 20-box cell):
the coal path below (pinocchio FK + self pairs in one C++ call, then a coal broad-phase
manager-vs-manager collide, C++ callback) costs 7-8 us per check (~130k checks/s); the python-fcl
path (FK, per-link setTransform, the self pairs and a broad-phase collide driven from Python) 57-64 us,
7-8x slower, nearly all of it Python-to-C++ call overhead. They agree on every random configuration
tried (1000/1000 in the benchmark, 600 with attachments and ignore sets in the tests), so coal is the
hot path and python-fcl is the independent cross-check (geometry_server/collision_fcl.py).

How a check works, and why it scales: for each (arm, ignore set) a `_ArmChecker` is built once and
cached until the scene's structure changes. It holds
  * a pinocchio GeometryModel of the arm's own bodies (base, links, attached bodies) with the self
    pairs that count (not adjacent links, not Arm.self_collision_excluded, not allowed pairs), and
  * a coal DynamicAABBTree of every *other* body (world bodies, other arms' links and their attached
    bodies, posed at their current configuration) minus the ignored ones, built once: a check only
    moves the ~7-9 moving boxes, so 1000 extra obstacles cost a tree descent, not 1000 updates
    (pinocchio's own BroadPhaseManager refits every object on every check, which is O(n)).
Bodies that have an allowed contact with one of the arm's moving bodies (a held part and the fixture
it sits in) are kept out of the tree and checked pairwise against the moving bodies they are not
allowed with, so allowed contacts never mask real ones.

`ignore` (body names, or arm names meaning all of that arm's bodies, treated as absent) selects a
cached checker: the first query with a new ignore set builds one (~0.5 ms for a 20-box cell, ~4 ms
with 1000 extra boxes), the next ones cost a dict lookup. Unknown names in `ignore` are simply absent.

Thread safety: a CollisionScene is NOT thread-safe (pinocchio Data, coal managers and the checker cache
are mutated by every query). Use one scene per worker thread: `scene.clone()` builds an independent copy
(shared read-only pinocchio Models, everything else new) in ~0.4 ms for a 20-box cell.

API (contract: /work/notes/geometry-interface.md):
    CollisionScene(arms)                          .arm(name), .arm_names
    add_body(name, shape, pose) / remove_body / set_body_pose / body_pose / body_shape / body_names
    attach(body, arm, rel_pose) / detach(body) / attachment(body) -> (arm, rel_pose) | None
    allow(a, b) / disallow(a, b) / allowed_pairs()
    set_arm_q(arm, q) / arm_q(arm) / arm_bodies(arm)
    is_valid(arm, q, ignore) / colliding_pairs(arm, q, ignore) / motion_valid(arm, q0, q1, resolution_rad, ignore)
    validity_fn(arm, ignore, clear) / path_clear(arm, path, volumes, steps, is_valid, resolution_rad, budget)
    volumes_met(arm, q, volumes) / distance_to(arm, q, volume)
    posed_frames(arm, states) -> PosedFrames     the arm's coal geometries posed at many states (swept volumes)
    clone()
"""

from __future__ import annotations

import itertools
import logging
import math
from collections import OrderedDict
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass
from typing import Protocol

import coal
import numpy as np
import pinocchio as pin

from bus.errors import GeobdiError
from geometry_server.budget import Budget
from geometry_server.planner import bisection_order, coarse_to_fine
from geometry_server.robots import Arm
from geometry_server.shapes import Shape

__all__ = ["CollisionScene", "PosedFrames", "SceneError", "Shape", "group_sizes", "motion_steps"]

log = logging.getLogger(__name__)

_MAX_CACHED_CHECKERS = 32
_ROWS = 64  # rows of joint vectors per numpy operation in path_clear: 384 numbers, under numpy's GIL threshold
FK_BATCH = 24  # states per numpy operation in _Kinematics.frames: 24 * 16 numbers, under numpy's GIL threshold
_BUDGET_EVERY = 64  # states path_clear checks between two looks at the budget


class SceneError(GeobdiError):
    """A scene operation names a body or arm that does not exist, or would clash with an existing one."""

    def __init__(self, name: str, problem: str) -> None:
        self.name = name
        self.problem = problem
        super().__init__(f"collision scene: {name!r}: {problem}")


_Tree = coal.BroadPhaseCollisionManager


class VolumePart(Protocol):
    """A part of a Volume (motion's sections): a coarse tree (None: no such stage) and the exact one."""

    coarse: _Tree | None

    def exact(self) -> _Tree: ...


class Volume(Protocol):
    """A space an arm must keep out of (motion.SweptVolume): its `stages`, coal broad-phase trees (first, parts)
    — a probe clear of `first` (None: no such stage) is clear of the volume, else it is clear when it is clear
    of the `coarse` or of the `exact()` tree of every part —, the density a path is checked at against it, its
    objects, the callback that applies its security margin, and an outer stage for groups of states (path_clear)."""

    stages: tuple[_Tree | None, Sequence[VolumePart]]
    step_scale: float  # a path is checked against it at steps this many times Steps' (motion.SweptVolume.step_scale)
    outer: _Tree  # holds the part in force, its boxes grown for security + reach_m (motion.SweptVolume.outer)
    reach_m: float
    objects: Sequence[coal.CollisionObject]

    def callback(self) -> coal.CollisionCallBackDefault: ...

    def outer_callback(self) -> coal.CollisionCallBackDefault: ...


_Stages = tuple[_Tree | None, Sequence[VolumePart], coal.CollisionCallBackDefault]


def _stages(volume: Volume) -> _Stages:
    """(first, parts, a callback of its own) of a volume, as _ArmChecker.clear_of takes it."""
    first, parts = volume.stages
    return first, parts, volume.callback()


class Steps(Protocol):
    """Steps per joint-space segment (motion.DenseSteps): `counts(dq, scale)` for the segments of rows dq (q1 - q0),
    with steps `scale` times longer, and `travel(dq)`, a bound on how far any point of the arm moves on each."""

    def counts(self, dq: np.ndarray, scale: float = 1.0) -> np.ndarray: ...

    def travel(self, dq: np.ndarray) -> np.ndarray: ...


@dataclass(slots=True)
class _Body:
    name: str
    shape: Shape
    geom: coal.CollisionGeometry
    obj: coal.CollisionObject  # posed in the world, shared by every checker's tree
    pose: np.ndarray  # world pose of the shape centre
    arm: str | None = None  # the arm it belongs to (its link) or hangs on (attached)
    rel_pose: np.ndarray | None = None  # attached: pose relative to the arm's tool0
    is_link: bool = False


def coal_geometry(shape: Shape) -> coal.CollisionGeometry:
    if shape.kind == "box":
        return coal.Box(*shape.size)
    if shape.kind == "cylinder":
        return coal.Cylinder(shape.size[0], shape.size[1])
    return coal.Sphere(shape.size[0])


def _coal_tf(pose: np.ndarray) -> coal.Transform3s:
    return coal.Transform3s(np.ascontiguousarray(pose[:3, :3]), np.ascontiguousarray(pose[:3, 3]))


def motion_steps(q0: np.ndarray, q1: np.ndarray, resolution_rad: float) -> int:
    """Number of equal segments so that no joint moves more than resolution_rad between checks."""
    span = float(np.max(np.abs(np.asarray(q1, dtype=float) - np.asarray(q0, dtype=float))))
    return max(1, math.ceil(span / resolution_rad - 1e-12))


def group_sizes(n: Sequence[int], travel: Sequence[float], reach_m: float) -> list[int]:
    """Per segment of n[k] equal steps on which no point of the arm moves more than travel[k] in all: how many
    consecutive steps a group of path_clear holds, so that no point of the arm at any of them is farther than
    reach_m from where it is at the group's middle step ((first + last) // 2): at most reach_m / (travel / n)
    steps on either side."""
    out = []
    for n_k, t in zip(n, travel):
        side = n_k if t <= 0 else int(reach_m * n_k / t)  # whole steps that fit in reach_m (rounded down)
        out.append(max(1, min(n_k, 1 + 2 * side)))
    return out


@dataclass(frozen=True, slots=True)
class PosedFrames:
    """An arm's bodies at many states (CollisionScene.posed_frames): body b at state k is `geometries[b]` at
    rotation rot[k, b] and position pos[k, b] in the world."""

    names: tuple[str, ...]
    geometries: tuple[coal.CollisionGeometry, ...]
    rot: np.ndarray
    pos: np.ndarray


class _Kinematics:
    """Forward kinematics of a serial arm of revolute joints for many states at once, in numpy, with the
    placements of a pinocchio GeometryModel's objects. The joints' axes are read off the model numerically
    (each joint turned alone); the result is checked against pinocchio at a few states when built."""

    def __init__(self, model: pin.Model, geom: pin.GeometryModel) -> None:
        data = model.createData()
        # (joint, parent joint, placement in the parent, [axis]x and its square (Rodrigues), index in q)
        self.joints: list[tuple[int, int, np.ndarray, np.ndarray, np.ndarray, int]] = []
        for j in range(1, model.njoints):
            if model.nqs[j] != 1 or model.nvs[j] != 1:
                raise SceneError(model.names[j], "swept volumes need revolute joints of one degree of freedom")
            q = np.zeros(model.nq)
            q[model.idx_qs[j]] = 0.5
            pin.forwardKinematics(model, data, q)
            placement = model.jointPlacements[j]
            rel = placement.rotation.T @ data.liMi[j].rotation
            if not np.allclose(placement.translation, data.liMi[j].translation, atol=1e-12):
                raise SceneError(model.names[j], "swept volumes need revolute joints (a joint that translates)")
            x, y, z = pin.log3(rel) / 0.5  # the unit axis
            skew = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
            self.joints.append((j, model.parents[j], placement.homogeneous.copy(), skew, skew @ skew, model.idx_qs[j]))
        self.geoms = [(o.parentJoint, o.placement.homogeneous.copy()) for o in geom.geometryObjects]
        self._check(model, geom)

    def frames(self, states: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(rot (S, B, 3, 3), pos (S, B, 3)) of every geometry object at every state (rows of `states`).

        In batches of FK_BATCH states: numpy lets the GIL go in an operation on more than ~500 numbers, and a
        thread that lets it go waits for it until the thread holding it next gives it up (up to the switch
        interval, or the length of a C++ call, per operation): the reservation of a motion built beside an INT
        that plans was measured at 300-750 ms for 20 ms of work with whole-motion arrays, and keeps its share
        with these."""
        n = len(states)
        rot = np.empty((n, len(self.geoms), 3, 3))
        pos = np.empty((n, len(self.geoms), 3))
        eye3, eye4 = np.eye(3), np.eye(4)
        for k0 in range(0, n, FK_BATCH):
            k1 = min(k0 + FK_BATCH, n)
            batch = states[k0:k1]
            world = {0: np.broadcast_to(eye4, (k1 - k0, 4, 4))}
            for j, parent, placement, k, kk, iq in self.joints:
                theta = batch[:, iq]
                turn = np.zeros((k1 - k0, 4, 4))
                turn[:, :3, :3] = eye3 + np.sin(theta)[:, None, None] * k + (1.0 - np.cos(theta))[:, None, None] * kk
                turn[:, 3, 3] = 1.0
                world[j] = (world[parent] @ placement) @ turn
            for b, (joint, placement) in enumerate(self.geoms):
                pose = world[joint] @ placement
                rot[k0:k1, b] = pose[:, :3, :3]
                pos[k0:k1, b] = pose[:, :3, 3]
        return rot, pos

    def _check(self, model: pin.Model, geom: pin.GeometryModel) -> None:
        data, gdata = model.createData(), geom.createData()
        states = np.random.default_rng(0).uniform(-3.0, 3.0, (3, model.nq))
        rot, pos = self.frames(states)
        for k, q in enumerate(states):
            pin.updateGeometryPlacements(model, data, geom, gdata, q)
            for b, m in enumerate(gdata.oMg):
                if not (np.allclose(m.rotation, rot[k, b], atol=1e-9) and np.allclose(m.translation, pos[k, b], atol=1e-9)):
                    raise SceneError(geom.geometryObjects[b].name, "numpy forward kinematics disagrees with pinocchio")


class CollisionScene:
    """Arms, world bodies, attachments and allowed contacts; answers validity queries (see module docstring)."""

    def __init__(self, arms: Sequence[Arm]) -> None:
        self._arms: dict[str, Arm] = {}
        self._q: dict[str, np.ndarray] = {}
        self._bodies: dict[str, _Body] = {}
        self._allowed: set[frozenset[str]] = set()
        self._auto_allowed: dict[str, frozenset[str]] = {}  # attach() allows body<->link_6; detach() undoes it
        self._version = 0
        self._checkers: OrderedDict[tuple[str, frozenset[str]], _ArmChecker] = OrderedDict()
        for arm in arms:
            if arm.name in self._arms:
                raise SceneError(arm.name, "two arms with the same name")
            own = arm.copy()
            self._arms[arm.name] = own
            self._q[arm.name] = own.clip(np.zeros(6))
            for link, (shape, pose) in own.collision_boxes(self._q[arm.name]).items():
                self._new_body(link, shape, pose, arm=arm.name, is_link=True)

    # ---- arms -------------------------------------------------------------------------------------
    @property
    def arm_names(self) -> tuple[str, ...]:
        return tuple(self._arms)

    def arm(self, name: str) -> Arm:
        try:
            return self._arms[name]
        except KeyError:
            raise SceneError(name, f"no such arm (arms: {sorted(self._arms)})") from None

    def arm_q(self, arm: str) -> np.ndarray:
        self.arm(arm)
        return self._q[arm].copy()

    def set_arm_q(self, arm: str, q: np.ndarray) -> None:
        """Move an arm (and what hangs on it); other arms' checks see it there from now on."""
        a = self.arm(arm)
        q = np.array(q, dtype=float)
        if q.shape != (6,):
            raise SceneError(arm, f"joint vector must have 6 entries, got shape {q.shape}")
        self._q[arm] = q
        moved = []
        for link, (_, pose) in a.collision_boxes(q).items():
            moved.append(self._place(link, pose))
        tool = a.tool_pose(q)
        for body in self._bodies.values():
            if body.arm == arm and not body.is_link:
                assert body.rel_pose is not None
                moved.append(self._place(body.name, tool @ body.rel_pose))
        self._notify_moved(moved)

    def arm_bodies(self, arm: str) -> tuple[str, ...]:
        """The arm's links followed by the bodies currently attached to it (sorted)."""
        a = self.arm(arm)
        attached = sorted(b.name for b in self._bodies.values() if b.arm == arm and not b.is_link)
        return a.link_names + tuple(attached)

    # ---- bodies -----------------------------------------------------------------------------------
    def body_names(self) -> tuple[str, ...]:
        """World and movable bodies (not arm links), attached ones included, in insertion order."""
        return tuple(n for n, b in self._bodies.items() if not b.is_link)

    def has_body(self, name: str) -> bool:
        return name in self._bodies

    def add_body(self, name: str, shape: Shape, pose: np.ndarray) -> None:
        if name in self._bodies or name in self._arms:
            raise SceneError(name, "a body or arm with this name already exists")
        if "/" in name and name.split("/", 1)[0] in self._arms:
            raise SceneError(name, "names '<arm>/...' are reserved for arm links")
        self._new_body(name, shape, np.array(pose, dtype=float))
        self._version += 1

    def remove_body(self, name: str) -> None:
        body = self._body(name, movable=True)
        del self._bodies[body.name]
        self._allowed = {p for p in self._allowed if name not in p}
        self._auto_allowed.pop(name, None)
        self._version += 1

    def body_pose(self, name: str) -> np.ndarray:
        """World pose of a body's shape centre (for a link: of its collision box)."""
        return self._body(name).pose.copy()

    def body_shape(self, name: str) -> Shape:
        return self._body(name).shape

    def set_body_pose(self, name: str, pose: np.ndarray) -> None:
        """Move a world body; for an attached body this changes where it sits relative to tool0."""
        body = self._body(name, movable=True)
        pose = np.array(pose, dtype=float)
        if body.arm is not None:
            a = self._arms[body.arm]
            body.rel_pose = np.linalg.inv(a.tool_pose(self._q[body.arm])) @ pose
            self._version += 1  # it is part of an arm's moving set: that arm's checkers must be rebuilt
        self._notify_moved([self._place(name, pose)])

    # ---- attachments and allowed contacts ---------------------------------------------------------
    def attach(self, body: str, arm: str, rel_pose: np.ndarray) -> None:
        """Fix `body` to the arm's tool0 (world = tool0 @ rel_pose); contact with <arm>/link_6 becomes allowed."""
        b = self._body(body, movable=True)
        a = self.arm(arm)
        if b.arm is not None:
            raise SceneError(body, f"already attached to {b.arm}")
        b.arm = arm
        b.rel_pose = np.array(rel_pose, dtype=float)
        pair = frozenset((body, f"{arm}/link_6"))
        if pair not in self._allowed:
            self._allowed.add(pair)
            self._auto_allowed[body] = pair
        self._place(body, a.tool_pose(self._q[arm]) @ b.rel_pose)
        self._version += 1

    def detach(self, body: str) -> None:
        """Release `body`: it stays where it is now, as a world body."""
        b = self._body(body, movable=True)
        if b.arm is None:
            raise SceneError(body, "is not attached")
        b.arm = None
        b.rel_pose = None
        auto = self._auto_allowed.pop(body, None)
        if auto is not None:
            self._allowed.discard(auto)
        self._version += 1

    def attachment(self, body: str) -> tuple[str, np.ndarray] | None:
        b = self._body(body, movable=True)
        if b.arm is None:
            return None
        assert b.rel_pose is not None
        return b.arm, b.rel_pose.copy()

    def allow(self, a: str, b: str) -> None:
        """Contact between bodies a and b is not a collision (tool on flange, part in gripper or fixture)."""
        self._body(a)
        self._body(b)
        pair = frozenset((a, b))
        self._allowed.add(pair)
        # An explicit allow outlives detach(): it is no longer "ours".
        for body, auto in list(self._auto_allowed.items()):
            if auto == pair:
                del self._auto_allowed[body]
        self._version += 1

    def disallow(self, a: str, b: str) -> None:
        pair = frozenset((a, b))
        self._allowed.discard(pair)
        for body, auto in list(self._auto_allowed.items()):
            if auto == pair:
                del self._auto_allowed[body]
        self._version += 1

    def allowed_pairs(self) -> frozenset[frozenset[str]]:
        return frozenset(self._allowed)

    def is_allowed(self, a: str, b: str) -> bool:
        return frozenset((a, b)) in self._allowed

    # ---- queries ----------------------------------------------------------------------------------
    def is_valid(self, arm: str, q: np.ndarray, ignore: frozenset[str] = frozenset()) -> bool:
        """True iff the arm (+ attached bodies) at q touches nothing that counts (joint limits are not checked). HOT PATH."""
        if type(ignore) is not frozenset:
            ignore = frozenset(ignore)
        chk = self._checkers.get((arm, ignore))
        if chk is None or chk.version != self._version:
            chk = self._checker(arm, ignore)
        return chk.check(q)

    def colliding_pairs(self, arm: str, q: np.ndarray, ignore: frozenset[str] = frozenset()) -> list[tuple[str, str]]:
        """Every colliding (moving body, other body) pair at q by body name, sorted; self pairs included."""
        return self._checker(arm, frozenset(ignore)).pairs(np.asarray(q, dtype=float))

    def motion_valid(
        self,
        arm: str,
        q0: np.ndarray,
        q1: np.ndarray,
        resolution_rad: float,
        ignore: frozenset[str] = frozenset(),
        check_start: bool = False,
    ) -> bool:
        """Straight joint-space motion q0 -> q1 checked so that no joint moves more than resolution_rad between checks."""
        q0 = np.asarray(q0, dtype=float)
        dq = np.asarray(q1, dtype=float) - q0
        n = motion_steps(q0, q1, resolution_rad)
        chk = self._checker(arm, frozenset(ignore))
        if check_start and not chk.check(q0):
            return False
        return all(chk.check(q0 + dq * (i / n)) for i in bisection_order(n))

    def validity_fn(self, arm: str, ignore: frozenset[str] = frozenset(), clear: Sequence[Volume] = ()):
        """A `q -> bool` closure for the planner with the checker lookup hoisted out of the hot loop.

        `clear`: volumes the arm must also keep out of (the clearance of the other arms, motion.SweptVolume):
        each is a coal tree collided with the arm's posed moving bodies in C++, with its own security margin."""
        scene = self
        ignore = frozenset(ignore)
        current = [scene._checker(arm, ignore)]
        volumes = [_stages(v) for v in clear]  # own callbacks: this closure serves one thread

        def is_valid(q: np.ndarray) -> bool:
            chk = current[0]
            if chk.version != scene._version:
                chk = current[0] = scene._checker(arm, ignore)
            return chk.check(q) and (not volumes or chk.clear_of(volumes))

        return is_valid

    def path_clear(self, arm: str, path: Sequence[np.ndarray], volumes: Sequence[Volume], steps: Steps, *,
                   is_valid: Callable[[np.ndarray], bool] | None = None, resolution_rad: float = 0.0,
                   budget: Budget | None = None) -> bool:
        """The arm keeps out of every volume along the joint-space polyline `path`, each volume checked at
        `steps.counts(dq, volume.step_scale)` equal steps per segment.

        The steps of a segment go in groups whose states lie within `reach_m` (of the volumes) of the group's
        middle one, for every point of the arm (steps.travel bounds it): a group whose middle state is farther
        than security + reach from the volume's `outer` stage (which holds all of it) is clear, every state of
        it, at one check; only a group closer than that has its states checked, each against the volume's
        stages. Far from a volume most of a path is groups, close to it states, as before.

        With `is_valid`, also every state at most `resolution_rad` apart per joint passes it, as in
        planner.path_valid (the arm against the cell). All are checked in one pass, coarse to fine over the
        whole path (planner.coarse_to_fine), level by level, the volumes' groups then the cell's states: a
        path blocked by any is refused after a few checks, not after every state before the block. `budget`
        is looked at every _BUDGET_EVERY checks."""
        if not volumes and is_valid is None:
            return True
        chk = self._checker(arm, frozenset())
        states = np.asarray(path, dtype=float)
        if is_valid is not None and not is_valid(states[0]):
            return False
        if volumes:
            chk.pose(states[0])
            if not chk.clear_of([_stages(v) for v in volumes]):
                return False
        if len(states) < 2:
            return True
        # Numpy in blocks of _ROWS rows: it lets the GIL go on larger arrays (collision._Kinematics.frames).
        segments = len(states) - 1
        blocks = range(0, segments, _ROWS)
        dq = np.concatenate([states[i + 1:min(i + _ROWS, segments) + 1] - states[i:min(i + _ROWS, segments)] for i in blocks])

        def per_segment(f: Callable[[np.ndarray], np.ndarray]) -> list:
            return [x for i in blocks for x in f(dq[i:i + _ROWS]).tolist()]

        # One stream of levels per density: the volumes' (by their step scale; a group's check is the cheaper),
        # then the cell's states.
        streams: list[Iterator[tuple[Callable[[int, int], bool], list[tuple[int, int]]]]] = []
        travel = per_segment(steps.travel) if volumes else []
        for scale in sorted({v.step_scale for v in volumes}):
            group = [v for v in volumes if v.step_scale == scale]
            streams.append(self._group_levels(chk, states, dq, per_segment(lambda d: steps.counts(d, scale)), travel, group))
        if is_valid is not None:
            cell = per_segment(lambda d: np.maximum(1, np.ceil(np.abs(d).max(axis=1) / resolution_rad - 1e-12)).astype(int))

            def cell_ok(k: int, i: int) -> bool:
                return is_valid(states[k] + dq[k] * (i / cell[k]))

            streams.append((cell_ok, level) for level in coarse_to_fine(cell))
        count = 0
        for levels in itertools.zip_longest(*streams, fillvalue=None):
            for item in levels:
                if item is None:
                    continue
                ok, level = item
                for k, i in level:
                    if not ok(k, i):
                        return False
                count += len(level)
            if budget is not None and count >= _BUDGET_EVERY:
                budget.check("checking a path")
                count = 0
        return True

    @staticmethod
    def _group_levels(chk: _ArmChecker, states: np.ndarray, dq: np.ndarray, n: list[int], travel: list[float],
                      volumes: Sequence[Volume]) -> Iterator[tuple[Callable[[int, int], bool], list[tuple[int, int]]]]:
        """path_clear's levels for volumes of one step scale: every group's outer check (and, when it is not clear at
        once, its middle state), coarse to fine over the path, then the other states of the groups that were not
        clear at once, coarse to fine over those groups."""
        stages = [_stages(v) for v in volumes]
        outer = [(v.outer, v.outer_callback()) for v in volumes]
        size = group_sizes(n, travel, min(v.reach_m for v in volumes))
        near: list[tuple[int, int, int, int]] = []  # (segment, first, last, middle step) of the groups to check state by state

        def group_ok(k: int, j: int) -> bool:
            first = (j - 1) * size[k] + 1
            last = min(j * size[k], n[k])
            mid = (first + last) // 2
            chk.pose(states[k] + dq[k] * (mid / n[k]))
            if chk.clear_of_outer(outer):
                return True  # the whole group, at one check
            # Close to a volume: its middle state now (a path into a volume is refused at once), the others later.
            near.append((k, first, last, mid))
            return chk.clear_of(stages)

        for level in coarse_to_fine([-(-n_k // g) for n_k, g in zip(n, size)]):
            yield group_ok, level

        def state_ok(g: int, i: int) -> bool:
            k, first, _, mid = near[g]
            step = first - 1 + i
            if step == mid:
                return True  # checked with its group
            chk.pose(states[k] + dq[k] * (step / n[k]))
            return chk.clear_of(stages)

        for level in coarse_to_fine([last - first + 1 for _, first, last, _ in near]):
            yield state_ok, level

    def distance_to(self, arm: str, q: np.ndarray, volume: Volume) -> float:
        """The distance from the arm's moving bodies at q to the nearest body of the volume (<= 0: they
        overlap). Pair by pair: meant for small volumes (an arm at rest); coal's broad-phase distance query
        was measured to overestimate (it returned 4-20 cm for pairs 1.5-5 cm apart)."""
        chk = self._checker(arm, frozenset())
        chk.pose(np.asarray(q, dtype=float))
        request = coal.DistanceRequest()
        best = np.inf
        for obj, m in zip(chk.gmove.geometryObjects, chk.gmove_data.oMg):
            tf = coal.Transform3s(m.rotation, m.translation)
            for other in volume.objects:
                d = coal.distance(obj.geometry, tf, other.collisionGeometry(), other.getTransform(), request,
                                  coal.DistanceResult())
                best = min(best, float(d))
        return best

    def posed_frames(self, arm: str, states: Sequence[np.ndarray]) -> PosedFrames:
        """The arm's bodies (base, links, attached bodies) posed at each state, for swept volumes: their names,
        coal geometries, and world rotations (S, B, 3, 3) and positions (S, B, 3), by a forward kinematics over
        all states at once in numpy (~1 ms for 500 states, where posing them one by one with pinocchio and
        reading the placements back cost ~35 us per state)."""
        chk = self._checker(arm, frozenset())
        rot, pos = chk.kinematics().frames(np.asarray(states, dtype=float))
        return PosedFrames(tuple(chk.own_names), tuple(o.geometry for o in chk.gself.geometryObjects), rot, pos)

    def volumes_met(self, arm: str, q: np.ndarray, volumes: Sequence[Volume]) -> list[int]:
        """The indices of the volumes the arm (its moving bodies) at q comes into, whatever else it touches."""
        chk = self._checker(arm, frozenset())
        chk.pose(np.asarray(q, dtype=float))
        return [i for i, v in enumerate(volumes) if not chk.clear_of([_stages(v)])]

    # ---- copying ----------------------------------------------------------------------------------
    def clone(self) -> CollisionScene:
        """An independent scene in the same state, for another thread."""
        other = CollisionScene(list(self._arms.values()))
        for name, body in self._bodies.items():
            if not body.is_link:
                other._new_body(name, body.shape, body.pose.copy())
        for name, body in self._bodies.items():
            if not body.is_link and body.arm is not None:
                b = other._bodies[name]
                b.arm, b.rel_pose = body.arm, None if body.rel_pose is None else body.rel_pose.copy()
        other._allowed = set(self._allowed)
        other._auto_allowed = dict(self._auto_allowed)
        for arm, q in self._q.items():
            other.set_arm_q(arm, q)
        other._version += 1
        return other

    @property
    def version(self) -> int:
        """Bumped on every structural change (bodies, attachments, allowed pairs)."""
        return self._version

    # ---- internals --------------------------------------------------------------------------------
    def _new_body(self, name: str, shape: Shape, pose: np.ndarray, arm: str | None = None, is_link: bool = False) -> _Body:
        geom = coal_geometry(shape)
        obj = coal.CollisionObject(geom, _coal_tf(pose))
        obj.computeAABB()
        body = _Body(name, shape, geom, obj, np.array(pose, dtype=float), arm=arm, is_link=is_link)
        self._bodies[name] = body
        return body

    def _body(self, name: str, movable: bool = False) -> _Body:
        body = self._bodies.get(name)
        if body is None:
            raise SceneError(name, "no such body")
        if movable and body.is_link:
            raise SceneError(name, "is an arm link; move it with set_arm_q")
        return body

    def _place(self, name: str, pose: np.ndarray) -> _Body:
        body = self._bodies[name]
        body.pose = np.array(pose, dtype=float)
        # coal's setTransform does not refresh the AABB the broad phase reads: computeAABB() is required.
        body.obj.setTransform(_coal_tf(body.pose))
        body.obj.computeAABB()
        return body

    def _notify_moved(self, bodies: Iterable[_Body]) -> None:
        bodies = list(bodies)
        for chk in self._checkers.values():
            if chk.version == self._version:
                chk.moved(bodies)

    def _checker(self, arm: str, ignore: frozenset[str]) -> _ArmChecker:
        key = (arm, ignore)
        chk = self._checkers.get(key)
        if chk is not None and chk.version == self._version:
            self._checkers.move_to_end(key)
            return chk
        if chk is not None or any(c.version != self._version for c in self._checkers.values()):
            # Stale checkers hold trees of the old structure: drop them all at once.
            self._checkers = OrderedDict((k, c) for k, c in self._checkers.items() if c.version == self._version)
        chk = _ArmChecker(self, self.arm(arm), self._expand_ignore(ignore))
        self._checkers[key] = chk
        while len(self._checkers) > _MAX_CACHED_CHECKERS:
            self._checkers.popitem(last=False)
        return chk

    def _expand_ignore(self, ignore: Iterable[str]) -> frozenset[str]:
        out: set[str] = set()
        for name in ignore:
            if name in self._arms:
                out.update(b.name for b in self._bodies.values() if b.arm == name)
            else:
                out.add(name)
        return frozenset(out)


class _ArmChecker:
    """The prepared state for validity queries of one arm with one ignore set (see module docstring)."""

    def __init__(self, scene: CollisionScene, arm: Arm, ignore: frozenset[str]) -> None:
        self.version = scene._version
        self.arm = arm
        self.model = arm.model
        self.data = arm.model.createData()
        # A snapshot: changing the allowed pairs bumps the scene version, which rebuilds this checker.
        allowed = self.allowed = frozenset(scene._allowed)
        bodies = scene._bodies
        base = arm.link_names[0]
        own = [b for b in bodies.values() if b.arm == arm.name and b.name not in ignore]
        own.sort(key=lambda b: (not b.is_link, b.name if not b.is_link else arm.link_names.index(b.name)))
        self.own_names = [b.name for b in own]
        self.moving_names = [n for n in self.own_names if n != base]
        tool_fid = arm.model.getFrameId("tool0")

        # Self model: base + links + attached bodies, the pairs that count.
        self.gself = pin.GeometryModel()
        self.gmove = pin.GeometryModel()
        for b in own:
            if b.is_link:
                link = b.name.split("/", 1)[1]
                fid = arm.model.getFrameId(link)
                joint = arm.model.frames[fid].parentJoint
                placement = arm.model.frames[fid].placement * pin.SE3(arm.link_shapes[b.name][1])
            else:
                assert b.rel_pose is not None
                fid, joint = tool_fid, arm.model.frames[tool_fid].parentJoint
                placement = pin.SE3(arm.tool_in_joint6 @ b.rel_pose)
            self.gself.addGeometryObject(pin.GeometryObject(b.name, joint, fid, placement, b.geom))
            if b.name != base:
                self.gmove.addGeometryObject(pin.GeometryObject(b.name, joint, fid, placement, b.geom))
        self.self_pairs: list[tuple[str, str]] = []
        for i, a in enumerate(self.own_names):
            for j in range(i + 1, len(self.own_names)):
                c = self.own_names[j]
                pair = frozenset((a, c))
                if pair in arm.self_collision_excluded or pair in allowed:
                    continue
                self.gself.addCollisionPair(pin.CollisionPair(i, j))
                self.self_pairs.append((a, c))
        self.gself_data = self.gself.createData()
        self.gmove_data = self.gmove.createData()
        self._kinematics: _Kinematics | None = None
        self.bpm = pin.BroadPhaseManager_DynamicAABBTreeCollisionManager(self.model, self.gmove, self.gmove_data)
        self.move_mgr = self.bpm.getManager()

        # Everything else: in the tree, or pairwise when an allowed contact involves a moving body.
        moving = set(self.moving_names)
        self.tree = coal.DynamicAABBTreeCollisionManager()
        self.tree_bodies: list[_Body] = []
        self.special: list[tuple[int, _Body]] = []  # (index in gmove, other body) pairs checked one by one
        self.others: list[_Body] = []
        for b in bodies.values():
            if b.name in ignore or b.arm == arm.name:
                continue
            self.others.append(b)
            partners = [m for m in moving if frozenset((m, b.name)) in allowed]
            if partners:
                for i, m in enumerate(self.moving_names):
                    if m not in partners:
                        self.special.append((i, b))
            else:
                self.tree.registerObject(b.obj)
                self.tree_bodies.append(b)
        self.tree.setup()
        self.tree_names = {b.name for b in self.tree_bodies}
        self.has_tree = bool(self.tree_bodies)
        self.has_self = bool(self.self_pairs)
        self.cb = coal.CollisionCallBackDefault()
        self.cb_data = self.cb.data
        self.request = coal.CollisionRequest()
        self.result = coal.CollisionResult()

    def __del__(self) -> None:
        # The broad-phase manager refers to the geometry model/data: let it go first.
        self.move_mgr = None
        self.bpm = None

    def kinematics(self) -> _Kinematics:
        """The numpy forward kinematics of the self model (built on first use)."""
        if self._kinematics is None:
            self._kinematics = _Kinematics(self.model, self.gself)
        return self._kinematics

    def pose(self, q: np.ndarray) -> None:
        """Place the moving bodies at q (check() does it too, when the self pairs are clear)."""
        pin.forwardKinematics(self.model, self.data, q)
        pin.updateGeometryPlacements(self.model, self.data, self.gmove, self.gmove_data)
        self.bpm.update(False)

    def clear_of(self, volumes: Sequence[_Stages]) -> bool:
        """The moving bodies as last posed (by check() or pose()) keep out of every volume, given as its
        stages (Volume.stages). The base is not checked: it does not move, and the other arm's own plan kept
        its clearance from it."""
        mgr = self.move_mgr
        for first, parts, cb in volumes:
            data = cb.data
            if first is not None:
                data.clear()
                first.collide(mgr, cb)
                if not data.result.isCollision():
                    continue
            for part in parts:
                if part.coarse is not None:
                    data.clear()
                    part.coarse.collide(mgr, cb)
                    if not data.result.isCollision():
                        continue
                data.clear()
                part.exact().collide(mgr, cb)
                if data.result.isCollision():
                    return False
        return True

    def clear_of_outer(self, outer: Sequence[tuple[_Tree, coal.CollisionCallBackDefault]]) -> bool:
        """The moving bodies as last posed keep farther than security + reach from each volume's outer stage,
        given as (tree, callback with that margin) (Volume.outer)."""
        mgr = self.move_mgr
        for tree, cb in outer:
            cb.data.clear()
            tree.collide(mgr, cb)
            if cb.data.result.isCollision():
                return False
        return True

    def moved(self, bodies: list[_Body]) -> None:
        for b in bodies:
            if b.name in self.tree_names:
                self.tree.update(b.obj)

    def check(self, q: np.ndarray) -> bool:
        model, data = self.model, self.data
        if self.has_self:
            # FK, placements and every self pair in one C++ call, stopping at the first hit.
            if pin.computeCollisions(model, data, self.gself, self.gself_data, q, True):
                return False
        else:
            pin.forwardKinematics(model, data, q)
        pin.updateGeometryPlacements(model, data, self.gmove, self.gmove_data)
        self.bpm.update(False)
        if self.has_tree:
            self.cb_data.clear()  # reusing the callback saves ~0.7 us of allocation per check
            self.tree.collide(self.move_mgr, self.cb)
            if self.cb_data.result.isCollision():
                return False
        if self.special:
            oMg, req, res = self.gmove_data.oMg, self.request, self.result
            for i, other in self.special:
                res.clear()
                m = oMg[i]
                if coal.collide(self.gmove.geometryObjects[i].geometry, coal.Transform3s(m.rotation, m.translation), other.geom, other.obj.getTransform(), req, res):
                    return False
        return True

    def pairs(self, q: np.ndarray) -> list[tuple[str, str]]:
        """Exact list of colliding pairs (slow path: narrow phase on every AABB-overlapping candidate)."""
        model, data = self.model, self.data
        out: list[tuple[str, str]] = []
        pin.computeCollisions(model, data, self.gself, self.gself_data, q, False)
        for k, (a, b) in enumerate(self.self_pairs):
            if self.gself_data.collisionResults[k].isCollision():
                out.append((a, b))
        pin.updateGeometryPlacements(model, data, self.gmove, self.gmove_data)
        moving = []
        for i, name in enumerate(self.moving_names):
            m = self.gmove_data.oMg[i]
            obj = coal.CollisionObject(self.gmove.geometryObjects[i].geometry, coal.Transform3s(m.rotation, m.translation))
            obj.computeAABB()
            moving.append((name, obj))
        if self.others:
            lo = np.array([b.obj.getAABB().min_ for b in self.others])
            hi = np.array([b.obj.getAABB().max_ for b in self.others])
        req = coal.CollisionRequest()
        for name, obj in moving:
            if not self.others:
                break
            box = obj.getAABB()
            cand = np.nonzero(np.all(lo <= box.max_, axis=1) & np.all(hi >= box.min_, axis=1))[0]
            for k in cand:
                other = self.others[int(k)]
                if frozenset((name, other.name)) in self.allowed:
                    continue
                res = coal.CollisionResult()
                if coal.collide(obj, other.obj, req, res):
                    out.append((name, other.name))
        return sorted(out)
