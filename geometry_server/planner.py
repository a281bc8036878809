"""Joint-space motion planning with OMPL (RRTConnect by default) and time-parameterisation by velocity limits.

API (contract: /work/notes/geometry-interface.md):
    PlannerOptions(planner, max_planning_time_s, simplify, max_simplify_time_s, resolution_rad, seed,
                   interpolate_max_step_rad, range_rad, try_direct, verify_factor, max_verify_retries)
    PlanStatus: SOLVED, TIMEOUT, INVALID_START, NO_VALID_GOAL, UNVERIFIED
    PlanResult(status, path, planning_ms, reason, checks, goal_index)   .ok
    plan_motion(is_valid, start, goals, lower, upper, options, verify, budget, recheck) -> PlanResult   (raises only when
                   the budget runs out: budget.BudgetExceeded / Cancelled)
    path_valid(is_valid, path, resolution_rad) -> bool      coarse_to_fine(counts): the order it checks states in
    Trajectory(waypoints, times_s)   .at(t_s), .duration_s
    time_parameterise(path, vmax_rad_s, speed_factor) -> Trajectory

Why the pieces are there:
  * several goals at once: OMPL GoalStates holds every valid IK solution, so RRTConnect grows toward
    whichever is easiest instead of us planning to each in turn;
  * `ss.haveExactSolutionPath()`: solve()'s status is truthy for an APPROXIMATE path after a time-out;
  * simplification is capped: OMPL's reduceVertices (a bounded number of shortcut attempts) by default;
    the full simplifier, unbounded, costs 5-10x the planning time (NOTES-apis.md), so it is opt-in with
    its own budget (`simplify="full"`, `max_simplify_time_s`);
  * a straight-line check first (`try_direct`): short moves between free poses need no tree at all
    (a start -> home -> goal "via" move was tried as well: no clear gain in the benchmark cell, left out);
  * after simplification the path is re-checked at resolution/verify_factor, and re-planned at a finer
    resolution if a segment grazes an obstacle between two checked states, so what comes back is
    collision-free at 4x the planning resolution (tests re-check that with python-fcl).

Reproducibility: OMPL's RNGs take their seeds from one process-wide seed generator; plan_motion re-seeds
it (ompl.util.RNG.setSeed) and creates every object that owns an RNG under one lock (_seeded_setup), so a
call with the same inputs and seed returns the same path, also while other threads plan (each with its own
validity function over its own CollisionScene, scene.clone()): solving runs outside the lock. All OMPL
objects live inside plan_motion (none in module globals), which keeps nanobind's "leaked instances"
warning away at exit. The OMPL solve runs in slices of budget.SLICE_S, so a request's budget (and the
server's stop) is looked at while it plans.
"""

from __future__ import annotations

import bisect
import functools
import itertools
import logging
import math
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from enum import StrEnum

import numpy as np

from bus.errors import GeobdiError
from geometry_server.budget import SLICE_S, Budget

__all__ = [
    "PlannerOptions",
    "PlanStatus",
    "PlanResult",
    "Trajectory",
    "PlannerError",
    "plan_motion",
    "path_valid",
    "time_parameterise",
    "interpolate_path",
    "coarse_to_fine",
    "bisection_order",
]

log = logging.getLogger(__name__)

_SEED_LOCK = threading.Lock()  # OMPL's seed generator is process-wide: see _seeded_setup
_PLANNERS = ("RRTConnect", "RRT", "RRTstar", "PRM", "KPIECE1", "BKPIECE1", "LBKPIECE1", "BITstar", "AORRTC")


class PlannerError(GeobdiError):
    """The planner was asked for something that cannot be planned at all (bad options, wrong dimensions)."""

    def __init__(self, problem: str) -> None:
        self.problem = problem
        super().__init__(f"planner: {problem}")


