"""Shared fixtures: supervised child processes and a Zenoh router on a free loopback port."""

from __future__ import annotations

import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

from geobdi.supervise import ProcessGroup, free_port, geobdi_command, wait_for_port

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture
def procs(tmp_path: Path):
    """A ProcessGroup whose children are always stopped, even when the test fails."""
    group = ProcessGroup(log_dir=tmp_path / "logs", env={"PYTHONPATH": str(ROOT)})
    try:
        yield group
    finally:
        group.stop_all()


@dataclass(frozen=True)
class Router:
    """A running router: its endpoint and the flags that connect to it."""

    endpoint: str
    port: int

    def flags(self, cell: str = "test") -> list[str]:
        return ["--connect", self.endpoint, "--cell", cell]


@pytest.fixture
def router(procs: ProcessGroup) -> Router:
    """A `geobdi router` process on a free port (multicast off)."""
    port = free_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    procs.start("router", geobdi_command("router", "--listen", endpoint))
    wait_for_port(port, 15)
    return Router(endpoint, port)


def run_geobdi(*args: str, timeout_s: float = 60) -> subprocess.CompletedProcess:
    """Run `geobdi ARGS` to completion and capture its output."""
    return subprocess.run(geobdi_command(*args), capture_output=True, text=True, timeout=timeout_s,
                          cwd=ROOT, env=_env())


def probe_argv(*args: str) -> list[str]:
    """The argv of the probe publisher/sink process."""
    return [sys.executable, "-m", "bus.probe", *args]


def _env() -> dict[str, str]:
    import os
    return {**os.environ, "PYTHONPATH": str(ROOT)}


def announce_subscribed(sub_session, pub_session, cell: str, name: str, timeout_s: float = 10.0):
    """Declare a presence token from the subscribing session (after its subscribers) and wait until the
    publishing session sees it: from then on the router routes the publisher's samples to those
    subscribers. Returns the token (undeclare it, or let the session close)."""
    from bus.presence import declare_presence, wait_for_roles

    token = declare_presence(sub_session, cell, "sink", name)
    wait_for_roles(pub_session, cell, [("sink", name)], timeout_s)
    return token
