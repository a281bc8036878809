"""`geobdi demo` as a user runs it: a taken port, a failing child, SIGTERM, and its process-log folder."""

from __future__ import annotations

import os
import signal
import subprocess
import time
from pathlib import Path

import psutil
import pytest

from geobdi.supervise import EXIT_SIGTERM, geobdi_command
from tests.conftest import ROOT


def _env(tmp_path: Path) -> dict[str, str]:
    # TMPDIR: the demo's process-log folder lands in tmp_path, where the test can look for it.
    return {**os.environ, "PYTHONPATH": str(ROOT), "TMPDIR": str(tmp_path)}


def _demo(tmp_path: Path, *args: str, timeout_s: float = 90) -> subprocess.CompletedProcess:
    return subprocess.run(geobdi_command("demo", *args), capture_output=True, text=True, timeout=timeout_s,
                          cwd=ROOT, env=_env(tmp_path))


def _log_dirs(tmp_path: Path) -> list[Path]:
    return sorted(tmp_path.glob("geobdi-demo-*"))


def test_demo_succeeds_and_removes_its_process_logs(tmp_path: Path) -> None:
    out = tmp_path / "demo.mcap"
    res = _demo(tmp_path, "--publishers", "1", "--count", "20", "--out", str(out))
    assert res.returncode == 0, res.stderr
    assert "demo: act canMov(k2, curr, gr4) -> true" in res.stdout
    assert "cell/hinge/probe/probe1" in res.stdout  # the `log info` of the recording
    assert out.stat().st_size > 0
    assert _log_dirs(tmp_path) == []


def test_demo_refuses_a_port_held_by_a_foreign_router(router, tmp_path: Path) -> None:
    start = time.monotonic()
    res = _demo(tmp_path, "--port", str(router.port), "--out", str(tmp_path / "x.mcap"))
    assert res.returncode == 2
    assert res.stderr.strip().splitlines() == [
        f"geobdi demo: port {router.port} is in use (another router?): the demo runs its own router; "
        f"choose another --port, or leave it out for a free one"]
    assert "INT" not in res.stdout and "act" not in res.stdout  # nothing ran on the foreign router
    assert time.monotonic() - start < 15


@pytest.mark.parametrize("child", ["geometry", "recorder"])
def test_a_failing_child_is_named_at_once_with_its_log(tmp_path: Path, child: str) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text("this is [not toml\n")
    if child == "geometry":
        args, line = ["--config", str(bad), "--out", str(tmp_path / "x.mcap")], f"geobdi geometry: {bad}: not valid TOML"
    else:  # /proc takes no new file, even from root: the recorder fails, the geometry server is fine
        args, line = ["--out", "/proc/geobdi-demo-test.mcap"], "geobdi record: cannot write /proc/geobdi-demo-test.mcap"
    start = time.monotonic()
    res = _demo(tmp_path, *args)
    assert res.returncode == 1, res.stderr
    assert time.monotonic() - start < 30  # not the 60 s presence time-out
    assert f"demo: {child} exited with code 2" in res.stderr
    assert line in res.stderr  # the tail of ITS log
    (kept,) = _log_dirs(tmp_path)
    assert f"demo: process logs kept in {kept}" in res.stderr
    assert (kept / f"{child}.log").exists()


def test_sigterm_stops_every_child(tmp_path: Path) -> None:
    stdout = tmp_path / "demo.out"
    with open(stdout, "w") as f:
        demo = subprocess.Popen(geobdi_command("demo", "--publishers", "1", "--count", "1000000", "--rate", "100",
                                               "--out", str(tmp_path / "s.mcap")),
                                stdout=f, stderr=subprocess.STDOUT, cwd=ROOT, env=_env(tmp_path))
    children: list[psutil.Process] = []
    try:
        deadline = time.monotonic() + 60
        while "demo: act " not in stdout.read_text():  # the queries ran: every child is up
            assert demo.poll() is None and time.monotonic() < deadline, stdout.read_text()
            time.sleep(0.05)
        children = psutil.Process(demo.pid).children(recursive=True)
        names = {" ".join(c.cmdline()[2:4]) for c in children}
        assert {"geobdi router", "geobdi record", "geobdi geometry", "bus.probe pub"} <= names, names
        demo.send_signal(signal.SIGTERM)
        assert demo.wait(30) == EXIT_SIGTERM, stdout.read_text()
        gone, alive = psutil.wait_procs(children, timeout=10)
        assert alive == [], [c.cmdline() for c in alive]
        assert "demo: stopped by SIGTERM" in stdout.read_text()
    finally:
        for p in [*children, psutil.Process(demo.pid) if demo.poll() is None else None]:
            if p is not None and p.is_running():
                p.kill()
        demo.wait(10)
