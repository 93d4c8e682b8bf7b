"""Shared fixtures: real processes on loopback, always cleaned up."""

from __future__ import annotations

import contextlib
import os
import queue
import re
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from sitl.procs import die_with_parent

REPO = Path(__file__).resolve().parents[1]
SHARED = REPO.parent / "shared"
TIERS = ("unit", "flight", "sitl", "interop", "fuzz")


def pytest_collection_modifyitems(items) -> None:
    """Each test is marked with its tier, the folder it is in (`-m sitl`, `-m "not fuzz"`)."""
    for item in items:
        tier = Path(str(item.path)).relative_to(REPO / "tests").parts[0]
        if tier in TIERS:
            item.add_marker(getattr(pytest.mark, tier))


class Proc:
    """A child process whose output lines are collected by a thread."""

    def __init__(self, args: list[str], *, env: dict | None = None, cwd: Path | None = None,
                 ignore_sigint: bool = False):  # fmt: skip
        """``ignore_sigint``: the child starts with SIGINT ignored, as a command started
        with & by a non-interactive shell does."""
        self.args = args
        on_exit = die_with_parent()

        def preexec() -> None:
            if on_exit is not None:  # None off Linux
                on_exit()
            if ignore_sigint:
                signal.signal(signal.SIGINT, signal.SIG_IGN)

        self.popen = subprocess.Popen(
            args,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL,
            text=True,
            cwd=cwd or REPO,
            env={**os.environ, "PYTHONUNBUFFERED": "1", **(env or {})},
            start_new_session=True,
            preexec_fn=preexec,  # killed with the test run, however it ends
        )
        self.lines: list[str] = []
        self._q: queue.Queue[str | None] = queue.Queue()
        threading.Thread(target=self._pump, daemon=True).start()

    def _pump(self) -> None:
        for line in self.popen.stdout:
            self.lines.append(line.rstrip("\n"))
            self._q.put(line.rstrip("\n"))
        self._q.put(None)

    def wait_for(self, pattern: str, timeout_s: float = 20.0) -> re.Match:
        """The first output line matching `pattern` (searching what came already too)."""
        rx = re.compile(pattern)
        for line in list(self.lines):
            if m := rx.search(line):
                return m
        deadline = time.monotonic() + timeout_s
        while (left := deadline - time.monotonic()) > 0:
            try:
                line = self._q.get(timeout=left)
            except queue.Empty:
                break
            if line is None:
                time.sleep(0.05)
                break
            if m := rx.search(line):
                return m
        raise AssertionError(
            f"{self.args[:3]}: no line matching {pattern!r} within {timeout_s}s; "
            f"output so far:\n" + "\n".join(self.lines[-40:])
        )

    @property
    def output(self) -> str:
        return "\n".join(self.lines)

    def stop(self, sig: int = signal.SIGTERM, timeout_s: float = 10.0) -> int | None:
        if self.popen.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(self.popen.pid, sig)
            try:
                self.popen.wait(timeout_s)
            except subprocess.TimeoutExpired:
                os.killpg(self.popen.pid, signal.SIGKILL)
                self.popen.wait(5)
        return self.popen.returncode


@pytest.fixture
def spawn():
    """spawn(args) -> Proc; every process is killed at the end of the test."""
    procs: list[Proc] = []

    def _spawn(args: list[str], **kw) -> Proc:
        p = Proc(args, **kw)
        procs.append(p)
        return p

    yield _spawn
    for p in procs:
        p.stop()


def python_module(module: str, *args: str) -> list[str]:
    return [sys.executable, "-m", module, *args]
