"""Geometry-server benchmark on the default cell (in-process): INT latency per predicate, planning, obsSome/obsAll, IK, checks; prints JSON.

Also under concurrency: k1's INT while k2 moves back and forth beside it (`int_beside_motion`), and
`describe` over Zenoh while a maximal coll runs (`describe_beside_coll`).

Run from the repository root: `python benchmarks/bench_geometry.py [--quick]`.
The query set and the statistics are transport-independent: `run_queries(ask, queries)` takes any
`ask(request) -> reply` callable, so the same queries can be sent through the Zenoh server
(e.g. `ask = lambda req: client.ask(req)`) and compared with `overhead(in_process, over_zenoh)`.
Times: time.perf_counter around each call, wall-clock milliseconds; the machine is shared, so read
them as orders of magnitude.
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import time
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

import numpy as np

if __package__ in (None, ""):
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bus import codec, keys  # noqa: E402
from geometry_server.service import GeometryService  # noqa: E402
from geometry_server.transforms import from_xyz_rpy_deg  # noqa: E402

Ask = Callable[[dict], dict]


def percentile(values: list[float], p: float) -> float | None:
    return float(np.percentile(values, p)) if values else None


def summary_ms(values: Iterable[float]) -> dict[str, Any]:
    v = [float(x) for x in values]
    return {"n": len(v), "p50": percentile(v, 50), "p90": percentile(v, 90), "p99": percentile(v, 99),
            "max": max(v) if v else None}


def run_queries(ask: Ask, queries: list[dict]) -> dict[str, Any]:
    """Send each query, time it; per predicate: latency p50/p90/p99, success rate, planner and explanation times."""
    per: dict[str, dict[str, list]] = {}
    for q in queries:
        t0 = time.perf_counter()
        r = ask(q)
        ms = (time.perf_counter() - t0) * 1e3
        key = q.get("pred") or q["kind"]
        d = per.setdefault(key, {"ms": [], "ok": [], "plan_ms": [], "explain_ms": [], "ik_ms": [], "errors": [], "obs": []})
        d["ms"].append(ms)
        d["ok"].append(bool(r.get("ok")))
        if r.get("error"):
            d["errors"].append(r["error"])
        det = (r.get("details") or r.get("extra", {}).get("details") or {})
        if "plan_ms" in det:
            d["plan_ms"].append(det["plan_ms"])
        if "explain_ms" in det:
            d["explain_ms"].append(det["explain_ms"])
        if "ik_ms" in det:
            d["ik_ms"].append(det["ik_ms"])
        if any(f.startswith(("obsAll", "obsSome")) for f in r.get("facts", ())):
            d["obs"].append(ms)
    out = {}
    for key, d in per.items():
        out[key] = {
            "queries": len(d["ms"]),
            "success_rate": sum(d["ok"]) / len(d["ok"]),
            "latency_ms": summary_ms(d["ms"]),
            "planner_ms": summary_ms(d["plan_ms"]),
            "ik_ms": summary_ms(d["ik_ms"]),
            "explain_ms": summary_ms(d["explain_ms"]),
            "with_obs_facts_ms": summary_ms(d["obs"]),
            "errors": len(d["errors"]),
        }
    return out


def overhead(in_process: dict[str, Any], remote: dict[str, Any]) -> dict[str, float | None]:
    """p50 latency ratio remote / in-process per predicate (target <= 1.15)."""
    out = {}
    for key, a in in_process.items():
        b = remote.get(key)
        pa, pb = a["latency_ms"]["p50"], (b or {}).get("latency_ms", {}).get("p50")
        out[key] = None if not pa or pb is None else pb / pa
    return out


def default_queries(n_per_pred: int = 50) -> list[dict]:
    """INT queries on the default cell, in the start state; a mix of reachable, unreachable and slot targets."""
    k1_targets = ["gr1", "gr2", "gr3", "gr4", "slot5", "slot6", "fix1", "pc", "conveyor", "home", "over_rack", "ws2"]
    k2_targets = ["gr1", "gr2", "gr3", "gr4", "slot5", "slot6", "fix2", "pc", "conveyor", "home", "over_rack", "ws1"]
    parts = ["pc", "leaf1", "leaf2", "pin", "ball1", "ball2", "ball3", "spring1", "spring2", "spring3", "retainer"]
    qs: list[dict] = []
    for i in range(n_per_pred):
        arm, targets = ("k1", k1_targets) if i % 2 == 0 else ("k2", k2_targets)
        qs.append({"kind": "int", "pred": "canMov", "args": [arm, "curr", targets[(i // 2) % len(targets)]]})
    for i in range(n_per_pred):
        arm, gr = ("k1", "gr5") if i % 2 == 0 else ("k2", "gr6")
        qs.append({"kind": "int", "pred": "canMovGr", "args": [arm, gr, "curr", parts[(i // 2) % len(parts)]]})
    return qs


def place_queries(n: int = 50) -> list[dict]:
    targets = ["fix1", "pc", "fix1", "pc", "fix2"]  # fix2 is out of k1's reach
    return [{"kind": "int", "pred": "canPlace", "args": ["k1", "retainer", "curr", targets[i % len(targets)]]} for i in range(n)]


def hold_retainer(service: GeometryService) -> None:
    """Bench set-up: k1 holds the retainer in gr5 (placed under the fingers directly, no motion)."""
    w = service.world
    with w.lock:
        tool = w.arms["k1"].tool_pose(w.arm_q("k1"))
        w.detach("retainer")
        w.set_body_pose("retainer", tool @ from_xyz_rpy_deg((0, 0, 0.123), (180, 0, 0)))
        w.attach("retainer", "gr5")


def obstruction_queries(service: GeometryService, n: int = 50) -> dict[str, Any]:
    """k2 parked over slot 1 (obsAll exact) and over slot 6 (obsSome, plan found): time of INT with explanations."""
    out = {}
    for label, target in (("k2_over_slot1", "gr1"), ("k2_over_slot6", "slot6")):
        s = GeometryService.from_config(None, seed=0, speed_factor=1000.0)
        s.handle({"kind": "act", "pred": "canMov", "args": ["k2", "curr", target]})
        qs = [{"kind": "int", "pred": "canMov", "args": ["k1", "curr", "gr1"]} for _ in range(n)]
        stats = run_queries(s.handle, qs)["canMov"]
        stats["facts"] = s.handle(qs[0])["facts"]
        out[label] = stats
    return out


def coll_times(service: GeometryService, n: int = 20) -> dict[str, Any]:
    out = {}
    for pair in (("k1", "k2"), ("k2", "fix1"), ("k1", "gr1")):
        ms = []
        statuses = set()
        for _ in range(n):
            t0 = time.perf_counter()
            r = service.handle({"kind": "facts", "pred": "coll", "args": list(pair)})
            ms.append((time.perf_counter() - t0) * 1e3)
            statuses.add(r["status"])
        out["coll(%s,%s)" % pair] = {"ms": summary_ms(ms), "status": sorted(statuses)}
    return out


def checks_on_default_cell(service: GeometryService, n: int = 3000) -> dict[str, Any]:
    w = service.world
    rng = np.random.default_rng(7)
    arm = w.arms["k1"]
    qs = [arm.random_q(rng) for _ in range(n)]
    free = [q for q in qs if w.scene.is_valid("k1", q)]
    fn = w.scene.validity_fn("k1")
    best = float("inf")
    for _ in range(3):
        t0 = time.perf_counter()
        for q in free:
            fn(q)
        best = min(best, (time.perf_counter() - t0) / max(1, len(free)))
    return {"free_configurations": len(free), "us_per_check": best * 1e6, "checks_per_s": 1.0 / best,
            "bodies_in_cell": len(w.bodies)}


def engine_figures(quick: bool) -> dict[str, Any]:
    """G1's engine benchmark (scaling with 10/100/1000 obstacles, IK), when present."""
    try:
        sys.path.insert(0, str(Path(__file__).resolve().parent))
        import bench_engine as be  # type: ignore[import-not-found]
    except Exception as exc:  # noqa: BLE001 - optional
        return {"available": False, "why": str(exc)}
    arms = be.load_arms()
    out: dict[str, Any] = {"available": True}
    out["scaling"] = be.measure_scaling(arms, n_q=300 if quick else 2000, repeats=2 if quick else 5)
    out["ik"] = be.measure_ik(arms[0], n=30 if quick else 100)
    return out


