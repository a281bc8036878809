"""Symbolic abstractions of the geometry (paper §5): att, vol, coll (witness / proof / unknown) and near."""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass, field
from enum import StrEnum

import coal
import numpy as np

from geometry_server.budget import Budget
from geometry_server.facts import literal
from geometry_server.shapes import Shape
from geometry_server.world import World

__all__ = [
    "CollStatus",
    "CollAnswer",
    "att_pairs",
    "att_holds",
    "att_facts",
    "volume_m3",
    "near_pairs",
    "coll",
    "verify_coll_witness",
    "reach_sphere",
    "carrier_of",
]

log = logging.getLogger(__name__)


# ---- att: the attachment tree ------------------------------------------------------------------------
def att_pairs(world: World, symbol: str | None = None) -> list[tuple[str, str]]:
    """(o, o') for every edge of the attachment tree whose two ends have symbols; o' is attached to o.

    Definition (paper §5): att(o, o') holds if a degree of freedom of o' is fixed relative to o. Every
    edge of the tree is a rigid attachment (tool locked on a flange, part gripped, part in a fixture, tool
    in a rack slot's locating seat), so all six are fixed. Only direct edges are listed, as the paper's
    example does (att(pc, leaf1), att(leaf1, retainer)); what moves together is their transitive closure.
    """
    out: list[tuple[str, str]] = []
    for name, b in world.bodies.items():
        if b.parent is None or b.symbol is None:
            continue
        parent_symbol = b.parent if b.parent in world.arms else world.bodies[b.parent].symbol
        if parent_symbol is None or parent_symbol == b.symbol:
            continue
        if symbol is None or symbol in (parent_symbol, b.symbol):
            out.append((parent_symbol, b.symbol))
    return out


def att_holds(world: World, a: str, b: str) -> bool:
    """att(a, b) for two given objects: some body of a and some body of b (an arm: the arm) are joined by a
    chain of attachment edges, in either direction. The paper's definition (§5: a degree of freedom of one
    is constrained by the other) is symmetric and holds along a rigid chain: att(conveyor, leaf1) when leaf1
    sits in pc on the line; att(k1, leaf1) when leaf1 is in the gripper on k1's flange."""
    if a == b:
        return False

    def nodes(s: str) -> set[str]:
        return {s} if s in world.arms else set(world.bodies_of(s))

    def root(n: str) -> str:
        while n in world.bodies and world.bodies[n].parent is not None:
            n = world.bodies[n].parent
        return n

    # The attachment graph is a forest: two nodes are connected iff they share a root.
    return bool({root(n) for n in nodes(a)} & {root(n) for n in nodes(b)})


def att_facts(world: World, symbol: str | None = None) -> list[str]:
    return [literal("att", a, b) for a, b in att_pairs(world, symbol)]


# ---- vol ---------------------------------------------------------------------------------------------
def volume_m3(world: World, symbol: str) -> float:
    """Sum of the volumes of all bodies mapped to `symbol` (config volume_m3 overrides the shape's)."""
    if symbol in world.arms:
        return float(sum(shape.volume_m3() for shape, _ in world.arms[symbol].link_shapes.values()))
    bodies = world.bodies_of(symbol)
    if not bodies:
        raise world.unknown(symbol)
    total = 0.0
    for n in bodies:
        b = world.bodies[n]
        total += b.volume_m3 if b.volume_m3 is not None else b.shape.volume_m3()
    return total


# ---- near --------------------------------------------------------------------------------------------
def near_pairs(world: World, symbol: str | None = None, distance_m: float | None = None) -> list[tuple[str, str]]:
    """near(o, o'): some body of o and some body of o' have their centres at most `distance_m` apart (o != o')."""
    d = world.config.near_distance_m if distance_m is None else distance_m
    centres: dict[str, list[np.ndarray]] = {}
    for s in world.symbols():
        if s in world.arms:
            arm = world.arms[s]
            centres[s] = [p[:3, 3] for _, p in arm.collision_boxes(world.arm_q(s)).values()]
        else:
            centres[s] = [world.pose_of(n)[:3, 3] for n in world.bodies_of(s)]
    symbols = list(centres)
    if symbol is not None and symbol not in centres:
        raise world.unknown(symbol)
    out: list[tuple[str, str]] = []
    for i, a in enumerate(symbols):
        for b in symbols[i + 1 :]:
            if symbol is not None and symbol not in (a, b):
                continue
            if min(float(np.linalg.norm(p - q)) for p in centres[a] for q in centres[b]) <= d:
                out.append((a, b) if symbol in (None, a) else (b, a))
    return out


