"""An independent python-fcl checker over a snapshot of a CollisionScene: the cross-check and benchmark peer.

It shares no collision code with geometry_server.collision: poses come from Arm.collision_boxes (plain
framesForwardKinematics), narrow and broad phase from python-fcl, pair filtering from Python sets. It is
~4-5x slower than the coal path (see benchmarks/bench_engine.py), which is why it is not the hot path.
Thread safety: like the scene, one checker per thread.
"""

from __future__ import annotations

import math
from collections.abc import Iterable

import fcl
import numpy as np

from geometry_server.collision import CollisionScene
from geometry_server.shapes import Shape

__all__ = ["FclChecker", "fcl_geometry"]


def fcl_geometry(shape: Shape):
    if shape.kind == "box":
        return fcl.Box(*shape.size)
    if shape.kind == "cylinder":
        return fcl.Cylinder(shape.size[0], shape.size[1])
    return fcl.Sphere(shape.size[0])


def _tf(pose: np.ndarray) -> fcl.Transform:
    return fcl.Transform(np.ascontiguousarray(pose[:3, :3]), np.ascontiguousarray(pose[:3, 3]))


class FclChecker:
    """Validity and colliding pairs with python-fcl, from a snapshot of `scene` taken at construction."""

    def __init__(self, scene: CollisionScene) -> None:
        self.arms = {name: scene.arm(name).copy() for name in scene.arm_names}
        self.q = {name: scene.arm_q(name) for name in scene.arm_names}
        self.allowed = scene.allowed_pairs()
        # (shape, world pose) of world bodies; (arm, shape, rel_pose) of attached ones.
        self.world: dict[str, tuple[Shape, np.ndarray]] = {}
        self.attached: dict[str, tuple[str, Shape, np.ndarray]] = {}
        for name in scene.body_names():
            att = scene.attachment(name)
            if att is None:
                self.world[name] = (scene.body_shape(name), scene.body_pose(name))
            else:
                self.attached[name] = (att[0], scene.body_shape(name), att[1])
        self._static_cache: dict[tuple[str, frozenset[str]], tuple] = {}

    # Bodies of `arm` at q: name -> (shape, world pose), base and links first.
    def _own(self, arm: str, q: np.ndarray, ignore: frozenset[str]) -> dict[str, tuple[Shape, np.ndarray]]:
        a = self.arms[arm]
        out = {n: sp for n, sp in a.collision_boxes(q).items() if n not in ignore}
        if any(att_arm == arm for att_arm, _, _ in self.attached.values()):
            tool = a.tool_pose(q)
            for name, (att_arm, shape, rel) in sorted(self.attached.items()):
                if att_arm == arm and name not in ignore:
                    out[name] = (shape, tool @ rel)
        return out

    def _expand(self, ignore: Iterable[str]) -> frozenset[str]:
        out: set[str] = set()
        for name in ignore:
            if name in self.arms:
                out.update(self.arms[name].link_names)
                out.update(n for n, (a, _, _) in self.attached.items() if a == name)
            else:
                out.add(name)
        return frozenset(out)

    def _statics(self, arm: str, ignore: frozenset[str]):
        key = (arm, ignore)
        if key not in self._static_cache:
            bodies: dict[str, tuple[Shape, np.ndarray]] = {n: sp for n, sp in self.world.items() if n not in ignore}
            for other in self.arms:
                if other != arm:
                    bodies.update(self._own(other, self.q[other], ignore))
            names, objs, geoms = [], [], {}
            for name, (shape, pose) in bodies.items():
                g = fcl_geometry(shape)
                objs.append(fcl.CollisionObject(g, _tf(pose)))
                names.append(name)
                geoms[id(g)] = name
            mgr = fcl.DynamicAABBTreeCollisionManager()
            mgr.registerObjects(objs)
            mgr.setup()
            self._static_cache[key] = (mgr, objs, geoms, names)
        return self._static_cache[key]

    def colliding_pairs(self, arm: str, q: np.ndarray, ignore: frozenset[str] = frozenset()) -> list[tuple[str, str]]:
        """Same meaning as CollisionScene.colliding_pairs."""
        ignore = self._expand(ignore)
        a = self.arms[arm]
        own = self._own(arm, np.asarray(q, dtype=float), ignore)
        names = list(own)
        objs = {n: fcl.CollisionObject(fcl_geometry(s), _tf(p)) for n, (s, p) in own.items()}
        out: list[tuple[str, str]] = []
        req = fcl.CollisionRequest()
        for i, n1 in enumerate(names):
            for n2 in names[i + 1 :]:
                pair = frozenset((n1, n2))
                if pair in a.self_collision_excluded or pair in self.allowed:
                    continue
                if fcl.collide(objs[n1], objs[n2], req, fcl.CollisionResult()):
                    out.append((n1, n2))
        mgr, _, geoms, _ = self._statics(arm, ignore)
        base = a.link_names[0]
        for n in names:
            if n == base:  # the base does not move: its contact with the pedestal is no collision
                continue
            data = fcl.CollisionData(request=fcl.CollisionRequest(num_max_contacts=100000))
            mgr.collide(objs[n], data, fcl.defaultCollisionCallback)
            hit = set()
            for c in data.result.contacts:
                other = geoms.get(id(c.o1)) or geoms.get(id(c.o2))
                if other is not None and frozenset((n, other)) not in self.allowed:
                    hit.add(other)
            out.extend((n, other) for other in hit)
        return sorted(out)

    def is_valid(self, arm: str, q: np.ndarray, ignore: frozenset[str] = frozenset()) -> bool:
        return not self.colliding_pairs(arm, q, ignore)

    def path_valid(self, arm: str, path, resolution_rad: float, ignore: frozenset[str] = frozenset()) -> tuple[bool, int]:
        """Check every segment of a joint-space path at `resolution_rad`; returns (valid, states checked)."""
        checked = 0
        if not self.is_valid(arm, path[0], ignore):
            return False, 1
        for q0, q1 in zip(path[:-1], path[1:]):
            q0, q1 = np.asarray(q0, dtype=float), np.asarray(q1, dtype=float)
            n = max(1, math.ceil(float(np.max(np.abs(q1 - q0))) / resolution_rad - 1e-12))
            for i in range(1, n + 1):
                checked += 1
                if not self.is_valid(arm, q0 + (q1 - q0) * (i / n), ignore):
                    return False, checked
        return True, checked