def over_zenoh(queries: list[dict], mode: str = "peer", paired: GeometryService | None = None) -> dict[str, Any]:
    """The same queries to a `geobdi geometry` process over Zenoh (`mode` peer: direct, found through a
    router; client: every message through the router): cold pass, then warm pass.

    With `paired` (a fresh in-process service of the same cell and seed), the warm pass alternates
    in-process and remote for each query, so that the machine's drift (a shared 2-core VM) weighs on
    both sides alike; the ratio of those two is the overhead figure."""
    import tempfile

    from bus.config import BusOptions
    from bus.messages import GeometryRequest
    from bus.presence import wait_for_roles
    from bus.session import Bus, open_session
    from geobdi.supervise import ProcessGroup, free_port, geobdi_command, wait_for_port
    from geometry_server.client import GeometryClient

    port = free_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    with ProcessGroup(log_dir=Path(tempfile.mkdtemp(prefix="bench-geometry-"))) as group:
        group.start("router", geobdi_command("router", "--listen", endpoint))
        wait_for_port(port, 15)
        # Peers that find each other through the router talk directly, as stations on one host do.
        group.start("geometry", geobdi_command("geometry", "--connect", endpoint, "--cell", "bench", "--mode", mode,
                                               "--speed-factor", "1000", "--seed", "0"))
        if paired is not None:
            group.start("echo", [sys.executable, "-m", "bus.probe", "echo", "--connect", endpoint, "--cell", "bench",
                                 "--mode", mode, "--name", "echo", "--size", "2400"])
        with open_session(BusOptions(cell="bench", connect=(endpoint,), mode=mode)) as session:
            wait_for_roles(session, "bench", [("geometry", "server")] + ([("probe", "echo")] if paired else []),
                           timeout_s=60)
            bus = Bus(session, "bench")
            client = GeometryClient(bus, requester="bench")

            def ask(q: dict) -> dict:
                r = client.ask(GeometryRequest(q["kind"], q.get("pred", ""), tuple(q.get("args", ())), "bench"))
                return {"ok": r.ok, "facts": list(r.facts), "error": r.error, "extra": r.extra}

            cold = run_queries(ask, queries)
            if paired is None:
                warm = run_queries(ask, queries)
                bus.close()
                return {"int_cold_ik": cold, "int_warm_ik": warm}
            run_queries(paired.handle, queries)  # its cold pass
            local: list[dict] = []
            remote: list[dict] = []
            for i, q in enumerate(queries * 5):
                order = ((paired.handle, local), (ask, remote)) if i % 2 == 0 else ((ask, remote), (paired.handle, local))
                for fn, sink in order:
                    sink.append(run_queries(fn, [q]))
            floor = zenoh_floor(session, paired, queries * 2)
            client.close()
            bus.close()
    merged_local, merged_remote = _merge(local), _merge(remote)
    return {"int_cold_ik": cold, "int_warm_ik": merged_remote, "paired_in_process": merged_local,
            "paired_ratio_p50": overhead(merged_local, merged_remote), "zenoh_floor": floor}


