"""Geometry-engine benchmark (coal vs python-fcl checks, scaling with obstacles, IK, planning); prints JSON.

Run from the repository root: `python benchmarks/bench_engine.py [--quick]`. Every measuring function is
importable (benchmarks/bench_geometry.py folds these figures in): build_cell, sample_configurations,
measure_checks, measure_fcl_checks, measure_scaling, measure_ik, measure_planning, run.
Times are medians of repeated passes with time.perf_counter; the machine is shared, so read them as
orders of magnitude. Physical floor for comparison (NOTES-apis.md): one fcl box-box test ~0.44 us,
pinocchio FK ~0.5 us.
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import sys
import time
from pathlib import Path

import numpy as np

if __package__ in (None, ""):
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from geometry_server import transforms as tf  # noqa: E402
from geometry_server.collision import CollisionScene, Shape  # noqa: E402
from geometry_server.collision_fcl import FclFastChecker  # noqa: E402
from geometry_server.planner import PlannerOptions, plan_motion  # noqa: E402
from geometry_server.robots import Arm, ArmSpec, IkOptions, load_arm  # noqa: E402

FLOOR = {"box_box_us": 0.44, "fk_us": 0.5, "source": "NOTES-apis.md"}
K2_BASE = tf.from_xyz_rpy([1.6, 0.0, 0.0], [0.0, 0.0, np.pi])
K2_PARKED = np.array([0.0, -1.9, 2.3, 0.0, 0.5, 0.0])
TARGETS = {"checks_per_s": 50_000, "scaling_1000_over_10": 3.0, "planning_p50_ms": 20.0}


def load_arms() -> tuple[Arm, Arm]:
    return load_arm(ArmSpec("k1")), load_arm(ArmSpec("k2", base_pose=K2_BASE))


def build_cell(arms: tuple[Arm, Arm], n_extra: int = 0, seed: int = 0, within_reach: bool = False) -> CollisionScene:
    """A 20-box cell around k1 (table, rack of 6 slots, two fixtures, inspection frame, conveyor, clutter),
    k2 parked opposite, plus `n_extra` small boxes scattered in the hall outside k1's reach or, with
    `within_reach`, in a shell 0.75-1.0 m from k1 (z > 0.1 m) where links pass close by."""
    sc = CollisionScene(arms)
    sc.set_arm_q("k2", K2_PARKED)
    box = lambda name, size, xyz: sc.add_body(name, Shape.box(*size), tf.from_xyz_rpy(xyz))  # noqa: E731
    box("table", (3.0, 2.4, 0.05), (0.6, 0.0, -0.025))
    for i in range(6):  # rack: six slots in a row on a shelf at the arm's left
        box(f"rack/slot{i + 1}", (0.12, 0.12, 0.04), (-0.35 + 0.15 * i, 0.65, 0.52))
    box("rack/shelf", (1.0, 0.25, 0.03), (0.05, 0.68, 0.485))
    box("rack/back", (1.0, 0.03, 0.6), (0.05, 0.82, 0.3))
    box("ws1/fixture", (0.2, 0.2, 0.12), (0.4, -0.35, 0.06))
    box("ws2/fixture", (0.2, 0.2, 0.12), (0.4, 0.35, 0.06))
    box("inspect/post_l", (0.05, 0.05, 0.7), (-0.55, -0.55, 0.35))
    box("inspect/post_r", (0.05, 0.05, 0.7), (-0.55, -0.85, 0.35))
    box("inspect/beam", (0.05, 0.35, 0.05), (-0.55, -0.7, 0.72))
    box("conveyor", (0.3, 2.4, 0.15), (0.85, 0.0, 0.075))
    box("pc", (0.25, 0.25, 0.04), (0.8, 0.0, 0.17))
    box("cable_tray", (0.4, 0.15, 0.1), (-0.4, 0.1, 0.05))
    box("gr5", (0.06, 0.06, 0.12), (0.1, 0.42, 0.06))
    box("ws1/clamp", (0.04, 0.2, 0.08), (0.52, -0.35, 0.04))
    box("ws2/clamp", (0.04, 0.2, 0.08), (0.52, 0.35, 0.04))
    rng = np.random.default_rng(seed)
    placed = 0
    while placed < n_extra:
        xyz = rng.uniform([-4.0, -4.0, 0.0], [5.0, 4.0, 2.5])
        near_k1 = np.linalg.norm(xyz - np.array([0.0, 0.0, 0.4]))
        if within_reach:
            # Inside the arm's reach, in a shell the cell leaves free: many near misses for the broad phase.
            if not (0.75 < near_k1 < 1.0) or xyz[2] < 0.1:
                continue
        elif near_k1 < 1.6 or np.linalg.norm(xyz - K2_BASE[:3, 3]) < 0.8:
            continue  # the hall beyond the cell: the broad phase should make these nearly free
        box(f"extra{placed}", tuple(rng.uniform(0.03, 0.1, 3)), tuple(xyz))
        placed += 1
    return sc


def sample_configurations(scene: CollisionScene, arm: str, n: int, seed: int = 1, valid_only: bool = True) -> list[np.ndarray]:
    """`n` configurations of `arm`; valid_only keeps free ones (a full check, no early exit: the worst case)."""
    a = scene.arm(arm)
    rng = np.random.default_rng(seed)
    out: list[np.ndarray] = []
    while len(out) < n:
        q = a.random_q(rng)
        if not valid_only or scene.is_valid(arm, q):
            out.append(q)
    return out


def _per_call_us(fn, items, repeats: int) -> float:
    runs = []
    for _ in range(repeats):
        t = time.perf_counter()
        for x in items:
            fn(x)
        runs.append((time.perf_counter() - t) / len(items) * 1e6)
    return statistics.median(runs)


def measure_checks(scene: CollisionScene, arm: str, qs: list[np.ndarray], repeats: int = 5, ignore: frozenset[str] = frozenset()) -> dict:
    fn = scene.validity_fn(arm, ignore)
    us = _per_call_us(fn, qs, repeats)
    return {"us_per_check": round(us, 2), "checks_per_s": round(1e6 / us)}


def measure_fcl_checks(scene: CollisionScene, arm: str, qs: list[np.ndarray], repeats: int = 3) -> dict:
    chk = FclFastChecker(scene, arm)
    agree = sum(chk.is_valid(q) == scene.is_valid(arm, q) for q in qs)
    us = _per_call_us(chk.is_valid, qs, repeats)
    return {"us_per_check": round(us, 2), "checks_per_s": round(1e6 / us), "agree_with_coal": f"{agree}/{len(qs)}"}


def measure_scaling(arms: tuple[Arm, Arm], extras=(10, 100, 1000), n_q: int = 2000, repeats: int = 5, within_reach: bool = False) -> dict:
    base = build_cell(arms)
    # The same configurations for every cell size: free in the base cell (a full check each) for the
    # hall; random ones within reach, where some extras are hit (early exits) and many are near misses.
    qs = sample_configurations(base, "k1", n_q, seed=2, valid_only=not within_reach)
    out: dict = {"placement": "within reach (0.75-1.0 m shell)" if within_reach else "hall, outside reach"}
    for n in extras:
        sc = build_cell(arms, n_extra=n, within_reach=within_reach)
        t = time.perf_counter()
        sc.is_valid("k1", qs[0])  # first query builds the cached broad-phase tree
        build_ms = (time.perf_counter() - t) * 1e3
        m = measure_checks(sc, "k1", qs, repeats)
        m["first_query_build_ms"] = round(build_ms, 2)
        m["fcl"] = measure_fcl_checks(sc, "k1", qs[: max(200, n_q // 5)], repeats=2)
        m["valid_fraction"] = round(float(np.mean([sc.is_valid("k1", q) for q in qs])), 3)
        out[str(n)] = m
    lo, hi = str(extras[0]), str(extras[-1])
    out["ratio_1000_over_10"] = round(out[hi]["us_per_check"] / out[lo]["us_per_check"], 2)
    out["fcl_ratio_1000_over_10"] = round(out[hi]["fcl"]["us_per_check"] / out[lo]["fcl"]["us_per_check"], 2)
    return out


def measure_ik(arm: Arm, n: int = 100, seed: int = 3) -> dict:
    rng = np.random.default_rng(seed)
    near, far, near_ok, far_ok, near_it = [], [], 0, 0, []
    for _ in range(n):
        q = arm.random_q(rng)
        target = arm.tool_pose(q)
        t = time.perf_counter()
        r = arm.ik(target, arm.clip(q + rng.normal(0.0, 0.1, 6)), rng)
        near.append((time.perf_counter() - t) * 1e3)
        near_ok += r.ok
        near_it.append(r.iterations)
        t = time.perf_counter()
        r = arm.ik(target, arm.random_q(rng), rng, IkOptions(max_restarts=10))
        far.append((time.perf_counter() - t) * 1e3)
        far_ok += r.ok
    return {
        "near_seed_p50_ms": round(statistics.median(near), 3),
        "near_seed_solved": f"{near_ok}/{n}",
        "near_seed_iterations_p50": statistics.median(near_it),
        "random_seed_p50_ms": round(statistics.median(far), 3),
        "random_seed_p90_ms": round(float(np.percentile(far, 90)), 3),
        "random_seed_solved": f"{far_ok}/{n}",
    }


def typical_targets(scene: CollisionScene) -> list[np.ndarray]:
    """Tool poses a cell program asks for: 12 cm above each rack slot, fixture, the pallet and the tray, tool pointing down."""
    names = [n for n in scene.body_names() if n.startswith(("rack/slot", "ws1/fixture", "ws2/fixture", "pc", "gr5"))]
    out = []
    for n in names:
        p = scene.body_pose(n)
        top = p[2, 3] + scene.body_shape(n).size[2] / 2
        out.append(tf.from_xyz_rpy([p[0, 3], p[1, 3], top + 0.12], [np.pi, 0.0, 0.0]))
    return out


HOME = np.array([0.0, -1.57, 1.57, 0.0, 1.2, 0.0])


def measure_planning(
    scene: CollisionScene, arm: str = "k1", moves: int = 50, seed: int = 4, options: PlannerOptions | None = None
) -> dict:
    """A sequence of moves between typical targets; each goal set = up to 4 IK solutions seeded from the current pose."""
    a = scene.arm(arm)
    rng = np.random.default_rng(seed)
    valid = scene.validity_fn(arm)
    targets = typical_targets(scene)
    q = HOME.copy()
    assert valid(q), "home pose of the benchmark collides"
    times, rrt_times, ik_times, checks, direct, solved, statuses = [], [], [], [], 0, 0, {}
    for k in range(moves):
        target = targets[int(rng.integers(len(targets)))]
        t = time.perf_counter()
        goals = a.ik_solutions(target, q, rng, max_solutions=4, accept=valid)
        ik_times.append((time.perf_counter() - t) * 1e3)
        if not goals:
            statuses["no_ik"] = statuses.get("no_ik", 0) + 1
            continue
        opts = options or PlannerOptions(seed=k)
        r = plan_motion(valid, q, goals, a.lower, a.upper, opts)
        statuses[r.status.value] = statuses.get(r.status.value, 0) + 1
        times.append(r.planning_ms)
        checks.append(r.checks)
        if r.ok:
            solved += 1
            direct += r.reason == "straight line"
            if r.reason != "straight line":
                rrt_times.append(r.planning_ms)
            q = r.path[-1]
    return {
        "moves": moves,
        "planned": len(times),
        "solved": solved,
        "straight_line": direct,
        "statuses": statuses,
        "planning_p50_ms": round(statistics.median(times), 2),
        "planning_p90_ms": round(float(np.percentile(times, 90)), 2),
        "planning_max_ms": round(max(times), 2),
        "planning_p50_ms_not_straight": round(statistics.median(rrt_times), 2) if rrt_times else None,
        "planning_p90_ms_not_straight": round(float(np.percentile(rrt_times, 90)), 2) if rrt_times else None,
        "checks_per_plan_p50": statistics.median(checks),
        "ik_goals_p50_ms": round(statistics.median(ik_times), 2),
    }


def measure_ignore(scene: CollisionScene, qs: list[np.ndarray]) -> dict:
    """Cost of `ignore`: the first query with a new set builds a tree, later ones reuse it."""
    names = [n for n in scene.body_names()][:3]
    t = time.perf_counter()
    scene.is_valid("k1", qs[0], frozenset(names))
    first_ms = (time.perf_counter() - t) * 1e3
    m = measure_checks(scene, "k1", qs, 3, frozenset(names))
    return {"first_query_ms": round(first_ms, 3), "us_per_check": m["us_per_check"]}


def measure_clone(scene: CollisionScene, n: int = 20) -> dict:
    t = time.perf_counter()
    for _ in range(n):
        scene.clone()
    return {"clone_ms": round((time.perf_counter() - t) / n * 1e3, 3)}


def run(quick: bool = False) -> dict:
    arms = load_arms()
    cell = build_cell(arms)
    n_q = 500 if quick else 3000
    free = sample_configurations(cell, "k1", n_q, seed=1, valid_only=True)
    mixed = sample_configurations(cell, "k1", n_q, seed=1, valid_only=False)
    coal_free = measure_checks(cell, "k1", free)
    report = {
        "benchmark": "geometry engine",
        "python": platform.python_version(),
        "cell_boxes": len(cell.body_names()),
        "checker_choice": "coal (pinocchio FK + self pairs, cached coal DynamicAABBTree); python-fcl is the cross-check",
        "validity_coal_free_configs": coal_free,
        "validity_coal_random_configs": measure_checks(cell, "k1", mixed) | {"valid_fraction": round(float(np.mean([cell.is_valid("k1", q) for q in mixed])), 3)},
        "validity_fcl_free_configs": measure_fcl_checks(cell, "k1", free[: n_q // 3]),
        "physical_floor": FLOOR
        | {
            "floor_us_per_check": round(FLOOR["fk_us"] + 13 * FLOOR["box_box_us"], 2),
            "floor_checks_per_s": round(1e6 / (FLOOR["fk_us"] + 13 * FLOOR["box_box_us"])),
            "note": "floor = one FK + the 13 self pairs as separate box-box tests (the world pairs are pruned by the broad phase); "
            "a coal check also pays the broad phase and ~2 us of Python call overhead",
        },
        "scaling_extra_obstacles": measure_scaling(arms, n_q=500 if quick else 2000, repeats=3 if quick else 5),
        "scaling_extra_obstacles_within_reach": measure_scaling(arms, n_q=500 if quick else 2000, repeats=3 if quick else 5, within_reach=True),
        "ignore": measure_ignore(cell, free[:500]),
        "clone": measure_clone(cell),
        "ik": measure_ik(arms[0], n=30 if quick else 100),
        "planning": measure_planning(cell, moves=20 if quick else 60),
    }
    report["targets"] = {
        "checks_per_s >= 50000": coal_free["checks_per_s"] >= TARGETS["checks_per_s"],
        "1000 extra <= 3x 10 extra": report["scaling_extra_obstacles"]["ratio_1000_over_10"] <= TARGETS["scaling_1000_over_10"],
        "planning p50 <= 20 ms": report["planning"]["planning_p50_ms"] <= TARGETS["planning_p50_ms"],
    }
    return report


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer samples (a smoke run)")
    args = parser.parse_args(argv)
    print(json.dumps(run(quick=args.quick), indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
