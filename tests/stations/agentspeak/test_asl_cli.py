"""`geobdi agents run|check` as a user runs them: output, exit codes, determinism."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[3]
CASES = Path(__file__).parent / "cases"


def geobdi(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    return subprocess.run([sys.executable, "-m", "geobdi", "agents", *args], capture_output=True,
                          text=True, env=env, cwd=cwd or ROOT, timeout=60)


def test_run_prints_like_jason_and_exits_0(tmp_path: Path) -> None:
    (tmp_path / "bob.asl").write_text('!start.\n+!start <- .print("hello"); .print(1.0, " ", 2.5).\n')
    r = geobdi("run", str(tmp_path / "bob.asl"))
    assert r.returncode == 0, r.stderr
    assert r.stdout == "[bob] hello\n[bob] 1 2.5\n"
    assert r.stderr == ""


def test_run_two_agents_askone_and_warnings_on_stderr() -> None:
    files = sorted(str(p) for p in (CASES / "ask").glob("*.asl"))
    r = geobdi("run", *files)
    assert r.returncode == 0, r.stderr
    assert r.stdout.splitlines() == (CASES / "ask" / "expected.out").read_text().splitlines()
    r = geobdi("run", str(CASES / "failure_unhandled.asl"))
    assert r.returncode == 0
    assert "warning: [failure_unhandled] goal !missing(3) failed" in r.stderr
    assert "warning" not in r.stdout


def test_same_programs_same_seed_same_output() -> None:
    files = [str(CASES / "random_seeded.asl"), str(CASES / "goal_management.asl"), str(CASES / "wait.asl")]
    runs = {geobdi("run", "--seed", "5", *files).stdout for _ in range(3)}
    assert len(runs) == 1 and runs.pop().count("\n") > 10


def test_parse_error_exits_1_and_names_the_place(tmp_path: Path) -> None:
    bad = tmp_path / "bad.asl"
    bad.write_text("ok.\n+!g : <- x.\np(1.\n")
    r = geobdi("run", str(bad))
    assert r.returncode == 1
    assert f"{bad}:2:7: error: expected a term, found '<-'" in r.stderr
    assert f"{bad}:3:4: error:" in r.stderr
    assert r.stdout == ""


def test_limits_exit_3(tmp_path: Path) -> None:
    loop = tmp_path / "loop.asl"
    loop.write_text("!l.\n+!l <- !l.\n")
    r = geobdi("run", "--max-cycles", "50", str(loop))
    assert r.returncode == 3 and "cycle limit" in r.stderr
    r = geobdi("run", "--timeout", "0.3", str(loop))
    assert r.returncode == 3 and "time limit" in r.stderr


def test_stop_mas_exits_0() -> None:
    r = geobdi("run", str(CASES / "misc_ias.asl"))
    assert r.returncode == 0 and r.stdout.splitlines()[-1] == "[misc_ias] 3"


def test_check_reports_every_error(tmp_path: Path) -> None:
    good = tmp_path / "good.asl"
    good.write_text("!g. +!g <- .print(x).\n")
    bad = tmp_path / "bad.asl"
    bad.write_text("p(1.\nq(2)\n+!g <- if (x) { y .\n")
    r = geobdi("check", str(good), str(bad))
    assert r.returncode == 1
    assert f"{good}: ok" in r.stdout
    errors = [line for line in r.stderr.splitlines() if ": error: " in line]
    assert len(errors) == 3
    assert f"{bad}: 3 error(s)" in r.stderr
    assert "^" in r.stderr
    assert geobdi("check", str(good)).returncode == 0


def test_unknown_internal_actions_are_warned_about(tmp_path: Path) -> None:
    f = tmp_path / "typo.asl"
    f.write_text("!g.\n+!g <- .pirnt(x).\n")
    r = geobdi("check", str(f))
    assert r.returncode == 0
    assert f"{f}:2:8: warning: unknown internal action .pirnt" in r.stderr
    r = geobdi("run", str(f))
    assert r.returncode == 0 and "unknown internal action .pirnt" in r.stderr