@dataclass(frozen=True, slots=True)
class PlannerOptions:
    """Options of one plan_motion call; units in the names."""

    planner: str = "RRTConnect"  # any name in ompl.geometric, e.g. RRT, PRM, KPIECE1
    max_planning_time_s: float = 1.0
    simplify: str = "reduce"  # "reduce" (bounded vertex shortcutting), "full" (OMPL simplify), "none"
    max_simplify_time_s: float = 0.05  # budget of "full"; 0 turns simplification off in every mode
    resolution_rad: float = 0.02  # max joint step between two validity checks along a motion
    seed: int = 0
    interpolate_max_step_rad: float = 0.05  # max joint step between two returned waypoints
    # RRT-family extension length; 0 = OMPL's default, 20% of the extent (~3.2 rad for the KR6, whose a6
    # spans 12.2 rad). Measured on 14 hard moves of the benchmark cell: p50 77 ms at OMPL's default,
    # 29 / 26 / 25 / 29 ms at 0.75 / 1.0 / 1.5 / 2.0 rad: long edges mostly end in collision.
    range_rad: float = 1.0
    try_direct: bool = True  # check the straight line to each goal before growing trees
    verify_factor: int = 4  # re-check the final path at resolution_rad / verify_factor
    max_verify_retries: int = 2  # re-plans at half the resolution when the dense re-check fails

    def __post_init__(self) -> None:
        if self.planner not in _PLANNERS:
            raise PlannerError(f"unknown planner {self.planner!r}; known: {', '.join(_PLANNERS)}")
        for name in ("max_planning_time_s", "resolution_rad", "interpolate_max_step_rad"):
            if not getattr(self, name) > 0:
                raise PlannerError(f"{name} must be > 0")
        if self.simplify not in ("reduce", "full", "none"):
            raise PlannerError(f"simplify must be 'reduce', 'full' or 'none', not {self.simplify!r}")
        if self.max_simplify_time_s < 0 or self.verify_factor < 1 or self.max_verify_retries < 0:
            raise PlannerError("max_simplify_time_s >= 0, verify_factor >= 1, max_verify_retries >= 0 required")


class PlanStatus(StrEnum):
    """How a planning query ended."""

    SOLVED = "solved"
    """A path from the start to one of the goals, collision-free at resolution_rad / verify_factor."""
    TIMEOUT = "timeout"
    """No exact path within max_planning_time_s (the goals may be unreachable from the start)."""
    INVALID_START = "invalid_start"
    """The start configuration is in collision or outside the joint limits."""
    NO_VALID_GOAL = "no_valid_goal"
    """No goal was given, or every goal is in collision or outside the joint limits."""
    UNVERIFIED = "unverified"
    """Paths were found but each failed the dense re-check, even after re-planning at finer resolution."""


@dataclass(frozen=True, slots=True)
class PlanResult:
    """Outcome of plan_motion. `path` is empty unless SOLVED; `goal_index` is the goal reached (or -1)."""

    status: PlanStatus
    path: tuple[np.ndarray, ...]
    planning_ms: float
    reason: str
    checks: int
    goal_index: int = -1

    @property
    def ok(self) -> bool:
        return self.status is PlanStatus.SOLVED


@dataclass(frozen=True, slots=True)
class Trajectory:
    """Joint waypoints with times (s from the start); between waypoints the motion is linear in joint space."""

    waypoints: tuple[np.ndarray, ...]
    times_s: tuple[float, ...]

    def __post_init__(self) -> None:
        if len(self.waypoints) != len(self.times_s) or not self.waypoints:
            raise PlannerError("a trajectory needs as many times as waypoints, and at least one")
        if any(b < a for a, b in zip(self.times_s, self.times_s[1:])):
            raise PlannerError("trajectory times must not decrease")

    @property
    def duration_s(self) -> float:
        return self.times_s[-1] - self.times_s[0]

    def at(self, t_s: float) -> np.ndarray:
        """Joint vector at time t_s, clamped to the first/last waypoint outside the time range."""
        times = self.times_s
        if t_s <= times[0]:
            return self.waypoints[0].copy()
        if t_s >= times[-1]:
            return self.waypoints[-1].copy()
        k = int(np.searchsorted(times, t_s, side="right")) - 1
        t0, t1 = times[k], times[k + 1]
        u = 0.0 if t1 <= t0 else (t_s - t0) / (t1 - t0)
        return self.waypoints[k] + (self.waypoints[k + 1] - self.waypoints[k]) * u


def time_parameterise(path: Sequence[np.ndarray], vmax_rad_s: np.ndarray, speed_factor: float = 1.0) -> Trajectory:
    """Times at which each waypoint is reached when every segment runs as fast as its slowest joint allows.

    speed_factor scales the velocity limits (0.5 = half speed). Accelerations are not limited: the
    simulated arm changes velocity at waypoints, which is what the dense interpolation makes harmless.
    """
    if not speed_factor > 0:
        raise PlannerError("speed_factor must be > 0")
    vmax = np.asarray(vmax_rad_s, dtype=float) * speed_factor
    wps = tuple(np.array(q, dtype=float) for q in path)
    times = [0.0]
    for q0, q1 in zip(wps, wps[1:]):
        times.append(times[-1] + float(np.max(np.abs(q1 - q0) / vmax)))
    return Trajectory(wps, tuple(times))