# ---- coll ---------------------------------------------------------------------------------------------
class CollStatus(StrEnum):
    """The three answers of coll(o, o')."""

    TRUE = "true"
    """A witness pair of configurations in which the two objects' geometry intersects was found."""
    FALSE = "false"
    """Proved: conservative bounds of everything the two can occupy are disjoint."""
    UNKNOWN = "unknown"
    """The bounds overlap but no witness was found within the sampling budget."""


@dataclass(frozen=True, slots=True)
class CollAnswer:
    """coll(a, b) with its evidence: `witness` maps each arm among a, b to its joint vector (rad)."""

    a: str
    b: str
    status: CollStatus
    witness: dict[str, list[float]] = field(default_factory=dict)
    touching: tuple[str, str] | None = None  # the two bodies that intersect in the witness
    proof: str = ""
    samples: int = 0

    def facts(self) -> list[str]:
        if self.status is CollStatus.TRUE:
            return [literal("coll", self.a, self.b)]
        if self.status is CollStatus.FALSE:
            return [literal("coll", self.a, self.b, negated=True)]
        return []


def carrier_of(world: World, symbol: str) -> str | None:
    """The arm whose configuration moves the object: the arm itself, the arm carrying it (tool, gripped
    part), or None for an object that stays where it is (its configuration space is its current pose)."""
    if symbol in world.arms:
        return symbol
    bodies = world.bodies_of(symbol)
    if not bodies:
        raise world.unknown(symbol)
    carriers = {world.carrier_arm(n) for n in bodies}
    return carriers.pop() if len(carriers) == 1 else None


def reach_sphere(world: World, symbol: str) -> tuple[np.ndarray, float]:
    """Centre and radius of a sphere that contains every point the object can occupy.

    For an arm: centred on joint a1's origin (which a1 does not move); every link lies within the sum of
    the joint offsets up to it plus its box's reach from its frame; carried bodies hang on tool0. That is
    conservative whatever q is. An object an arm carries can be anywhere its carrier takes it: the same
    centre, with the reach of tool0 plus its own offset from tool0. Any other object: its current bodies'
    bounding spheres.
    """
    carrier = carrier_of(world, symbol)
    if carrier is not None:
        arm = world.arms[carrier]
        model = arm.model
        centre = np.array(model.jointPlacements[1].translation)
        # chain length from joint 1 to each joint
        chain = [0.0, 0.0]
        for j in range(2, model.njoints):
            chain.append(chain[-1] + float(np.linalg.norm(model.jointPlacements[j].translation)))
        radius = 0.0
        if symbol == carrier:
            for link, (shape, off) in arm.link_shapes.items():
                j = arm.joint_of_link[link]
                if j == 0:  # the base does not move: measure it exactly
                    pose = arm.link_poses(np.zeros(6))[link] @ off
                    r = float(np.linalg.norm(pose[:3, 3] - centre)) + shape.bounding_radius_m()
                else:
                    r = chain[j] + float(np.linalg.norm(off[:3, 3])) + shape.bounding_radius_m()
                radius = max(radius, r)
        tool_reach = chain[-1] + float(np.linalg.norm(arm.tool_in_joint6[:3, 3]))
        tool = arm.tool_pose(world.arm_q(carrier))
        carried = world.carried_by(carrier) if symbol == carrier else list(world.bodies_of(symbol))
        for n in carried:
            rel = np.linalg.inv(tool) @ world.pose_of(n)
            radius = max(radius, tool_reach + float(np.linalg.norm(rel[:3, 3])) + world.bodies[n].shape.bounding_radius_m())
        return centre, radius
    bodies = world.bodies_of(symbol)
    pts = [world.pose_of(n)[:3, 3] for n in bodies]
    centre = np.mean(pts, axis=0)
    radius = max(float(np.linalg.norm(p - centre)) + world.bodies[n].shape.bounding_radius_m() for p, n in zip(pts, bodies))
    return centre, radius


def _coal_geom(shape: Shape) -> coal.CollisionGeometry:
    if shape.kind == "box":
        return coal.Box(*shape.size)
    if shape.kind == "cylinder":
        return coal.Cylinder(*shape.size)
    return coal.Sphere(shape.size[0])


def _coal_tf(pose: np.ndarray) -> coal.Transform3s:
    return coal.Transform3s(np.ascontiguousarray(pose[:3, :3]), np.ascontiguousarray(pose[:3, 3]))


