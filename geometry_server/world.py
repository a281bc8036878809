"""The world: bodies and poses, the symbol map (body -> constant), the attachment tree and the arms' joint states."""

from __future__ import annotations

import logging
import threading
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, replace
from enum import StrEnum

import numpy as np

from bus.errors import GeobdiError
from geometry_server.collision import CollisionScene
from geometry_server.config import BodyConfig, CellConfig, TypeSpec
from geometry_server.excerpt import excerpt, listing
from geometry_server.robots import Arm, ArmSpec, load_arm
from geometry_server.shapes import Shape
from geometry_server.transforms import from_xyz_rpy, invert, relative

__all__ = ["World", "BodyState", "WorldError", "ObjectKind", "anchor_pose", "half_height_m", "shape_gap_m"]

log = logging.getLogger(__name__)


class WorldError(GeobdiError):
    """A world operation that cannot be done (unknown object, tool already locked, ...); says why."""


class ObjectKind(StrEnum):
    """What a constant of the symbol map stands for."""

    ARM = "arm"
    """All links of one arm (e.g. k1)."""
    MOVABLE = "movable"
    """A body that can change pose: a gripper, the pallet carrier, a part."""
    STATIC = "static"
    """Fixed bodies of the cell: the rack and its slots, tables, fixtures, the inspection frame."""


@dataclass(slots=True)
class BodyState:
    """A body as the world holds it now. `rel_pose` is the pose in the parent's frame (tool0 for an arm)."""

    name: str
    shape: Shape
    cls: str
    movable: bool
    symbol: str | None
    type_name: str | None
    epc: str | None
    volume_m3: float | None
    parent: str | None
    rel_pose: np.ndarray  # world pose when parent is None


def half_height_m(shape: Shape) -> float:
    """Half the extent of a shape along its own z axis."""
    if shape.kind == "box":
        return shape.size[2] / 2.0
    if shape.kind == "cylinder":
        return shape.size[1] / 2.0
    return shape.size[0]


def shape_gap_m(a: Shape, pose_a: np.ndarray, b: Shape, pose_b: np.ndarray) -> float:
    """The distance between two posed shapes (negative when they overlap)."""
    import coal

    def geom(s: Shape) -> coal.CollisionGeometry:
        if s.kind == "box":
            return coal.Box(*s.size)
        if s.kind == "cylinder":
            return coal.Cylinder(*s.size)
        return coal.Sphere(s.size[0])

    def tf(p: np.ndarray) -> coal.Transform3s:
        return coal.Transform3s(np.ascontiguousarray(p[:3, :3]), np.ascontiguousarray(p[:3, 3]))

    return float(coal.distance(geom(a), tf(pose_a), geom(b), tf(pose_b), coal.DistanceRequest(), coal.DistanceResult()))


def anchor_pose(pose: np.ndarray, shape: Shape, anchor: str) -> np.ndarray:
    """The anchor frame of a body for SMP goals: "top" = centre of its top face, axes of the world (z up)."""
    if anchor == "center":
        return pose
    out = np.eye(4)
    # The top along world z, whatever the body's tilt; keep the body's heading (yaw) so goals turn with it.
    z_world = np.abs(pose[:3, :3].T @ np.array([0.0, 0.0, 1.0]))
    if shape.kind == "box":
        extents = np.array(shape.size) / 2.0
    elif shape.kind == "cylinder":
        extents = np.array([shape.size[0], shape.size[0], shape.size[1] / 2.0])
    else:
        extents = np.array([shape.size[0]] * 3)
    top = float(z_world @ extents)
    yaw = float(np.arctan2(pose[1, 0], pose[0, 0]))
    out[:3, :3] = from_xyz_rpy((0, 0, 0), (0, 0, yaw))[:3, :3]
    out[:3, 3] = pose[:3, 3] + np.array([0.0, 0.0, top])
    return out


