"""The example agent programs that the README runs keep producing what the README shows."""

from __future__ import annotations

from tests.conftest import ROOT, run_geobdi

EXAMPLES = ROOT / "configs" / "agents" / "examples"


def test_readme_example_runs_as_documented() -> None:
    res = run_geobdi("agents", "run", str(EXAMPLES / "k1.asl"), str(EXAMPLES / "rack.asl"))
    assert res.returncode == 0, res.stderr
    assert res.stdout.splitlines() == [
        "[rack] lending gr3 to k1",
        "[k1] cannot equip a vacuum gripper: no_gripper",
        "[k1] locked gr3 (pneumatic)",
    ]
    readme = (ROOT / "README.md").read_text()
    assert "\n".join(res.stdout.splitlines()) in readme


def test_examples_check_clean() -> None:
    res = run_geobdi("agents", "check", str(EXAMPLES / "k1.asl"), str(EXAMPLES / "rack.asl"))
    assert res.returncode == 0, res.stdout + res.stderr