class _Geometry:
    """The shapes of one object, posed for a configuration of its carrier arm (arms and what they carry)
    or as they are now (every other body)."""

    def __init__(self, world: World, symbol: str, exclude: frozenset[str] = frozenset()) -> None:
        self.world = world
        self.symbol = symbol
        self.carrier = carrier_of(world, symbol)
        self.is_arm = symbol in world.arms
        self.names: list[str] = []
        self.geoms: list[coal.CollisionGeometry] = []
        self.rel: list[np.ndarray] = []  # carried bodies: pose in tool0
        self.fixed: list[np.ndarray] = []
        if self.is_arm:
            arm = world.arms[symbol]
            for link, (shape, _) in arm.link_shapes.items():
                self.names.append(link)
                self.geoms.append(_coal_geom(shape))
            self.carried = [n for n in world.carried_by(symbol) if n not in exclude]
        else:
            self.carried = list(world.bodies_of(symbol)) if self.carrier is not None else []
        if self.carrier is not None:
            tool = world.arms[self.carrier].tool_pose(world.arm_q(self.carrier))
            for n in self.carried:
                self.names.append(n)
                self.geoms.append(_coal_geom(world.bodies[n].shape))
                self.rel.append(np.linalg.inv(tool) @ world.pose_of(n))
        else:
            for n in world.bodies_of(symbol):
                self.names.append(n)
                self.geoms.append(_coal_geom(world.bodies[n].shape))
                self.fixed.append(world.pose_of(n))

    def poses(self, q: np.ndarray | None) -> list[np.ndarray]:
        if self.carrier is None:
            return self.fixed
        arm = self.world.arms[self.carrier]
        out = []
        if self.is_arm:
            boxes = arm.collision_boxes(q)
            out = [boxes[n][1] for n in arm.link_names]
        tool = arm.tool_pose(q)
        out.extend(tool @ r for r in self.rel)
        return out


def _first_contact(ga: _Geometry, pa: list[np.ndarray], gb: _Geometry, pb: list[np.ndarray]) -> tuple[str, str] | None:
    req = coal.CollisionRequest()
    scene = ga.world.scene
    for na, geo_a, xa in zip(ga.names, ga.geoms, pa):
        ta = _coal_tf(xa)
        for nb, geo_b, xb in zip(gb.names, gb.geoms, pb):
            if scene.is_allowed(na, nb):  # a tool on its flange, a part in its gripper: contact, not collision
                continue
            res = coal.CollisionResult()
            if coal.collide(geo_a, ta, geo_b, _coal_tf(xb), req, res) > 0:
                return na, nb
    return None


