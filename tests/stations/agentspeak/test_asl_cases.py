"""Behaviour cases: each cases/NAME.asl (one agent) or cases/NAME/ (one agent per .asl) runs to
idle and its .print lines and warnings must equal the expected file exactly."""

from __future__ import annotations

from pathlib import Path

import pytest

from stations.agentspeak import MultiAgentSystem, RunStatus, compile_source

CASES = Path(__file__).parent / "cases"


def case_ids() -> list[str]:
    out = [p.stem for p in sorted(CASES.glob("*.asl"))]
    out += [p.name for p in sorted(CASES.iterdir()) if p.is_dir()]
    return out


def run_case(name: str, seed: int = 0) -> tuple[list[str], RunStatus]:
    path = CASES / name
    files = sorted(path.glob("*.asl")) if path.is_dir() else [CASES / f"{name}.asl"]
    lines: list[str] = []
    mas = MultiAgentSystem(seed=seed, out=lines.append, warn=lambda w: lines.append("warning: " + w))
    for f in files:
        mas.add_agent(f.stem, compile_source(f.read_text(), f.name))
    result = mas.run(max_cycles=200_000)
    return lines, result.status


def expected(name: str) -> list[str]:
    path = CASES / name
    f = path / "expected.out" if path.is_dir() else CASES / f"{name}.out"
    return f.read_text().splitlines()


@pytest.mark.parametrize("name", case_ids())
def test_case_output(name: str) -> None:
    lines, status = run_case(name)
    assert status in (RunStatus.IDLE, RunStatus.STOPPED)
    assert lines == expected(name)


def test_there_are_many_cases() -> None:
    assert len(case_ids()) >= 30


@pytest.mark.parametrize("name", ["ask", "goal_management", "random_seeded", "wait"])
def test_twenty_runs_identical(name: str) -> None:
    first = run_case(name, seed=7)
    for _ in range(19):
        assert run_case(name, seed=7) == first


def test_random_depends_on_seed() -> None:
    src = "!s. +!s <- .random(X); .print(X)."
    outs = set()
    for seed in (1, 1, 2):
        lines: list[str] = []
        mas = MultiAgentSystem(seed=seed, out=lines.append)
        mas.add_agent("r", compile_source(src))
        mas.run()
        outs.add((seed, lines[0]))
    assert len(outs) == 2  # same seed, same draw; other seed, other draw