def zenoh_floor(session: Any, service: GeometryService, queries: list[dict]) -> dict[str, Any]:
    """What a Zenoh query costs with no geometry work behind it, in the pattern of the paired pass: each
    in-process INT alternates with a query to the echo probe (bus.probe echo) that computes for as long
    as that INT took, so both processes idle and wake as they do with the real server. The round trip
    minus the echo's hold time is the floor under the remote INT's overhead; (in-process p50 + floor
    p50) / in-process p50 is the ratio the transport alone would give."""
    import zenoh

    querier = session.declare_querier(keys.probe("bench", "echo"), target=zenoh.QueryTarget.BEST_MATCHING, timeout=10)
    local: dict[str, list[float]] = {}
    floor: dict[str, list[float]] = {}

    def echo(pred: str, hold_ms: float) -> None:
        t0 = time.perf_counter_ns()
        for reply in querier.get(parameters=f"hold_ms={hold_ms:.3f}"):
            held = codec.decode("echo", reply.ok.payload.to_bytes(), str(reply.ok.encoding)).message.held_ns
            floor.setdefault(pred, []).append((time.perf_counter_ns() - t0 - held) / 1e6)
            break

    last: dict[str, float] = {}
    for i, q in enumerate(queries):
        pred = q.get("pred") or q["kind"]
        if i % 2:
            echo(pred, last.get(pred, 5.0))
        t0 = time.perf_counter()
        service.handle(dict(q))
        last[pred] = (time.perf_counter() - t0) * 1e3
        local.setdefault(pred, []).append(last[pred])
        if not i % 2:
            echo(pred, last[pred])
    querier.undeclare()
    out: dict[str, Any] = {}
    for pred, values in floor.items():
        f50, l50 = percentile(values, 50), percentile(local[pred], 50)
        out[pred] = {"floor_ms": summary_ms(values), "in_process_p50_ms": l50,
                     "transport_only_ratio_p50": (l50 + f50) / l50 if l50 else None}
    return out


