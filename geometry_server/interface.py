"""INT (paper §3): plan from the current pose to a goal of SMP; true with SOL, or false with FCT (obsSome/obsAll/unreachable)."""

from __future__ import annotations

import copy
import logging
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from geometry_server.budget import UNLIMITED, Budget, BudgetExceeded
from geometry_server.config import PlannerSettings
from geometry_server.facts import literal, split_annotation, substitute
from geometry_server.motion import DenseSteps, SweptVolume, dense_steps
from geometry_server.planner import PlannerOptions, PlanResult, Trajectory, plan_motion, time_parameterise
from geometry_server.smp import IkCache, QueryError, SmpGoal, Task, smp_goals
from geometry_server.world import World

__all__ = ["IntResult", "GoalCheck", "Interface", "EXACT", "BOUNDED", "MOVING"]

log = logging.getLogger(__name__)

EXACT = "exact"
"""obsAll annotation: every goal pose of SMP collides with the obstacle."""
BOUNDED = "bounded"
"""obsAll annotation: no plan with the obstacle present within the budget, one without it."""
MOVING = "moving"
"""obsAll annotation: the obstacle is an arm whose motion in flight is in the way (its reservation): the start
pose, every goal or every plan found meets it. Transient: act waits for that motion to end and plans again."""

_CLEARANCE_SLACK_M = 1e-4  # a reduced clearance sits this far inside the start's (goal's) own distance


@dataclass(frozen=True, slots=True)
class GoalCheck:
    """Why one joint goal is (in)valid: candidate obstacles (symbols), static bodies, self-collision, the target."""

    goal: SmpGoal
    blockers: frozenset[str]
    static: tuple[str, ...]
    self_collision: bool
    hits_target: bool

    @property
    def free(self) -> bool:
        return not self.blockers and not self.static and not self.self_collision and not self.hits_target

    def free_without(self, o: str) -> bool:
        """Collision-free once obstacle o is removed (and only o was in the way)."""
        return self.blockers == frozenset((o,)) and not self.static and not self.self_collision and not self.hits_target


@dataclass(frozen=True, slots=True)
class IntResult:
    """INT(p, o..): `ok` with SOL (`path`, `trajectory`), or not ok with FCT (`facts`) and a reason."""

    ok: bool
    task: Task
    facts: tuple[str, ...]
    path: tuple[np.ndarray, ...] = ()
    trajectory: Trajectory | None = None
    reason: str = ""
    planning_ms: float = 0.0
    details: dict = field(default_factory=dict)

    @property
    def transient(self) -> bool:
        """False because of a motion in flight (an obsAll(..)[moving] fact): the answer may change when it ends."""
        return not self.ok and any(split_annotation(f)[1] == MOVING for f in self.facts)

    @property
    def phi(self) -> tuple[str, ...]:
        """Φ⊤ (on true) or Φ⊥ (on false) of the predicate, ground with the query's constants (paper §4). None
        for a transient false: another arm's motion in flight says nothing lasting about the predicate."""
        if self.transient:
            return ()
        templates = self.task.pred.phi_true if self.ok else self.task.pred.phi_false
        return tuple(substitute(t, self.task.bindings) for t in templates)


