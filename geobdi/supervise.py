"""Start child processes, watch them, and always stop them: used by `demo`, the launcher and tests."""

from __future__ import annotations

import logging
import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

log = logging.getLogger(__name__)


def free_port() -> int:
    """A TCP port on 127.0.0.1 that nothing listens on right now."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def geobdi_command(*args: str) -> list[str]:
    """The argv that runs `geobdi ARGS` with this interpreter (works without the console script)."""
    return [sys.executable, "-m", "geobdi", *args]


def wait_for_port(port: int, timeout_s: float, host: str = "127.0.0.1") -> None:
    """Block until something accepts TCP connections on host:port."""
    deadline = time.monotonic() + timeout_s
    while True:
        try:
            with socket.create_connection((host, port), timeout=0.2):
                return
        except OSError:
            if time.monotonic() > deadline:
                raise TimeoutError(f"nothing listens on {host}:{port} after {timeout_s:g} s") from None
            time.sleep(0.02)


@dataclass
class Child:
    """One supervised process."""

    name: str
    argv: list[str]
    proc: subprocess.Popen
    log_path: Path | None = None


@dataclass
class ProcessGroup:
    """Processes started together and stopped together (SIGINT, then SIGTERM, then SIGKILL)."""

    log_dir: Path | None = None
    env: dict[str, str] = field(default_factory=dict)
    children: list[Child] = field(default_factory=list)

    def start(self, name: str, argv: Sequence[str], *, capture: bool = True) -> Child:
        """Start `argv`; its stdout+stderr go to `<log_dir>/<name>.log` when log_dir is set."""
        env = {**os.environ, **self.env}
        env.setdefault("PYTHONUNBUFFERED", "1")
        out = None
        log_path = None
        if capture and self.log_dir is not None:
            self.log_dir.mkdir(parents=True, exist_ok=True)
            log_path = self.log_dir / f"{name}.log"
            out = open(log_path, "wb")
        proc = subprocess.Popen(list(argv), stdout=out or (subprocess.DEVNULL if capture else None),
                                stderr=subprocess.STDOUT if out else (subprocess.DEVNULL if capture else None),
                                stdin=subprocess.DEVNULL, env=env, start_new_session=True)
        if out:
            out.close()
        child = Child(name, list(argv), proc, log_path)
        self.children.append(child)
        log.info("started %s (pid %d): %s", name, proc.pid, " ".join(argv))
        return child

    def get(self, name: str) -> Child:
        """The child called `name`."""
        for c in self.children:
            if c.name == name:
                return c
        raise KeyError(name)

    def output(self, name: str) -> str:
        """What a child wrote so far (its log file)."""
        c = self.get(name)
        return c.log_path.read_text(errors="replace") if c.log_path and c.log_path.exists() else ""

    def stop(self, name: str, timeout_s: float = 5.0, sig: int = signal.SIGINT) -> int | None:
        """Stop one child: `sig`, then SIGTERM, then SIGKILL; returns its exit code."""
        return _stop(self.get(name).proc, timeout_s, sig)

    def dead(self) -> list[Child]:
        """Children that have exited."""
        return [c for c in self.children if c.proc.poll() is not None]

    def stop_all(self, timeout_s: float = 5.0) -> None:
        """Stop every child, newest first."""
        for c in reversed(self.children):
            _stop(c.proc, timeout_s, signal.SIGINT)

    def __enter__(self) -> ProcessGroup:
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop_all()


def _stop(proc: subprocess.Popen, timeout_s: float, sig: int) -> int | None:
    if proc.poll() is not None:
        return proc.returncode
    for s, wait in ((sig, timeout_s), (signal.SIGTERM, 2.0), (signal.SIGKILL, 2.0)):
        try:
            os.killpg(proc.pid, s)
        except ProcessLookupError:
            break
        try:
            return proc.wait(wait)
        except subprocess.TimeoutExpired:
            continue
    return proc.poll()
