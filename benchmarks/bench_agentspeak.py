"""Benchmark: our AgentSpeak interpreter vs python-agentspeak (PyPI ``agentspeak``), side by side.

Workloads: (a) 100 000-step subgoal recursion, (b) 20 000 belief add/remove churn counted by
``-+`` plans, (c) 10 000 achieve messages ping-pong, (d) 10 000 tell messages ping-pong.
Also: constant memory of a 1 000 000-step tail recursion (peak RSS of a child process vs a
100 000-step one) and ground belief queries at 100 / 10 000 / 1 000 000 beliefs.
Prints one JSON object. ``--quick`` runs smaller sizes (for tests).
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from stations.agentspeak import MultiAgentSystem, compile_source  # noqa: E402
from stations.agentspeak.agent import Agent  # noqa: E402
from stations.agentspeak.query import QLit, first_solution  # noqa: E402
from stations.agentspeak.terms import ANNOTS_SELF, Struct  # noqa: E402

JASON = {"subgoals_per_s": 228_000, "churn_items_per_s": 27_600}


def programs(n_sub: int, n_churn: int, n_msgs: int) -> dict[str, dict[str, str]]:
    """Workload name -> {agent name: source}; the same text runs on both interpreters."""
    half = n_msgs // 2
    return {
        "subgoal_recursion": {"counter": f"""
!count(0).
+!count(N) : N < {n_sub} <- !count(N+1).
+!count(N) <- .print(done, N).
"""},
        "belief_churn": {"churn": f"""
added(0).
removed(0).
!start(0).
+!start(N) : N < {n_churn} <- +item(N); -item(N); !start(N+1).
+!start(N) : added(A) & removed(R) <- .print(A, " ", R).
+item(X) : added(C) <- -+added(C+1).
-item(X) : removed(C) <- -+removed(C+1).
"""},
        "achieve_pingpong": {
            "ping": f"""
!start.
+!start <- .send(pong, achieve, ping(0)).
+!pong(N) : N < {half - 1} <- .send(pong, achieve, ping(N+1)).
+!pong(N) <- .print(done, N).
""",
            "pong": """
+!ping(N) <- .send(ping, achieve, pong(N)).
"""},
        "tell_pingpong": {
            "ping": f"""
!start.
+!start <- .send(pong, tell, ping(0)).
+pong(N) : N < {half - 1} <- .send(pong, tell, ping(N+1)).
+pong(N) : N >= {half - 1} <- .print(done, N).
""",
            "pong": """