class FclFastChecker:
    """python-fcl the fast way (bool only, no allowed pairs): the speed peer of the coal checker in the benchmark."""

    def __init__(self, scene: CollisionScene, arm: str) -> None:
        ref = FclChecker(scene)
        self.arm = ref.arms[arm]
        self.base = self.arm.link_names[0]
        self.static, self._keep, _, _ = ref._statics(arm, frozenset())
        boxes = self.arm.collision_boxes(scene.arm_q(arm))
        self.moving = {n: fcl.CollisionObject(fcl_geometry(s), _tf(p)) for n, (s, p) in boxes.items() if n != self.base}
        self.all_objs = {n: fcl.CollisionObject(fcl_geometry(s), _tf(p)) for n, (s, p) in boxes.items()}
        self.self_pairs = [
            (n1, n2)
            for i, n1 in enumerate(boxes)
            for n2 in list(boxes)[i + 1 :]
            if frozenset((n1, n2)) not in self.arm.self_collision_excluded
        ]
        self.mgr = fcl.DynamicAABBTreeCollisionManager()
        self.mgr.registerObjects(list(self.moving.values()))
        self.mgr.setup()
        self.req = fcl.CollisionRequest()

    def is_valid(self, q: np.ndarray) -> bool:
        boxes = self.arm.collision_boxes(q)
        for n, (_, pose) in boxes.items():
            tf = _tf(pose)
            self.all_objs[n].setTransform(tf)
            if n != self.base:
                self.moving[n].setTransform(tf)
        for n1, n2 in self.self_pairs:
            if fcl.collide(self.all_objs[n1], self.all_objs[n2], self.req, fcl.CollisionResult()):
                return False
        self.mgr.update()
        data = fcl.CollisionData(request=self.req)
        self.static.collide(self.mgr, data, fcl.defaultCollisionCallback)
        return not data.result.is_collision