def int_beside_motion(rounds: int = 10, speed_factor: float = 1.0) -> dict[str, Any]:
    """k1's INT while k2 shuttles between slot5 and home beside it (real-time motions, speed_factor), against
    the same queries with k2 at rest at home. A false refusal: INT false beside the motion, true at rest, and
    no obsAll(k2,..) fact saying that k2 is why — `[moving]` for its motion in flight, `[exact]`/`[bounded]`
    for k2 standing over slot5 between two motions (a motion keeps the margin from an arm at rest) — as the
    issue's `in collision where it stands: []` was."""
    import threading

    from geometry_server.motion import RealClock

    service = GeometryService.from_config(None, seed=0, speed_factor=speed_factor, clock=RealClock())
    targets = ("gr1", "gr2", "gr3", "slot6", "ws1", "pc")
    queries = [{"kind": "int", "pred": "canMov", "args": ["k1", "curr", t]} for t in targets]
    at_rest = {q["args"][2]: service.handle(q)["ok"] for q in queries}  # also warms the IK cache

    def timed(q: dict) -> tuple[float, dict]:
        t0 = time.perf_counter()
        r = service.handle(q)
        return (time.perf_counter() - t0) * 1e3, r

    idle = [timed(q)[0] for _ in range(rounds) for q in queries]
    stop = threading.Event()

    def shuttle() -> None:
        i = 0
        while not stop.is_set():
            service.handle({"kind": "act", "pred": "canMov", "args": ["k2", "curr", ("slot5", "home")[i % 2]]})
            i += 1

    switch = sys.getswitchinterval()
    sys.setswitchinterval(0.001)  # as `geobdi geometry` runs: the mover's planning hands the GIL over sooner
    mover = threading.Thread(target=shuttle, daemon=True)
    mover.start()
    busy: list[float] = []
    moving_refusals = standing_refusals = false_refusals = while_moving = 0
    examples: list[str] = []
    try:
        while len(busy) < rounds * len(queries):
            for q in queries:
                moving = "k2" in service.reservations()
                ms, r = timed(q)
                busy.append(ms)
                while_moving += moving
                if r["ok"]:
                    continue
                if any(f.startswith("obsAll(k2,") and f.endswith("[moving]") for f in r["facts"]):
                    moving_refusals += 1
                elif any(f.startswith("obsAll(k2,") for f in r["facts"]):
                    standing_refusals += 1
                elif at_rest[q["args"][2]]:
                    false_refusals += 1
                    examples.append(f"{q['args'][2]}: {r['reason']} {r['facts']}")
    finally:
        stop.set()
        mover.join(60)
        sys.setswitchinterval(switch)
    p50_idle, p50_busy = percentile(idle, 50), percentile(busy, 50)
    return {"idle_ms": summary_ms(idle), "beside_motion_ms": summary_ms(busy),
            "p50_ratio": p50_busy / p50_idle if p50_idle else None, "asked_while_k2_moved": while_moving,
            "k2_motions": service.motions, "refused_for_k2s_motion": moving_refusals,
            "refused_for_k2_standing_beside": standing_refusals,
            "false_refusals": false_refusals, "false_refusal_examples": examples[:5]}


