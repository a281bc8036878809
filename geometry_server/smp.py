"""SMP (paper §3): ground geometric predicates -> goal poses placed at the objects' current poses -> joint goals by IK."""

from __future__ import annotations

import logging
import threading
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from bus.errors import GeobdiError
from geometry_server.budget import Budget
from geometry_server.config import GoalSpec, PredicateConfig
from geometry_server.excerpt import excerpt, listing
from geometry_server.facts import strip_reserved
from geometry_server.robots import IkOptions
from geometry_server.transforms import from_xyz_rpy, invert
from geometry_server.world import World, anchor_pose, half_height_m

__all__ = ["QueryError", "Task", "SmpGoal", "SmpResult", "parse_task", "smp_poses", "smp_goals", "IkCache"]

log = logging.getLogger(__name__)


class QueryError(GeobdiError):
    """A bad query: unknown predicate, wrong arity, unknown object, an argument of the wrong kind."""


@dataclass(frozen=True, slots=True)
class Task:
    """A ground instance p(o1..on) of a geometric predicate, with its arguments sorted by role."""

    pred: PredicateConfig
    args: tuple[str, ...]
    arm: str
    target: str
    gripper: str | None = None
    held: str | None = None

    @property
    def obs_args(self) -> list[str]:
        """The arguments as obs facts name them: without `curr` and `null` (paper: obsAll(k2, canMov, k1, t1))."""
        return strip_reserved(self.args)

    @property
    def bindings(self) -> dict[str, str]:
        return dict(zip(self.pred.params, self.args))

    def __str__(self) -> str:
        return f"{self.pred.name}({','.join(self.args)})"


@dataclass(frozen=True, slots=True)
class SmpGoal:
    """One goal of SMP: the tool0 pose (None for a named joint pose), the joint goal, and where it came from."""

    tool0: np.ndarray | None
    q: np.ndarray
    label: str


@dataclass(frozen=True, slots=True)
class SmpResult:
    """SMP(c, p, o..) as joint goals; `poses` counts the Cartesian goal poses, `unreachable` those without IK."""

    goals: tuple[SmpGoal, ...]
    poses: int
    unreachable: int
    ik_ms: float