+ping(N) <- .send(ping, tell, pong(N)).
"""},
    }


def run_ours(srcs: dict[str, str]) -> tuple[float, list[str]]:
    out: list[str] = []
    mas = MultiAgentSystem(out=out.append, warn=out.append)
    for name, text in srcs.items():
        mas.add_agent(name, compile_source(text, f"{name}.asl"))
    t0 = time.perf_counter()
    mas.run()
    return time.perf_counter() - t0, out


def run_peer(srcs: dict[str, str]) -> tuple[float, str]:
    import agentspeak.runtime
    import agentspeak.stdlib
    with tempfile.TemporaryDirectory() as d:
        env = agentspeak.runtime.Environment()
        for name, text in srcs.items():
            p = Path(d) / f"{name}.asl"
            p.write_text(text)
            with open(p) as f:
                env.build_agent(f, agentspeak.stdlib.actions)
        buf = io.StringIO()
        t0 = time.perf_counter()
        with contextlib.redirect_stdout(buf):
            env.run()
        return time.perf_counter() - t0, buf.getvalue()


def best_of(fn, srcs, repeat: int):
    best = None
    last = None
    for _ in range(repeat):
        dt, last = fn(srcs)
        best = dt if best is None else min(best, dt)
    return best, last


def memory_child(n: int) -> dict:
    """Run an n-step tail recursion in a fresh process; its peak RSS (VmHWM: ru_maxrss would
    include the forking parent's) and its largest intention stack."""
    code = f"""
import json, sys
sys.path.insert(0, {str(ROOT)!r})
from stations.agentspeak import MultiAgentSystem, compile_source
mas = MultiAgentSystem(out=lambda l: None)
ag = mas.add_agent('t', compile_source('''
!count(0).
+!count(N) : N < {n} <- !count(N+1).
+!count(N) <- .print(N).
''', 't.asl'))
depth = 0
while ag.step():
    for it in ag.intentions.values():
        depth = max(depth, len(it.stack))
hwm = [l for l in open('/proc/self/status') if l.startswith('VmHWM')][0].split()[1]
print(json.dumps({{"peak_rss_kb": int(hwm), "max_stack_depth": depth}}))
"""
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return json.loads(r.stdout.strip().splitlines()[-1])


def ground_query_ns(n_beliefs: int, reps: int = 20000) -> float:
    ag = Agent("q", None, out=lambda line: None)
    for i in range(n_beliefs):
        ag.bb.add(Struct("b", (i,), ANNOTS_SELF, False), at_end=True)
    q = QLit(Struct("b", (n_beliefs // 2,)))
    s: dict = {}
    trail: list = []
    assert first_solution(q, ag, s, trail)
    t0 = time.perf_counter_ns()
    for _ in range(reps):
        first_solution(q, ag, s, trail)
    return (time.perf_counter_ns() - t0) / reps


def first_arg_query_ns(n_beliefs: int, reps: int = 20000) -> float:
    """``c(K, X)`` with K bound, X free: served by the first-argument index."""
    from stations.agentspeak.terms import Var
    ag = Agent("q", None, out=lambda line: None)
    for i in range(n_beliefs):
        ag.bb.add(Struct("c", (i, i * 2), ANNOTS_SELF, False), at_end=True)
    q = QLit(Struct("c", (n_beliefs // 2, Var("X"))))
    trail: list = []
    assert first_solution(q, ag, {}, trail)
    t0 = time.perf_counter_ns()
    for _ in range(reps):
        first_solution(q, ag, {}, trail)
    return (time.perf_counter_ns() - t0) / reps


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--quick", action="store_true", help="small sizes, one repetition")
    ap.add_argument("--no-peer", action="store_true", help="skip python-agentspeak")
    args = ap.parse_args(argv)
    if args.quick:
        n_sub, n_churn, n_msgs, repeat, mem = 5000, 1000, 1000, 1, (1000, 10000)
        sizes = (100, 1000, 10000)
    else:
        n_sub, n_churn, n_msgs, repeat, mem = 100_000, 20_000, 10_000, 3, (100_000, 1_000_000)
        sizes = (100, 10_000, 1_000_000)
    units = {"subgoal_recursion": n_sub, "belief_churn": n_churn,
             "achieve_pingpong": n_msgs, "tell_pingpong": n_msgs}
    unit_names = {"subgoal_recursion": "subgoals", "belief_churn": "items (one +item and one -item each)",
                  "achieve_pingpong": "messages (both directions counted)",
                  "tell_pingpong": "messages (both directions counted)"}
    result: dict = {"python": sys.version.split()[0], "cpu_count": os.cpu_count(), "workloads": {}}
    for name, srcs in programs(n_sub, n_churn, n_msgs).items():
        ours_dt, ours_out = best_of(run_ours, srcs, repeat)
        entry = {"units": units[name], "unit": unit_names[name], "ours_s": round(ours_dt, 4),
                 "ours_units_per_s": round(units[name] / ours_dt), "ours_output": ours_out}
        if not args.no_peer:
            peer_dt, peer_out = best_of(run_peer, srcs, repeat)
            entry.update({"peer_s": round(peer_dt, 4), "peer_units_per_s": round(units[name] / peer_dt),
                          "ratio": round(peer_dt / ours_dt, 2), "peer_output": peer_out.strip()})
        result["workloads"][name] = entry
    w = result["workloads"]
    result["targets"] = {
        "subgoal_recursion_ratio>=3": w["subgoal_recursion"].get("ratio", 0) >= 3,
        "belief_churn_ratio>=3": w["belief_churn"].get("ratio", 0) >= 3,
        "achieve_pingpong_ratio>=1": w["achieve_pingpong"].get("ratio", 0) >= 1,
        "tell_pingpong_ratio>=1": w["tell_pingpong"].get("ratio", 0) >= 1,
    }
    result["jason_moonshot"] = {
        "subgoal_recursion": {"jason_units_per_s": JASON["subgoals_per_s"],
                              "ours_fraction_of_jason": round(w["subgoal_recursion"]["ours_units_per_s"] / JASON["subgoals_per_s"], 2)},
        "belief_churn": {"jason_units_per_s": JASON["churn_items_per_s"],
                         "ours_fraction_of_jason": round(w["belief_churn"]["ours_units_per_s"] / JASON["churn_items_per_s"], 2)},
    }
    small, big = (memory_child(n) for n in mem)
    result["tail_recursion_memory"] = {
        f"steps_{mem[0]}": small, f"steps_{mem[1]}": big,
        "rss_growth_kb": big["peak_rss_kb"] - small["peak_rss_kb"],
        "constant": big["max_stack_depth"] == small["max_stack_depth"]
        and big["peak_rss_kb"] - small["peak_rss_kb"] < 8 * 1024,
    }
    gq = {str(n): round(ground_query_ns(n), 1) for n in sizes}
    result["ground_query_ns"] = gq
    vals = list(gq.values())
    result["ground_query_flat"] = max(vals) < 2.0 * min(vals)
    result["first_argument_query_ns"] = {str(n): round(first_arg_query_ns(n), 1) for n in sizes}
    print(json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