class Interface:
    """The intermediate layer. evaluate() reads the world it is bound to without locking: callers either hold
    world.lock for the whole call or (the service) bind it to a private snapshot with `bound()`."""

    def __init__(
        self,
        world: World,
        planner: PlannerSettings,
        rng: np.random.Generator,
        reservations: Callable[[], Sequence[SweptVolume]] = lambda: (),
        obs_plan_time_s: float | None = None,
    ) -> None:
        self.world = world
        self.rng = rng
        self.options = PlannerOptions(
            planner=planner.planner,
            max_planning_time_s=planner.max_planning_time_s,
            max_simplify_time_s=planner.max_simplify_time_s,
            resolution_rad=planner.resolution_rad,
            seed=planner.seed,
        )
        budget = world.config.reasoning.obs_plan_time_s if obs_plan_time_s is None else obs_plan_time_s
        self.obs_options = PlannerOptions(
            planner=planner.planner,
            max_planning_time_s=budget,
            max_simplify_time_s=0.0,  # the explanation needs existence, not a pretty path
            resolution_rad=planner.resolution_rad,
            seed=planner.seed,
        )
        self.reservations = reservations
        self.ik_cache = IkCache()
        self.cache_tag: object = None  # which random stream IK drew from (bound(): the request's seed)
        self._steps: dict[str, tuple[int, DenseSteps]] = {}
        self._rest: dict[str, tuple[int, SweptVolume]] = {}  # arm -> (world.version, its volume at rest)
        self.clearance: dict[str, float] = {}  # arm at rest -> the (smaller) clearance this task keeps from it
        self.budget: Budget = UNLIMITED

    def bound(
        self,
        world: World,
        *,
        rng: np.random.Generator,
        seed: int,
        reservations: Sequence[SweptVolume],
        budget: Budget = UNLIMITED,
    ) -> Interface:
        """The same layer (options, IK cache) over another world (a snapshot), with its own random generator
        and OMPL seed, a fixed list of reservations and the request's time budget: one per request, so answers
        do not depend on history."""
        other = copy.copy(self)
        other.world = world
        other.rng = rng
        other.cache_tag = seed
        other.options = replace(self.options, seed=seed)
        other.obs_options = replace(self.obs_options, seed=seed)
        res = list(reservations)
        other.reservations = lambda: res
        other._steps = {}
        other._rest = {}
        other.clearance = {}
        other.budget = budget
        return other

    # ---- the reservations of the other arms' motions in flight (geometry_server.motion) --------------
    def moving(self) -> set[str]:
        """The arms with a motion in flight (a reservation)."""
        return {sv.arm for sv in self.reservations()}

    def volumes(self, arm: str, ignore: frozenset[str] = frozenset()) -> list[SweptVolume]:
        """What `arm` keeps its clearance from: each other arm's reservation when it moves, else the arm as it
        stands (at `clearance[b]` when the task starts or must end closer than the margin); not those in `ignore`."""
        reserved = {sv.arm: sv for sv in self.reservations()}
        out = []
        for b in self.world.arms:
            if b == arm or b in ignore:
                continue
            if b in reserved:
                out.append(reserved[b])
                continue
            rest = self.at_rest(b)
            c = self.clearance.get(b)
            out.append(rest if c is None else rest.with_security(c))
        return out

    def at_rest(self, arm: str) -> SweptVolume:
        """The volume of `arm` where it stands (cached until the world changes)."""
        cached = self._rest.get(arm)
        if cached is None or cached[0] != self.world.version:
            cached = self._rest[arm] = (self.world.version, SweptVolume.at_rest(self.world, arm, self.world.config.motion.swept_margin_m))
        return cached[1]

    def clearances(self, task: Task, goals: Sequence[SmpGoal]) -> dict[str, float]:
        """The clearance the task keeps from each arm at rest: the full one (swept_margin_m + δ), unless the
        arm starts closer than that, or every usable goal is closer (two arms over neighbouring rack slots):
        then as close as it starts or as its farthest usable goal, whichever is less. So a motion never
        brings the arm closer to a resting one than the margin, or than it is at its start or goal."""
        w, arm = self.world, task.arm
        moving = self.moving()
        out: dict[str, float] = {}
        for b in w.arms:
            if b == arm or b in moving:
                continue
            rest = self.at_rest(b)
            full = rest.security_m

            def gap(q: np.ndarray) -> float:
                return w.scene.distance_to(arm, q, rest) if w.scene.volumes_met(arm, q, [rest]) else full

            limit = min(full, gap(w.arm_q(arm)))
            usable = [g.q for g in goals if w.scene.is_valid(arm, g.q)]
            best = 0.0 if usable else full
            for q in usable:
                best = max(best, gap(q))
                if best >= full:
                    break
            limit = min(limit, best)
            if limit < full:
                out[b] = max(0.0, limit - _CLEARANCE_SLACK_M)
        return out

    def dense_steps(self, arm: str) -> DenseSteps:
        """How finely a path of `arm` is checked against the other arms' volumes (motion.dense_steps)."""
        cached = self._steps.get(arm)
        if cached is None or cached[0] != self.world.version:
            fine = self.options.resolution_rad / self.options.verify_factor
            cached = self._steps[arm] = (self.world.version, dense_steps(self.world, arm, fine))
        return cached[1]

    def path_check(self, arm: str, ignore: frozenset[str] = frozenset()) -> Callable[[Sequence[np.ndarray]], bool]:
        """path -> every state at the planner's dense resolution (resolution / verify_factor) is valid with
        the objects in `ignore` absent, and the path keeps out of the other arms' volumes at dense_steps: one
        coarse-to-fine pass (collision.CollisionScene.path_clear), planner.plan_motion's `recheck`."""
        volumes = self.volumes(arm, ignore)
        steps, scene, budget = self.dense_steps(arm), self.world.scene, self.budget
        valid = self.validity(arm, ignore, volumes=False)
        fine = self.options.resolution_rad / self.options.verify_factor
        return lambda path: scene.path_clear(arm, path, volumes, steps, is_valid=valid, resolution_rad=fine,
                                             budget=budget)

    # ---- validity with an obstacle "removed" ---------------------------------------------------------
    def validity(self, arm: str, ignore: frozenset[str] = frozenset(), *, volumes: bool = True) -> Callable[[np.ndarray], bool]:
        """q -> valid for `arm`, with the objects in `ignore` (symbols) treated as absent: clear of the cell and,
        with `volumes`, of the other arms' volumes (path_check checks those at its own density)."""
        w = self.world
        bodies: set[str] = set()
        for o in ignore:
            bodies.update([o] if o in w.arms else w.bodies_of(o))
        return w.scene.validity_fn(arm, frozenset(bodies), clear=self.volumes(arm, ignore) if volumes else ())

    def candidates(self, task: Task) -> set[str]:
        """Objects that may be named as obstructions: other arms (with what they carry) and free movable objects."""
        w = self.world
        out = {a for a in w.arms if a != task.arm}
        for s in w.movable_symbols():
            if w.carrier_arm(w.main_body(s).name) is None and s != task.target:
                out.add(s)
        return out

    def check_goal(self, task: Task, goal: SmpGoal, candidates: set[str]) -> GoalCheck:
        w = self.world
        volumes = self.volumes(task.arm)
        met = w.scene.volumes_met(task.arm, goal.q, volumes) if volumes else []
        moving = frozenset(volumes[i].arm for i in met)  # within another arm's reservation: that arm is in the way
        if w.scene.is_valid(task.arm, goal.q):
            return GoalCheck(goal, moving, (), False, False)  # the common case: no need for the pair list
        mine = set(w.scene.arm_bodies(task.arm))
        blockers: set[str] = set()
        static: list[str] = []
        self_hit = hits_target = False
        for a, b in w.scene.colliding_pairs(task.arm, goal.q):
            if a in mine and b in mine:
                self_hit = True
                continue
            other = b if a in mine else a
            # A body another arm carries moves with that arm: the arm is the obstacle to name (and move).
            carrier = w.carrier_arm(other) if other in w.bodies else None
            sym = carrier if carrier is not None else w.symbol_of(other)
            if sym is not None and sym == task.target:
                hits_target = True
            elif sym is not None and sym in candidates:
                blockers.add(sym)
            else:
                static.append(other)
        blockers.update(moving)
        return GoalCheck(goal, frozenset(blockers), tuple(sorted(set(static))), self_hit, hits_target)

    def _plan(self, task: Task, goals: Sequence[np.ndarray], ignore: frozenset[str], options: PlannerOptions) -> PlanResult:
        arm = self.world.arms[task.arm]
        return plan_motion(self.validity(task.arm, ignore), self.world.arm_q(task.arm), list(goals), arm.lower, arm.upper,
                           options, budget=self.budget, recheck=self.path_check(task.arm, ignore))

    # ---- INT --------------------------------------------------------------------------------------
    def evaluate(self, task: Task) -> IntResult:
        """INT(p, o1..on) on the world as it is now."""
        t0 = time.perf_counter()
        w = self.world
        details: dict = {}
        self.clearance = {}

        def done(ok: bool, facts: list[str], reason: str, plan: PlanResult | None = None) -> IntResult:
            details["total_ms"] = (time.perf_counter() - t0) * 1e3
            traj = None
            path: tuple[np.ndarray, ...] = ()
            if ok and plan is not None:
                path = plan.path
                traj = time_parameterise(path, w.arms[task.arm].vmax_rad_s)
            return IntResult(ok, task, tuple(dict.fromkeys(facts)), path, traj, reason, details["total_ms"], details)

        # Preconditions that are facts of the world, not of geometry.
        if task.gripper is not None:
            tool = w.tool_of(task.arm)
            held = w.bodies[tool].symbol if tool else None
            if held != task.gripper:
                return done(False, [literal("att", task.arm, task.gripper, negated=True)],
                            f"{task.gripper} is not locked on {task.arm} ({task.arm} holds {held or 'nothing'})")
        if task.held is not None:
            body = w.main_body(task.held).name
            if w.carrier_arm(body) != task.arm:
                return done(False, [literal("holding", task.arm, task.held, negated=True)], f"{task.arm} does not hold {task.held}")

        q0 = w.arm_q(task.arm)
        smp = smp_goals(w, task, self.rng, self.ik_cache, cache_tag=self.cache_tag, budget=self.budget)
        details.update(ik_ms=smp.ik_ms, goal_poses=smp.poses, goals=len(smp.goals), unreachable_poses=smp.unreachable)
        if smp.poses == 0:
            # Not a geometric fact: the config gives SMP nothing to aim at (unreachable would be false).
            raise QueryError(f"{task.pred.name} declares no goals for {task.target} ({_describe_target(w, task)})")
        if not smp.goals:
            return done(False, [literal("unreachable", task.pred.name, *task.obs_args)],
                        f"no IK solution for any of the {smp.poses} goal pose(s) of {task}")
        self.clearance = self.clearances(task, smp.goals)
        if self.clearance:
            details["clearance_m"] = dict(self.clearance)
        cands = self.candidates(task)
        checks = [self.check_goal(task, g, cands) for g in smp.goals]
        free = [c.goal.q for c in checks if c.free]
        details["free_goals"] = len(free)
        start_ok = self.validity(task.arm)(q0)
        if not start_ok:
            facts, reason = self._blocked_start(task, q0)
            return done(False, facts, reason)

        plan: PlanResult | None = None
        if free:
            plan = self._plan(task, free, frozenset(), self.options)
            details.update(plan_ms=plan.planning_ms, plan_status=str(plan.status), checks=plan.checks)
            if plan.ok:
                facts = [self._obs_some(task, o) for o in sorted(cands) if any(c.free_without(o) for c in checks)]
                return done(True, facts, plan.reason, plan)

        # No plan: explain. Obstacles named by the goals first, then the other arms (they may block the way).
        t_explain = time.perf_counter()
        facts: list[str] = []
        tried: list[str] = []
        named = sorted({o for c in checks for o in c.blockers if any(c2.free_without(o) for c2 in checks)})
        on_line = [o for o in self._line_blockers(task, free, cands) if o not in named] if free else []
        others = sorted(a for a in cands if a in w.arms and a not in named and a not in on_line) if free else []
        details["explain_candidates"] = named + on_line + others
        cut = False
        for o in named + on_line + others:
            goals_o = free + [c.goal.q for c in checks if c.free_without(o)]
            try:
                res = self._plan(task, goals_o, frozenset((o,)), self.obs_options)
            except BudgetExceeded:
                cut = True  # a false answer with the explanations found so far beats no answer
                break
            tried.append(o)
            if not res.ok:
                continue
            if self._path_valid_with_all(task, res.path):
                # The plan found ignoring o does not touch o: it is a plan, the first search just ran out of time.
                details["rescued_by"] = o
                return done(True, [], f"found while explaining ({res.reason})", res)
            exact = all(o in c.blockers for c in checks)
            facts.append(self._obs_some(task, o))
            kind = MOVING if o in self.moving() else EXACT if exact else BOUNDED
            facts.append(literal("obsAll", o, task.pred.name, *task.obs_args, annotation=kind))
        details.update(explain_ms=(time.perf_counter() - t_explain) * 1e3, explained=tried)
        reason = self._reason(task, checks, plan, facts)
        if cut:
            untried = [o for o in named + on_line + others if o not in tried]
            reason += (f"; explanation stopped at the request's time budget of {self.budget.seconds:g} s "
                       f"({', '.join(untried)} not tried)")
        return done(False, facts, reason)

    def _blocked_start(self, task: Task, q0: np.ndarray) -> tuple[list[str], str]:
        """Why the arm cannot start where it stands: the reservation of another arm's motion in flight (a fact
        naming that arm), a collision (the pairs), or both."""
        w = self.world
        volumes = self.volumes(task.arm)
        met = [volumes[i] for i in w.scene.volumes_met(task.arm, q0, volumes)] if volumes else []
        facts: list[str] = []
        parts: list[str] = []
        for sv in met:
            if not sv.moving:  # clearances() keeps the start's own distance: only rounding can land here
                parts.append(f"{task.arm} stands {sv.security_m * 100:.1f} cm or closer to {sv.arm}")
                continue
            facts.append(literal("obsAll", sv.arm, task.pred.name, *task.obs_args, annotation=MOVING))
            parts.append(f"{task.arm} stands within the reservation of {sv.arm}'s motion in flight (its swept volume "
                         f"+ {sv.security_m * 100:.1f} cm): it can start when that motion has ended")
        pairs = w.scene.colliding_pairs(task.arm, q0)
        if pairs:
            shown = ", ".join(f"{a}/{b}" for a, b in pairs[:4]) + (f" and {len(pairs) - 4} more" if len(pairs) > 4 else "")
            parts.append(f"{task.arm} is in collision where it stands: {shown}")
        if not parts:  # the validity check and the diagnosis disagree: say so rather than print nothing
            parts.append(f"{task.arm}'s current pose fails the validity check")
        return facts, "; ".join(parts)

    def _line_blockers(self, task: Task, free: Sequence[np.ndarray], cands: set[str], steps: int = 24) -> list[str]:
        """Candidate obstacles met on the straight joint-space lines to the free goals (the plan a planner
        ignoring every obstacle would return first): cheap suspects for paths, not only goals."""
        w = self.world
        q0 = w.arm_q(task.arm)
        mine = set(w.scene.arm_bodies(task.arm))
        found: dict[str, None] = {}
        for g in free[:4]:
            for i in range(1, steps):
                q = q0 + (g - q0) * (i / steps)
                for a, b in w.scene.colliding_pairs(task.arm, q):
                    other = b if a in mine else a
                    if other in mine:
                        continue
                    carrier = w.carrier_arm(other) if other in w.bodies else None
                    sym = carrier if carrier is not None else w.symbol_of(other)
                    if sym in cands:
                        found.setdefault(sym)
        return list(found)

    def _obs_some(self, task: Task, o: str) -> str:
        return literal("obsSome", o, task.pred.name, *task.obs_args)

    def _path_valid_with_all(self, task: Task, path: Sequence[np.ndarray]) -> bool:
        return self.path_check(task.arm)(path)

    def _reason(self, task: Task, checks: Sequence[GoalCheck], plan: PlanResult | None, facts: list[str]) -> str:
        n = len(checks)
        parts = []
        static = sorted({s for c in checks for s in c.static})
        n_static = sum(1 for c in checks if c.static)
        if n_static:
            parts.append(f"{n_static} of {n} goals collide with the static world ({', '.join(static[:5])})")
        n_self = sum(1 for c in checks if c.self_collision)
        if n_self:
            parts.append(f"{n_self} of {n} goals put {task.arm} in self-collision")
        n_target = sum(1 for c in checks if c.hits_target)
        if n_target:
            parts.append(f"{n_target} of {n} goals collide with the target {task.target}")
        blockers = sorted({o for c in checks for o in c.blockers})
        if blockers:
            parts.append(f"goals blocked by {', '.join(blockers)}")
        moving = sorted({split_annotation(f)[0].split("(", 1)[1].split(",", 1)[0] for f in facts
                         if split_annotation(f)[1] == MOVING})
        if moving:
            parts.append(f"in the way of the motion in flight of {', '.join(moving)} (its swept volume + clearance): "
                         "ask again when it has ended")
        if plan is not None and not plan.ok:
            parts.append(f"planner: {plan.status}: {plan.reason}")
        if not facts and not parts:
            parts.append("no plan found")
        return "; ".join(parts)


def _describe_target(world: World, task: Task) -> str:
    body = world.main_body(task.target)
    what = f"class {body.cls}" + (f", type {body.type_name}" if body.type_name else "")
    if task.gripper is not None and any(g.frame == "tcp" for g in task.pred.goals):
        gr = world.main_body(task.gripper)
        spec = world.config.catalog.types.get(gr.type_name or "")
        if spec is None or spec.tcp_pose is None:
            what += f"; gripper {task.gripper} has no tcp pose"
    return what
