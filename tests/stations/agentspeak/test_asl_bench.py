"""The benchmark runs (small sizes) and prints the JSON the issue asks for."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[3]


def test_benchmark_quick_prints_json() -> None:
    r = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "bench_agentspeak.py"), "--quick"],
                       capture_output=True, text=True, timeout=120, check=True)
    d = json.loads(r.stdout)
    assert set(d["workloads"]) == {"subgoal_recursion", "belief_churn", "achieve_pingpong", "tell_pingpong"}
    for w in d["workloads"].values():
        assert w["ours_units_per_s"] > 0 and w["peer_units_per_s"] > 0 and "ratio" in w
    assert d["workloads"]["subgoal_recursion"]["ours_output"] == ["[counter] done5000"]
    assert d["workloads"]["belief_churn"]["ours_output"] == ["[churn] 1000 1000"]  # as Jason prints it
    assert d["tail_recursion_memory"]["constant"] is True
    assert set(d["ground_query_ns"]) == {"100", "1000", "10000"}
    assert "jason_moonshot" in d