def describe_beside_coll(n: int = 200) -> dict[str, Any]:
    """`describe` over Zenoh, idle and while a maximal coll (limits.max_samples, no witness to find) runs."""
    import tempfile

    from bus.config import BusOptions
    from bus.messages import GeometryRequest
    from bus.presence import wait_for_roles
    from bus.session import Bus, open_session
    from geobdi.supervise import ProcessGroup, free_port, geobdi_command, wait_for_port
    from geometry_server.client import GeometryClient

    samples = GeometryService.from_config(None).config.limits.max_samples
    port = free_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    with ProcessGroup(log_dir=Path(tempfile.mkdtemp(prefix="bench-geometry-coll-"))) as group:
        group.start("router", geobdi_command("router", "--listen", endpoint))
        wait_for_port(port, 15)
        group.start("geometry", geobdi_command("geometry", "--connect", endpoint, "--cell", "bench", "--mode", "peer"))
        with open_session(BusOptions(cell="bench", connect=(endpoint,), mode="peer")) as session:
            wait_for_roles(session, "bench", [("geometry", "server")], timeout_s=60)
            bus = Bus(session, "bench")
            client = GeometryClient(bus, requester="bench")
            describe = GeometryRequest("describe")

            def timed() -> float:
                t0 = time.perf_counter()
                client.ask(describe, timeout_s=30)
                return (time.perf_counter() - t0) * 1e3

            idle = [timed() for _ in range(n)]
            coll = client.ask_async(GeometryRequest("facts", "coll", ("k1", "ws2"), "bench", {"samples": samples}),
                                    timeout_s=120)
            client.ask(describe, timeout_s=30)  # in order on one route: the coll is in its lane now
            busy = []
            while len(busy) < n and not coll.done():
                busy.append(timed())
            overlapped = not coll.done()
            client.close()
            bus.close()
    return {"idle_ms": summary_ms(idle), "beside_maximal_coll_ms": summary_ms(busy), "coll_samples": samples,
            "coll_still_running_at_the_end": overlapped}


def _merge(single_runs: list[dict]) -> dict[str, Any]:
    """Per-predicate statistics over many one-query runs (as run_queries reports them)."""
    lat: dict[str, list[float]] = {}
    ok: dict[str, list[bool]] = {}
    for run in single_runs:
        for key, st in run.items():
            lat.setdefault(key, []).append(st["latency_ms"]["p50"])
            ok.setdefault(key, []).append(st["success_rate"] == 1.0)
    return {k: {"queries": len(v), "success_rate": sum(ok[k]) / len(ok[k]), "latency_ms": summary_ms(v)}
            for k, v in lat.items()}