def parse_task(world: World, pred_name: str, args: Sequence[str]) -> Task:
    """Check a query p(o1..on) against the config and the world; a QueryError says exactly what is wrong."""
    preds = world.config.predicates
    pred = preds.get(pred_name)
    if pred is None:
        known = ", ".join(p.signature for p in preds.values())
        raise QueryError(f"unknown predicate {excerpt(pred_name)} (known: {known})")
    args = [str(a) for a in args]
    # INT(canMov, k1, curr, t1, null): trailing nulls pad to the largest arity (paper §3).
    while len(args) > pred.arity and args[-1] == "null":
        args.pop()
    if len(args) != pred.arity:
        raise QueryError(f"{pred.signature} takes {pred.arity} arguments ({', '.join(pred.params)}), got {len(args)}: {excerpt(args)}")
    for i, (param, value) in enumerate(zip(pred.params, args)):
        where = f"{pred.name} argument {i + 1} ({param})"
        if param == "curr":
            if value != "curr":
                raise QueryError(f"{where} must be 'curr' (only the current pose can be the start), got {excerpt(value)}")
            continue
        if value == "curr":
            raise QueryError(f"{where}: 'curr' stands for the current pose and only fits the curr parameter")
    arm = args[pred.arm_index]
    if arm not in world.arms:
        raise QueryError(f"{pred.name} argument {pred.arm_index + 1} ({pred.params[pred.arm_index]}) must be an arm "
                         f"({', '.join(world.arms)}), got {excerpt(arm)}")
    target = args[pred.target_index]
    is_pose = target in world.config.arms[arm].poses_rad
    if not is_pose and target not in world.symbols():
        raise QueryError(f"unknown object {excerpt(target)} in {pred.name} argument {pred.target_index + 1} "
                         f"(known: {listing(world.symbols())}; poses of {arm}: {listing(world.config.arms[arm].poses_rad)})")
    if target in world.arms:
        raise QueryError(f"{pred.name} argument {pred.target_index + 1}: the target {excerpt(target)} is an arm")
    gripper = held = None
    if pred.gripper_index is not None:
        gripper = args[pred.gripper_index]
        if gripper == "null":  # an unused parameter: whatever the arm holds now
            tool = world.tool_of(arm)
            gripper = world.bodies[tool].symbol if tool else None
        elif gripper not in world.symbols():
            raise QueryError(f"unknown object {excerpt(gripper)} in {pred.name} argument {pred.gripper_index + 1}")
        elif world.class_of(gripper) != "gripper":
            raise QueryError(f"{pred.name} argument {pred.gripper_index + 1} must be a gripper, {excerpt(gripper)} is a {world.class_of(gripper)}")
    if pred.held_index is not None:
        held = args[pred.held_index]
        if held not in world.symbols():
            raise QueryError(f"unknown object {excerpt(held)} in {pred.name} argument {pred.held_index + 1}")
        if held in world.arms or not world.main_body(held).movable:
            raise QueryError(f"{pred.name} argument {pred.held_index + 1}: {excerpt(held)} cannot be held (not movable)")
    for i, value in enumerate(args):
        if i in (pred.arm_index, pred.target_index, pred.gripper_index, pred.held_index) or value in ("curr", "null"):
            continue
        if value not in world.symbols():
            raise QueryError(f"unknown object {excerpt(value)} in {pred.name} argument {i + 1}")
    task = Task(pred, tuple(args), arm, target, gripper, held)
    if not is_pose and not _matching_goals(world, task):
        body = world.main_body(target)
        # A false `unreachable` would claim a geometric fact; the config simply has no goal for this target.
        raise QueryError(f"{pred.name} declares no goals for {target} (class {body.cls}"
                         + (f", type {body.type_name})" if body.type_name else ")"))
    return task


def _matching_goals(world: World, task: Task) -> list[GoalSpec]:
    body = world.main_body(task.target)
    scored = [(g.specificity(task.target, body.type_name, body.cls), g) for g in task.pred.goals]
    best = max((s for s, _ in scored), default=0)
    return [g for s, g in scored if s == best and s > 0]


def smp_poses(world: World, task: Task) -> list[tuple[np.ndarray, str]]:
    """The Cartesian goals of SMP: tool0 poses in the world, placed at the target's current pose."""
    goals = _matching_goals(world, task)
    body = world.main_body(task.target)
    anchor = anchor_pose(world.pose_of(body.name), body.shape, goals[0].anchor) if goals else None
    out: list[tuple[np.ndarray, str]] = []
    for g in goals:
        a = anchor_pose(world.pose_of(body.name), body.shape, g.anchor) if g.anchor != goals[0].anchor else anchor
        assert a is not None
        for pi, rel in enumerate(g.poses):
            for yaw in g.yaws_rad:
                pose = a @ from_xyz_rpy((0, 0, 0), (0, 0, yaw)) @ rel
                label = f"{g.key_path} pose {pi} yaw {np.degrees(yaw):.0f}"
                tool0 = _to_tool0(world, task, g, pose)
                if tool0 is not None:
                    out.append((tool0, label))
    return out


def _to_tool0(world: World, task: Task, g: GoalSpec, pose: np.ndarray) -> np.ndarray | None:
    if g.frame == "tool0":
        return pose
    if g.frame == "tcp":
        assert task.gripper is not None
        gr = world.main_body(task.gripper)
        spec = world.config.catalog.types.get(gr.type_name or "")
        if spec is None or spec.tcp_pose is None:
            return None
        return pose @ invert(spec.tcp_pose)
    # held: `pose` is where the held object's bottom centre goes; the grip fixes tool0 relative to it
    assert task.held is not None
    held = world.main_body(task.held)
    arm = task.arm
    tool_now = world.arms[arm].tool_pose(world.arm_q(arm))
    grip = invert(tool_now) @ world.pose_of(held.name)  # held object in tool0
    centre = pose.copy()
    centre[:3, 3] = pose[:3, 3] + pose[:3, :3] @ np.array([0.0, 0.0, half_height_m(held.shape)])
    return centre @ invert(grip)