class World:
    """The geometric state W of paper §2 plus the §5 symbol map and attachment tree.

    Not thread-safe by itself: the service holds `lock` around every use (the scene and the
    pinocchio Data of each Arm are shared scratch state).
    """

    def __init__(self, config: CellConfig, arms: Mapping[str, Arm], scene: CollisionScene) -> None:
        self.config = config
        self.arms: dict[str, Arm] = dict(arms)
        self.scene = scene
        self.lock = threading.RLock()
        self.bodies: dict[str, BodyState] = {}
        self._q: dict[str, np.ndarray] = {}
        self.version = 0  # bumped on every change; lets callers know their view is stale
        self.layout_version = 0  # bumped on every change but an arm following its reserved motion

    # ---- building ---------------------------------------------------------------------------------
    @classmethod
    def from_config(cls, config: CellConfig) -> World:
        """Load the arms' URDFs and build the scene with every body of the config at its start pose."""
        arms = {name: load_arm(ArmSpec(name, a.urdf_path, a.base_pose)) for name, a in config.arms.items()}
        scene = CollisionScene(list(arms.values()))
        world = cls(config, arms, scene)
        for name, a in config.arms.items():
            world._q[name] = np.array(a.start_q_rad, dtype=float)
            scene.set_arm_q(name, world._q[name])
        # Parents before children: the config may list them in any order.
        pending = list(config.bodies)
        placed: set[str] = set()
        while pending:
            progressed = False
            for b in list(pending):
                if b.parent is None or b.parent in placed or b.parent in arms:
                    world._add_from_config(b)
                    placed.add(b.name)
                    pending.remove(b)
                    progressed = True
            if not progressed:  # the config validator rejects cycles; this is a guard
                raise WorldError(f"cannot place bodies {[b.name for b in pending]}: attachment cycle")
        return world

    def _add_from_config(self, b: BodyConfig) -> None:
        type_spec = self.config.catalog.types.get(b.type_name) if b.type_name else None
        state = BodyState(b.name, b.shape, b.cls, b.movable, b.symbol, b.type_name, b.epc, b.volume_m3, None, np.eye(4))
        self.bodies[b.name] = state
        self.scene.add_body(b.name, b.shape, np.eye(4))
        if b.parent is None:
            assert b.pose is not None
            state.rel_pose = np.array(b.pose)
            self._sync(b.name)
        else:
            self._set_parent(b.name, b.parent, b.pose, type_spec)

    def clone(self) -> World:
        """A private copy to plan and reason on without the lock (caller holds `lock` while cloning): its own
        scene (CollisionScene.clone, ~0.5 ms), pinocchio Data and body states; config and arm models shared."""
        other = World(self.config, {n: a.copy() for n, a in self.arms.items()}, self.scene.clone())
        other.bodies = {n: replace(b, rel_pose=b.rel_pose.copy()) for n, b in self.bodies.items()}
        other._q = {a: q.copy() for a, q in self._q.items()}
        other.version = self.version
        other.layout_version = self.layout_version
        return other

    # ---- the symbol map (paper §5: a surjection from bodies onto constants) -------------------------
    def symbol_of(self, body: str) -> str | None:
        """The constant of a body or arm link ("k1/link_2" -> "k1"); None for unmapped bodies."""
        if body in self.bodies:
            return self.bodies[body].symbol
        arm = body.split("/", 1)[0]
        return arm if arm in self.arms and body in self.arms[arm].link_names else None

    def bodies_of(self, symbol: str) -> tuple[str, ...]:
        """Every body mapped to `symbol` (an arm: its links), in a stable order."""
        if symbol in self.arms:
            return tuple(self.arms[symbol].link_names)
        return tuple(n for n, b in self.bodies.items() if b.symbol == symbol)

    def symbols(self) -> tuple[str, ...]:
        """All constants the world knows: arms first, then bodies' symbols in config order."""
        seen: dict[str, None] = dict.fromkeys(self.arms)
        for b in self.bodies.values():
            if b.symbol is not None:
                seen.setdefault(b.symbol)
        return tuple(seen)

    def kind_of(self, symbol: str) -> ObjectKind:
        if symbol in self.arms:
            return ObjectKind.ARM
        bodies = self.bodies_of(symbol)
        if not bodies:
            raise self.unknown(symbol)
        return ObjectKind.MOVABLE if self.bodies[bodies[0]].movable else ObjectKind.STATIC

    def unknown(self, symbol: str) -> WorldError:
        return WorldError(f"unknown object {excerpt(symbol)} (known: {listing(self.symbols())})")

    def main_body(self, symbol: str) -> BodyState:
        """The body of a (non-arm) constant; for a symbol over several bodies, the first one."""
        bodies = self.bodies_of(symbol)
        if not bodies or symbol in self.arms:
            raise self.unknown(symbol)
        return self.bodies[bodies[0]]

    def class_of(self, symbol: str) -> str:
        return "arm" if symbol in self.arms else self.main_body(symbol).cls

    # ---- poses and joint states -------------------------------------------------------------------
    def arm_q(self, arm: str) -> np.ndarray:
        return self._q[arm].copy()

    def set_arm_q(self, arm: str, q: np.ndarray, *, in_reservation: bool = False) -> None:
        """Move an arm; the bodies it carries follow (the scene moves its attached bodies itself).

        `in_reservation`: the arm follows a motion whose swept volume is reserved (motion.run_motion), so
        plans made meanwhile, which avoid that reservation, stay valid: layout_version is not bumped."""
        if arm not in self.arms:
            raise self.unknown(arm)
        q = np.asarray(q, dtype=float)
        self._q[arm] = q.copy()
        self.scene.set_arm_q(arm, q)
        self.version += 1
        if not in_reservation:
            self.layout_version += 1

    def pose_of(self, body: str) -> np.ndarray:
        """World pose of a body (or an arm link at the arm's current q)."""
        b = self.bodies.get(body)
        if b is None:
            arm = body.split("/", 1)[0]
            if arm in self.arms:
                return self.arms[arm].link_poses(self._q[arm])[body]
            raise WorldError(f"unknown body {excerpt(body)}")
        if b.parent is None:
            return b.rel_pose.copy()
        if b.parent in self.arms:
            return self.arms[b.parent].tool_pose(self._q[b.parent]) @ b.rel_pose
        return self.pose_of(b.parent) @ b.rel_pose

    def object_pose(self, symbol: str) -> np.ndarray:
        if symbol in self.arms:
            return self.arms[symbol].tool_pose(self._q[symbol])
        return self.pose_of(self.main_body(symbol).name)

    def tool_of(self, arm: str) -> str | None:
        """The body locked on the arm's flange, if any."""
        for b in self.bodies.values():
            if b.parent == arm:
                return b.name
        return None

    def carrier_arm(self, body: str) -> str | None:
        """The arm whose flange carries this body (through any chain of attachments), if any."""
        p = self.bodies[body].parent if body in self.bodies else None
        while p is not None and p not in self.arms:
            p = self.bodies[p].parent
        return p

    def children(self, body: str) -> list[str]:
        return [n for n, b in self.bodies.items() if b.parent == body]

    def subtree(self, body: str) -> list[str]:
        """The body and everything attached to it, parents first."""
        out = [body]
        for c in self.children(body):
            out.extend(self.subtree(c))
        return out

    def carried_by(self, arm: str) -> list[str]:
        """Every body that moves with the arm (its tool, the part in the tool, ...)."""
        tool = self.tool_of(arm)
        return [] if tool is None else self.subtree(tool)

    # ---- changing the attachment tree (tool on flange, part in gripper, part in fixture) ----------
    def attach(self, child: str, parent: str) -> None:
        """Make `child` rigidly attached to `parent` (an arm = its flange, or a body).

        A gripper attached to an arm is locked at its catalog mount pose; a gripper put into a rack slot
        sits on the slot's seat; anything else keeps its current world pose. Nothing is teleported: the
        flange's mount point or the slot's seat must be within `motion.lock_distance_m` of the child
        (the lock-in motion), any other parent within `motion.attach_distance_m` (shape to shape).
        """
        if child not in self.bodies:
            raise WorldError(f"unknown body {excerpt(child)}")
        b = self.bodies[child]
        if not b.movable:
            raise WorldError(f"{child} is static and cannot be attached")
        if parent not in self.arms and parent not in self.bodies:
            raise WorldError(f"unknown body or arm {excerpt(parent)}")
        if parent == child or (parent in self.bodies and child in self._ancestors(parent)):
            raise WorldError(f"attaching {child} to {parent} would make a cycle")
        type_spec = self.config.catalog.types.get(b.type_name) if b.type_name else None
        if parent not in self.arms:
            self._check_reach(child, parent)
        if parent in self.arms:
            held = self.tool_of(parent)
            if held is not None and held != child:
                raise WorldError(f"{parent} already holds {held}")
            if type_spec is None or type_spec.mount_pose is None:
                raise WorldError(f"{child} is not a tool (no mount pose), it cannot be locked on a flange")
            carrier = self.carrier_arm(child)
            if carrier is not None and carrier != parent:
                raise WorldError(f"{child} is carried by {carrier}")
            mount_world = self.arms[parent].tool_pose(self._q[parent]) @ type_spec.mount_pose
            dist = float(np.linalg.norm(mount_world[:3, 3] - self.pose_of(child)[:3, 3]))
            if dist > self.config.motion.lock_distance_m:
                raise WorldError(
                    f"{parent}'s flange is {dist:.3f} m from {child} (lock distance {self.config.motion.lock_distance_m} m): "
                    f"move there first, e.g. canMov({parent}, curr, {b.symbol or child})"
                )
        self._set_parent(child, parent, None, type_spec)

    def detach(self, child: str) -> None:
        """Release `child`: it stays where it is now as a free world body."""
        if child not in self.bodies:
            raise WorldError(f"unknown body {excerpt(child)}")
        if self.bodies[child].parent is None:
            raise WorldError(f"{child} is not attached to anything")
        self._set_parent(child, None, None, None)

    def attach_gap_m(self, child: str, parent: str, child_pose: np.ndarray | None = None) -> tuple[float, float, str]:
        """How far `child` (at `child_pose`, default its pose now) is from where attaching to `parent` puts it:
        (distance m, the allowed distance m, what was measured). A slot: its seat; a body: shape to shape."""
        pose = self.pose_of(child) if child_pose is None else child_pose
        b = self.bodies[child]
        if parent in self.arms:
            spec = self.config.catalog.types.get(b.type_name) if b.type_name else None
            mount = self.arms[parent].tool_pose(self._q[parent]) @ (spec.mount_pose if spec and spec.mount_pose is not None else np.eye(4))
            return float(np.linalg.norm(mount[:3, 3] - pose[:3, 3])), self.config.motion.lock_distance_m, f"{parent}'s flange"
        p = self.bodies[parent]
        if p.cls == "slot":
            seat = self.pose_of(parent) @ self._seat_pose(parent, b.shape)
            return float(np.linalg.norm(seat[:3, 3] - pose[:3, 3])), self.config.motion.lock_distance_m, f"the seat of {p.symbol or parent}"
        gap = shape_gap_m(b.shape, pose, p.shape, self.pose_of(parent))
        return max(0.0, gap), self.config.motion.attach_distance_m, p.symbol or parent

    def _check_reach(self, child: str, parent: str) -> None:
        p = self.bodies[parent]
        if p.cls == "slot":
            occupant = self.slot_occupant(parent)
            if occupant is not None and occupant != child:
                raise WorldError(f"slot {p.symbol or parent} already holds {occupant}")
        dist, limit, what = self.attach_gap_m(child, parent)
        if dist > limit:
            raise WorldError(f"{child} is {dist:.3f} m from {what} (at most {limit} m to attach): bring it there first")

    def _ancestors(self, body: str) -> list[str]:
        out = []
        p = self.bodies[body].parent
        while p is not None:
            out.append(p)
            p = self.bodies[p].parent if p in self.bodies else None
        return out

    def _set_parent(self, child: str, parent: str | None, rel: np.ndarray | None, type_spec: TypeSpec | None) -> None:
        b = self.bodies[child]
        world_now = self.pose_of(child) if (b.parent is not None or child in self.bodies) else None
        old_parent = b.parent
        if old_parent is not None:
            self._allow(child, old_parent, False)
        if parent is None:
            b.parent, b.rel_pose = None, world_now if world_now is not None else b.rel_pose
        elif rel is not None:
            b.parent, b.rel_pose = parent, np.array(rel)
        elif parent in self.arms:
            assert type_spec is not None and type_spec.mount_pose is not None
            b.parent, b.rel_pose = parent, np.array(type_spec.mount_pose)
        elif self.bodies[parent].cls == "slot":
            b.parent, b.rel_pose = parent, self._seat_pose(parent, b.shape)
        else:
            b.parent, b.rel_pose = parent, relative(self.pose_of(parent), world_now)
        if parent is not None:
            self._allow(child, parent, True)
        for n in self.subtree(child):
            self._sync(n)
        self.version += 1
        self.layout_version += 1

    def _seat_pose(self, slot: str, shape: Shape) -> np.ndarray:
        s = self.bodies[slot]
        rel = np.eye(4)
        rel[2, 3] = half_height_m(s.shape) + self.config.slot_gap_m + half_height_m(shape)
        return rel

    def _allow(self, child: str, parent: str, allow: bool) -> None:
        # A tool touches the flange, a part its gripper or fixture: these contacts are not collisions.
        other = self.arms[parent].link_names[-1] if parent in self.arms else parent
        (self.scene.allow if allow else self.scene.disallow)(child, other)

    def _sync(self, body: str) -> None:
        """Push one body's current placement into the collision scene."""
        arm = self.carrier_arm(body)
        pose = self.pose_of(body)
        current = self.scene.attachment(body)
        if current is not None and current[0] != arm:
            self.scene.detach(body)
            current = None
        if arm is not None:
            tool = self.arms[arm].tool_pose(self._q[arm])
            if current is None:
                self.scene.attach(body, arm, invert(tool) @ pose)
            else:  # already on this arm: set_body_pose re-derives its pose relative to tool0
                self.scene.set_body_pose(body, pose)
        else:
            self.scene.set_body_pose(body, pose)

    def set_body_pose(self, body: str, pose: np.ndarray) -> None:
        """Put a free (or root-level) body somewhere else; what is attached to it moves along."""
        b = self.bodies.get(body)
        if b is None:
            raise WorldError(f"unknown body {excerpt(body)}")
        if not b.movable:
            raise WorldError(f"{body} is static")
        if b.parent is None:
            b.rel_pose = np.array(pose, dtype=float)
        else:
            b.rel_pose = relative(self.pose_of(b.parent), np.asarray(pose, dtype=float))
        for n in self.subtree(body):
            self._sync(n)
        self.version += 1
        self.layout_version += 1

    # ---- adding and removing bodies at run time --------------------------------------------------
    def add_body(
        self,
        name: str,
        shape: Shape,
        *,
        cls: str,
        symbol: str | None,
        parent: str | None = None,
        pose: np.ndarray | None = None,
        type_name: str | None = None,
        epc: str | None = None,
        movable: bool = True,
        volume_m3: float | None = None,
    ) -> BodyState:
        """A new body (e.g. a tool found by RFID in a slot): placed on a slot's seat, relative to a parent, or in the world.

        Everything is checked before the world changes: a refused add_body leaves no trace.
        """
        if name.split("/", 1)[0] in self.arms:
            raise WorldError(f"body name {excerpt(name)} is reserved for the links of {name.split('/', 1)[0]}")
        if name in self.bodies:
            raise WorldError(f"body {excerpt(name)} exists already")
        if symbol is not None and (symbol in self.arms or any(b.symbol == symbol for b in self.bodies.values())):
            raise WorldError(f"symbol {excerpt(symbol)} is taken")
        if symbol in ("curr", "null"):
            raise WorldError(f"{symbol!r} is reserved")
        if parent is not None and parent not in self.bodies and parent not in self.arms:
            raise WorldError(f"unknown body or arm {excerpt(parent)}")
        if parent is None and pose is None:
            raise WorldError(f"{name}: needs a slot/parent or a pose")
        if pose is not None and not np.all(np.isfinite(pose)):
            raise WorldError(f"{name}: the pose is not finite")
        type_spec = self.config.catalog.types.get(type_name) if type_name else None
        if parent in self.arms:
            held = self.tool_of(parent)
            if held is not None:
                raise WorldError(f"{parent} already holds {held}")
            if type_spec is None or type_spec.mount_pose is None:
                raise WorldError(f"{name} is not a tool (no mount pose), it cannot be locked on a flange")
            if pose is not None:
                raise WorldError(f"{name}: a tool on {parent}'s flange sits at its type's mount pose; give no 'pose'")
        elif parent is not None and self.bodies[parent].cls == "slot":
            occupant = self.children(parent)
            if occupant:
                raise WorldError(f"slot {self.bodies[parent].symbol or parent} already holds {occupant[0]}")
        state = BodyState(name, shape, cls, movable, symbol, type_name, epc, volume_m3, None,
                          np.eye(4) if pose is None else np.asarray(pose, dtype=float))
        self.bodies[name] = state
        try:
            self.scene.add_body(name, shape, state.rel_pose if parent is None else np.eye(4))
        except Exception:
            del self.bodies[name]
            raise
        try:
            if parent is not None:
                self._set_parent(name, parent, pose, type_spec)
            else:
                self._sync(name)
        except Exception:
            self.remove_body(name)
            raise
        self.version += 1
        self.layout_version += 1
        log.info("added body %s (%s) as %s", name, cls, symbol)
        return state

    def remove_body(self, name: str) -> None:
        if name not in self.bodies:
            raise WorldError(f"unknown body {excerpt(name)}")
        if self.children(name):
            raise WorldError(f"{name} still carries {self.children(name)}")
        b = self.bodies[name]
        if b.parent is not None:
            self._allow(name, b.parent, False)
            if self.carrier_arm(name) is not None:
                self.scene.detach(name)
        self.scene.remove_body(name)
        del self.bodies[name]
        self.version += 1
        self.layout_version += 1

    def next_symbol(self, prefix: str) -> str:
        """The first free constant prefix<N> after the existing ones (gr7 after gr1..gr6)."""
        used = [int(s[len(prefix):]) for s in self.symbols() if s.startswith(prefix) and s[len(prefix):].isdigit()]
        return f"{prefix}{max(used, default=0) + 1}"

    def slot_occupant(self, slot: str) -> str | None:
        kids = self.children(slot)
        return kids[0] if kids else None

    # ---- views ------------------------------------------------------------------------------------
    def snapshot(self) -> dict:
        """Joint states and body poses, plain data (for the world stream and the `world` request)."""
        return {
            "version": self.version,
            "arms": {a: {"q": [float(x) for x in self._q[a]], "tool": self.tool_of(a)} for a in self.arms},
            "bodies": {
                n: {
                    "symbol": b.symbol,
                    "class": b.cls,
                    "parent": b.parent,
                    "xyz": [round(float(x), 6) for x in self.pose_of(n)[:3, 3]],
                    "quat_wxyz": _quat(self.pose_of(n)),
                }
                for n, b in self.bodies.items()
                if b.movable
            },
        }

    def movable_symbols(self) -> list[str]:
        return [s for s in self.symbols() if s not in self.arms and self.kind_of(s) is ObjectKind.MOVABLE]

    def body_names(self) -> Iterable[str]:
        return self.bodies.keys()


def _quat(pose: np.ndarray) -> list[float]:
    import pinocchio as pin

    q = pin.Quaternion(pose[:3, :3])
    return [round(float(q.w), 6), round(float(q.x), 6), round(float(q.y), 6), round(float(q.z), 6)]