def run(quick: bool = False) -> dict[str, Any]:
    n = 50
    t_build = time.perf_counter()
    service = GeometryService.from_config(None, seed=0, speed_factor=1000.0)
    build_ms = (time.perf_counter() - t_build) * 1e3
    queries = default_queries(n)
    # the same queries twice: the first pass pays IK (cold), the second hits the IK cache (warm)
    cold = run_queries(service.handle, queries)
    warm = run_queries(service.handle, queries)
    hold_retainer(service)
    place = run_queries(service.handle, place_queries(n))
    result = {
        "machine": {"python": platform.python_version(), "platform": platform.platform()},
        "cell": {"build_ms": build_ms, "bodies": len(service.world.bodies), "arms": list(service.world.arms)},
        "int_cold_ik": cold,
        "int_warm_ik": warm | place,
        "targets": {
            "canMov_planner_p50_ms": warm["canMov"]["planner_ms"]["p50"],
            "canMov_planner_p50_target_ms": 20.0,
        },
        "obstruction": obstruction_queries(service, 20 if quick else n),
        "coll": coll_times(service, 5 if quick else 20),
        "checks_default_cell_k1": checks_on_default_cell(service, 1000 if quick else 3000),
        "engine": engine_figures(quick),
        "physical_floor_us": {"fcl_box_box": 0.44, "pinocchio_fk": 0.5},
    }
    remote = over_zenoh(queries, "peer", paired=GeometryService.from_config(None, seed=0, speed_factor=1000.0))
    ratio = remote["paired_ratio_p50"]
    result["over_zenoh"] = remote
    result["zenoh_overhead_p50_ratio"] = ratio
    result["zenoh_floor_ms_p50"] = {k: v["floor_ms"]["p50"] for k, v in remote["zenoh_floor"].items()}
    result["zenoh_transport_only_ratio_p50"] = {k: v["transport_only_ratio_p50"] for k, v in remote["zenoh_floor"].items()}
    result["zenoh_overhead_p50_ratio_separate_runs"] = overhead(warm, remote["int_warm_ik"])
    result["beside_motion"] = beside = int_beside_motion(5 if quick else 20)
    result["describe_beside_coll"] = beside_coll = describe_beside_coll(100 if quick else 300)
    via_router = over_zenoh(queries, "client")
    result["over_zenoh_via_router"] = via_router
    result["zenoh_overhead_p50_ratio_via_router"] = overhead(warm, via_router["int_warm_ik"])
    result["targets"].update({
        "zenoh_overhead_p50_ratio_target": 1.15,
        "zenoh_overhead_p50_ratio_met": all(v is not None and v <= 1.15 for v in ratio.values()),
        "canMov_planner_p50_met": warm["canMov"]["planner_ms"]["p50"] <= 20.0,
        "checks_per_s_target": 50_000,
        "checks_per_s_met": result["checks_default_cell_k1"]["checks_per_s"] >= 50_000,
        "int_beside_motion_p50_ratio_target": 1.5,
        "int_beside_motion_p50_ratio_met": beside["p50_ratio"] is not None and beside["p50_ratio"] <= 1.5,
        "int_beside_motion_false_refusals_met": beside["false_refusals"] == 0,
        "describe_beside_coll_p99_target_ms": 10.0,
        "describe_beside_coll_p99_met": (beside_coll["beside_maximal_coll_ms"]["p99"] or 1e9) <= 10.0,
    })
    scaling = result["engine"].get("scaling") if isinstance(result["engine"], dict) else None
    if isinstance(scaling, dict) and "ratio_1000_over_10" in scaling:
        result["targets"]["scaling_1000_over_10_met"] = scaling["ratio_1000_over_10"] <= 3.0
    return result


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--quick", action="store_true", help="fewer repetitions (CI smoke run)")
    args = parser.parse_args(argv)
    print(json.dumps(run(quick=args.quick), indent=2, default=float))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