def interpolate_path(path: Sequence[np.ndarray], max_step_rad: float) -> tuple[np.ndarray, ...]:
    """Insert states on each segment so that no joint moves more than max_step_rad between waypoints."""
    out = [np.array(path[0], dtype=float)]
    for q0, q1 in zip(path, path[1:]):
        q0, q1 = np.asarray(q0, dtype=float), np.asarray(q1, dtype=float)
        n = max(1, math.ceil(float(np.max(np.abs(q1 - q0))) / max_step_rad - 1e-12))
        out.extend(q0 + (q1 - q0) * (i / n) for i in range(1, n + 1))
    return tuple(out)


def path_valid(is_valid: Callable[[np.ndarray], bool], path: Sequence[np.ndarray], resolution_rad: float,
               budget: Budget | None = None) -> bool:
    """Every state of every segment, at most resolution_rad apart per joint, is valid (start included).
    Checked coarse to fine over the whole path (coarse_to_fine); `budget` every ~64 states (BudgetExceeded /
    Cancelled)."""
    if not is_valid(np.asarray(path[0], dtype=float)):
        return False
    segments = []
    for q0, q1 in zip(path, path[1:]):
        q0, q1 = np.asarray(q0, dtype=float), np.asarray(q1, dtype=float)
        segments.append((q0, q1 - q0, max(1, math.ceil(float(np.max(np.abs(q1 - q0))) / resolution_rad - 1e-12))))
    count = 0
    for level in coarse_to_fine([n for _, _, n in segments]):
        if budget is not None and count >= _BUDGET_EVERY:
            budget.check("checking a path")
            count = 0
        count += len(level)
        for k, i in level:
            q0, dq, n = segments[k]
            if not is_valid(q0 + dq * (i / n)):
                return False
    return True


_BUDGET_EVERY = 64  # states between two looks at the budget (~1-3 ms of checks)


def coarse_to_fine(counts: Sequence[int]) -> Iterator[list[tuple[int, int]]]:
    """Every step i (1..counts[k]) of every segment k of a path, coarse to fine over the whole path: a bisection
    of all its steps taken together (the last one, the middle one, the quarters, ...), in rounds of 1, 2, 4, ...
    steps, as (segment, step) pairs.

    Why: a path that is blocked is usually blocked over a stretch, which this order meets after a handful
    of states, where segment after segment (each midpoint-first) checks every state before the stretch
    (measured: 240-400 states for a straight line into a motion's reservation). A valid path costs the same."""
    total = sum(counts)
    ends = list(itertools.accumulate(counts))
    order = bisection_order(total) if total else ()
    start, size = 0, 1
    while start < total:
        out = []
        for g in order[start:start + size]:
            k = bisect.bisect_left(ends, g)
            out.append((k, g - ends[k] + counts[k]))
        yield out
        start += size
        size *= 2


@functools.lru_cache(maxsize=1024)
def bisection_order(n: int) -> tuple[int, ...]:
    """1..n with n first, then midpoints of ever finer halvings."""
    order, seen, spans = [n], {0, n}, [(0, n)]
    while spans:
        finer = []
        for lo, hi in spans:
            if hi - lo >= 2:
                mid = (lo + hi) // 2
                if mid not in seen:
                    seen.add(mid)
                    order.append(mid)
                finer += [(lo, mid), (mid, hi)]
        spans = finer
    return tuple(order)


