"""Start child processes, watch them, and always stop them: used by the launcher, `demo` and tests."""

from __future__ import annotations

import logging
import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Callable, Iterable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

from bus.errors import GeobdiError

log = logging.getLogger(__name__)

TAIL_LINES = 15
EXIT_SIGTERM = 143   # 128 + SIGTERM, as a shell reports a process ended by it


class ChildExited(GeobdiError):
    """A supervised process ended while it was still needed; the message ends with the tail of its log."""

    def __init__(self, name: str, returncode: int, tail: str, log_path: Path | None) -> None:
        self.name = name
        self.returncode = returncode
        self.tail = tail
        self.log_path = log_path
        how = (f"was killed by {signal.Signals(-returncode).name}" if returncode < 0
               else f"exited with code {returncode}")
        where = f" (log {log_path})" if log_path else ""
        last = f"; its last lines:\n{tail}" if tail else " without a word"
        super().__init__(f"{name} {how}{where}{last}")


class NotReady(GeobdiError):
    """Supervised processes did not become ready in time, though none of them exited."""

    def __init__(self, what: str, timeout_s: float) -> None:
        self.what = what
        self.timeout_s = timeout_s
        super().__init__(f"{what}: not ready after {timeout_s:g} s")


class Terminated(BaseException):
    """SIGTERM arrived (see terminate_on_sigterm); a BaseException so that no `except Exception` eats it."""


@contextmanager
def terminate_on_sigterm() -> Iterator[None]:
    """Within the block, SIGTERM raises Terminated in the main thread, so `with ProcessGroup` blocks unwind
    and stop their children instead of leaving them orphaned. Further SIGTERMs during the clean-up are ignored."""

    def handler(signum: int, frame: object) -> None:
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        raise Terminated()

    previous = signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def port_in_use(port: int, host: str = "127.0.0.1") -> bool:
    """True when something already listens on host:port (binding there fails as it would for a router)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)  # as Zenoh binds: TIME_WAIT is no obstacle
        try:
            s.bind((host, port))
        except OSError:
            return True
    return False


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

    def tail(self, name: str, lines: int = TAIL_LINES) -> str:
        """The last lines a child wrote."""
        return "\n".join(self.output(name).rstrip().splitlines()[-lines:])

    def dead(self) -> list[Child]:
        """Children that have exited."""
        return [c for c in self.children if c.proc.poll() is not None]

    def check_running(self, names: Iterable[str] | None = None) -> None:
        """Raise ChildExited for the first of the children (all, or those named) that has exited."""
        wanted = None if names is None else set(names)
        for c in self.children:
            if (wanted is None or c.name in wanted) and c.proc.poll() is not None:
                raise ChildExited(c.name, c.proc.returncode, self.tail(c.name), c.log_path)

    def wait_until(self, ready: Callable[[float], bool], timeout_s: float, what: str,
                   names: Iterable[str] | None = None, poll_s: float = 0.1) -> None:
        """Call ready(poll_s) (a wait of at most poll_s returning True when done) until it is done, and
        between calls check that the children (all, or those named) still run: a child that dies is
        reported at once, by name, instead of after the whole time-out."""
        names = None if names is None else list(names)
        deadline = time.monotonic() + timeout_s
        while True:
            self.check_running(names)
            if ready(poll_s):
                return
            if time.monotonic() > deadline:
                self.check_running(names)
                raise NotReady(what, timeout_s)

    def stop_together(self, names: Iterable[str], timeout_s: float = 5.0) -> dict[str, int | None]:
        """Stop several children at once: SIGINT to all, then wait for each (SIGTERM, SIGKILL for those that
        stay); their exit codes. A child already gone keeps its code."""
        procs = {n: self.get(n).proc for n in names}
        for p in procs.values():
            if p.poll() is None:
                try:
                    os.killpg(p.pid, signal.SIGINT)
                except ProcessLookupError:
                    pass
        deadline = time.monotonic() + timeout_s
        codes: dict[str, int | None] = {}
        for n, p in procs.items():
            try:
                codes[n] = p.wait(max(0.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                codes[n] = _stop(p, 0.0, signal.SIGTERM)
        return codes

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
