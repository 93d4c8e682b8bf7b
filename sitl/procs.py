"""Child processes for the SITL harness: started in their own session, their output
collected line by line (and copied to a log file), waited for, and always stopped.

``Child.stop()`` sends SIGTERM to the child's whole process group, waits, then SIGKILL:
nothing the harness started outlives it. Should the harness itself die without stopping
them (SIGKILL, a timeout's SIGTERM in a script without a handler), every child is sent
SIGTERM by the kernel (Linux PR_SET_PDEATHSIG, `die_with_parent`): no orphans, ever.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import queue
import re
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path


class ChildError(RuntimeError):
    """A child process did not become ready, or exited when it should not have."""


def free_port(kind: int = socket.SOCK_STREAM) -> int:
    """A port on 127.0.0.1 that is free now (the OS's pick; a tiny race is possible)."""
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def python_command(module: str, *args: str, profile: Path | None = None) -> list[str]:
    """``python -m module args``, with this interpreter (the project's virtualenv);
    with ``profile``, under cProfile, its statistics written there when it exits."""
    if profile is not None:
        return [sys.executable, "-m", "cProfile", "-o", str(profile), "-m", module, *args]
    return [sys.executable, "-m", module, *args]


CLK_TCK = os.sysconf("SC_CLK_TCK")


def proc_usage(pid: int) -> dict[str, float] | None:
    """CPU seconds (user, system) and context switches of a process, from /proc (Linux).

    ``wakeups``: voluntary switches (it slept, then was woken); ``preempted``: involuntary
    ones (another runnable process took its CPU). None when the process is gone."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
        status = Path(f"/proc/{pid}/status").read_text()
    except OSError:
        return None
    switches = dict(
        line.split(":", 1) for line in status.splitlines() if line.endswith(tuple("0123456789"))
    )
    return {
        "user_s": int(stat[11]) / CLK_TCK,
        "sys_s": int(stat[12]) / CLK_TCK,
        "wakeups": float(switches.get("voluntary_ctxt_switches", 0)),
        "preempted": float(switches.get("nonvoluntary_ctxt_switches", 0)),
    }


def usage_between(before: dict | None, after: dict | None) -> dict[str, float] | None:
    """What a process used between two ``proc_usage`` readings."""
    if before is None or after is None:
        return None
    return {k: after[k] - before[k] for k in after}


PR_SET_PDEATHSIG = 1  # linux/prctl.h


def die_with_parent(parent_pid: int | None = None):
    """A ``preexec_fn``: the child is sent SIGTERM when the process that started it dies
    (Linux only; elsewhere nothing). Checks the parent is still there afterwards, since
    it may have died before the call."""
    parent = os.getpid() if parent_pid is None else parent_pid
    if not sys.platform.startswith("linux"):
        return None

    def _in_child() -> None:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(PR_SET_PDEATHSIG, signal.SIGTERM)
        if os.getppid() != parent:
            os.kill(os.getpid(), signal.SIGTERM)

    return _in_child


class Child:
    """One process; ``lines`` holds its output (stdout and stderr merged)."""

    def __init__(
        self,
        name: str,
        args: list[str],
        *,
        log_path: Path | None = None,
        echo: Callable[[str], None] | None = None,
        cwd: Path | None = None,
    ) -> None:
        self.name = name
        self.args = args
        self.lines: list[str] = []
        self._queue: queue.SimpleQueue[str | None] = queue.SimpleQueue()
        self._echo = echo
        self._log = open(log_path, "w", encoding="utf-8") if log_path else None  # noqa: SIM115
        self.popen = subprocess.Popen(
            args,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL,
            text=True,
            cwd=cwd,
            env={**os.environ, "PYTHONUNBUFFERED": "1"},
            start_new_session=True,  # its own process group: stop() reaches its children
            preexec_fn=die_with_parent(),
        )
        self._pump_thread = threading.Thread(target=self._pump, name=f"{name}-out", daemon=True)
        self._pump_thread.start()

    def _pump(self) -> None:
        for raw in self.popen.stdout:
            line = raw.rstrip("\n")
            self.lines.append(line)
            if self._log is not None and not self._log.closed:
                self._log.write(line + "\n")
                self._log.flush()
            if self._echo is not None:
                self._echo(line)
            self._queue.put(line)
        self._queue.put(None)

    @property
    def pid(self) -> int:
        return self.popen.pid

    @property
    def returncode(self) -> int | None:
        return self.popen.poll()

    def running(self) -> bool:
        return self.popen.poll() is None

    def tail(self, n: int = 20) -> str:
        return "\n".join(self.lines[-n:])

    def wait_for(self, pattern: str, timeout_s: float) -> re.Match:
        """The first output line matching ``pattern``; ChildError on timeout or exit."""
        rx = re.compile(pattern)
        seen = 0
        deadline = time.monotonic() + timeout_s
        while True:
            lines = self.lines
            for line in lines[seen:]:
                if match := rx.search(line):
                    return match
            seen = len(lines)
            left = deadline - time.monotonic()
            if left <= 0:
                raise ChildError(
                    f"{self.name}: no line matching {pattern!r} within {timeout_s:g} s; "
                    f"last output:\n{self.tail()}"
                )
            try:
                item = self._queue.get(timeout=min(left, 0.2))
            except queue.Empty:
                continue
            if item is None:
                self.popen.wait(5)
                for line in self.lines[seen:]:
                    if match := rx.search(line):
                        return match
                raise ChildError(
                    f"{self.name} exited with code {self.popen.returncode} before printing "
                    f"{pattern!r}; last output:\n{self.tail()}"
                )

    def wait(self, timeout_s: float | None = None) -> int | None:
        """The exit code, or None if still running after ``timeout_s``."""
        try:
            return self.popen.wait(timeout_s)
        except subprocess.TimeoutExpired:
            return None

    def send_signal(self, signum: int) -> None:
        """Send ``signum`` to the child's process group (nothing if it has exited)."""
        if self.popen.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(self.popen.pid, signum)

    def stop(self, *, signum: int = signal.SIGTERM, timeout_s: float = 10.0) -> int:
        """Stop the process group (``signum``, then SIGKILL after ``timeout_s``); exit code."""
        self.send_signal(signum)
        if self.wait(timeout_s) is None:
            self.send_signal(signal.SIGKILL)
            self.popen.wait(5)
        self._pump_thread.join(2.0)
        if self._log is not None and not self._log.closed:
            self._log.close()
        return self.popen.returncode