def plan_motion(
    is_valid: Callable[[np.ndarray], bool],
    start: np.ndarray,
    goals: Sequence[np.ndarray],
    lower: np.ndarray,
    upper: np.ndarray,
    options: PlannerOptions = PlannerOptions(),
    verify: Callable[[Sequence[np.ndarray]], bool] | None = None,
    budget: Budget | None = None,
    recheck: Callable[[Sequence[np.ndarray]], bool] | None = None,
) -> PlanResult:
    """Plan from `start` to any of `goals` (joint vectors) in the box [lower, upper].

    The path returned is the one verified: every state at resolution_rad / verify_factor per joint is
    valid, and `verify(path)` holds when given (the service: the other arms' volumes, checked at a density
    bounded in metres, geometry_server.collision.CollisionScene.path_clear). `recheck(path)`, when given,
    is that whole test instead (the dense re-check and verify), and must be at least as strict (the service:
    CollisionScene.path_clear with its `is_valid`, which checks the cell at that resolution and the other
    arms' volumes at theirs in one coarse-to-fine pass: checking the volumes in both, or one after the
    other, was most of the cost of a plan beside a motion). `budget` (the request's) caps the
    planning time and is checked between OMPL slices: BudgetExceeded / Cancelled when it runs out."""
    t_start = time.perf_counter()
    lower = np.asarray(lower, dtype=float)
    upper = np.asarray(upper, dtype=float)
    start = np.asarray(start, dtype=float)
    dim = lower.shape[0]
    if upper.shape != (dim,) or start.shape != (dim,):
        raise PlannerError(f"start {start.shape}, lower {lower.shape} and upper {upper.shape} must all be ({dim},)")

    calls = [0]

    def counted(q: np.ndarray) -> bool:
        calls[0] += 1
        return bool(is_valid(q))

    def result(status: PlanStatus, reason: str, path: Sequence[np.ndarray] = (), goal_index: int = -1) -> PlanResult:
        ms = (time.perf_counter() - t_start) * 1e3
        if status is not PlanStatus.SOLVED:
            log.debug("plan_motion: %s: %s", status, reason)
        return PlanResult(status, tuple(path), ms, reason, calls[0], goal_index)

    def accept(path: Sequence[np.ndarray]) -> bool:
        if recheck is not None:
            return recheck(path)
        return path_valid(counted, path, fine, budget) and (verify is None or verify(path))

    def inside(q: np.ndarray) -> bool:
        return bool(np.all(q >= lower - 1e-9) and np.all(q <= upper + 1e-9))

    if not inside(start):
        return result(PlanStatus.INVALID_START, f"start {np.round(start, 4).tolist()} is outside the joint limits")
    start = np.clip(start, lower, upper)
    if not counted(start):
        return result(PlanStatus.INVALID_START, "start configuration is in collision")
    if not goals:
        return result(PlanStatus.NO_VALID_GOAL, "no goal configurations given")

    valid_goals: list[tuple[int, np.ndarray]] = []
    outside = colliding = 0
    for i, g in enumerate(goals):
        g = np.asarray(g, dtype=float)
        if g.shape != (dim,):
            raise PlannerError(f"goal {i} has shape {g.shape}, expected ({dim},)")
        if not inside(g):
            outside += 1
        elif not counted(np.clip(g, lower, upper)):
            colliding += 1
        else:
            valid_goals.append((i, np.clip(g, lower, upper)))
    if not valid_goals:
        return result(PlanStatus.NO_VALID_GOAL, f"all {len(goals)} goal(s) invalid: {colliding} in collision, {outside} outside the joint limits")

    fine = options.resolution_rad / options.verify_factor
    for i, g in valid_goals:
        if float(np.max(np.abs(g - start))) < 1e-9:
            return result(PlanStatus.SOLVED, "already at a goal", (start, g), i)
    if options.try_direct:
        for i, g in sorted(valid_goals, key=lambda ig: float(np.max(np.abs(ig[1] - start)))):
            line = interpolate_path((start, g), options.interpolate_max_step_rad)
            if accept(line):
                return result(PlanStatus.SOLVED, "straight line", line, i)

    resolution = options.resolution_rad
    last_reason = ""
    for attempt in range(options.max_verify_retries + 1):
        remaining_s = options.max_planning_time_s - (time.perf_counter() - t_start)
        if remaining_s <= 0:
            break
        if budget is not None:
            budget.check("motion planning")
        raw, reason = _solve_ompl(counted, start, [g for _, g in valid_goals], lower, upper, options, resolution, remaining_s,
                                  options.seed + attempt, budget)
        if raw is None:
            return result(PlanStatus.TIMEOUT, reason)
        path = interpolate_path(raw, options.interpolate_max_step_rad)
        if accept(path):
            goal_index = min(valid_goals, key=lambda ig: float(np.max(np.abs(ig[1] - raw[-1]))))[0]
            why = f"{options.planner}, {len(raw)} states after simplification" + (f", re-planned {attempt}x at finer resolution" if attempt else "")
            return result(PlanStatus.SOLVED, why, path, goal_index)
        last_reason = f"path failed the re-check at {fine:.4g} rad (planned at {resolution:.4g} rad)"
        log.info("plan_motion: %s; re-planning at half the resolution", last_reason)
        resolution /= 2.0
    if last_reason:
        return result(PlanStatus.UNVERIFIED, last_reason)
    return result(PlanStatus.TIMEOUT, f"no time left of {options.max_planning_time_s} s")