class IkCache:
    """IK solutions per (arm, goal pose, seed pose, tag): SMP goals repeat (the same tool in the same slot asked
    from the same pose), so INT does not pay IK again. IK results depend on the seed pose (the arm's current
    pose) and on the random generator (`tag`: the request's seed, see service.request_seed), so both are in
    the key: a cached answer is exactly what a fresh search would return. Bounded, FIFO, thread-safe."""

    def __init__(self, max_entries: int = 4096) -> None:
        self._d: dict[tuple, list[np.ndarray]] = {}
        self._max = max_entries
        self._lock = threading.Lock()

    @staticmethod
    def key(arm: str, pose: np.ndarray, seed: np.ndarray | None = None, tag: object = None) -> tuple:
        s = () if seed is None else tuple(np.round(np.asarray(seed, dtype=float), 9).tolist())
        return (arm, *np.round(pose[:3, :].ravel(), 6).tolist(), *s, tag)

    def get(self, arm: str, pose: np.ndarray, seed: np.ndarray | None = None, tag: object = None) -> list[np.ndarray] | None:
        with self._lock:
            return self._d.get(self.key(arm, pose, seed, tag))

    def put(self, arm: str, pose: np.ndarray, sols: list[np.ndarray], seed: np.ndarray | None = None, tag: object = None) -> None:
        with self._lock:
            if len(self._d) >= self._max:
                self._d.pop(next(iter(self._d)))
            self._d[self.key(arm, pose, seed, tag)] = sols

    def clear(self) -> None:
        with self._lock:
            self._d.clear()


def smp_goals(world: World, task: Task, rng: np.random.Generator, cache: IkCache | None = None, cache_tag: object = None,
              budget: Budget | None = None) -> SmpResult:
    """SMP(c_I, p, o..): joint goals (IK from the current pose, with restarts), nearest the current pose first.
    `budget` is checked between IK attempts (BudgetExceeded / Cancelled)."""
    import time

    t0 = time.perf_counter()
    arm = world.arms[task.arm]
    q0 = world.arm_q(task.arm)
    named = world.config.arms[task.arm].poses_rad.get(task.target)
    if named is not None:
        return SmpResult((SmpGoal(None, np.array(named), f"pose {task.target}"),), 1, 0, 0.0)
    poses = smp_poses(world, task)
    r = world.config.reasoning
    options = IkOptions(max_restarts=r.ik_restarts)
    goals: list[SmpGoal] = []
    unreachable = 0
    for pose, label in poses:
        sols = cache.get(task.arm, pose, q0, cache_tag) if cache is not None else None
        if sols is None:
            sols = arm.ik_solutions(pose, q0, rng, max_solutions=r.ik_solutions_per_goal, options=options, budget=budget)
            if cache is not None:
                cache.put(task.arm, pose, sols, q0, cache_tag)
        if not sols:
            unreachable += 1
        for i, q in enumerate(sols):
            if goals and float(np.min(np.max(np.abs(np.asarray([g.q for g in goals]) - q), axis=1))) < 1e-3:
                continue  # the same joint goal from another pose (e.g. a symmetric yaw)
            goals.append(SmpGoal(pose, q, f"{label} ik {i}"))
    goals.sort(key=lambda g: float(np.max(np.abs(g.q - q0))))
    return SmpResult(tuple(goals), len(poses), unreachable, (time.perf_counter() - t0) * 1e3)