def coll(world: World, a: str, b: str, rng: np.random.Generator, samples: int | None = None,
         budget: Budget | None = None) -> CollAnswer:
    """coll(a, b) (paper §5): is there a pose of a and a pose of b in which their geometry intersects?

    Configuration spaces: an arm's is its joint box (with what it carries now); an object an arm carries
    has its carrier's (it moves only with the arm); any other object's is its current pose (a free movable
    object can be put anywhere, so sampling it would make coll trivially true). When one carries the other
    (coll(k1, gr5)) or both ride on one arm, both take the same sampled configuration: the question is
    then whether the arm can fold onto what it carries (self-collision), the tool/flange contact excluded.
    Order: disjoint reach spheres prove false; otherwise sample (half uniformly, half aimed by IK at the
    other object) until a witness is found or the budget is spent (unknown). The witness maps each arm
    whose configuration was sampled to its joint vector. `budget` (the request's time budget) ends the
    sampling early: the answer is then unknown, and says so; the server stopping raises budget.Cancelled.
    """
    if a == b:
        raise ValueError("coll needs two different objects")
    n_samples = world.config.reasoning.coll_samples if samples is None else samples
    ca, ra = reach_sphere(world, a)
    cb, rb = reach_sphere(world, b)
    gap = float(np.linalg.norm(ca - cb)) - ra - rb
    oa, ob = carrier_of(world, a), carrier_of(world, b)
    if gap > 0 and oa != ob:
        return CollAnswer(a, b, CollStatus.FALSE, proof=(
            f"reach spheres disjoint: {a} within {ra:.3f} m of {np.round(ca, 3).tolist()}, "
            f"{b} within {rb:.3f} m of {np.round(cb, 3).tolist()}, {gap:.3f} m apart"))
    if oa is None and ob is None:
        ga, gb = _Geometry(world, a), _Geometry(world, b)
        hit = _first_contact(ga, ga.poses(None), gb, gb.poses(None))
        if hit:
            return CollAnswer(a, b, CollStatus.TRUE, touching=hit, samples=1)
        return CollAnswer(a, b, CollStatus.FALSE, proof="neither object can move and their shapes are disjoint", samples=1)
    ga = _Geometry(world, a, exclude=frozenset(world.bodies_of(b)) if b not in world.arms else frozenset())
    gb = _Geometry(world, b, exclude=frozenset(world.bodies_of(a)) if a not in world.arms else frozenset())
    for i in range(n_samples):
        time.sleep(0)  # let a waiting request have the GIL now rather than after the switch interval
        if budget is not None and budget.expired():
            if budget.stopped:
                budget.check("coll sampling")  # the server stops: Cancelled
            return CollAnswer(a, b, CollStatus.UNKNOWN, samples=i, proof=(
                f"bounds overlap; no witness in {i} samples (the request's time budget of {budget.seconds:g} s "
                f"ended the {n_samples} asked for)"))
        if oa == ob:
            qa = qb = world.arms[oa].random_q(rng)
        else:
            qa = _sample_q(world, oa, gb, None, rng, aimed=i % 2 == 1)
            qb = _sample_q(world, ob, ga, qa, rng, aimed=i % 2 == 1)
        hit = _first_contact(ga, ga.poses(qa), gb, gb.poses(qb))
        if hit:
            witness = {arm: [float(x) for x in q] for arm, q in ((oa, qa), (ob, qb)) if arm is not None and q is not None}
            return CollAnswer(a, b, CollStatus.TRUE, witness=witness, touching=hit, samples=i + 1)
    return CollAnswer(a, b, CollStatus.UNKNOWN, proof=f"bounds overlap; no witness in {n_samples} samples", samples=n_samples)


def _sample_q(world: World, arm_name: str | None, other: _Geometry, other_q: np.ndarray | None,
              rng: np.random.Generator, aimed: bool) -> np.ndarray | None:
    """A configuration of `arm_name` (None: the object does not move): uniform, or tool0 aimed by IK at a
    random body of the other object (at its sampled configuration when it has one)."""
    if arm_name is None:
        return None
    arm = world.arms[arm_name]
    if other.carrier is not None and other_q is not None and rng.random() < 0.5:
        poses = other.poses(other_q)
        return _aim(arm, poses[int(rng.integers(len(poses)))][:3, 3], rng)
    if aimed and other.carrier is None:
        poses = other.poses(None)
        return _aim(arm, poses[int(rng.integers(len(poses)))][:3, 3], rng)
    return arm.random_q(rng)


def _aim(arm, target_xyz: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """A configuration whose tool0 is at `target_xyz` (random orientation); the best IK attempt otherwise."""
    from geometry_server.robots import IkOptions

    rot = _random_rotation(rng)
    goal = np.eye(4)
    goal[:3, :3] = rot
    goal[:3, 3] = target_xyz
    res = arm.ik(goal, arm.random_q(rng), rng, IkOptions(max_iterations=40, max_restarts=1, tolerance_m=0.02, tolerance_rad=math.pi))
    return res.q


def _random_rotation(rng: np.random.Generator) -> np.ndarray:
    q = rng.normal(size=4)
    w, x, y, z = q / np.linalg.norm(q)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def verify_coll_witness(world: World, answer: CollAnswer) -> bool:
    """Re-check a coll witness with the collision engine (an independent scene clone): does a touch b?"""
    if answer.status is not CollStatus.TRUE:
        return False
    scene = world.scene.clone()
    a, b = answer.a, answer.b
    for arm, q in answer.witness.items():
        scene.set_arm_q(arm, np.array(q))

    def bodies(s: str) -> set[str]:
        return set(scene.arm_bodies(s)) if s in world.arms else set(world.bodies_of(s))

    mine, theirs = bodies(a), bodies(b)
    if a in world.arms and b not in world.arms:
        mine -= theirs  # coll(k1, gr5): k1's links (and other carried bodies) against gr5
    if b in world.arms and a not in world.arms:
        theirs -= mine
    movers = sorted(answer.witness) or [s for s in (a, b) if s in world.arms]
    for mover in movers:
        for x, y in scene.colliding_pairs(mover, scene.arm_q(mover)):
            if (x in mine and y in theirs) or (y in mine and x in theirs):
                return True
    return False