def _solve_ompl(
    is_valid: Callable[[np.ndarray], bool],
    start: np.ndarray,
    goals: list[np.ndarray],
    lower: np.ndarray,
    upper: np.ndarray,
    options: PlannerOptions,
    resolution_rad: float,
    budget_s: float,
    seed: int,
    budget: Budget | None = None,
) -> tuple[list[np.ndarray] | None, str]:
    """One OMPL query; every OMPL object is local, so nothing outlives the call. Solved in slices of at most
    SLICE_S so the request's `budget` is looked at while it runs (RRT-family planners grow their trees on)."""
    import ompl.base as ob
    import ompl.geometric as og
    import ompl.util as ou

    dim = lower.shape[0]
    with _SEED_LOCK:
        ss, si, ps, space = _seeded_setup(ob, og, ou, is_valid, start, goals, lower, upper, options, resolution_rad, seed)
    t0 = time.perf_counter()
    status: object = "no time to solve"
    while True:
        left = budget_s - (time.perf_counter() - t0)
        if budget is not None:
            left = min(left, budget.remaining_s())
        if left <= 0 or ss.haveExactSolutionPath():
            break
        status = ss.solve(min(left, SLICE_S))
        time.sleep(0)  # between slices, a waiting request gets the GIL at once
    if budget is not None and not ss.haveExactSolutionPath():
        budget.check("motion planning")
    if not ss.haveExactSolutionPath():
        ss.clear()
        return None, f"{options.planner} found no exact path within {budget_s * 1e3:.0f} ms ({status})"
    solution = ss.getSolutionPath()
    _simplify(ps, solution, options)
    path = [np.array(s[0:dim], dtype=float) for s in solution.getStates()]
    ss.clear()
    return path, str(status)


def _seeded_setup(ob, og, ou, is_valid, start, goals, lower, upper, options: PlannerOptions, resolution_rad: float, seed: int):
    """Build the OMPL problem with every random generator it will use seeded from `seed` (caller holds _SEED_LOCK).

    OMPL seeds each RNG it creates from one process-wide seed generator, so the objects that own RNGs (the
    path simplifier, the planner's sampler, allocated at the start of its first solve) are created here,
    right after re-seeding; a zero-time solve makes the planner allocate its sampler now. Solving itself then
    runs without the lock, so two arms plan at the same time and each answer still depends on its seed only.
    """
    dim = lower.shape[0]
    # RNG.setSeed logs an error once random numbers have been drawn, yet still re-seeds the generator that
    # seeds every RNG created afterwards — which is what makes each call reproducible. Hush that one line.
    ou.setLogLevel(ou.LogLevel.LOG_NONE)
    ou.RNG.setSeed(int(seed) % 2_147_483_646 + 1)  # OMPL rejects 0
    ou.setLogLevel(ou.LogLevel.LOG_WARN)

    space = ob.RealVectorStateSpace(dim)
    bounds = ob.RealVectorBounds(dim)
    for i in range(dim):
        bounds.setLow(i, float(lower[i]))
        bounds.setHigh(i, float(upper[i]))
    space.setBounds(bounds)
    ss = og.SimpleSetup(space)
    ss.setStateValidityChecker(lambda s: is_valid(np.array(s[0:dim])))
    si = ss.getSpaceInformation()
    # OMPL's resolution is a fraction of the space's extent and its motion check counts segments by the
    # Euclidean distance, so no joint moves more than resolution_rad between two checks.
    si.setStateValidityCheckingResolution(resolution_rad / space.getMaximumExtent())
    st = space.allocState()
    st[0:dim] = [float(v) for v in start]
    ss.setStartState(st)
    gs = ob.GoalStates(si)
    for g in goals:
        x = space.allocState()
        x[0:dim] = [float(v) for v in g]
        gs.addState(x)
    ss.setGoal(gs)
    planner = getattr(og, options.planner)(si)
    if options.range_rad > 0 and hasattr(planner, "setRange"):
        planner.setRange(options.range_rad)
    ss.setPlanner(planner)
    ps = og.PathSimplifier(si)
    ss.setup()
    ss.solve(0.0)
    return ss, si, ps, space


def _simplify(ps, path, options: PlannerOptions) -> None:
    # Measured on a 20-box cell (40 random queries): "reduce" costs ~1 ms and shortens paths by ~20%;
    # OMPL's full simplify() spends its whole budget (and runs at least one full pass when asked to),
    # tripling the p50 for a few % shorter paths, so it is opt-in. partialShortcutPath and
    # ropeShortcutPath after reduceVertices bought 5-15% shorter paths for 10-30% more time: left out.
    if options.max_simplify_time_s <= 0:
        return  # 0 turns simplification off whatever the mode (callers who only need existence)
    if options.simplify == "reduce":
        ps.reduceVertices(path)
    elif options.simplify == "full":
        ps.simplify(path, options.max_simplify_time_s, False)
